#!/usr/bin/env bash
# The pipeline's learning check: the Pendulum recipe (configs/pendulum.toml) trained for 200k env
# steps on each of 5 seeds, each final policy judged in gymnasium's own Pendulum-v1 by its mean
# action over 20 episodes (scripts/pendulum_gym_eval.py, reset seeds 0-19). A seed passes at a
# mean return of -220 or better (docs/RESULTS.md, "Pendulum learning check"); the script exits 1
# when any seed fails. About 1 minute per seed on a 2-core machine alone.
#
#   bash scripts/pendulum_check.sh [--seeds "1 2 3 4 5"] [--steps 200000] [--pass -220] [--out DIR]
#
# Prints one line per seed (`pendulum_check seed=S gym_return=R pass=yes|no run=DIR`) and a
# summary line; the runs stay under DIR (default runs/pendulum-check-<UTC time>).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"

seeds="1 2 3 4 5"
steps=200000
pass=-220
out=runs/pendulum-check-$(date -u +%Y%m%dT%H%M%SZ)
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --pass) pass="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) sed -n '2,/^set /{/^#/p}' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "pendulum_check.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
for s in $seeds; do
  [[ $s =~ ^[0-9]+$ ]] || { echo "pendulum_check.sh: --seeds: '$s' is not a non-negative integer" >&2; exit 2; }
done
[[ $steps =~ ^[1-9][0-9]*$ ]] || { echo "pendulum_check.sh: --steps: '$steps' is not a positive integer" >&2; exit 2; }
[[ $pass =~ ^-?[0-9]+([.][0-9]+)?$ ]] || { echo "pendulum_check.sh: --pass: '$pass' is not a number" >&2; exit 2; }
[ -x target/release/broker ] || { echo "pendulum_check.sh: no target/release/broker: run bash scripts/setup.sh" >&2; exit 2; }
.venv/bin/python -c "import gymnasium" 2>/dev/null || { echo "pendulum_check.sh: gymnasium is not in .venv: run bash scripts/setup.sh" >&2; exit 2; }

mkdir -p "$out"
failed=0
returns=()
for s in $seeds; do
  log="$out/seed-$s.log"
  if ! target/release/broker train --config configs/pendulum.toml --seed "$s" --name "seed-$s" \
      --set run.max_env_steps="$steps" --runs-dir "$out" >"$log" 2>&1; then
    echo "pendulum_check seed=$s training failed (see $log)"
    failed=$((failed + 1))
    continue
  fi
  run=$(sed -n 's/.*event=run_dir path=\([^ ]*\).*/\1/p' "$log" | head -1)
  [ -n "$run" ] || { echo "pendulum_check seed=$s: no event=run_dir line in $log"; failed=$((failed + 1)); continue; }
  line=$(.venv/bin/python scripts/pendulum_gym_eval.py "$run" --episodes 20 --seed 0)
  r=$(sed -n 's/.*mean_return=\([^ ]*\).*/\1/p' <<<"$line")
  ok=$(awk -v r="$r" -v p="$pass" 'BEGIN { print (r >= p) ? "yes" : "no" }')
  [ "$ok" = yes ] || failed=$((failed + 1))
  returns+=("$r")
  echo "pendulum_check seed=$s gym_return=$r pass=$ok run=$run"
done
n=$(wc -w <<<"$seeds")
echo "pendulum_check passed=$((n - failed))/$n threshold=$pass steps=$steps returns=${returns[*]:-none}"
[ "$failed" -eq 0 ]
