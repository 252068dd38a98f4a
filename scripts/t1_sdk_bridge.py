"""The Booster T1's own SDK on one side, the robot interface (docs/ROBOT_INTERFACE.md) on the
other, so that `target/release/deploy` drives the real robot exactly as it drives the simulated
ones (scripts/robot_mujoco.py, target/release/robot-rapier):

  SDK LowState (serial joints, IMU)         -> robot/<name>/state      (every --state-period-ms)
  robot/<name>/joint_targets                -> SDK LowCmd, SERIAL mode (each new target)
  SDK RemoteControllerState (the T1's pad)  -> robot/<name>/command    (left stick, A zero, B E-stop)

Joints are mapped by name, from the robot config's joint list (assets/t1/robot.toml) to the SDK's
own joint enumeration (`JointIndex`): deploy's targets are joint angles of the serial chain (the
ankle's pitch and roll, as in our MJCF), so the command type is SERIAL and the state is read from
`motor_state_serial`; the SDK turns ankle pitch/roll into its two crank motors. The joints deploy
does not drive (arms, waist) hold the pose measured when the bridge starts, with --hold-kp/--hold-kd.

Safety, as deploy's own: when deploy stops answering (no new joint targets for --timeout-ms), the
bridge sends damping (kp 0, kd = the robot config's kd x --damping-kd-scale on every joint) until
targets come again; it also damps on Ctrl-C/SIGTERM before it exits, and when no state has come
from the robot for --timeout-ms it stops publishing state (deploy then damps too).

On the robot's computer, with the robot in PREP mode on the ground (Booster's own procedure):

  .venv/bin/python scripts/t1_sdk_bridge.py --net 127.0.0.1        # the SDK's network interface
  target/release/deploy --checkpoint models/dribble-stage2-pitch-long    # in another terminal

  .venv/bin/python scripts/t1_sdk_bridge.py --dry-run --seconds 2   # no SDK channel: a synthetic
      standing LowState, the robot interface for real, and every LowCmd printed instead of written

Not tested on a robot (there is none here): the mapping is checked against the SDK's enumeration
and our MJCF, the conversions by round trips (scripts/test_t1_sdk_bridge.py), --dry-run against
deploy; the remote controller's axis signs are the SDK's documented convention, not verified.
"""
import argparse
import math
import pathlib
import signal
import sys
import threading
import time
import tomllib

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import dribble_robot_io as rio  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent

# In SERIAL mode the SDK's indices kCrankUp*/kCrankDown* carry the ankle's pitch and roll (it names
# them after the parallel mode's crank motors); booster_gym's deploy reads motor_state_serial and
# writes SERIAL commands in this order.
SERIAL_ALIASES = {
    "leftanklepitch": "kCrankUpLeft", "leftankleroll": "kCrankDownLeft",
    "rightanklepitch": "kCrankUpRight", "rightankleroll": "kCrankDownRight",
}


def sdk():
    import booster_robotics_sdk_python as br
    return br


def _key(name):
    k = name.lower().replace("_", "")
    return k[2:] if k.startswith("aa") else k  # our MJCF's "AAHead_yaw"


def joint_map(names, br=None):
    """SDK joint index of each of our joints (robot config order), by name; raises naming every
    joint the SDK does not have."""
    br = br or sdk()
    members = {_key(m[1:] if m.startswith("k") else m): int(v) for m, v in br.JointIndex.__members__.items()}
    out, missing = [], []
    for n in names:
        k = _key(n)
        if k in SERIAL_ALIASES:
            out.append(int(br.JointIndex.__members__[SERIAL_ALIASES[k]]))
        elif k in members:
            out.append(members[k])
        else:
            missing.append(n)
    if missing:
        raise ValueError(f"joints {missing} have no counterpart in the SDK's JointIndex "
                         f"({', '.join(br.JointIndex.__members__)})")
    if len(set(out)) != len(out):
        raise ValueError(f"two joints map to one SDK index: {dict(zip(names, out))}")
    return out


def quat_xyzw_from_rpy(roll, pitch, yaw):
    """The SDK's IMU attitude (intrinsic Z-Y-X: yaw, then pitch, then roll) as a quaternion."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def state_from_low_state(low, idx):
    """A robot/<name>/state message from the SDK's LowState: our joints' q, dq, estimated torque
    (rad, rad/s, N*m) in robot config order, the IMU's attitude, gyro (rad/s, body) and
    accelerometer (m/s^2, body)."""
    motors = low.motor_state_serial
    s = rio.RobotState()
    s.n_joints = len(idx)
    for k, j in enumerate(idx):
        m = motors[j]
        s.q[k], s.dq[k], s.tau[k] = m.q, m.dq, m.tau_est
    imu = low.imu_state
    s.imu_quat_xyzw[:] = quat_xyzw_from_rpy(*imu.rpy)
    s.imu_gyro[:] = tuple(imu.gyro)
    s.imu_acc[:] = tuple(imu.acc)
    return s


def _motor(br, q, kp, kd):
    m = br.MotorCmd()
    m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.weight = 0, float(q), 0.0, 0.0, float(kp), float(kd), 1.0
    return m


def low_cmd_from_targets(tg, idx, hold, br=None):
    """The SDK's LowCmd (SERIAL) for deploy's joint targets: our joints from the targets (q, kp,
    kd; a damping target is kp 0), every other joint from `hold` (index -> (q, kp, kd))."""
    br = br or sdk()
    if tg.n_joints != len(idx):
        raise ValueError(f"joint targets for {tg.n_joints} joints, the robot config has {len(idx)}")
    ours = {j: (tg.q[k], tg.kp[k], tg.kd[k]) for k, j in enumerate(idx)}
    n = int(br.kJointCnt)
    cmd = br.LowCmd()
    cmd.cmd_type = br.LowCmdType.SERIAL
    cmd.motor_cmd = [_motor(br, *ours.get(j, hold.get(j, (0.0, 0.0, 0.0)))) for j in range(n)]
    return cmd


def damping_cmd(idx, damping_kd, n_sdk, br=None):
    """kp 0 everywhere, kd = `damping_kd` on our joints and the largest of them on the others."""
    br = br or sdk()
    kd = {j: damping_kd[k] for k, j in enumerate(idx)}
    other = max(damping_kd) if damping_kd else 1.0
    cmd = br.LowCmd()
    cmd.cmd_type = br.LowCmdType.SERIAL
    cmd.motor_cmd = [_motor(br, 0.0, 0.0, kd.get(j, other)) for j in range(n_sdk)]
    return cmd


def command_from_remote(rc, max_speed, dead_zone, latched_estop=False):
    """robot/<name>/command from the T1's remote controller: left stick up = +vx (forward), left
    = +vy (the SDK reports a stick pushed up or left as negative ly/lx), a dead zone then a linear
    ramp to `max_speed` m/s; A zeroes the command, B latches the E-stop (returned with it)."""
    def axis(v):
        v = max(-1.0, min(1.0, float(v)))
        if abs(v) <= dead_zone:
            return 0.0
        return math.copysign((abs(v) - dead_zone) / (1.0 - dead_zone), v)

    estop = latched_estop or bool(rc.b)
    c = rio.OperatorCommand()
    if not rc.a and not estop:
        c.vx, c.vy = -axis(rc.ly) * max_speed, -axis(rc.lx) * max_speed
    c.buttons = rio.BUTTON_ESTOP if estop else 0
    return c, estop


def describe(cmd):
    ms = cmd.motor_cmd
    body = " ".join(f"{i}:q={m.q:+.3f},kp={m.kp:g},kd={m.kd:g}" for i, m in enumerate(ms))
    return f"LowCmd {cmd.cmd_type.name} {len(ms)} motors {body}"


def synthetic_low_state(br, idx, pose):
    """A LowState of the robot standing still in `pose` (--dry-run, tests). The binding's
    MotorState cannot be written from Python (its setters refuse every value), so the motors are
    stand-ins with the same fields; the IMU is the SDK's own ImuState."""
    import types
    motors = [types.SimpleNamespace(q=0.0, dq=0.0, ddq=0.0, tau_est=0.0, mode=0, temperature=0, lost=0)
              for _ in range(int(br.kJointCnt))]
    for k, j in enumerate(idx):
        motors[j].q = float(pose[k])
    imu = br.ImuState()
    imu.rpy, imu.gyro, imu.acc = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 9.81]
    return types.SimpleNamespace(motor_state_serial=motors, imu_state=imu)


STOP = []


def main():
    signal.signal(signal.SIGTERM, lambda s, _f: STOP.append(s))
    signal.signal(signal.SIGINT, lambda s, _f: STOP.append(s))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot-config", default="assets/t1/robot.toml")
    ap.add_argument("--robot", default="t1")
    ap.add_argument("--domain", default="robot")
    ap.add_argument("--net", default="127.0.0.1", help="the SDK's network interface (ChannelFactory.Init)")
    ap.add_argument("--dds-domain", type=int, default=0)
    ap.add_argument("--state-period-ms", type=float, default=20.0, help="robot/<name>/state period (deploy's 50 Hz)")
    ap.add_argument("--timeout-ms", type=float, default=100.0, help="no new targets (or no robot state) this long: damping")
    ap.add_argument("--damping-kd-scale", type=float, default=1.0, help="damping kd = this x the robot config's kd (deploy's default)")
    ap.add_argument("--hold-kp", type=float, default=20.0, help="gains holding the joints deploy does not drive")
    ap.add_argument("--hold-kd", type=float, default=0.5)
    ap.add_argument("--max-speed", type=float, default=1.0, help="the remote's full stick, m/s")
    ap.add_argument("--dead-zone", type=float, default=0.1)
    ap.add_argument("--seconds", type=float, default=0.0, help="0: until Ctrl-C")
    ap.add_argument("--dry-run", action="store_true", help="no SDK channel: print each LowCmd instead of writing it")
    a = ap.parse_args()
    for name, v, lo, hi in (("--state-period-ms", a.state_period_ms, 1, 1000), ("--timeout-ms", a.timeout_ms, 10, 10000),
                            ("--damping-kd-scale", a.damping_kd_scale, 0, 10), ("--max-speed", a.max_speed, 0, 3),
                            ("--dead-zone", a.dead_zone, 0, 0.9)):
        if not lo <= v <= hi:
            sys.exit(f"error: {name} = {v} is not allowed: {lo} to {hi}")
    try:
        br = sdk()
    except ImportError as e:
        sys.exit(f"error: booster-robotics-sdk-python is not importable ({e}); bash scripts/setup.sh installs it")
    cfg = tomllib.loads((ROOT / a.robot_config).read_text())
    names, kd = cfg["joints"], cfg["kd"]
    idx = joint_map(names, br)
    damping_kd = [k * a.damping_kd_scale for k in kd]
    n_sdk = int(br.kJointCnt)
    print(f"t1-sdk-bridge: {len(names)} joints -> SDK indices {idx} (SERIAL), {n_sdk} SDK joints", file=sys.stderr)

    lock = threading.Lock()
    latest = {"low": None, "low_t": 0.0, "rc": None}
    if a.dry_run:
        latest["low"], latest["low_t"] = synthetic_low_state(br, idx, cfg["default_pose"]), time.monotonic()
        write = lambda cmd: print(describe(cmd), flush=True)  # noqa: E731
    else:
        def on_low(msg):
            with lock:
                latest["low"], latest["low_t"] = msg, time.monotonic()

        def on_rc(msg):
            with lock:
                latest["rc"] = msg

        br.ChannelFactory.Instance().Init(a.dds_domain, a.net)
        low_sub = br.B1LowStateSubscriber(on_low)
        low_sub.InitChannel()
        rc_sub = br.B1RemoteControllerStateSubscriber(on_rc)
        rc_sub.InitChannel()
        cmd_pub = br.B1LowCmdPublisher()
        cmd_pub.InitChannel()
        write = cmd_pub.Write

    link = rio.RobotLink(a.domain, a.robot, "t1-sdk-bridge")
    state_pub, command_pub = link.publisher(rio.RobotState), link.publisher(rio.OperatorCommand)
    targets_sub = link.subscriber(rio.JointTargets)
    counts = dict(states=0, targets=0, damping=0, refused_targets=0)
    hold, estop = None, False
    last_target_t, damping = time.monotonic(), False
    t0 = next_state = time.monotonic()
    period, timeout = a.state_period_ms / 1e3, a.timeout_ms / 1e3
    reason = ""
    try:
        while True:
            if STOP:
                reason = "SIGINT/SIGTERM"
                break
            now = time.monotonic()
            if a.seconds > 0 and now - t0 >= a.seconds:
                reason = f"--seconds {a.seconds} reached"
                break
            with lock:
                low, low_t, rc = latest["low"], latest["low_t"], latest["rc"]
            if a.dry_run:
                low_t = now
            fresh = low is not None and now - low_t < timeout
            if fresh and hold is None:
                hold = {j: (low.motor_state_serial[j].q, a.hold_kp, a.hold_kd) for j in range(n_sdk) if j not in idx}
            if fresh and now >= next_state:
                state_pub.send(state_from_low_state(low, idx))
                counts["states"] += 1
                next_state += period
                if rc is not None:
                    c, estop = command_from_remote(rc, a.max_speed, a.dead_zone, estop)
                    command_pub.send(c)
            for tg in targets_sub.drain():
                try:
                    write(low_cmd_from_targets(tg, idx, hold or {}, br))
                except ValueError as e:
                    counts["refused_targets"] += 1
                    print(f"t1-sdk-bridge: {e}: refused", file=sys.stderr)
                    continue
                counts["targets"] += 1
                last_target_t, damping = time.monotonic(), False
            if time.monotonic() - last_target_t > timeout and not damping:
                # Deploy stopped answering: damp, once per silence (the robot keeps the command).
                write(damping_cmd(idx, damping_kd, n_sdk, br))
                counts["damping"] += 1
                damping = True
                print(f"t1-sdk-bridge: no joint targets for {a.timeout_ms:.0f} ms after {counts['targets']} targets: damping",
                      file=sys.stderr)
            targets_sub.wait(max(0.0, min(next_state - time.monotonic(), 0.005)))
    finally:
        write(damping_cmd(idx, damping_kd, n_sdk, br))
        counts["damping"] += 1
        link.close()
    print(f"t1-sdk-bridge: stopped ({reason}), damped; " + " ".join(f"{k}={v}" for k, v in counts.items()), file=sys.stderr)


if __name__ == "__main__":
    main()
