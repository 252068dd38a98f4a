"""Tests of scripts/t1_sdk_bridge.py without a robot: the joint mapping against our MJCF and the
SDK's own enumeration (imported from booster-robotics-sdk-python, not copied), units and signs,
each message through the conversion functions and back, and a --dry-run process over the real
robot interface. Run by tests/tests/deploy.rs (`cargo test`), or by hand:

  .venv/bin/python -m unittest scripts/test_t1_sdk_bridge.py -v
"""
import math
import os
import pathlib
import subprocess
import sys
import time
import tomllib
import unittest
import xml.etree.ElementTree as ET

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import dribble_robot_io as rio  # noqa: E402
import t1_sdk_bridge as bridge  # noqa: E402

br = bridge.sdk()
CFG = tomllib.loads((ROOT / "assets/t1/robot.toml").read_text())
NAMES = CFG["joints"]


def rotate(q_xyzw, v):
    x, y, z, w = q_xyzw
    # v' = q v q*, expanded.
    tx, ty, tz = 2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + (y * tz - z * ty), v[1] + w * ty + (z * tx - x * tz), v[2] + w * tz + (x * ty - y * tx))


class Mapping(unittest.TestCase):
    def test_every_robot_config_joint_is_an_mjcf_joint_and_maps_to_the_sdk_joint_of_its_name(self):
        mjcf = {j.get("name") for j in ET.parse(ROOT / "assets/t1" / CFG["model"]).iter("joint")}
        self.assertLessEqual(set(NAMES), mjcf)
        idx = bridge.joint_map(NAMES, br)
        J = br.JointIndex
        want = [J.kHeadYaw, J.kHeadPitch,
                J.kLeftHipPitch, J.kLeftHipRoll, J.kLeftHipYaw, J.kLeftKneePitch, J.kCrankUpLeft, J.kCrankDownLeft,
                J.kRightHipPitch, J.kRightHipRoll, J.kRightHipYaw, J.kRightKneePitch, J.kCrankUpRight, J.kCrankDownRight]
        self.assertEqual(idx, [int(j) for j in want])
        self.assertEqual(len(set(idx)), len(idx))
        self.assertTrue(all(0 <= j < int(br.kJointCnt) for j in idx))

    def test_a_joint_the_sdk_lacks_is_refused_by_name(self):
        with self.assertRaisesRegex(ValueError, "Left_Tail_Wag"):
            bridge.joint_map(NAMES + ["Left_Tail_Wag"], br)


# A second source of the T1's serial joint order: Booster's own deploy code,
# BoosterRobotics/booster_gym, deploy/configs/T1.yaml (commit da396a0), whose per-joint lists run
# in the SDK's serial order (head 2, arms 4 + 4, waist, legs 6 + 6) and whose `parallel_mech_indexes`
# names the four ankle motors. Copied values (nothing is fetched at test time):
BOOSTER_GYM_T1 = {
    "default_qpos": [0, 0, 0.2, -1.35, 0, -0.5, 0.2, 1.35, 0, 0.5, 0,
                     -0.2, 0, 0, 0.4, -0.25, 0, -0.2, 0, 0, 0.4, -0.25, 0],
    "stiffness": [20, 20, 20, 20, 20, 20, 20, 20, 20, 20, 200,
                  200, 200, 200, 200, 50, 50, 200, 200, 200, 200, 50, 50],
    "torque_limit": [7, 7, 10, 10, 10, 10, 10, 10, 10, 10, 30,
                     60, 25, 30, 60, 24, 15, 60, 25, 30, 60, 24, 15],
    "parallel_mech_indexes": [15, 16, 21, 22],
}


class SecondSource(unittest.TestCase):
    """Our joint map against Booster's deploy config: each of our joints, at the SDK index we map it
    to, has Booster's default angle and stiffness, and the ankles Booster's torque limits (24 N·m
    pitch, 15 N·m roll) — so a pitch/roll swap of the ankles (default −0.25 against 0, limit 24
    against 15) or of two legs fails here, whatever our alias table says."""

    idx = bridge.joint_map(NAMES, br)

    def test_every_joint_has_booster_s_default_angle_and_stiffness_at_its_sdk_index(self):
        for k, (name, j) in enumerate(zip(NAMES, self.idx)):
            self.assertAlmostEqual(BOOSTER_GYM_T1["default_qpos"][j], CFG["default_pose"][k], places=6, msg=name)
            self.assertAlmostEqual(BOOSTER_GYM_T1["stiffness"][j], CFG["kp"][k], places=6, msg=name)

    def test_the_ankles_are_booster_s_parallel_motors_pitch_then_roll(self):
        ankles = {n: j for n, j in zip(NAMES, self.idx) if "Ankle" in n}
        self.assertEqual(sorted(ankles.values()), BOOSTER_GYM_T1["parallel_mech_indexes"])
        for name, j in ankles.items():
            limit = BOOSTER_GYM_T1["torque_limit"][j]
            self.assertEqual(limit, 24 if "Pitch" in name else 15, name)
            self.assertAlmostEqual(limit, CFG["torque_limit"][NAMES.index(name)], places=6, msg=name)


class SdkObjects(unittest.TestCase):
    """The state conversion on the SDK's own message types. The binding cannot fill a MotorState
    from Python (its setters are bound without a value argument: `m.q = 0.5` raises TypeError) and
    has no LowState publisher to loop one back through DDS (only `B1LowStateSubscriber`), so the
    motors keep the SDK's own defaults (0) and the IMU, which is writable, carries the values."""

    idx = bridge.joint_map(NAMES, br)

    def test_the_binding_still_refuses_motor_writes(self):
        # If this starts to fail, the binding can fill motors: use them in the test below.
        with self.assertRaises(TypeError):
            br.MotorState().q = 0.5

    def test_a_low_state_of_sdk_objects_converts(self):
        low = br.LowState()
        low.motor_state_serial = [br.MotorState() for _ in range(int(br.kJointCnt))]
        imu = br.ImuState()
        imu.rpy, imu.gyro, imu.acc = [0.1, -0.2, 0.3], [0.01, 0.02, 0.03], [0.0, 0.0, 9.81]
        low.imu_state = imu
        s = bridge.state_from_low_state(low, self.idx)
        self.assertEqual(s.n_joints, len(NAMES))
        self.assertEqual([s.q[k] for k in range(len(NAMES))], [0.0] * len(NAMES))
        want = bridge.quat_xyzw_from_rpy(0.1, -0.2, 0.3)
        for g, w in zip(s.imu_quat_xyzw, want):
            self.assertAlmostEqual(g, w, places=6)
        self.assertAlmostEqual(s.imu_gyro[1], 0.02, places=6)


class Conversions(unittest.TestCase):
    idx = bridge.joint_map(NAMES, br)

    def test_state_takes_our_joints_from_the_serial_motors_in_config_order(self):
        pose = [0.01 * (k + 1) for k in range(len(NAMES))]
        low = bridge.synthetic_low_state(br, self.idx, pose)
        for k, j in enumerate(self.idx):
            low.motor_state_serial[j].dq, low.motor_state_serial[j].tau_est = -pose[k], 10 * pose[k]
        s = bridge.state_from_low_state(low, self.idx)
        self.assertEqual(s.n_joints, len(NAMES))
        for k in range(len(NAMES)):
            self.assertAlmostEqual(s.q[k], pose[k], places=6)
            self.assertAlmostEqual(s.dq[k], -pose[k], places=6)
            self.assertAlmostEqual(s.tau[k], 10 * pose[k], places=5)
        self.assertEqual(list(s.imu_quat_xyzw), [0.0, 0.0, 0.0, 1.0])
        self.assertAlmostEqual(s.imu_acc[2], 9.81, places=5)

    def test_the_imu_attitude_is_yaw_then_pitch_then_roll(self):
        r, p, y = 0.3, -0.2, 1.1
        q = bridge.quat_xyzw_from_rpy(r, p, y)
        self.assertAlmostEqual(sum(c * c for c in q), 1.0, places=12)
        # R = Rz(y) Ry(p) Rx(r): the body x axis in the world.
        got = rotate(q, (1.0, 0.0, 0.0))
        want = (math.cos(y) * math.cos(p), math.sin(y) * math.cos(p), -math.sin(p))
        for g, w in zip(got, want):
            self.assertAlmostEqual(g, w, places=12)
        # A robot rolled right (positive roll) has its body y axis pointing up.
        up = rotate(bridge.quat_xyzw_from_rpy(0.5, 0, 0), (0.0, 1.0, 0.0))
        self.assertGreater(up[2], 0.4)

    def test_targets_go_to_a_serial_low_cmd_and_come_back_and_the_other_joints_hold(self):
        tg = rio.JointTargets()
        tg.mode, tg.n_joints = rio.MODE_POLICY, len(NAMES)
        for k in range(len(NAMES)):
            tg.q[k], tg.kp[k], tg.kd[k] = CFG["default_pose"][k] + 0.001 * k, CFG["kp"][k], CFG["kd"][k]
        others = [j for j in range(int(br.kJointCnt)) if j not in self.idx]
        hold = {j: (0.1 * j, 20.0, 0.5) for j in others}
        cmd = bridge.low_cmd_from_targets(tg, self.idx, hold, br)
        self.assertEqual(cmd.cmd_type, br.LowCmdType.SERIAL)
        self.assertEqual(len(cmd.motor_cmd), int(br.kJointCnt))
        for k, j in enumerate(self.idx):
            m = cmd.motor_cmd[j]
            self.assertAlmostEqual(m.q, tg.q[k], places=6)
            self.assertAlmostEqual(m.kp, tg.kp[k], places=5)
            self.assertAlmostEqual(m.kd, tg.kd[k], places=5)
            self.assertEqual((m.dq, m.tau), (0.0, 0.0))
        for j in others:
            m = cmd.motor_cmd[j]
            self.assertEqual((round(m.q, 6), m.kp, m.kd), (round(0.1 * j, 6), 20.0, 0.5))
        tg.n_joints = 12
        with self.assertRaisesRegex(ValueError, "12 joints"):
            bridge.low_cmd_from_targets(tg, self.idx, hold, br)

    def test_damping_is_kp_0_and_the_configs_kd_on_every_joint(self):
        kd = [2 * k for k in CFG["kd"]]
        cmd = bridge.damping_cmd(self.idx, kd, int(br.kJointCnt), br)
        self.assertEqual(cmd.cmd_type, br.LowCmdType.SERIAL)
        self.assertTrue(all(m.kp == 0.0 for m in cmd.motor_cmd))
        for k, j in enumerate(self.idx):
            self.assertAlmostEqual(cmd.motor_cmd[j].kd, kd[k], places=5)
        self.assertTrue(all(m.kd > 0 for m in cmd.motor_cmd))

    def test_the_remote_stick_is_the_command_with_a_dead_zone_and_b_latches_the_e_stop(self):
        rc = br.RemoteControllerState()
        rc.ly, rc.lx = -1.0, 0.05  # up, inside the dead zone sideways
        c, estop = bridge.command_from_remote(rc, 0.8, 0.1)
        self.assertAlmostEqual(c.vx, 0.8, places=6)
        self.assertEqual((c.vy, c.buttons, estop), (0.0, 0, False))
        rc.ly, rc.lx = 0.55, -0.55  # half back (past the dead zone: (0.55 - 0.1) / 0.9 = 0.5), half left
        c, _ = bridge.command_from_remote(rc, 0.8, 0.1)
        self.assertAlmostEqual(c.vx, -0.4, places=6)
        self.assertAlmostEqual(c.vy, 0.4, places=6)
        rc.a = True
        c, _ = bridge.command_from_remote(rc, 0.8, 0.1)
        self.assertEqual((c.vx, c.vy), (0.0, 0.0))
        rc.a, rc.b = False, True
        c, estop = bridge.command_from_remote(rc, 0.8, 0.1)
        self.assertEqual((c.vx, c.vy, c.buttons, estop), (0.0, 0.0, rio.BUTTON_ESTOP, True))
        rc.b = False
        c, estop = bridge.command_from_remote(rc, 0.8, 0.1, estop)
        self.assertEqual((c.buttons, estop), (rio.BUTTON_ESTOP, True), "the E-stop stays latched")


class DryRun(unittest.TestCase):
    def test_a_dry_run_publishes_state_prints_low_cmds_for_targets_and_damps_when_they_stop(self):
        domain = f"t1bridge{os.getpid()}"
        p = subprocess.Popen([sys.executable, str(HERE / "t1_sdk_bridge.py"), "--dry-run", "--domain", domain, "--seconds", "4"],
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        link = rio.RobotLink(domain, "t1", "test")
        try:
            states, targets = link.subscriber(rio.RobotState), link.publisher(rio.JointTargets)
            got, deadline = [], time.monotonic() + 30
            while not got and time.monotonic() < deadline:
                states.wait(0.1)
                got = states.drain()
            self.assertTrue(got, "no state from the bridge")
            self.assertAlmostEqual(got[0].q[2], CFG["default_pose"][2], places=6)
            tg = rio.JointTargets()
            tg.mode, tg.n_joints = rio.MODE_POLICY, len(NAMES)
            for k in range(len(NAMES)):
                tg.q[k], tg.kp[k], tg.kd[k] = 0.123, CFG["kp"][k], CFG["kd"][k]
            for _ in range(5):
                targets.send(tg)
                time.sleep(0.02)
        finally:
            link.close()
        out, err = p.communicate(timeout=60)
        self.assertEqual(p.returncode, 0, err)
        lines = out.splitlines()
        self.assertTrue(any("11:q=+0.123,kp=200,kd=5" in l for l in lines), out[:2000])
        self.assertRegex(err, r"no joint targets for 100 ms after [1-9][0-9]* targets: damping")
        self.assertTrue(lines and "kp=0," in lines[-1] and "kp=200" not in lines[-1], "the last command damps")
        self.assertIn("stopped (--seconds 4.0 reached), damped", err)


if __name__ == "__main__":
    unittest.main()
