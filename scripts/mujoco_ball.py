"""The nominal ball in MuJoCo, from assets/ball.toml (generated from task/src/randomization.rs):
the same size-5 thin shell and losses as sim-worker/src/ball.rs, so a policy judged in MuJoCo
meets the ball it trained on (docs/TASK.md, "The ball").

  ball = MujocoBall.load()
  xml = xml.replace("</worldbody>", ball.body_xml((1.5, 0.0)) + "</worldbody>", 1)
  ...
  ball.bind(model)          # once the model is compiled
  ball.apply_losses(data)   # before each mj_step

Rolling resistance is MuJoCo's rolling friction (condim 6), a torque up to mu_roll * N with
mu_roll = mu_r * r, rapier's torque; air drag and ground drag are applied as external forces
(xfrc_applied). `python scripts/mujoco_ball.py` runs the ball-roll test and prints the figures;
scripts/test_mujoco_ball.py holds them to the pitch standard.
"""

import math
import pathlib
import tomllib

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
BALL_TOML = ROOT / "assets" / "ball.toml"
# MuJoCo lists a contact within this distance (margin) but only acts on it once the ball
# touches (gap = margin): "in contact" is within 2 mm, as rapier's speculative contacts.
CONTACT_BAND_M = 0.002


class MujocoBall:
    def __init__(self, figures, name="ball"):
        self.f = dict(figures)
        self.name = name
        self.body_id = self.geom_id = self.dof = None

    @classmethod
    def load(cls, path=BALL_TOML, **overrides):
        figures = tomllib.loads(pathlib.Path(path).read_text())
        for k, v in overrides.items():
            if k not in figures:
                raise KeyError(f"{k!r} is not a figure of {path} (have: {', '.join(sorted(figures))})")
            figures[k] = v
        return cls(figures)

    @property
    def radius(self):
        return self.f["radius_m"]

    @property
    def mass(self):
        return self.f["mass_kg"]

    def body_xml(self, xy, z=None):
        """The ball's <body> at (x, y) resting on the ground (or at height z of its centre)."""
        r, m = self.radius, self.mass
        inertia = 2.0 / 3.0 * m * r * r  # a thin shell, as rapier's
        z = r if z is None else z
        return (f'<body name="{self.name}" pos="{xy[0]} {xy[1]} {z}"><freejoint name="{self.name}"/>'
                f'<inertial pos="0 0 0" mass="{m}" diaginertia="{inertia} {inertia} {inertia}"/>'
                f'<geom name="{self.name}" type="sphere" size="{r}" condim="6" margin="{CONTACT_BAND_M}" gap="{CONTACT_BAND_M}" '
                f'friction="{self.f["friction"]} 0.005 {self.f["rolling_resistance"] * r}"/></body>')

    def bind(self, model):
        self.body_id = model.body(self.name).id
        self.geom_id = model.geom(self.name).id
        self.dof = model.jnt_dofadr[model.joint(self.name).id]

    def in_contact(self, data):
        return any(self.geom_id in (c.geom1, c.geom2) for c in data.contact[:data.ncon])

    def apply_losses(self, data):
        """Air drag always, ground drag while the ball touches something, as forces on the body
        for the next mj_step (sim-worker/src/ball.rs `apply_losses`)."""
        r = self.radius
        v = data.qvel[self.dof:self.dof + 3].copy()  # a free joint's linear velocity, world frame
        area = math.pi * r * r
        force = -0.5 * self.f["air_density"] * self.f["drag_coefficient"] * area * np.linalg.norm(v) * v
        c = self.f["ground_drag"]
        if c > 0.0 and self.in_contact(data):
            vh = np.array([v[0], v[1], 0.0])
            force = force - c * np.linalg.norm(vh) * vh
        data.xfrc_applied[self.body_id, :3] = force
        data.xfrc_applied[self.body_id, 3:] = 0.0


def flat_world(ball, dt=0.002):
    xml = (f'<mujoco><option timestep="{dt}"/><worldbody>'
           '<geom name="ground" type="plane" size="100 100 0.1" friction="1 0.005 0.0001" condim="3"/>'
           f'{ball.body_xml((-50.0, 0.0))}</worldbody></mujoco>')
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    ball.bind(m)
    return m, d


def set_rolling(m, d, ball, v0):
    """Rolling without slipping along +x at v0 (omega_y = v0 / r)."""
    d.qvel[ball.dof:ball.dof + 6] = (v0, 0.0, 0.0, 0.0, v0 / ball.radius, 0.0)
    mujoco.mj_forward(m, d)


def ramp_speed(ball):
    """The speed at the foot of the standards' 45-degree ramp: m g h = 1/2 m v^2 (1 + 2/3)."""
    return math.sqrt(1.2 * 9.81 * ball.f["roll_test_height_m"])


def run(m, d, ball, seconds, until=None):
    """Steps the world for `seconds` with the ball's losses, or until `until(d)` holds."""
    for _ in range(int(seconds / m.opt.timestep)):
        ball.apply_losses(d)
        mujoco.mj_step(m, d)
        if until is not None and until(d):
            return


def roll_distance(ball, v0, seconds=60.0, dt=0.002):
    m, d = flat_world(ball, dt)
    set_rolling(m, d, ball, v0)
    x0 = d.xpos[ball.body_id][0]
    run(m, d, ball, seconds, until=lambda d: np.linalg.norm(d.qvel[ball.dof:ball.dof + 3]) < 1e-3)
    return d.xpos[ball.body_id][0] - x0


def sideways_share(ball, impulse=0.2, dt=0.002):
    """A ball rolling at 1 m/s along +x is pushed by `impulse` N s along +y through its centre;
    1.5 s later: (sideways velocity over J/m, velocity along x, omega_x * r + v_y)."""
    m, d = flat_world(ball, dt)
    set_rolling(m, d, ball, 1.0)
    run(m, d, ball, 0.2)
    k = ball.dof
    d.qvel[k + 1] += impulse / ball.mass
    run(m, d, ball, 1.5)
    vx, vy = d.qvel[k], d.qvel[k + 1]
    wx = (d.xmat[ball.body_id].reshape(3, 3) @ d.qvel[k + 3:k + 6])[0]  # a free joint's omega is in the body frame
    return vy / (impulse / ball.mass), vx, wx * ball.radius + vy


def main():
    ball = MujocoBall.load()
    v0 = ramp_speed(ball)
    d = roll_distance(ball, v0)
    predicted = ball.f["roll_test_height_m"] / ball.f["rolling_resistance"]
    print(f"ball-roll test in MuJoCo {mujoco.__version__}: from {v0:.2f} m/s the nominal ball "
          f"(mu_r {ball.f['rolling_resistance']}) stopped after {d:.2f} m; h/mu_r {predicted:.2f} m; "
          f"band {ball.f['roll_test_band_m']} m")
    share, vx, slip = sideways_share(MujocoBall.load(rolling_resistance=0.0, drag_coefficient=0.0))
    print(f"sideways push: keeps {share:.3f} of J/m (a shell: 0.600); along x {vx:.3f} m/s; slip {slip:+.4f} m/s")


if __name__ == "__main__":
    main()
