"""The robot interface of core/src/robot_io.rs for Python clients (iceoryx2 == the Rust crate's
version, 0.10.0): the four message layouts as ctypes structures and the service settings both
sides must create them with. docs/ROBOT_INTERFACE.md is the reference; the Rust side asserts the
same sizes and offsets.

    link = RobotLink(domain="robot", robot="t1", node="my-robot")
    pub = link.publisher(RobotState); sub = link.subscriber(JointTargets)
    s = RobotState(); s.n_joints = 14; ...; pub.send(s)
    for t in sub.drain(): ...
    link.close()   # the last node out also removes the domain's management segment

Stop a client on a flag set by signal handlers (as scripts/robot_mujoco.py does), not by a
KeyboardInterrupt raised inside an iceoryx2 call: a sample held by the interrupted frame keeps the
node, and its files in /dev/shm, alive until the process dies.
"""
import ctypes
import time

import iceoryx2 as iox2

iox2.set_log_level_from_env_or(iox2.LogLevel.Error)

ROBOT_INTERFACE_VERSION = 1
MAX_JOINTS = 32
DETECTION_NONE, DETECTION_PIXEL, DETECTION_POSITION = 0, 1, 2
BUTTON_ESTOP, BUTTON_DAMP = 1, 2
MODE_DAMPING, MODE_RAMP, MODE_POLICY = 0, 1, 2
# Service settings: identical on every side (the first side to create a service fixes them).
MAX_WRITERS, MAX_READERS = 4, 4

F32N = ctypes.c_float * MAX_JOINTS


class MsgHeader(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("size", ctypes.c_uint32), ("seq", ctypes.c_uint64), ("stamp_ns", ctypes.c_uint64)]

    @staticmethod
    def type_name():
        return "dribble::robot::MsgHeader"


class RobotState(ctypes.Structure):
    SERVICE = "state"
    _fields_ = [
        ("header", MsgHeader), ("n_joints", ctypes.c_uint32), ("flags", ctypes.c_uint32),
        ("q", F32N), ("dq", F32N), ("tau", F32N),
        ("imu_quat_xyzw", ctypes.c_float * 4), ("imu_gyro", ctypes.c_float * 3), ("imu_acc", ctypes.c_float * 3),
    ]

    @staticmethod
    def type_name():
        return "dribble::robot::RobotState"


class BallDetection(ctypes.Structure):
    SERVICE = "ball"
    _fields_ = [
        ("header", MsgHeader), ("kind", ctypes.c_uint32), ("confidence", ctypes.c_float),
        ("pixel", ctypes.c_float * 3), ("position", ctypes.c_float * 3), ("capture_ns", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name():
        return "dribble::robot::BallDetection"


class OperatorCommand(ctypes.Structure):
    SERVICE = "command"
    _fields_ = [("header", MsgHeader), ("vx", ctypes.c_float), ("vy", ctypes.c_float), ("buttons", ctypes.c_uint32), ("reserved", ctypes.c_uint32)]

    @staticmethod
    def type_name():
        return "dribble::robot::OperatorCommand"


class JointTargets(ctypes.Structure):
    SERVICE = "joint_targets"
    _fields_ = [
        ("header", MsgHeader), ("mode", ctypes.c_uint32), ("n_joints", ctypes.c_uint32),
        ("state_seq", ctypes.c_uint64), ("state_stamp_ns", ctypes.c_uint64),
        ("q", F32N), ("kp", F32N), ("kd", F32N),
    ]

    @staticmethod
    def type_name():
        return "dribble::robot::JointTargets"


# The Rust side asserts the same (core/src/robot_io.rs).
for _t, _size in ((MsgHeader, 24), (RobotState, 456), (BallDetection, 64), (OperatorCommand, 40), (JointTargets, 432)):
    assert ctypes.sizeof(_t) == _size, f"{_t.__name__}: {ctypes.sizeof(_t)} bytes, the interface says {_size}"


class Publisher:
    def __init__(self, link, t):
        self.t, self.seq = t, 0
        self.pub = link._pubsub(t).publisher_builder().create()
        self.notifier = link._event(t).notifier_builder().create()

    def send(self, msg, version=ROBOT_INTERFACE_VERSION):
        """Stamps (version, size, seq, now) and sends `msg`; returns the header as sent."""
        msg.header.version = version
        msg.header.size = ctypes.sizeof(self.t)
        msg.header.seq = self.seq
        msg.header.stamp_ns = time.monotonic_ns()
        self.seq += 1
        self.pub.send_copy(msg)
        self.notifier.notify()
        return msg.header


class Subscriber:
    def __init__(self, link, t):
        self.t = t
        self.sub = link._pubsub(t).subscriber_builder().buffer_size(8).create()
        self.listener = link._event(t).listener_builder().create()
        self.refused = 0

    def drain(self):
        """Every queued message (copies), oldest first; other versions refused and counted."""
        self.listener.try_wait()
        out = []
        while True:
            s = self.sub.receive()
            if s is None:
                return out
            m = self.t.from_buffer_copy(s.payload().contents)
            if m.header.version != ROBOT_INTERFACE_VERSION or m.header.size != ctypes.sizeof(self.t):
                self.refused += 1
                continue
            out.append(m)

    def wait(self, seconds):
        """Blocks until something may have arrived or `seconds` pass."""
        if self.sub.has_samples():
            return True
        # Under 10 µs: no wait. iceoryx2 sets the listener's timeout as its socket's SO_RCVTIMEO in
        # whole microseconds, and a zero timeval there blocks until the next event (a hang once
        # the peer goes quiet; core/src/transport.rs MIN_LISTENER_WAIT).
        if seconds >= 1e-5:
            try:
                self.listener.timed_wait(iox2.Duration.from_secs_f64(seconds))
            except iox2.ListenerWaitError:
                # A signal (Ctrl-C) interrupted the wait: Python raises KeyboardInterrupt next.
                pass
        return self.sub.has_samples()


class RobotLink:
    """A node in the robot's domain (iceoryx2 prefix `dr_<domain>_`, as core/src/run.rs)."""

    def __init__(self, domain, robot, node):
        cfg = iox2.config.global_config()
        cfg.global_cfg.prefix = iox2.FileName.new(f"dr_{domain}_")
        # Python's own SIGINT/SIGTERM handling stays in charge (KeyboardInterrupt), so that a
        # client's `finally` runs and its node is dropped cleanly.
        self.node = (iox2.NodeBuilder.new().name(iox2.NodeName.new(node)).config(cfg)
                     .signal_handling_mode(iox2.SignalHandlingMode.Disabled).create(iox2.ServiceType.Ipc))
        self.robot = robot
        self.cfg, self.prefix = cfg, f"dr_{domain}_"
        self._ps, self._ev = {}, {}
        self._ports = []

    def _name(self, t):
        return iox2.ServiceName.new(f"robot/{self.robot}/{t.SERVICE}")

    def _pubsub(self, t):
        if t not in self._ps:
            self._ps[t] = (
                self.node.service_builder(self._name(t)).publish_subscribe(t)
                .max_publishers(MAX_WRITERS).max_subscribers(MAX_READERS).max_nodes(MAX_WRITERS + MAX_READERS + 2)
                .history_size(1).subscriber_max_buffer_size(8).subscriber_max_borrowed_samples(2)
                .enable_safe_overflow(True).open_or_create()
            )
        return self._ps[t]

    def _event(self, t):
        if t not in self._ev:
            self._ev[t] = (
                self.node.service_builder(self._name(t)).event()
                .max_notifiers(MAX_WRITERS).max_listeners(MAX_READERS).max_nodes(MAX_WRITERS + MAX_READERS + 2)
                .open_or_create()
            )
        return self._ev[t]

    def publisher(self, t):
        p = Publisher(self, t)
        self._ports.append(p)
        return p

    def subscriber(self, t):
        s = Subscriber(self, t)
        self._ports.append(s)
        return s

    def close(self):
        """Drops the ports and the node; the last node of the domain also removes the domain's
        management segment (what the Rust side's Transport does on drop), so nothing is left in
        /dev/shm."""
        import gc
        import os

        for p in self._ports:
            for port in ("pub", "notifier", "sub", "listener"):
                if hasattr(p, port):
                    getattr(p, port).delete()
        self._ports, self._ps, self._ev = [], {}, {}
        cfg = self.cfg
        self.node = None
        gc.collect()
        # Listing can fail while another node of the domain is being created or removed: retry.
        alive = None
        for _ in range(20):
            try:
                alive = [n for n in iox2.Node.list(iox2.ServiceType.Ipc, cfg) if type(n).__name__ == "Alive"]
                break
            except Exception:  # noqa: BLE001 - listing is best effort
                time.sleep(0.05)
        if alive == []:
            for name in os.listdir("/dev/shm"):
                if name.startswith(self.prefix) and name.endswith("global_mgmt"):
                    try:
                        os.remove(os.path.join("/dev/shm", name))
                    except FileNotFoundError:
                        pass
