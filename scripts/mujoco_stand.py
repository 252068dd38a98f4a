"""Steps our T1 MJCF (assets/t1/t1.xml) in MuJoCo with the same explicit PD law and gains as
assets/t1/robot.toml, from the same start (trunk at init_height, joints at the default pose),
and prints the trunk height over time; with --bench it also prints simulated seconds per
core-second. The MuJoCo peer of the rapier robot scene.

Usage: .venv/bin/python scripts/mujoco_stand.py [--seconds 10] [--dt 0.002]
"""
import argparse
import pathlib
import time
import tomllib

import mujoco
import numpy as np

root = pathlib.Path(__file__).resolve().parent.parent
p = argparse.ArgumentParser()
p.add_argument("--seconds", type=float, default=10.0)
p.add_argument("--dt", type=float, default=0.002)
p.add_argument("--ankle-kp", type=float, default=None, help="override the ankle pitch/roll kp (experiments)")
a = p.parse_args()

cfg = tomllib.loads((root / "assets/t1/robot.toml").read_text())
model = mujoco.MjModel.from_xml_path(str(root / "assets/t1" / cfg["model"]))
model.opt.timestep = a.dt
data = mujoco.MjData(model)
qadr = [model.jnt_qposadr[model.joint(n).id] for n in cfg["joints"]]
vadr = [model.jnt_dofadr[model.joint(n).id] for n in cfg["joints"]]
act = [model.actuator(n).id for n in cfg["joints"]]
q0, kp, kd, lim = (np.array(cfg[k], dtype=float) for k in ("default_pose", "kp", "kd", "torque_limit"))
if a.ankle_kp is not None:
    for k, n in enumerate(cfg["joints"]):
        if "Ankle" in n:
            kp[k] = a.ankle_kp
data.qpos[2] = cfg["init_height"]
data.qpos[qadr] = q0
mujoco.mj_forward(model, data)
print(f"total mass {sum(model.body_mass):.3f} kg")
steps = int(a.seconds / a.dt)
start = time.process_time()
for i in range(steps):
    tau = np.clip(kp * (q0 - data.qpos[qadr]) - kd * data.qvel[vadr], -lim, lim)
    data.ctrl[act] = tau
    mujoco.mj_step(model, data)
    if i % int(0.5 / a.dt) == 0:
        print(f"t={i * a.dt:.2f} z={data.qpos[2]:.3f} ankle_pitch_L={data.qpos[qadr[6]]:.3f}")
cpu = time.process_time() - start
print(f"final z={data.qpos[2]:.3f}; {a.seconds / cpu:.1f} simulated s per core-s ({steps / cpu:.0f} steps/s)")
