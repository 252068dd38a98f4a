#!/usr/bin/env bash
# The training launch script (the README's main job): sets up on first use, then starts a
# training run through the broker and renders its learning curves when it ends.
#
#   scripts/launch.sh [--pendulum] [--name NAME] [--config FILE] [--workers W] [--seed S]
#                     [--resume RUN_DIR] [-- any other `broker train` flags, e.g. --set ppo.learning_rate=3e-4]
#
# Defaults: configs/dribble-stage1.toml (the paper's stage 1: 30M env steps, hours on 2 cores;
# Ctrl-C stops it with a checkpoint, --resume goes on); --pendulum: configs/pendulum.toml, the
# one-minute check that the pipeline trains.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"

config=configs/dribble-stage1.toml
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --pendulum) config=configs/pendulum.toml; shift ;;
    --name) args+=(--name "$2"); shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --workers) args+=(--workers "$2"); shift 2 ;;
    --seed) args+=(--seed "$2"); shift 2 ;;
    --resume) args+=(--resume "$2"); shift 2 ;;
    --) shift; args+=("$@"); break ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    *) echo "launch.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

bash scripts/setup.sh >&2
out=$(mktemp)
trap 'rm -f "$out"' EXIT
set +e
target/release/broker train --config "$config" "${args[@]}" | tee "$out"
status=${PIPESTATUS[0]}
set -e
run_dir=$(sed -n 's/^event=run_dir path=\([^ ]*\).*/\1/p' "$out" | tail -1)
if [ -n "$run_dir" ] && [ -s "$run_dir/metrics.csv" ]; then
  target/release/broker plot "$run_dir" && echo "learning curves: $run_dir/curves.png"
fi
exit "$status"
