#!/usr/bin/env bash
# The physics-step study of docs/BENCHMARKS.md in one run:
#  1. speed per dt: rapier (sim-bench, the T1 + ball scene, 1 solver iteration) and MuJoCo stepping
#     the same MJCF with its PD in C (scripts/mujoco_stand.py --internal-pd), ankle kp 400 so that
#     both stand without a policy, single core each;
#  2. target/release/step-study over the given t1-stand runs (cross-evaluation at every dt);
#  3. the sim2sim replay of the same episodes in MuJoCo at 2 ms for each run.
#   scripts/bench_step_study.sh [episodes] <run> [<run> ...]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
episodes=${1:?usage: bench_step_study.sh <episodes> <run> [<run> ...]}
shift
runs=("$@")
(( ${#runs[@]} > 0 )) || { echo "give at least one t1-stand run directory" >&2; exit 2; }
out=bench-out/step-study
mkdir -p "$out"

echo "| dt ms | rapier sim s / core-s | rapier policy steps / core-s | MuJoCo (PD in C) sim s / core-s | MuJoCo policy steps / core-s | rapier / MuJoCo |"
echo "|---|---|---|---|---|---|"
for dt in 0.002 0.004 0.005 0.01; do
  dec=$(python3 -c "print(round(0.02 / $dt))")
  r=$(target/release/sim-bench --ankle-kp 400 --iterations 1 --no-impulse --scenes 1 --dt "$dt" --decimation "$dec" --seconds 10 | grep "1 scene per process" | awk -F'|' '{gsub(/ /, "", $6); print $6}')
  m=$(.venv/bin/python scripts/mujoco_stand.py --table --internal-pd --ankle-kp 400 --dt "$dt" | awk -F'|' '{gsub(/ /, "", $6); print $6}')
  python3 -c "dt=$dt; r=$r; m=$m; print(f'| {dt*1000:.0f} | {r:.1f} | {r*50:.0f} | {m:.1f} | {m*50:.0f} | {r/m:.2f} |')"
done
echo

target/release/step-study --episodes "$episodes" --out "$out" $(printf -- "--policy %s " "${runs[@]}") 2>/dev/null | grep -v '^wrote'

echo "| policy | engine | rapier fall rate | fall rate | episode s | contact changes / episode | policy steps / core-s | trunk height RMS vs rapier, cm | joint RMS vs rapier, deg | foot contact agrees with rapier |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for run in "${runs[@]}"; do
  label=$(basename "$run")
  .venv/bin/python scripts/sim2sim_mujoco.py --run "$run" --episodes "$out/episodes.toml" --reference "$out/traj-$label-dt2.csv" | tail -n 1
done
