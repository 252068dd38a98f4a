#!/usr/bin/env bash
# The long fuzz campaign (issue 47): the config, checkpoint, wire, frame and robot-message fuzz tests with many more cases
# than CI's 200 per target. Usage: bash scripts/fuzz.sh [CASES]   (default 20000)
# Each target prints its seed, its case count and what was refused; any panic fails it.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
export DRIBBLE_FUZZ_CASES="${1:-20000}"
cargo test --release -p dribble-task --test fuzz_config -- --nocapture
cargo test --release -p dribble-learner --test fuzz_checkpoint -- --nocapture
cargo test --release -p dribble-core --test fuzz_wire -- --nocapture
cargo test --release -p dribble-remote --test fuzz_frames -- --nocapture
cargo test --release -p dribble-deploy --test fuzz_messages -- --nocapture
