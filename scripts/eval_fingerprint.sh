#!/usr/bin/env bash
# Hashes of two fixed evaluations, to prove a refactor leaves behaviour unchanged: run it before
# and after, and the two hash lists must be identical (`diff`).
#   1. `dribble-eval --protocol all` (turn, targets, obstacle, ATE) on the default policy, seed 1000;
#   2. the turn test from random starts (10 per case, held 10 s) on `models/dribble-stage2-progress`.
# Every file the two write is hashed (the reports without their wall-time lines).
# Usage: scripts/eval_fingerprint.sh --out DIR   (writes DIR/all, DIR/turn, DIR/hashes.txt; ~10 min on 2 cores)
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
out=""
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "eval_fingerprint.sh: unknown argument '$1' (allowed: --out DIR)" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] || { echo "eval_fingerprint.sh: --out DIR is required" >&2; exit 2; }
mkdir -p "$out"
target/release/dribble-eval --checkpoint models/dribble-stage2-pitch-long --protocol all --seed 1000 \
  --physics-dt 0.002 --out "$out/all" > "$out/all.log" 2>&1
target/release/dribble-eval --checkpoint models/dribble-stage2-progress --protocol turn --trials 10 --seed 2000 \
  --turn-hold-s 10 --physics-dt 0.002 --turn-start-wait-s 0.8 --out "$out/turn" > "$out/turn.log" 2>&1
# The reports' "(N s wall time on this machine)" lines are the only part that may differ.
(cd "$out" && for f in $(find all turn -type f | sort); do
  case "$f" in
    *.md) echo "$(grep -v 'wall time on this machine' "$f" | sha256sum | cut -d' ' -f1)  $f (wall-time lines left out)" ;;
    *) sha256sum "$f" ;;
  esac
done) > "$out/hashes.txt"
cat "$out/hashes.txt"
