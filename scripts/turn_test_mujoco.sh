#!/usr/bin/env bash
# The turn test (paper §IV-A) in MuJoCo, through the deployment path: for each case (left/right
# 45°/90°) and roll-out, scripts/deploy_sim.sh runs the policy with `deploy` against
# scripts/robot_mujoco.py, which plays the operator from the ball's truth (--turn); then
# `dribble-eval --turn-tracks` fits the lines and writes the table and the tracks.
#
#   scripts/turn_test_mujoco.sh [--checkpoint DIR] [--per-case N] [--symmetric] [--start-wait S] [--hold S] [--out DIR]
#
# --hold S: the turned command is held S s (default 4, the paper-style window); 10 adds the long
# window (the second line fitted over the hold's second half), as dribble-eval --turn-hold-s 10.
# --start-wait S: each roll-out first commands zero for its own uniform draw in [0, S) s after the
# policy takes over (robot_mujoco.py --turn-start-wait; recorded as case.toml's start_wait_s), so
# the roll-outs reach the turn at different points of the gait cycle, as `dribble-eval
# --turn-start-wait-s` and scripts/judge_turns.sh do in rapier (0.8 s there); 0, the default:
# every roll-out starts at once.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
checkpoint=models/dribble-stage2
per_case=5
out=runs/turn-test-mujoco
sym=()
wait=0
hold=4
while [ $# -gt 0 ]; do
  case "$1" in
    --checkpoint) checkpoint="$2"; shift 2 ;;
    --per-case) per_case="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --symmetric) sym=(--symmetric); shift ;;
    --start-wait) wait="$2"; shift 2 ;;
    --hold) hold="$2"; shift 2 ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "turn_test_mujoco.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$per_case" =~ ^[1-9][0-9]*$ ]] || { echo "turn_test_mujoco.sh: --per-case $per_case: a whole number from 1" >&2; exit 2; }
python3 -c "import sys; w = float(sys.argv[1]); sys.exit(0 if 0 <= w <= 5 else 1)" "$wait" 2>/dev/null \
  || { echo "turn_test_mujoco.sh: --start-wait $wait: seconds from 0 to 5" >&2; exit 2; }
[[ "$hold" =~ ^[0-9]+$ ]] && [ "$hold" -ge 4 ] && [ "$hold" -le 60 ] \
  || { echo "turn_test_mujoco.sh: --hold $hold: whole seconds from 4 to 60" >&2; exit 2; }
# Ramp, start wait and the way to the turn circle take up to 16 s; then the hold.
seconds=$((16 + hold))
rm -rf "$out"
mkdir -p "$out"
dirs=()
k=0
for turn in 45 90 -45 -90; do
  for r in $(seq 1 "$per_case"); do
    k=$((k + 1))
    # ±0.1 m/s on each axis of the command, drawn per roll-out (seeded by its index).
    read -r vx vy < <(python3 -c "import random; r = random.Random($k); print(1 + r.uniform(-0.1, 0.1), r.uniform(-0.1, 0.1))")
    # The start wait from its own stream (the commands' draws unchanged).
    sw=$(python3 -c "import random; print(random.Random(7761 * 1000 + $k).uniform(0, 1) * $wait)")
    dir="$out/turn${turn}-$r"
    echo "turn_test_mujoco: turn $turn°, roll-out $r, command ($vx, $vy), start wait $sw s" >&2
    bash scripts/deploy_sim.sh --robot mujoco --checkpoint "$checkpoint" --seconds "$seconds" --ball 0.5,0 --script none "${sym[@]}" --out "$dir" \
      -- --turn "$turn" --turn-command "$vx,$vy" --turn-start-wait "$sw" --turn-hold "$hold" --seed "$k" > "$dir.log" 2>&1 || { echo "failed: see $dir.log" >&2; exit 1; }
    speed=$(python3 -c "import math; print(math.hypot($vx, $vy))")
    printf 'turn_deg = %s.0\nspeed = %s\nstart_wait_s = %s\n' "$turn" "$speed" "$sw" > "$dir/case.toml"
    dirs+=("$dir")
  done
done
target/release/dribble-eval --checkpoint "$checkpoint" --turn-tracks "${dirs[@]}" --turn-hold-s "$hold" --out "$out"
