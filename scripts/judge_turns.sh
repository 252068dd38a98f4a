#!/usr/bin/env bash
# Judge a run checkpoint by checkpoint on the turn test at the reference physics step: for each
# iteration, `dribble-eval --iteration N --protocol turn` (10 per case, the command held 10 s,
# rapier at 2 ms), then one summary line per checkpoint (scripts/turn_summary.py; the summary
# file lists every checkpoint judged with the same flags into the same --out, earlier calls'
# too). Policies of this task swing between checkpoints, and one trained at 10 ms can turn there
# and not at 2 ms (docs/RESULTS.md, round 6): pick a checkpoint from these lines, not from the
# last one.
#
#   scripts/judge_turns.sh --run DIR [--trials N] [--seed S] [--physics-dt S] [--symmetric] [--start-wait S] [--out DIR] ITER...
#
# --symmetric plays each checkpoint symmetrized (`dribble-eval --symmetric`). Each roll-out
# starts after a random 0–S s at zero command (--start-wait S, default 0.8 = one gait cycle;
# `dribble-eval --turn-start-wait-s`), so the roll-outs reach the turn at different points of
# the gait cycle: from a fixed start (--start-wait 0, how checkpoints were judged before
# 2026-12-24's round 15) every roll-out is nearly the same and a checkpoint's number is that
# one start's (docs/RESULTS.md, round 15).
#
# Beside the summary, DIR's judged checkpoints as a metrics table against env steps,
# `<out>/curves-<tag>/metrics.csv` (turn_summary.py --csv), for `broker plot`:
#   target/release/broker plot runs/A/judge-turns/curves-seed2000-dt0.002-wait0.8 runs/B/judge-turns/curves-… \
#     --columns judge/window_error_pct,judge/into_circle_pct
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
run=""
trials=10
seed=2000
dt=0.002
out=""
sym=()
wait=0.8
iters=()
while [ $# -gt 0 ]; do
  case "$1" in
    --run) run="$2"; shift 2 ;;
    --trials) trials="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --physics-dt) dt="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --symmetric) sym=(--symmetric); shift ;;
    --start-wait) wait="$2"; shift 2 ;;
    -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
    -*) echo "judge_turns.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) [[ "$1" =~ ^[0-9]+$ ]] || { echo "judge_turns.sh: iteration '$1': a whole number" >&2; exit 2; }
       iters+=("$1"); shift ;;
  esac
done
[ -n "$run" ] || { echo "judge_turns.sh: --run DIR is required (see --help)" >&2; exit 2; }
[ -f "$run/config.toml" ] || { echo "judge_turns.sh: --run $run: no config.toml there (a run directory)" >&2; exit 2; }
[ ${#iters[@]} -gt 0 ] || { echo "judge_turns.sh: no iterations given (e.g. 200 300 400)" >&2; exit 2; }
out="${out:-$run/judge-turns}"
mkdir -p "$out"
tag="seed$seed-dt$dt${sym:+-sym}"
[ "$wait" = 0 ] || tag="$tag-wait$wait"   # --start-wait 0: the tag of the judgements before round 15
summary="$out/summary-$tag.txt"
for it in "${iters[@]}"; do
  d="$out/it-$(printf '%08d' "$it")-$tag"
  target/release/dribble-eval --checkpoint "$run" --iteration "$it" --protocol turn --trials "$trials" \
    --seed "$seed" --turn-hold-s 10 --physics-dt "$dt" "${sym[@]}" --turn-start-wait-s "$wait" --out "$d" > "$d.log" 2>&1 \
    || { echo "judge_turns.sh: iteration $it failed:" >&2; tail -n 5 "$d.log" >&2; exit 1; }
  .venv/bin/python scripts/turn_summary.py "$d"
done
# The summary holds every checkpoint judged so in $out, this call's and earlier ones', in order.
judged=()
for d in "$out"/it-*-"$tag"; do
  if [ -d "$d" ]; then judged+=("$d"); fi
done
.venv/bin/python scripts/turn_summary.py --csv "$out/curves-$tag/metrics.csv" --run "$run" "${judged[@]}" > "$summary"
echo "judge_turns.sh: $summary; curves: $out/curves-$tag/metrics.csv"
