# Sourced by the other scripts: the project venv (PyTorch 2.13.0 for libtorch) and the build
# environment tch needs. Safe to source from any directory.
DRIBBLE_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export DRIBBLE_ROOT
export VIRTUAL_ENV="$DRIBBLE_ROOT/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
# torch-sys asks `python` (the venv's, because VIRTUAL_ENV is set) where libtorch lives.
export LIBTORCH_USE_PYTORCH=1
# Keep libtorch to one thread per process unless the caller says otherwise; the workers and the
# learner set their own thread counts explicitly.
export CARGO_TERM_PROGRESS_WHEN="${CARGO_TERM_PROGRESS_WHEN:-never}"
