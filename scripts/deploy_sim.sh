#!/usr/bin/env bash
# Deploys a policy on a simulated robot, as on the T1: a robot side in wall-clock time (MuJoCo
# by default — the sim2sim check — or our rapier scene) and `deploy` over the robot interface,
# then the plots.
#
#   scripts/deploy_sim.sh [--robot mujoco|rapier] [--checkpoint DIR] [--seconds S] [--ball X,Y]
#                         [--script COMMANDS.csv|none] [--symmetric] [--out DIR] [-- extra robot-side flags]
#
# Defaults: the shipped dribbling policy (models/dribble-stage2-pitch-long), 18 s, the ball 0.5 m
# ahead, the camera's field of view as the policy was trained (the checkpoint's
# env.dribble.fov_scale), and a scripted turning command played through `operator`
# (assets/commands/turns.csv: ahead at 0.8 m/s, 45° left at 6 s, 90° right of that at 12 s).
# --script plays another command file (t_s,vx,vy[,buttons]); `--script none` sends no command
# (a stage-1 policy walks to the ball: `--checkpoint models/dribble-stage1 --ball 4,1 --script
# none`). Output: runs/deploy-sim-<time>/{robot,deploy}/ with deploy's cycles.csv,
# summary.toml and targets.png, ball.png, in_view.png, track.png. --symmetric plays the policy
# symmetrized (`deploy --symmetric`).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"

robot=mujoco
checkpoint=models/dribble-stage2-pitch-long
seconds=18
ball=0.5,0
script=assets/commands/turns.csv
out=""
sym=()
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --robot) robot="$2"; shift 2 ;;
    --checkpoint) checkpoint="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --ball) ball="$2"; shift 2 ;;
    --script) script="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --symmetric) sym=(--symmetric); shift ;;
    --) shift; extra+=("$@"); break ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "deploy_sim.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
case "$robot" in mujoco|rapier) ;; *) echo "deploy_sim.sh: --robot is mujoco or rapier, not '$robot'" >&2; exit 2 ;; esac
[ -f "$checkpoint/config.toml" ] || { echo "deploy_sim.sh: $checkpoint/config.toml not found (a run directory or models/<name>)" >&2; exit 2; }
[ "$script" = none ] && script=""
[ -z "$script" ] || [ -f "$script" ] || { echo "deploy_sim.sh: --script $script: no such file (t_s,vx,vy[,buttons] lines, or none)" >&2; exit 2; }
[ -x target/release/deploy ] || bash scripts/setup.sh >&2
out="${out:-runs/deploy-sim-$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$out"
fov=$(sed -n 's/^fov_scale = \([0-9.]*\)/\1/p' "$checkpoint/config.toml" | head -1)
fov="${fov:-1.0}"
domain="sim-$$"
pids=()
# SIGTERM: background jobs of a script ignore SIGINT; both robot sides and operator stop cleanly on it.
cleanup() { for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT INT TERM

robot_args=(--domain "$domain" --seconds "$((seconds + 5))" --ball "$ball" --fov-scale "$fov" --out "$out/robot" "${extra[@]}")
if [ "$robot" = mujoco ]; then
  .venv/bin/python scripts/robot_mujoco.py "${robot_args[@]}" > "$out/robot.log" 2>&1 &
else
  target/release/robot-rapier "${robot_args[@]}" > "$out/robot.log" 2>&1 &
fi
pids+=($!)
if [ -n "$script" ]; then
  target/release/operator --domain "$domain" --script "$script" > "$out/operator.log" 2>&1 &
  pids+=($!)
fi
target/release/deploy --checkpoint "$checkpoint" --domain "$domain" --seconds "$seconds" --out "$out/deploy" --no-plots "${sym[@]}"
wait "${pids[0]}" || true
tail -n 1 "$out/robot.log"
target/release/deploy --plot-dir "$out/deploy"
echo "deploy_sim: plots in $out/deploy/ (targets.png, ball.png, in_view.png, track.png)"
