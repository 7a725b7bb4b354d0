#!/usr/bin/env bash
# Create .venv, install the pinned wheels, fix the wheels' CMake paths, colcon build into install/.
# Idempotent: a second run only re-runs colcon's incremental build.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT="$(pwd)"
VENV="$ROOT/.venv"

pick_python() {
  # Jazzy's own Python (3.12) when present, else the default python3 (3.11 wheels exist too).
  for p in "$HOME"/.pyenv/versions/3.12*/bin/python3.12 python3.12 python3; do
    if "$p" -c 'import venv' >/dev/null 2>&1; then command -v "$p" || echo "$p"; return; fi
  done
  echo "[setup] no usable python3 found" >&2; exit 1
}

if [ ! -x "$VENV/bin/python" ]; then
  PY="$(pick_python)"
  echo "[setup] creating .venv with $PY ($("$PY" --version))"
  "$PY" -m venv "$VENV"
fi

STAMP="$VENV/.requirements.sha256"
WANT="$(sha256sum requirements.txt | cut -d' ' -f1)"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$WANT" ]; then
  echo "[setup] installing pinned requirements (first run takes a few minutes)"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet -r requirements.txt
  "$VENV/bin/python" scripts/fix_cmake_paths.py "$VENV"
  echo "$WANT" > "$STAMP"
else
  echo "[setup] requirements up to date"
fi

# shellcheck disable=SC1091
source "$VENV/bin/activate"
export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
mkdir -p "$ROOT/log"
echo "[setup] colcon build"
colcon --log-base log build --symlink-install --base-paths . --build-base build --install-base install \
  --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF >"$ROOT/log/colcon-build.txt" 2>&1 || {
    echo "[setup] colcon build failed:"; tail -60 "$ROOT/log/colcon-build.txt"; exit 1; }
echo "[setup] done. Activate with: source scripts/activate.sh"
