"""The MuJoCo ball (scripts/mujoco_ball.py) against the pitch standard and rapier's ball
(sim-worker/src/ball.rs has the same three tests). Run: .venv/bin/python -m unittest scripts/test_mujoco_ball.py
(tests/tests/deploy.rs runs it)."""

import math
import pathlib
import sys
import unittest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import mujoco_ball as mb  # noqa: E402


class BallRollTest(unittest.TestCase):
    def test_the_nominal_ball_rolled_off_the_standards_ramp_stops_inside_the_fifa_band(self):
        ball = mb.MujocoBall.load()
        d = mb.roll_distance(ball, mb.ramp_speed(ball))
        lo, hi = ball.f["roll_test_band_m"]
        predicted = ball.f["roll_test_height_m"] / ball.f["rolling_resistance"]
        self.assertTrue(lo <= d <= hi, f"stopped after {d:.2f} m, band {lo}-{hi} m")
        self.assertLess(abs(d - predicted), 0.1 * predicted, f"stopped after {d:.2f} m, h/mu_r {predicted:.2f} m")

    def test_more_rolling_resistance_or_ground_drag_stops_the_ball_sooner(self):
        far = mb.roll_distance(mb.MujocoBall.load(), 2.0)
        near = mb.roll_distance(mb.MujocoBall.load(rolling_resistance=0.25), 2.0)
        self.assertLess(near, 0.7 * far, f"mu_r 0.25: {near:.2f} m, nominal {far:.2f} m")
        ball = mb.MujocoBall.load(ground_drag=0.2)
        dragged = mb.roll_distance(ball, 2.0)
        # The rolling shell from v0: ln(1 + k v0^2 / a0) / (2k), a0 = 0.6 mu_r g, k = 0.6 c / m.
        a0, k = 0.6 * ball.f["rolling_resistance"] * 9.81, 0.6 * 0.2 / ball.mass
        predicted = math.log(1.0 + k * 4.0 / a0) / (2.0 * k)
        self.assertLess(abs(dragged - predicted), 0.1 * predicted, f"{dragged:.2f} m, predicted {predicted:.2f} m")

    def test_a_rolling_ball_keeps_the_analytic_share_of_a_sideways_push(self):
        share, vx, slip = mb.sideways_share(mb.MujocoBall.load(rolling_resistance=0.0, drag_coefficient=0.0))
        self.assertLess(abs(share - 0.6), 0.05 * 0.6, f"keeps {share:.3f} of J/m, a shell 0.600")
        self.assertLess(abs(vx - 1.0), 0.05, f"along x {vx:.3f} m/s")
        self.assertLess(abs(slip), 0.01, f"rolling again: slip {slip:.4f} m/s")

    def test_an_unknown_figure_is_refused_by_name(self):
        with self.assertRaisesRegex(KeyError, "rolling_resistence"):
            mb.MujocoBall.load(rolling_resistence=0.1)


if __name__ == "__main__":
    unittest.main()
