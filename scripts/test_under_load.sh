#!/usr/bin/env bash
# The whole test suite N times in a row (default 5) on a loaded machine: two CPU-bound busy
# loops and a disk writer that fsyncs in a loop run beside it, as a busy CI machine would.
# Every run must pass; the load is stopped on exit however this script ends.
#   bash scripts/test_under_load.sh [runs, default 5] [extra cargo test arguments]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
RUNS="${1:-5}"
shift || true
bash scripts/setup.sh > /dev/null
scratch="$(mktemp -d "${TMPDIR:-/tmp}/dribble-load.XXXXXX")"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$scratch"
}
trap cleanup EXIT
for _ in 1 2; do
  bash -c 'while :; do :; done' &
  pids+=($!)
done
bash -c "while :; do dd if=/dev/zero of='$scratch/fill' bs=1M count=256 conv=fsync status=none; done" &
pids+=($!)
echo "load: 2 busy loops and a dd fsync loop (pids ${pids[*]})"
for i in $(seq 1 "$RUNS"); do
  start=$(date +%s)
  if cargo test --release --workspace "$@" > "$scratch/run-$i.log" 2>&1; then
    echo "run $i/$RUNS: green ($(( $(date +%s) - start )) s, $(grep -c '^test .* ok$' "$scratch/run-$i.log") tests)"
  else
    echo "run $i/$RUNS: FAILED"
    grep -E "panicked|FAILED|failures:" -A40 "$scratch/run-$i.log" | head -200
    exit 1
  fi
done
echo "all $RUNS runs green under load"
