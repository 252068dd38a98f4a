"""sim2sim: a trained t1-stand policy, run headless in MuJoCo on our MJCF (assets/t1/t1.xml).

The check the paper and booster_gym make before a policy goes to the robot: the policy trained in
rapier meets another engine's contacts and integrator. Everything the policy sees or commands
comes from the same tables the Rust side uses:

- the observation, its term order and scales, and the action map: assets/observations/t1-stand.toml
  (generated from task/src/spec.rs and checked against it by `cargo test -p dribble-task`);
- joints, default pose, gains and torque limits: assets/t1/robot.toml;
- the actor: the checkpoint's safetensors (normaliser included), read here without torch;
- the episodes — each one's randomization draw (gains, torque limits, joint offsets, base mass and
  CoM, friction, actuation delay, action scale) and its scripted pushes — from the `episodes.toml`
  that `target/release/step-study` wrote, so rapier and MuJoCo run the same episodes.

The PD law τ = clip(kp·(q* − q) − kd·q̇, ±limit) runs inside MuJoCo's actuators at every physics
step; new targets take effect after the episode's delay, as in sim-worker/src/t1.rs. With
--reference (a rapier trajectory CSV from step-study, the same policy at 2 ms) it also prints the
divergence from rapier.

Usage:
  .venv/bin/python scripts/sim2sim_mujoco.py --run models/t1-stand \
      --episodes runs/step-study/episodes.toml --reference runs/step-study/traj-t1-stand-dt2.csv
"""
import argparse
import json
import pathlib
import sys
import time
import tomllib

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
FALL_HEIGHT = 0.45  # sim-worker/src/t1_stand.rs FALL_HEIGHT
POLICY_DT = 0.02
# What a draw is when it draws nothing (the robot config as loaded), for --keep-draws.
NOMINAL = {"action_scale": 1.0, "friction": 1.0, "base_mass_delta": 0.0, "base_com_offset": [0.0] * 3,
           "kp_scale": 1.0, "kd_scale": 1.0, "torque_scale": 1.0, "joint_offset": 0.0, "delay_s": 0.0}


def read_safetensors(path):
    """{name: np.ndarray} of a safetensors file (8-byte header length, JSON header, raw data)."""
    raw = pathlib.Path(path).read_bytes()
    n = int.from_bytes(raw[:8], "little")
    header = json.loads(raw[8:8 + n])
    data = raw[8 + n:]
    kinds = {"F32": np.float32, "F64": np.float64, "I64": np.int64}
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        a, b = info["data_offsets"]
        out[name] = np.frombuffer(data[a:b], dtype=kinds[info["dtype"]]).reshape(info["shape"])
    return out


class Actor:
    """The policy crate's actor (policy/src/lib.rs): normaliser, ELU MLP, mean action."""

    def __init__(self, tensors):
        t = {k[len("actor."):]: v.astype(np.float64) for k, v in tensors.items() if k.startswith("actor.")}
        if "obs_norm.mean" not in t:
            sys.exit("not a dribble checkpoint: no actor.obs_norm.mean")
        self.mean, self.var = t["obs_norm.mean"], t["obs_norm.var"]
        self.layers = []
        i = 0
        while f"net.l{i}.weight" in t:
            self.layers.append((t[f"net.l{i}.weight"], t[f"net.l{i}.bias"]))
            i += 1
        self.out = (t["net.out.weight"], t["net.out.bias"])
        self.obs_dim, self.act_dim = self.mean.shape[0], self.out[0].shape[0]

    def __call__(self, obs):
        x = np.clip((obs - self.mean) / np.sqrt(self.var + 1e-8), -5.0, 5.0)
        for w, b in self.layers:
            x = x @ w.T + b
            x = np.where(x > 0, x, np.expm1(np.minimum(x, 0)))  # ELU
        w, b = self.out
        return x @ w.T + b


def quat_rotate_inv(q_wxyz, v):
    """v rotated by the inverse of the unit quaternion q (MuJoCo's w, x, y, z)."""
    w, x, y, z = q_wxyz
    u = np.array([-x, -y, -z])
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


class Sim:
    """The T1 in MuJoCo with the PD law in its actuators, one episode's draw applied."""

    def __init__(self, robot, dt):
        self.cfg = robot
        self.model = mujoco.MjModel.from_xml_path(str(ROOT / "assets/t1" / robot["model"]))
        self.model.opt.timestep = dt
        self.dt = dt
        self.decimation = int(round(POLICY_DT / dt))
        m = self.model
        self.qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in robot["joints"]])
        self.vadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in robot["joints"]])
        self.act = np.array([m.actuator(n).id for n in robot["joints"]])
        # The floating base: the body of the free joint (the robot's root, "Trunk" for the T1).
        if m.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
            sys.exit(f"{robot['model']}: the first joint is not the floating base's free joint")
        self.trunk = m.jnt_bodyid[0]
        self.feet = [m.body(n).id for n in robot["feet"]]
        self.floor = m.geom("floor").id
        self.robot_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0]
        self.nominal = {
            "mass": m.body_mass[self.trunk], "ipos": m.body_ipos[self.trunk].copy(),
            "friction": m.geom_friction[:, 0].copy(),
        }
        self.default = np.array(robot["default_pose"], dtype=float)
        self.kp0, self.kd0, self.lim0 = (np.array(robot[k], dtype=float) for k in ("kp", "kd", "torque_limit"))
        self.data = mujoco.MjData(m)

    def start(self, ep):
        """Applies episode `ep`'s draw (as RobotScene::apply_randomization does) and resets."""
        m = self.model
        m.body_mass[self.trunk] = max(self.nominal["mass"] + ep["base_mass_delta"], 0.1)
        m.body_ipos[self.trunk] = self.nominal["ipos"] + np.array(ep["base_com_offset"])
        # rapier averages the two friction coefficients of a contact (its default combine rule),
        # ground 1.0; MuJoCo takes the larger: give both sides the average.
        mu = 0.5 * (ep["friction"] + 1.0)
        m.geom_friction[self.robot_geoms, 0] = mu
        m.geom_friction[self.floor, 0] = mu
        self.kp = self.kp0 * np.array(ep["kp_scale"])
        self.kd = self.kd0 * np.array(ep["kd_scale"])
        self.lim = self.lim0 * np.array(ep["torque_scale"])
        for k, i in enumerate(self.act):
            m.actuator_gaintype[i] = mujoco.mjtGain.mjGAIN_FIXED
            m.actuator_gainprm[i, 0] = self.kp[k]
            m.actuator_biastype[i] = mujoco.mjtBias.mjBIAS_AFFINE
            m.actuator_biasprm[i, :3] = (0.0, -self.kp[k], -self.kd[k])
            m.actuator_forcelimited[i] = 1
            m.actuator_forcerange[i] = (-self.lim[k], self.lim[k])
            m.actuator_ctrllimited[i] = 0
        self.pose = self.default + np.array(ep["joint_offset"])
        self.action_scale = ep["action_scale"]
        self.delay = min(int(np.floor(ep["delay_s"] / self.dt + 1e-4)), self.decimation - 1)
        d = self.data
        mujoco.mj_resetData(m, d)
        d.qpos[2] = self.cfg["init_height"]
        d.qpos[self.qadr] = self.pose
        d.ctrl[self.act] = self.pose
        mujoco.mj_forward(m, d)

    def policy_step(self, targets, push=None):
        """`decimation` physics steps; the targets take effect at substep `delay`; a push is a
        force impulse/dt on the trunk during the first substep (RobotScene::push_base)."""
        d = self.data
        for s in range(self.decimation):
            if s == self.delay:
                d.ctrl[self.act] = targets
            if s == 0 and push is not None:
                d.xfrc_applied[self.trunk, :2] = np.array(push) / self.dt
            mujoco.mj_step(self.model, d)
            if s == 0:
                d.xfrc_applied[self.trunk, :] = 0.0

    def feet_in_contact(self):
        d, m = self.data, self.model
        touching = [False] * len(self.feet)
        for c in d.contact[: d.ncon]:
            for g, other in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if other == self.floor and m.geom_bodyid[g] in self.feet:
                    touching[self.feet.index(m.geom_bodyid[g])] = True
        return touching


def observation(sim, table, last_action):
    """The actor observation, term by term in the table's order and scales (task/src/spec.rs)."""
    d = sim.data
    q = d.qpos[3:7]
    raw = {
        "gravity": quat_rotate_inv(q, np.array([0.0, 0.0, -1.0])),
        # MuJoCo's free-joint angular velocity is already in the body frame.
        "base_angvel": d.qvel[3:6].copy(),
        "joint_pos": d.qpos[sim.qadr] - sim.default,
        "joint_vel": d.qvel[sim.vadr].copy(),
        "last_action": last_action,
    }
    parts = []
    for term in table["actor"]:
        v = np.asarray(raw[term["name"]], dtype=float)
        if v.shape != (term["width"],):
            sys.exit(f"observation term {term['name']}: {v.shape} values, the table says {term['width']}")
        parts.append(term["scale"] * v)
    return np.concatenate(parts)


def run_episode(sim, actor, table, ep, max_steps):
    sim.start(ep)
    pushes = {int(s): (x, y) for s, x, y in ep["pushes"]}
    clip, scale = table["action"]["clip"], table["action"]["scale"]
    last = np.zeros(actor.act_dim)
    heights, qs, contacts, fell = [], [], [], False
    for t in range(max_steps):
        obs = observation(sim, table, last)
        a = actor(obs)
        targets = sim.pose + sim.action_scale * scale * np.clip(a, -clip, clip)
        sim.policy_step(targets, pushes.get(t))
        last = a
        z = sim.data.qpos[2]
        if z < FALL_HEIGHT or not np.isfinite(z):
            fell = True
            break
        heights.append(z)
        qs.append(sim.data.qpos[sim.qadr].copy())
        contacts.append(sim.feet_in_contact())
    return {"height": np.array(heights), "q": np.array(qs), "contact": np.array(contacts, dtype=bool), "fell": fell}


def read_reference(path):
    """step-study's trajectory CSV → per-episode tracks."""
    raw = np.genfromtxt(path, delimiter=",", names=True)
    out = {}
    for e in np.unique(raw["episode"]).astype(int):
        r = raw[raw["episode"] == e]
        qcols = [n for n in raw.dtype.names if n.startswith("q")]
        out[e] = {
            "height": r["height"], "q": np.stack([r[c] for c in qcols], axis=1),
            "contact": np.stack([r["contact_0"], r["contact_1"]], axis=1).astype(bool), "fell": bool(r["fell"][0]),
        }
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", required=True, help="a t1-stand run directory (checkpoints/best) or a .safetensors file")
    p.add_argument("--episodes", required=True, help="episodes.toml written by target/release/step-study")
    p.add_argument("--reference", help="step-study's rapier trajectory CSV of the same policy and episodes")
    p.add_argument("--dt", type=float, default=0.002, help="MuJoCo physics step, s (default 2 ms)")
    p.add_argument("--robot", default=str(ROOT / "assets/t1/robot.toml"))
    p.add_argument("--label", default=None, help="the policy's name in the table")
    p.add_argument("--keep-draws", default=None,
                   help="ablation: comma-separated draw keys to keep (e.g. delay_s); every other draw is nominal; 'none' = all nominal")
    p.add_argument("--no-pushes", action="store_true", help="ablation: drop the episodes' pushes")
    a = p.parse_args()

    weights = pathlib.Path(a.run)
    if weights.is_dir():
        best = weights / "checkpoints/best.safetensors"
        cands = sorted((weights / "checkpoints").glob("ckpt-*.safetensors"))
        weights = best if best.exists() else (cands[-1] if cands else sys.exit(f"no checkpoint in {weights}"))
    actor = Actor(read_safetensors(weights))
    table = tomllib.loads((ROOT / "assets/observations/t1-stand.toml").read_text())
    robot = tomllib.loads(pathlib.Path(a.robot).read_text())
    if actor.obs_dim != table["obs"] or actor.act_dim != table["act"]:
        sys.exit(f"{weights}: actor takes {actor.obs_dim} observations and gives {actor.act_dim} actions; "
                 f"the t1-stand table has {table['obs']} and {table['act']}")
    episodes = tomllib.loads(pathlib.Path(a.episodes).read_text())
    if a.keep_draws is not None:
        keep = set() if a.keep_draws == "none" else set(a.keep_draws.split(","))
        unknown = keep - set(NOMINAL)
        if unknown:
            sys.exit(f"--keep-draws {a.keep_draws}: {sorted(unknown)} not among {sorted(NOMINAL)}")
        for ep in episodes["episode"]:
            for k, v in NOMINAL.items():
                if k not in keep:
                    ep[k] = v if isinstance(v, list) else ([v] * len(ep[k]) if isinstance(ep[k], list) else v)
    if a.no_pushes:
        for ep in episodes["episode"]:
            ep["pushes"] = []
    sim = Sim(robot, a.dt)
    # An ablation changes the episodes: rapier's trajectories no longer describe them.
    ablated = a.keep_draws is not None or a.no_pushes
    ref = read_reference(a.reference) if a.reference and not ablated else None

    start = time.process_time()
    tracks = [run_episode(sim, actor, table, ep, episodes["max_steps"]) for ep in episodes["episode"]]
    cpu = time.process_time() - start

    n = len(tracks)
    steps = sum(len(t["height"]) + int(t["fell"]) for t in tracks)
    fall_rate = sum(t["fell"] for t in tracks) / n
    mean_len = steps / n * POLICY_DT
    changes = sum(int(np.sum(t["contact"][1:] != t["contact"][:-1])) for t in tracks) / n
    cols = ["fall rate", "episode s", "contact changes / episode", "policy steps / core-s"]
    vals = [f"{fall_rate:.2f}", f"{mean_len:.2f}", f"{changes:.1f}", f"{steps / cpu:.0f}"]
    if ref is not None:
        h2 = q2 = agree = common = 0.0
        for e, t in enumerate(tracks):
            r = ref.get(e)
            if r is None:
                continue
            k = min(len(t["height"]), len(r["height"]))
            h2 += float(np.sum((t["height"][:k] - r["height"][:k]) ** 2))
            q2 += float(np.sum(np.mean((t["q"][:k] - r["q"][:k]) ** 2, axis=1)))
            agree += float(np.sum(np.all(t["contact"][:k] == r["contact"][:k], axis=1)))
            common += k
        c = max(common, 1)
        ref_fall = sum(r["fell"] for r in ref.values()) / max(len(ref), 1)
        cols = ["rapier fall rate", *cols, "trunk height RMS vs rapier, cm", "joint RMS vs rapier, deg", "foot contact agrees with rapier"]
        vals = [f"{ref_fall:.2f}", *vals, f"{np.sqrt(h2 / c) * 100:.2f}", f"{np.degrees(np.sqrt(q2 / c)):.2f}", f"{agree / c:.3f}"]
    label = a.label or pathlib.Path(a.run).name
    print(f"MuJoCo {mujoco.__version__}, dt {a.dt * 1000:.0f} ms, {n} episodes of {episodes['max_steps']} steps, policy {weights}")
    print("| policy | engine | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 2) + "|")
    print(f"| {label} | MuJoCo dt {a.dt * 1000:.0f} ms | " + " | ".join(vals) + " |")


if __name__ == "__main__":
    main()
