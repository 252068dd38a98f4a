#!/usr/bin/env bash
# Pipeline efficiency: end-to-end env steps/s of broker + learner + W workers against the same W
# workers stepping and inferring standalone (no transport, no learner), in one run.
#   scripts/bench_pipeline.sh [config] [seconds]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
cfg=${1:-configs/pendulum.toml}
secs=${2:-20}
out=bench-out/pipeline
rm -rf "$out"; mkdir -p "$out"
shift $(( $# > 2 ? 2 : $# )) || true
extra=("$@")

standalone() { # W -> summed steps/s of W concurrent standalone workers
  local w=$1 pids=() i
  for ((i = 0; i < w; i++)); do
    target/release/sim-worker --config "$cfg" --worker-id "$i" --standalone-s "$secs" > "$out/standalone-$w-$i.txt" &
    pids+=($!)
  done
  wait "${pids[@]}"
  cat "$out"/standalone-"$w"-*.txt | sed 's/standalone_sps=//' | awk '{s+=$1} END {printf "%.0f", s}'
}

pipeline() { # W -> env steps/s from metrics.csv after the first 3 iterations
  local w=$1
  timeout $((secs + 60)) target/release/broker train --config "$cfg" --workers "$w" --name "pipe-w$w" \
    --runs-dir "$out" --set run.max_iterations=0 --set run.max_env_steps=0 --set run.checkpoint_every=1000000 "${extra[@]}" > "$out/broker-$w.txt" 2>/dev/null &
  local pid=$!
  sleep "$secs"
  kill -INT "$pid"; wait "$pid" || true
  python3 - "$out"/pipe-w"$w"-*/metrics.csv <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))[3:]
s0, s1 = float(rows[0]["env_steps"]), float(rows[-1]["env_steps"])
t0, t1 = float(rows[0]["wall_time_s"]), float(rows[-1]["wall_time_s"])
c = sum(float(r["time/collect_s"]) for r in rows); l = sum(float(r["time/learn_s"]) for r in rows)
print(f"{(s1 - s0) / (t1 - t0):.0f} {c:.1f} {l:.1f}")
PY
}

echo "| workers | standalone steps/s (sum) | pipeline steps/s | pipeline/standalone | learner collect s / learn s |"
echo "|---|---|---|---|---|"
for w in 1 2; do
  s=$(standalone "$w")
  read -r p c l < <(pipeline "$w")
  echo "| $w | $s | $p | $(python3 -c "print(f'{$p/$s:.2f}')") | $c / $l |"
done
