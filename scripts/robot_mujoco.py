"""The MuJoCo robot side of the robot interface: our MJCF (assets/t1/t1.xml) plus a size-5 ball,
stepped in wall-clock time as the robot would be, for `deploy` to drive — the paper's and
booster_gym's sim2sim check, and the proof that another language can take the robot's side.

It speaks core/src/robot_io.rs through scripts/dribble_robot_io.py (iceoryx2 0.10.0's Python
binding): publishes robot/<name>/state every control period and robot/<name>/ball for each camera
frame (the head camera through H2 and the calibrated offset, D455 intrinsics, latency, noise,
drop-outs), applies robot/<name>/joint_targets with the PD law τ = clip(kp·(q* − q) − kd·q̇) of the
targets' gains at every physics step (kp 0: damping). It mirrors sim-worker's robot-rapier, flag
for flag (see `target/release/robot-rapier --help`).

  .venv/bin/python scripts/robot_mujoco.py --seconds 20 --ball 1.5,0 --out runs/robot-mujoco
"""
import argparse
import collections
import math
import pathlib
import random
import signal
import sys
import time
import tomllib

import mujoco
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import dribble_robot_io as rio  # noqa: E402
from mujoco_ball import MujocoBall  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
# core/src/camera.rs Intrinsics::T1_D455 and MAX_FOV_DEG.
D455 = dict(width=1280.0, height=720.0, fx=643.898, fy=643.216, cx=649.038, cy=357.21)
MAX_FOV_DEG = 170.0


def intrinsics(fov_scale):
    """D455 with both field-of-view angles × fov_scale (Intrinsics::widened)."""
    k = dict(D455)
    if abs(fov_scale - 1.0) < 1e-12:
        return k
    for size, f in (("width", "fx"), ("height", "fy")):
        fov = 2.0 * math.degrees(math.atan(k[size] / (2.0 * D455[f])))
        k[f] = k[size] / (2.0 * math.tan(math.radians(min(fov * fov_scale, MAX_FOV_DEG)) / 2.0))
    return k


def window(s):
    a, b = (float(x) for x in s.split(":"))
    if not (0 <= a < b):
        raise argparse.ArgumentTypeError(f"{s!r}: needs 0 <= start < end")
    return (a, b)


def xy(s):
    a, b = (float(x) for x in s.split(","))
    return (a, b)


def inside(w, t):
    return w is not None and w[0] <= t < w[1]


class Robot:
    def __init__(self, a):
        cfg_path = ROOT / a.robot_config
        self.cfg = tomllib.loads(cfg_path.read_text())
        xml = (cfg_path.parent / self.cfg["model"]).read_text()
        bx, by = a.ball if a.ball is not None else (100.0, 100.0)
        # The nominal ball of sim-worker/src/ball.rs, from assets/ball.toml (scripts/mujoco_ball.py).
        self.ball = MujocoBall.load()
        xml = xml.replace("</worldbody>", self.ball.body_xml((bx, by)) + "</worldbody>", 1)
        self.m = mujoco.MjModel.from_xml_string(xml)
        self.m.opt.timestep = a.dt
        self.d = mujoco.MjData(self.m)
        m = self.m
        joints = self.cfg["joints"]
        self.n = len(joints)
        self.qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in joints])
        self.vadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in joints])
        self.act = np.array([m.actuator(j).id for j in joints])
        self.default = np.array(self.cfg["default_pose"], dtype=float)
        self.limit = np.array(self.cfg["torque_limit"], dtype=float)
        for k, i in enumerate(self.act):
            m.actuator_gaintype[i] = mujoco.mjtGain.mjGAIN_FIXED
            m.actuator_biastype[i] = mujoco.mjtBias.mjBIAS_AFFINE
            m.actuator_forcelimited[i] = 1
            m.actuator_forcerange[i] = (-self.limit[k], self.limit[k])
            m.actuator_ctrllimited[i] = 0
        self.set_gains(np.array(self.cfg["kp"], float), np.array(self.cfg["kd"], float))
        self.ball.bind(m)
        cam = self.cfg["camera"]
        self.cam_body, self.cam_offset = m.body(cam["body"]).id, np.array(cam["offset"], float)
        self.start_yaw = a.start_yaw
        self.pin()
        self.prev_v = np.zeros(3)

    def set_gains(self, kp, kd):
        for k, i in enumerate(self.act):
            self.m.actuator_gainprm[i, 0] = kp[k]
            self.m.actuator_biasprm[i, :3] = (0.0, -kp[k], -kd[k])

    def pin(self):
        """On the gantry: base at the start pose, joints at the default pose, at rest."""
        d = self.d
        d.qpos[:3] = (0.0, 0.0, self.cfg["init_height"])
        d.qpos[3:7] = (math.cos(self.start_yaw / 2), 0.0, 0.0, math.sin(self.start_yaw / 2))
        d.qpos[self.qadr] = self.default
        d.qvel[:6] = 0.0
        d.qvel[self.vadr] = 0.0
        d.ctrl[self.act] = self.default
        mujoco.mj_forward(self.m, d)

    def state(self, dt):
        d = self.d
        s = rio.RobotState()
        s.n_joints = self.n
        for k in range(self.n):
            s.q[k] = d.qpos[self.qadr[k]]
            s.dq[k] = d.qvel[self.vadr[k]]
            s.tau[k] = d.actuator_force[self.act[k]]
        w, x, y, z = d.qpos[3:7]
        s.imu_quat_xyzw[:] = (x, y, z, w)
        s.imu_gyro[:] = d.qvel[3:6]  # a free joint's angular velocity is in the body frame
        R = d.xmat[self.m.jnt_bodyid[0]].reshape(3, 3)
        acc_world = (d.qvel[:3] - self.prev_v) / dt + np.array([0.0, 0.0, 9.81])
        s.imu_acc[:] = R.T @ acc_world
        return s

    def camera_sees(self, k, max_range=15.0):
        """The ball in the optical frame when the head camera sees it, else None."""
        d = self.d
        R = d.xmat[self.cam_body].reshape(3, 3)
        cam = d.xpos[self.cam_body] + R @ self.cam_offset
        pb = R.T @ (d.xpos[self.ball.body_id] - cam)
        p = np.array([-pb[1], -pb[2], pb[0]])  # optical: x right, y down, z forward
        if p[2] <= 1e-6 or np.linalg.norm(p) > max_range:
            return None
        u, v = k["cx"] + k["fx"] * p[0] / p[2], k["cy"] + k["fy"] * p[1] / p[2]
        return p if (0 <= u <= k["width"] and 0 <= v <= k["height"]) else None


# The scripted operators of the paper's §IV-B tasks, as sim-worker/src/protocols.rs plays them in
# rapier: the robot at the origin facing +x, the ball 0.5 m ahead; world-frame commands from the
# ball's truth; trial time counts from the policy's takeover.
FIELD_HALF = (7.0, 5.0)
SUCCESS_M = 1.0
OBSTACLE_POST, OBSTACLE_R, OBSTACLE_TARGET = (2.75, 0.0), 0.25, (5.0, 0.0)


class Steer:
    """protocols.rs `steer`: every 0.2 s a command from the ball toward the goal, 0.3 to 0.8 m/s
    (0.4 m/s per metre of distance); zero within 0.6 m of a goal to stop at (`through` false),
    at least 0.3 m/s toward a waypoint to pass through (`through` true)."""

    def __init__(self):
        self.held, self.next_t = (0.0, 0.0), 0.0

    def __call__(self, ball, goal, t, through=False):
        if t >= self.next_t - 1e-9:
            self.next_t += 0.2
            dx, dy = goal[0] - ball[0], goal[1] - ball[1]
            d = math.hypot(dx, dy)
            v = min(max(0.4 * d, 0.3), 0.8)
            stop = d < 0.6 and not through
            self.held = (0.0, 0.0) if stop else (v * dx / max(d, 1e-6), v * dy / max(d, 1e-6))
        return self.held


def off_field(p):
    return abs(p[0]) > FIELD_HALF[0] or abs(p[1]) > FIELD_HALF[1]


class TargetTask:
    """Dribble to a target: ends 2 s after the ball first gets within 1 m of it, or when the ball
    leaves the field (the judging is dribble-eval's, on robot.csv)."""

    def __init__(self, goal):
        self.goal, self.steer, self.reached = goal, Steer(), None

    def command(self, t, ball, robot):
        if self.reached is None and math.hypot(ball[0] - self.goal[0], ball[1] - self.goal[1]) < SUCCESS_M:
            self.reached = t
        if self.reached is not None and t - self.reached > 2.0:
            return None, f"the ball reached the target at {self.reached:.2f} s"
        if off_field(ball):
            return None, "the ball left the field"
        return self.steer(ball, self.goal, t), ""


class ObstacleTask:
    """Obstacle avoidance: steer the ball through a point 1 m beside the post (side +1: left),
    then to the target; ends on any overlap of ball, base or foot with the post (`collided`), the
    ball within 1 m of the target, or the ball off the field."""

    def __init__(self, side):
        self.waypoint, self.steer, self.collided = (OBSTACLE_POST[0], OBSTACLE_POST[1] + side), Steer(), False

    def command(self, t, ball, robot):
        near = lambda p, margin: math.hypot(p[0] - OBSTACLE_POST[0], p[1] - OBSTACLE_POST[1]) < OBSTACLE_R + margin
        base, feet = robot
        if near(ball, 0.11) or near(base, 0.2) or any(near(f, 0.1) for f in feet):
            self.collided = True
            return None, f"the robot or the ball touched the post at {t:.2f} s"
        if math.hypot(ball[0] - OBSTACLE_TARGET[0], ball[1] - OBSTACLE_TARGET[1]) < SUCCESS_M:
            return None, f"the ball reached the target at {t:.2f} s"
        if off_field(ball):
            return None, "the ball left the field"
        through = ball[0] < OBSTACLE_POST[0]
        goal = self.waypoint if through else OBSTACLE_TARGET
        return self.steer(ball, goal, t, through), ""


STOP = []


def request_stop(signum, _frame):
    STOP.append(signum)


def main():
    # SIGINT and SIGTERM end the loop at the top of a step (not as an exception wherever it is:
    # a sample held by an interrupted frame would keep the node, and its files, alive). SIGINT is
    # honoured even when started in the background of a script (which ignores it).
    signal.signal(signal.SIGTERM, request_stop)
    signal.signal(signal.SIGINT, request_stop)
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot-config", default="assets/t1/robot.toml")
    ap.add_argument("--robot", default="t1")
    ap.add_argument("--domain", default="robot")
    ap.add_argument("--dt", type=float, default=0.002, help="physics step, s (booster_gym's MuJoCo check: 2 ms)")
    ap.add_argument("--decimation", type=int, default=10, help="physics steps per state message")
    ap.add_argument("--seconds", type=float, default=0.0, help="0: until Ctrl-C")
    ap.add_argument("--ball", type=xy, default=None, help="ball start x,y (m, world)")
    ap.add_argument("--start-yaw", type=float, default=0.0)
    ap.add_argument("--fov-scale", type=float, default=1.0)
    ap.add_argument("--camera-rate", type=float, default=30.0)
    ap.add_argument("--camera-latency", type=float, default=0.04)
    ap.add_argument("--camera-noise", type=float, default=0.02)
    ap.add_argument("--dropout", type=float, default=0.0)
    ap.add_argument("--blind", type=window, default=None, help="no camera frames in start:end (s)")
    ap.add_argument("--pause-state", type=window, default=None, help="no state messages in start:end (s)")
    ap.add_argument("--wait-targets-ms", type=float, default=3.0)
    ap.add_argument("--out", default=None, help="directory for robot.csv and summary.toml")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-gantry", action="store_true", help="start free instead of hanging until the policy takes over")
    ap.add_argument("--turn", type=float, default=None,
                    help="the turn test (paper §IV-A): this side is the operator — it commands --turn-command and turns "
                         "it by this many degrees (left positive) once the ball enters the 0.4 m circle 1.5 m past its "
                         "start; it stops --turn-hold s after the turn")
    ap.add_argument("--turn-hold", type=float, default=4.0,
                    help="--turn: hold the turned command this long, s (4, the paper-style window, to 60; 10 gives "
                         "dribble-eval --turn-tracks --turn-hold-s 10 its long window)")
    ap.add_argument("--turn-command", type=xy, default=(1.0, 0.0), help="the turn test's command before the turn, m/s")
    ap.add_argument("--turn-start-wait", type=float, default=0.0,
                    help="--turn: command zero for this long after the policy takes over, s (0 to 5; dribble-eval's "
                         "--turn-start-wait-s draws one per roll-out, turn_test_mujoco.sh --start-wait does here), so the "
                         "roll-out reaches the turn at another point of the gait cycle; 0: the command from the start")
    ap.add_argument("--target", type=xy, default=None,
                    help="dribble to target (paper §IV-B): this side is the operator — it steers the ball to x,y (m) as "
                         "dribble-eval's does and stops 2 s after the ball first gets within 1 m of it")
    ap.add_argument("--obstacle", type=int, choices=(-1, 1), default=None,
                    help="obstacle avoidance (paper §IV-B): this side is the operator — a post of radius 0.25 m at "
                         "(2.75, 0), the ball steered past it on this side (1: left) to (5, 0); stops on touching it")
    ap.add_argument("--trial-s", type=float, default=40.0, help="--target/--obstacle: the time limit after the takeover, s")
    a = ap.parse_args()
    if not (0 < a.dt <= 0.02 and a.decimation >= 1):
        sys.exit(f"error: dt = {a.dt}, decimation = {a.decimation}: needs 0 < dt <= 0.02 and decimation >= 1")
    if not (1.0 <= a.fov_scale <= 3.0):
        sys.exit(f"error: fov_scale = {a.fov_scale} is not allowed: 1 to 3")

    if not (0.0 <= a.turn_start_wait <= 5.0):
        sys.exit(f"error: turn_start_wait = {a.turn_start_wait} is not allowed: 0 to 5 s")
    if not (4.0 <= a.turn_hold <= 60.0):
        sys.exit(f"error: turn_hold = {a.turn_hold} is not allowed: 4 to 60 s")
    if a.turn_start_wait > 0 and a.turn is None:
        sys.exit(f"error: turn_start_wait = {a.turn_start_wait} needs --turn (it delays the turn test's first command)")
    if sum(x is not None for x in (a.turn, a.target, a.obstacle)) > 1:
        sys.exit("error: --turn, --target and --obstacle are different operators: give one")
    task = TargetTask(a.target) if a.target is not None else ObstacleTask(a.obstacle) if a.obstacle is not None else None
    robot = Robot(a)
    feet_bodies = [robot.m.body(f).id for f in robot.cfg["feet"]]
    k = intrinsics(a.fov_scale)
    rng = random.Random(a.seed)
    link = rio.RobotLink(a.domain, a.robot, "robot-mujoco")
    state_pub, ball_pub = link.publisher(rio.RobotState), link.publisher(rio.BallDetection)
    targets_sub = link.subscriber(rio.JointTargets)
    command_pub = link.publisher(rio.OperatorCommand) if a.turn is not None or task is not None else None
    ball0 = np.array(a.ball if a.ball is not None else (100.0, 100.0), dtype=float)
    turned_at = None
    took_over_at, stop_at, ended_step = None, None, -1
    out = pathlib.Path(a.out) if a.out else None
    log = None
    if out:
        out.mkdir(parents=True, exist_ok=True)
        log = open(out / "robot.csv", "w")
        log.write("t_s,base_x,base_y,base_z,yaw,ball_x,ball_y,mode,latency_us\n")
    n = robot.n
    summ = dict(states=0, targets=0, late_targets=0, frames=0, frames_with_ball=0, late_steps=0, last_mode=-1, min_base_height=math.inf,
                collided=0)
    latencies, in_flight = [], collections.deque()
    on_gantry = not a.no_gantry
    last_latency = float("nan")

    def apply(tg):
        if tg.n_joints != n:
            print(f"robot-mujoco: targets for {tg.n_joints} joints, the robot has {n}: ignored", file=sys.stderr)
            return
        robot.d.ctrl[robot.act] = np.array(tg.q[:n])
        robot.set_gains(np.array(tg.kp[:n]), np.array(tg.kd[:n]))
        summ["targets"] += 1
        summ["last_mode"] = tg.mode

    t0 = time.monotonic()
    step, frames_due, exit_reason = 0, 0, ""
    try:
        while True:
            if STOP:
                exit_reason = "SIGINT/SIGTERM"
                break
            deadline = t0 + step * a.dt
            now = time.monotonic()
            if deadline > now:
                time.sleep(deadline - now)
            elif now - deadline > 1e-3:
                summ["late_steps"] += 1
            t = time.monotonic() - t0
            if a.seconds > 0 and t >= a.seconds:
                exit_reason = f"--seconds {a.seconds} reached"
                break
            d = robot.d
            if took_over_at is None and summ["last_mode"] == rio.MODE_POLICY:
                took_over_at = t
            if stop_at is not None and t >= stop_at:
                break
            if command_pub is not None and step % a.decimation == 0:
                bp = d.xpos[robot.ball.body_id]
                cmd = rio.OperatorCommand()
                if stop_at is not None:
                    # Done: the E-stop ends deploy (its damping holds the robot) until this side stops.
                    cmd.buttons = rio.BUTTON_ESTOP
                elif task is not None:
                    ts = t - took_over_at if took_over_at is not None else 0.0
                    c, why = task.command(ts, (bp[0], bp[1]), ((d.qpos[0], d.qpos[1]), [d.xpos[f][:2] for f in feet_bodies]))
                    if c is None or ts > a.trial_s:
                        exit_reason = why or f"--trial-s {a.trial_s} reached"
                        summ["collided"] = int(getattr(task, "collided", False))
                        stop_at, ended_step = t + 0.5, step
                        c = (0.0, 0.0)
                    if took_over_at is None:
                        c = (0.0, 0.0)
                    cmd.vx, cmd.vy = c
                else:
                    # The start wait (--turn-start-wait): zero, and no trigger, as dribble-eval's operator.
                    waiting = a.turn_start_wait > 0 and (took_over_at is None or t - took_over_at < a.turn_start_wait)
                    if not waiting and turned_at is None and summ["last_mode"] == rio.MODE_POLICY and math.hypot(bp[0] - ball0[0] - 1.5, bp[1] - ball0[1]) < 0.4:
                        turned_at = t
                        print(f"robot-mujoco: turn test: the ball entered the turn circle at {t:.2f} s", file=sys.stderr)
                    if turned_at is not None and t - turned_at > a.turn_hold:
                        exit_reason = f"turn test done ({a.turn_hold:g} s after the turn)"
                        stop_at, ended_step = t + 0.5, step
                    ang = math.radians(a.turn) if turned_at is not None else 0.0
                    cx, cy = a.turn_command
                    if not waiting:
                        cmd.vx, cmd.vy = cx * math.cos(ang) - cy * math.sin(ang), cx * math.sin(ang) + cy * math.cos(ang)
                command_pub.send(cmd)
            if step % a.decimation == 0:
                z = float(d.qpos[2])
                if not on_gantry and summ["last_mode"] == rio.MODE_POLICY:
                    summ["min_base_height"] = min(summ["min_base_height"], z)
                if not inside(a.pause_state, t):
                    sent = state_pub.send(robot.state(a.dt))
                    summ["states"] += 1
                    wait_until = time.monotonic() + a.wait_targets_ms / 1e3
                    answered = False
                    while True:
                        for tg in targets_sub.drain():
                            apply(tg)
                            if tg.state_seq == sent.seq:
                                answered = True
                                last_latency = (time.monotonic_ns() - tg.state_stamp_ns) / 1e3
                                if t > 1.0:
                                    latencies.append(last_latency)
                        left = wait_until - time.monotonic()
                        if answered or left <= 0 or not targets_sub.wait(left):
                            if not answered:
                                for tg in targets_sub.drain():
                                    apply(tg)
                                    answered = answered or tg.state_seq == sent.seq
                            break
                    if not answered and summ["targets"] > 0:
                        summ["late_targets"] += 1
                # Rows until the one on which the operator ended the trial (the ball's last position).
                if log and (stop_at is None or step == ended_step):
                    w, x, y, zq = d.qpos[3:7]
                    yaw = math.atan2(2 * (w * zq + x * y), 1 - 2 * (y * y + zq * zq))
                    bp = d.xpos[robot.ball.body_id]
                    log.write(f"{t:.4f},{d.qpos[0]:.4f},{d.qpos[1]:.4f},{z:.4f},{yaw:.4f},{bp[0]:.4f},{bp[1]:.4f},{summ['last_mode']},{last_latency:.1f}\n")
            else:
                for tg in targets_sub.drain():
                    apply(tg)
            while frames_due / a.camera_rate <= t:
                frames_due += 1
                if inside(a.blind, t):
                    continue
                det = rio.BallDetection()
                det.capture_ns = time.monotonic_ns()
                p = robot.camera_sees(k)
                if p is not None and rng.random() >= a.dropout:
                    det.kind, det.confidence = rio.DETECTION_POSITION, 0.9
                    det.position[:] = [float(v + a.camera_noise * rng.gauss(0.0, 1.0)) for v in p]
                else:
                    det.kind = rio.DETECTION_NONE
                in_flight.append((time.monotonic() + a.camera_latency, det))
            while in_flight and in_flight[0][0] <= time.monotonic():
                _, det = in_flight.popleft()
                ball_pub.send(det)
                summ["frames"] += 1
                summ["frames_with_ball"] += int(det.kind != rio.DETECTION_NONE)
            if on_gantry and summ["last_mode"] == rio.MODE_POLICY:
                on_gantry = False
                print(f"robot-mujoco: the policy took over at {t:.2f} s: off the gantry", file=sys.stderr)
            robot.prev_v = d.qvel[:3].copy()
            if on_gantry:
                robot.pin()
            else:
                robot.ball.apply_losses(d)
                mujoco.mj_step(robot.m, d)
                if not np.all(np.isfinite(d.qpos)):
                    exit_reason = "the physics broke (non-finite state)"
                    break
            step += 1
    except KeyboardInterrupt:
        exit_reason = "SIGINT/SIGTERM"
    finally:
        state_pub = ball_pub = targets_sub = command_pub = None
        link.close()
    lat = sorted(latencies)
    pct = (lambda p: lat[min(len(lat) - 1, round(p * (len(lat) - 1)))]) if lat else (lambda p: float("nan"))
    summ["latency_us"] = [pct(0.5), pct(0.99), lat[-1] if lat else float("nan")]
    summ["final_base_height"] = float(robot.d.qpos[2])
    summ["exit"] = exit_reason
    if a.turn is not None:
        summ["turn_start_wait_s"] = a.turn_start_wait
    if log:
        log.close()
        with open(out / "summary.toml", "w") as f:
            for key, v in summ.items():
                if isinstance(v, str):
                    f.write(f'{key} = "{v}"\n')
                elif isinstance(v, list):
                    f.write(f"{key} = [{', '.join(repr(float(x)) if math.isfinite(x) else 'nan' for x in v)}]\n")
                elif isinstance(v, float) and not math.isfinite(v):
                    f.write(f"{key} = nan\n")
                else:
                    f.write(f"{key} = {v}\n")
    print(f"robot-mujoco: {summ['states']} states, {summ['targets']} targets ({summ['late_targets']} late), "
          f"state→targets p50 {summ['latency_us'][0]:.0f} µs p99 {summ['latency_us'][1]:.0f} µs max {summ['latency_us'][2]:.0f} µs; "
          f"{summ['frames']} frames ({summ['frames_with_ball']} with the ball); base height {summ['final_base_height']:.3f} m "
          f"(lowest {summ['min_base_height']:.3f}); exit: {exit_reason}")


if __name__ == "__main__":
    main()
