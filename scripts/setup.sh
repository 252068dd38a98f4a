#!/usr/bin/env bash
# One-time (and idempotent) setup: the project venv with torch==2.13.0 from PyPI, then the
# release binaries built against it with an rpath, so they run without LD_LIBRARY_PATH.
# Re-running it only does what is missing.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"

TORCH_VERSION=2.13.0
PYTHON="${PYTHON:-python3}"

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating the venv in .venv"
  "$PYTHON" -m venv .venv
fi
# uv puts the same wheels from PyPI into the venv several times faster than pip (torch and its
# CUDA libraries are 4.7 GB: about 50 s instead of about 4 minutes on the CI machine); pip is the
# fallback when uv cannot be had. Its download cache lives in the checkout and goes at the end.
UV_VERSION=0.13.15
export UV_CACHE_DIR="$DRIBBLE_ROOT/.uv-cache"
if [ ! -x .venv/bin/uv ]; then
  .venv/bin/pip install --quiet --disable-pip-version-check "uv==$UV_VERSION" || echo "setup: no uv; installing with pip"
fi
pip_install() {
  if [ -x .venv/bin/uv ] && .venv/bin/uv pip install --quiet --python .venv/bin/python "$@"; then
    return 0
  fi
  .venv/bin/pip install --quiet --disable-pip-version-check "$@"
}
# Installs package $1 at exactly version $2 unless the venv has it.
pin() {
  .venv/bin/python -c "import importlib.metadata as m, sys; sys.exit(0 if m.version('$1') == '$2' else 1)" 2>/dev/null \
    || pip_install "$1==$2"
}

if ! .venv/bin/python -c "import torch, sys; sys.exit(0 if torch.__version__.split('+')[0] == '$TORCH_VERSION' else 1)" 2>/dev/null; then
  echo "setup: installing torch==$TORCH_VERSION (about 4.7 GB)"
  pip_install "torch==$TORCH_VERSION" numpy
fi
# numpy silences a torch warning; mujoco is the peer of the physics benchmark (scripts/mujoco_stand.py);
# tensorboard is the real reader the tests check our event files with (learner/tests/).
if ! .venv/bin/python -c "import numpy, mujoco, tensorboard" 2>/dev/null; then
  pip_install numpy mujoco tensorboard
fi
# iceoryx2's Python binding for the MuJoCo robot side (scripts/robot_mujoco.py); it must be the
# Rust crate's version exactly (iceoryx2 refuses to connect other versions).
pin iceoryx2 0.10.0
# The bridge to the Booster T1's own SDK (scripts/t1_sdk_bridge.py) and its tests.
pin booster-robotics-sdk-python 1.6.3
# gymnasium's own Pendulum-v1, the learning check's judge (scripts/pendulum_check.sh).
pin gymnasium 1.4.0
rm -rf "$UV_CACHE_DIR"

# libudev's headers for `operator --gamepad` (gilrs reads gamepads through evdev and libudev).
if ! pkg-config --exists libudev 2>/dev/null; then
  echo "setup: installing libudev-dev (Debian) for the gamepad"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get install -y --no-install-recommends libudev-dev pkg-config >/dev/null \
    || { $SUDO apt-get update >/dev/null && $SUDO apt-get install -y --no-install-recommends libudev-dev pkg-config >/dev/null; }
fi

echo "setup: python packages ready (${SECONDS} s); building the release binaries"
build_start=$SECONDS
cargo build --release --workspace --bins
echo "setup: done; binaries in target/release/ (build $(( SECONDS - build_start )) s, setup ${SECONDS} s)"
