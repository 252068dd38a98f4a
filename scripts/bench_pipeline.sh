#!/usr/bin/env bash
# Pipeline efficiency: end-to-end env steps/s of broker + learner + W workers against the same W
# workers stepping and inferring standalone (no transport, no learner), in one run; with the
# learner's share of each iteration, what the workers wait for, and each process's peak memory.
#   scripts/bench_pipeline.sh [config] [seconds] [--set key=value ...]
#   WORKERS="1 2" (default) picks the worker counts.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
cfg=${1:-configs/pendulum.toml}
secs=${2:-20}
out=bench-out/pipeline
rm -rf "$out"; mkdir -p "$out"
shift $(( $# > 2 ? 2 : $# )) || true
extra=("$@")
workers=${WORKERS:-1 2}

standalone() { # W -> "summed steps/s of W concurrent standalone workers" "peak RSS MiB of one"
  local w=$1 pids=() i
  for ((i = 0; i < w; i++)); do
    target/release/sim-worker --config "$cfg" --worker-id "$i" --standalone-s "$secs" "${extra[@]}" \
      > "$out/standalone-$w-$i.txt" 2> "$out/standalone-$w-$i.err" &
    pids+=($!)
  done
  wait "${pids[@]}"
  local sps rss
  sps=$(cat "$out"/standalone-"$w"-*.txt | grep standalone_sps | sed 's/standalone_sps=//' | awk '{s+=$1} END {printf "%.0f", s}')
  rss=$(grep -h standalone_peak_rss_mib "$out"/standalone-"$w"-*.txt | sed 's/.*=//' | sort -n | tail -1)
  echo "$sps $rss"
}

peak_rss() { # process-name pattern, run dir -> the largest VmHWM (MiB) among the run's processes of that name
  local pat=$1 dir=$2 best=0 pid kb
  for pid in $(pgrep -f "$pat.*$dir" || true); do
    kb=$(awk '/VmHWM/ {print $2}' "/proc/$pid/status" 2>/dev/null || echo 0)
    (( kb > best )) && best=$kb
  done
  echo $((best / 1024))
}

pipeline() { # W -> "steps/s collect_s learn_s learner_share wait_us wait_max_s learn_s_per_it learner_MiB worker_MiB"
  local w=$1
  timeout $((secs + 60)) target/release/broker train --config "$cfg" --workers "$w" --name "pipe-w$w" \
    --runs-dir "$out" --set run.max_iterations=0 --set run.max_env_steps=0 --set run.checkpoint_every=1000000 "${extra[@]}" > "$out/broker-$w.txt" 2>/dev/null &
  local pid=$!
  sleep "$secs"
  local dir lm wm
  dir=$(ls -d "$out"/pipe-w"$w"-* | head -1)
  lm=$(peak_rss "target/release/learner" "$dir")
  wm=$(peak_rss "target/release/sim-worker" "$dir")
  kill -INT "$pid"; wait "$pid" || true
  python3 - "$dir/metrics.csv" "$lm" "$wm" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))[3:]
s0, s1 = float(rows[0]["env_steps"]), float(rows[-1]["env_steps"])
t0, t1 = float(rows[0]["wall_time_s"]), float(rows[-1]["wall_time_s"])
c = sum(float(r["time/collect_s"]) for r in rows); l = sum(float(r["time/learn_s"]) for r in rows)
wait = sum(float(r["stage/wait_us"]) for r in rows) / len(rows)
wmax = max(float(r["stage/wait_max_s"]) for r in rows)
print(f"{(s1 - s0) / (t1 - t0):.0f} {c:.1f} {l:.1f} {l / (c + l):.2f} {wait:.0f} {wmax:.2f} {l / len(rows):.2f} {sys.argv[2]} {sys.argv[3]}")
PY
}

echo "config: $cfg ${extra[*]}"
echo "| workers | standalone steps/s (sum) | pipeline steps/s | pipeline / standalone | learner collect s / learn s | learner share | worker wait µs / env step | longest wait s (one update s) | peak RSS MiB: learner / worker (standalone worker) |"
echo "|---|---|---|---|---|---|---|---|---|"
for w in $workers; do
  read -r s srss < <(standalone "$w")
  read -r p c l share wait wmax lper lm wm < <(pipeline "$w")
  echo "| $w | $s | $p | $(python3 -c "print(f'{$p/$s:.2f}')") | $c / $l | $share | $wait | $wmax ($lper) | $lm / $wm ($srss) |"
done
