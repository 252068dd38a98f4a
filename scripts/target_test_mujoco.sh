#!/usr/bin/env bash
# Dribble to target and obstacle avoidance (paper §IV-B) in MuJoCo, through the deployment path:
# for each trial scripts/deploy_sim.sh runs the policy with `deploy` against
# scripts/robot_mujoco.py, which plays the operator from the ball's truth as dribble-eval's does
# in rapier (--target X,Y; --obstacle ±1 for the side) and E-stops deploy when the trial is over;
# then `dribble-eval --target-tracks` judges the tracks by the rapier protocols' rules and writes
# the tables and the tracks.
#
#   scripts/target_test_mujoco.sh [--checkpoint DIR] [--per-target N] [--obstacle-trials N] [--symmetric] [--out DIR]
#
# Defaults: the shipped policy, 15 trials per target and 15 obstacle trials (the paper's), out
# runs/target-test-mujoco. Each trial runs in wall-clock time (up to 40 s after the takeover).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
checkpoint=models/dribble-stage2-pitch-long
per_target=15
obstacle_trials=15
out=runs/target-test-mujoco
sym=()
while [ $# -gt 0 ]; do
  case "$1" in
    --checkpoint) checkpoint="$2"; shift 2 ;;
    --per-target) per_target="$2"; shift 2 ;;
    --obstacle-trials) obstacle_trials="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --symmetric) sym=(--symmetric); shift ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "target_test_mujoco.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$per_target" =~ ^[0-9]+$ ]] || { echo "target_test_mujoco.sh: --per-target $per_target: a whole number" >&2; exit 2; }
[[ "$obstacle_trials" =~ ^[0-9]+$ ]] || { echo "target_test_mujoco.sh: --obstacle-trials $obstacle_trials: a whole number" >&2; exit 2; }
[ $((per_target + obstacle_trials)) -gt 0 ] || { echo "target_test_mujoco.sh: no trials (--per-target and --obstacle-trials are both 0)" >&2; exit 2; }
rm -rf "$out"
mkdir -p "$out"
dirs=()
k=0
run() { # name, case.toml text, robot-side flags...
  local dir="$out/$1" case="$2"
  shift 2
  k=$((k + 1))
  echo "target_test_mujoco: $(basename "$dir")" >&2
  # deploy's 45 s cover the 40 s trial after the ramp; the robot side E-stops it sooner.
  bash scripts/deploy_sim.sh --robot mujoco --checkpoint "$checkpoint" --seconds 45 --ball 0.5,0 --script none "${sym[@]}" --out "$dir" \
    -- --seed "$k" "$@" > "$dir.log" 2>&1 || { echo "failed: see $dir.log" >&2; exit 1; }
  printf '%s\n' "$case" > "$dir/case.toml"
  dirs+=("$dir")
}
# The targets of sim-worker/src/protocols.rs TARGETS, in its order.
targets=("4.5,0" "3.5,2.5" "3.5,-2.5")
for i in "${!targets[@]}"; do
  for r in $(seq 1 "$per_target"); do
    run "target$i-$r" "$(printf 'task = "target"\ntarget = %d' "$i")" --target "${targets[$i]}"
  done
done
for r in $(seq 1 "$obstacle_trials"); do
  # Alternating sides, left first (as dribble-eval's trials 0, 1, …).
  side=$(( r % 2 == 1 ? 1 : -1 ))
  run "obstacle-$r" 'task = "obstacle"' --obstacle "$side"
done
target/release/dribble-eval --checkpoint "$checkpoint" --target-tracks "${dirs[@]}" --out "$out"
