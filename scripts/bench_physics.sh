#!/usr/bin/env bash
# Physics speed of the T1 scene: rapier (target/release/sim-bench, 1/2/4 solver iterations)
# against MuJoCo stepping the same MJCF with the same dt and PD law (computed in a Python loop, and
# inside MuJoCo's actuators stepped in C), in one run, single core each.
#   scripts/bench_physics.sh [ankle kp, default 400: the nominal 50 does not stand in either engine]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
kp=${1:-400}
target/release/sim-bench --ankle-kp "$kp"
.venv/bin/python scripts/mujoco_stand.py --table --ankle-kp "$kp"
.venv/bin/python scripts/mujoco_stand.py --table --ankle-kp "$kp" --internal-pd
