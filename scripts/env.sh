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
# One build for users and CI (.ci/run): clippy-driver compiles the workspace's own crates (it is
# rustc plus clippy's lints; dependencies are built by plain rustc), with the same flags
# everywhere, so `launch.sh` after `.ci/run` reuses every artifact. CI's gate is that the build
# prints no warning (`.ci/run`), not a RUSTFLAGS change that would rebuild all 600 dependencies.
if [ -z "${RUSTC_WORKSPACE_WRAPPER+set}" ] && command -v clippy-driver >/dev/null 2>&1; then
  RUSTC_WORKSPACE_WRAPPER="$(command -v clippy-driver)"
  export RUSTC_WORKSPACE_WRAPPER
fi
