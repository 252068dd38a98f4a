#!/usr/bin/env bash
# The turn test (paper §IV-A) in MuJoCo, through the deployment path: for each case (left/right
# 45°/90°) and roll-out, scripts/deploy_sim.sh runs the policy with `deploy` against
# scripts/robot_mujoco.py, which plays the operator from the ball's truth (--turn); then
# `dribble-eval --turn-tracks` fits the lines and writes the table and the tracks.
#
#   scripts/turn_test_mujoco.sh [--checkpoint DIR] [--per-case N] [--symmetric] [--out DIR]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
checkpoint=models/dribble-stage2
per_case=5
out=runs/turn-test-mujoco
sym=()
while [ $# -gt 0 ]; do
  case "$1" in
    --checkpoint) checkpoint="$2"; shift 2 ;;
    --per-case) per_case="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --symmetric) sym=(--symmetric); shift ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "turn_test_mujoco.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$per_case" =~ ^[1-9][0-9]*$ ]] || { echo "turn_test_mujoco.sh: --per-case $per_case: a whole number from 1" >&2; exit 2; }
rm -rf "$out"
mkdir -p "$out"
dirs=()
k=0
for turn in 45 90 -45 -90; do
  for r in $(seq 1 "$per_case"); do
    k=$((k + 1))
    # ±0.1 m/s on each axis of the command, drawn per roll-out (seeded by its index).
    read -r vx vy < <(python3 -c "import random; r = random.Random($k); print(1 + r.uniform(-0.1, 0.1), r.uniform(-0.1, 0.1))")
    dir="$out/turn${turn}-$r"
    echo "turn_test_mujoco: turn $turn°, roll-out $r, command ($vx, $vy)" >&2
    bash scripts/deploy_sim.sh --robot mujoco --checkpoint "$checkpoint" --seconds 20 --ball 0.5,0 --script none "${sym[@]}" --out "$dir" \
      -- --turn "$turn" --turn-command "$vx,$vy" --seed "$k" > "$dir.log" 2>&1 || { echo "failed: see $dir.log" >&2; exit 1; }
    speed=$(python3 -c "import math; print(math.hypot($vx, $vy))")
    printf 'turn_deg = %s.0\nspeed = %s\n' "$turn" "$speed" > "$dir/case.toml"
    dirs+=("$dir")
  done
done
target/release/dribble-eval --checkpoint "$checkpoint" --turn-tracks "${dirs[@]}" --out "$out"
