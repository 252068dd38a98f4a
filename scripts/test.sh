#!/usr/bin/env bash
# The whole test suite: setup (when needed), then every unit and multi-process test in release
# mode, which reuses the binaries setup built. Extra arguments go to `cargo test`.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
bash scripts/setup.sh
cargo test --release --workspace "$@"
