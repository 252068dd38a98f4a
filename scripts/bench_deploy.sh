#!/usr/bin/env bash
# The deploy latency benchmark (docs/BENCHMARKS.md): the paper-sized dribbling actor in `deploy`
# against the rapier robot side in another process, 10,000 control cycles at 50 Hz (≈ 205 s):
# state published → joint targets received (p50 / p99 / max, measured by the robot side), the
# loop's jitter against its absolute deadlines, and observation + inference time on their own.
# Then the transport alone against a copy-based peer (robot-io-bench: iceoryx2 vs UDP loopback).
#
#   scripts/bench_deploy.sh [--cycles N] [--checkpoint DIR]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
cycles=10000
checkpoint=models/dribble-stage1
while [ $# -gt 0 ]; do
  case "$1" in
    --cycles) cycles="$2"; shift 2 ;;
    --checkpoint) checkpoint="$2"; shift 2 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "bench_deploy.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
out=runs/bench-deploy
rm -rf "$out"
seconds=$(( cycles / 50 + 3 ))
domain="bench-$$"
target/release/robot-rapier --domain "$domain" --seconds $(( seconds + 4 )) --ball 3,0 --fov-scale 2 --out "$out/robot" > "$out.robot.log" 2>&1 &
robot=$!
sleep 0.5
target/release/deploy --checkpoint "$checkpoint" --domain "$domain" --seconds "$seconds" --ramp-s 1 --out "$out/deploy" --no-plots 2> "$out.deploy.log"
wait $robot
tail -n 1 "$out.robot.log"
echo "robot side: $(grep -E '^(states|targets|late_targets|latency_us) ' "$out/robot/summary.toml" | tr '\n' ' ')"
echo "deploy: $(grep -E '^(cycles|policy_cycles|compute_us|jitter_us|state_transport_us) ' "$out/deploy/summary.toml" | tr '\n' ' ')"
target/release/robot-io-bench --cycles 2000
