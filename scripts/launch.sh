#!/usr/bin/env bash
# The main job. Until the training pipeline lands this runs the transport demo: one subscriber
# process verifying every float that two publisher processes send through shared memory.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
bash scripts/setup.sh
run="demo-$$"
peer=target/release/transport-peer
"$peer" --run "$run" subscribe --publishers 2 --chunks-each 1000 &
sub=$!
"$peer" --run "$run" publish --worker 0 --chunks 1000 &
"$peer" --run "$run" publish --worker 1 --chunks 1000
wait
