# Source me: `source scripts/activate.sh` — venv + ROS wheels + the aslam workspace overlay.
_aslam_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
# shellcheck disable=SC1091
source "$_aslam_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$_aslam_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# shellcheck disable=SC1091
source "$_aslam_root/install/setup.sh"
unset _aslam_root
