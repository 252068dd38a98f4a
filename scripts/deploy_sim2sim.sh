#!/usr/bin/env bash
# The deploy sim2sim table: the shipped policies driven by `deploy` over the robot interface
# against both robot sides in wall-clock time — the standing policy, then the stage-1 policy
# walking to balls placed around it. Writes runs/deploy-sim2sim/table.md (scripts/deploy_report.py).
#
#   scripts/deploy_sim2sim.sh [--out DIR] [--seconds S]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
out=runs/deploy-sim2sim
seconds=20
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
    *) echo "deploy_sim2sim.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
rm -rf "$out"
mkdir -p "$out"
for side in rapier mujoco; do
  cases=("t1-stand-clamped:" "dribble-stage1:6,0" "dribble-stage1:5,3" "dribble-stage1:4,-4.5")
  for c in "${cases[@]}"; do
    policy="${c%%:*}"; ball="${c#*:}"
    dir="$out/$side-$policy-${ball/,/_}"
    args=(--robot "$side" --checkpoint "models/$policy" --seconds "$seconds" --out "$dir" --script none)
    [ -n "$ball" ] && args+=(--ball "$ball")
    [ -z "$ball" ] && args+=(--ball 100,100)
    echo "deploy_sim2sim: $side $policy ${ball:-no ball}" >&2
    bash scripts/deploy_sim.sh "${args[@]}" > "$dir.log" 2>&1 || { echo "failed: see $dir.log" >&2; exit 1; }
    printf 'side = "%s"\npolicy = "%s"\nball = "%s"\n' "$side" "$policy" "$ball" > "$dir/case.toml"
  done
done
.venv/bin/python scripts/deploy_report.py "$out"/*/ | tee "$out/table.md"
