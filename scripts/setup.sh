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
# tf2_msgs has no PyPI wheel: build our field-identical copy of its TFMessage when absent.
if [ ! -d "$ROOT/install/tf2_msgs" ] && ! python -c 'import tf2_msgs.msg' >/dev/null 2>&1; then
  echo "[setup] colcon build compat/tf2_msgs"
  colcon --log-base log build --base-paths compat/tf2_msgs --build-base build \
    --install-base install --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" \
    -DBUILD_TESTING=OFF >"$ROOT/log/colcon-build-compat.txt" 2>&1 || {
      echo "[setup] building compat/tf2_msgs failed:"; tail -60 "$ROOT/log/colcon-build-compat.txt"
      exit 1; }
  set +u
  # shellcheck disable=SC1091
  source "$ROOT/install/setup.sh"
  set -u
fi
# With --symlink-install, Python edits need no rebuild; rebuild when anything colcon installs
# (package manifests, setup files, interfaces, launch/config/docs/resource files) changed.
BUILD_STAMP="$ROOT/install/.aslam-build.sha256"
BUILD_WANT="$(find . -path ./.venv -prune -o -path ./build -prune -o -path ./install -prune \
  -o -path ./log -prune -o -path ./.git -prune -o -path ./runs -prune -o -type f \( \
  -name package.xml -o -name setup.py -o -name setup.cfg -o -name CMakeLists.txt \
  -o -name '*.msg' -o -name '*.srv' -o -name '*.action' -o -path '*/launch/*' \
  -o -path '*/config/*' -o -path '*/docs/*' -o -path '*/resource/*' \) -print \
  | LC_ALL=C sort | xargs sha256sum | sha256sum | cut -d' ' -f1)"
if [ -f "$BUILD_STAMP" ] && [ "$(cat "$BUILD_STAMP")" = "$BUILD_WANT" ]; then
  echo "[setup] workspace build up to date"
  echo "[setup] done. Activate with: source scripts/activate.sh"
  exit 0
fi
echo "[setup] colcon build"
colcon --log-base log build --symlink-install --base-paths . --build-base build --install-base install \
  --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF >"$ROOT/log/colcon-build.txt" 2>&1 || {
    echo "[setup] colcon build failed:"; tail -60 "$ROOT/log/colcon-build.txt"; exit 1; }
echo "[setup] compiling the numba kernels (cached beside the built modules)"
( set +u; source "$ROOT/scripts/activate.sh" && python scripts/warm_numba.py ) || {
    echo "[setup] compiling the numba kernels failed"; exit 1; }
echo "$BUILD_WANT" > "$BUILD_STAMP"
echo "[setup] done. Activate with: source scripts/activate.sh"
