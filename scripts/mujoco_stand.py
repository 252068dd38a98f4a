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
p.add_argument("--ankle-limit", type=float, default=None, help="override the ankle torque limits (experiments)")
p.add_argument("--quiet", action="store_true")
p.add_argument("--table", action="store_true", help="print one markdown row (for bench_physics.sh)")
p.add_argument("--internal-pd", action="store_true",
               help="the same PD law as MuJoCo position actuators (kp, kv, force range), stepped in C "
                    "a policy step (decimation 10) per call: MuJoCo without Python in the physics loop")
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
if a.ankle_limit is not None:
    for k, n in enumerate(cfg["joints"]):
        if "Ankle" in n:
            lim[k] = a.ankle_limit
if a.internal_pd:
    # force = kp·ctrl − kp·q − kd·q̇, clipped to ±limit: the explicit PD law above, inside MuJoCo.
    for k, i in enumerate(act):
        model.actuator_gaintype[i] = mujoco.mjtGain.mjGAIN_FIXED
        model.actuator_gainprm[i, 0] = kp[k]
        model.actuator_biastype[i] = mujoco.mjtBias.mjBIAS_AFFINE
        model.actuator_biasprm[i, :3] = (0.0, -kp[k], -kd[k])
        model.actuator_forcelimited[i] = 1
        model.actuator_forcerange[i] = (-lim[k], lim[k])
        model.actuator_ctrllimited[i] = 0
data.qpos[2] = cfg["init_height"]
data.qpos[qadr] = q0
mujoco.mj_forward(model, data)
if not a.table:
    print(f"total mass {sum(model.body_mass):.3f} kg")
steps = int(a.seconds / a.dt)
start_z, worst = float("nan"), 0.0
start = time.process_time()
if a.internal_pd:
    data.ctrl[act] = q0
for i in range(steps):
    if a.internal_pd:
        if i % 10 == 0:
            mujoco.mj_step(model, data, nstep=10)
        if i == 250:
            start_z = data.qpos[2]
        if i > 250:
            worst = max(worst, abs(data.qpos[2] - start_z))
        continue
    tau = np.clip(kp * (q0 - data.qpos[qadr]) - kd * data.qvel[vadr], -lim, lim)
    data.ctrl[act] = tau
    mujoco.mj_step(model, data)
    if not (a.quiet or a.table) and i % int(0.5 / a.dt) == 0:
        print(f"t={i * a.dt:.2f} z={data.qpos[2]:.3f} ankle_pitch_L={data.qpos[qadr[6]]:.3f}")
    if i == 250:
        start_z = data.qpos[2]
    if i > 250:
        worst = max(worst, abs(data.qpos[2] - start_z))
cpu = time.process_time() - start
stands = "yes" if start_z > 0.6 and worst < 0.05 else "no"
if a.table:
    how = "generalized, PD in MuJoCo actuators" if a.internal_pd else "generalized, PD in a Python loop"
    print(f"| MuJoCo {mujoco.__version__} | {how} | {model.opt.iterations} (solver {['PGS','CG','Newton'][model.opt.solver]}) | {a.dt} | {a.seconds / cpu:.1f} | {steps / 10 / cpu:.0f} | {stands} |")
else:
    print(f"final z={data.qpos[2]:.3f}; {a.seconds / cpu:.1f} simulated s per core-s ({steps / cpu:.0f} steps/s); stands: {stands}")
