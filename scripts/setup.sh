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
if ! .venv/bin/python -c "import torch, sys; sys.exit(0 if torch.__version__.split('+')[0] == '$TORCH_VERSION' else 1)" 2>/dev/null; then
  echo "setup: installing torch==$TORCH_VERSION (about 4.7 GB, a few minutes)"
  .venv/bin/pip install --quiet --disable-pip-version-check "torch==$TORCH_VERSION" numpy
fi
# numpy silences a torch warning; mujoco is the peer of the physics benchmark (scripts/mujoco_stand.py);
# tensorboard is the real reader the tests check our event files with (learner/tests/).
if ! .venv/bin/python -c "import numpy, mujoco, tensorboard" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check numpy mujoco tensorboard
fi
# iceoryx2's Python binding for the MuJoCo robot side (scripts/robot_mujoco.py); it must be the
# Rust crate's version exactly (iceoryx2 refuses to connect other versions).
if ! .venv/bin/python -c "import importlib.metadata as m, sys; sys.exit(0 if m.version('iceoryx2') == '0.10.0' else 1)" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "iceoryx2==0.10.0"
fi

echo "setup: building the release binaries"
cargo build --release --workspace --bins
echo "setup: done; binaries in target/release/"
