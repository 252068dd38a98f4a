#!/usr/bin/env bash
# The training launch script (the README's main job): sets up on first use, then starts a
# training run through the broker and renders its learning curves when it ends.
#
#   scripts/launch.sh [--pendulum] [--name NAME] [--config FILE] [--workers W] [--seed S]
#                     [--resume RUN_DIR] [--join-ssh TARGET=HOST[:WORKERS]]...
#                     [-- any other `broker train` flags, e.g. --set ppo.learning_rate=3e-4]
#
# Other hosts (a config with [remote] listen/certs_dir, see README "Training across machines"):
# the broker prints the `broker join` command each worker host runs; --join-ssh runs it over ssh
# once the run listens (TARGET: what ssh connects to; HOST: the host's certificate name; the
# host has this repository at the same path, built, and its certificates in
# $DRIBBLE_JOIN_CERTS, default `certs/` there; $DRIBBLE_JOIN_ENDPOINT overrides the endpoint).
#
# Defaults: configs/dribble-stage1.toml (the paper's stage 1: 30M env steps, hours on 2 cores;
# Ctrl-C stops it with a checkpoint, --resume goes on); --pendulum: configs/pendulum.toml, the
# one-minute check that the pipeline trains.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"

config=configs/dribble-stage1.toml
args=()
joins=()
while [ $# -gt 0 ]; do
  case "$1" in
    --pendulum) config=configs/pendulum.toml; shift ;;
    --name) args+=(--name "$2"); shift 2 ;;
    --config) config="$2"; shift 2 ;;
    --workers) args+=(--workers "$2"); shift 2 ;;
    --seed) args+=(--seed "$2"); shift 2 ;;
    --resume) args+=(--resume "$2"); shift 2 ;;
    --join-ssh) joins+=("$2"); shift 2 ;;
    --) shift; args+=("$@"); break ;;
    -h|--help) sed -n '2,/^set /{/^#/p}' "$0"; exit 0 ;;
    *) echo "launch.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

# DRIBBLE_SKIP_SETUP=1: the binaries are built already (the tests of this script).
[ -n "${DRIBBLE_SKIP_SETUP:-}" ] || bash scripts/setup.sh >&2
out=$(mktemp)
trap 'rm -f "$out"' EXIT

# Starts `broker join` on each --join-ssh host once the run's gateway listens.
join_hosts() {
  local line="" run_id endpoint j target host workers
  while [ -z "$line" ]; do
    sleep 1
    line=$(grep -m1 '^event=remote_listening' "$out" || true)
    grep -q '^event=done\|^error' "$out" && return 0
  done
  run_id=$(sed 's/.*run_id=\([^ ]*\).*/\1/' <<<"$line")
  endpoint=${DRIBBLE_JOIN_ENDPOINT:-$(sed 's/.*endpoint=\([^ ]*\).*/\1/' <<<"$line")}
  for j in "${joins[@]}"; do
    target=${j%%=*}; host=${j#*=}; workers=2
    if [[ $host == *:* ]]; then workers=${host#*:}; host=${host%%:*}; fi
    echo "launch.sh: joining $host ($target) with $workers workers" >&2
    ssh "$target" "cd '$DRIBBLE_ROOT' && target/release/broker join '$endpoint' --run '$run_id' --host '$host' --workers '$workers' --certs '${DRIBBLE_JOIN_CERTS:-certs}'" \
      > "$out.$host.log" 2>&1 &
  done
}
if [ ${#joins[@]} -gt 0 ]; then join_hosts & fi

set +e
# tee ignores Ctrl-C (the broker stops on it and says so): the run's last lines still reach
# the terminal and "$out", and the broker never writes into a pipe whose reader has gone.
target/release/broker train --config "$config" "${args[@]}" | (trap '' INT; exec tee "$out")
status=${PIPESTATUS[0]}
set -e
run_dir=$(sed -n 's/^event=run_dir path=\([^ ]*\).*/\1/p' "$out" | tail -1)
if [ -n "$run_dir" ] && [ -s "$run_dir/metrics.csv" ]; then
  target/release/broker plot "$run_dir" && echo "learning curves: $run_dir/curves.png"
fi
exit "$status"
