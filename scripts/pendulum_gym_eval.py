#!/usr/bin/env python3
"""A Pendulum run's policy in gymnasium's own Pendulum-v1: the learning check's cross-check.

`dribble-eval --run <pendulum run> --episodes 20` evaluates on our Rust port of Pendulum-v1;
this runs the same checkpoint's actor (read straight from its safetensors file, forward pass in
numpy: normaliser, ELU MLP, mean action clipped to ±2) in gymnasium's environment, so a port
bug cannot hide behind our own evaluation. The final policy (the newest checkpoint) by default.

    bash scripts/setup.sh   # installs gymnasium 1.4.0 into the venv
    .venv/bin/python scripts/pendulum_gym_eval.py runs/<pendulum run> [--episodes 20] [--seed 0]

Prints one line per run: `gym_pendulum_eval mean_return=... min_return=... episodes=N`.
"""

import argparse
import json
import struct
import sys
from pathlib import Path

import numpy as np


def read_safetensors(path):
    """The tensors of a safetensors file as float32 numpy arrays (the format is a length, a
    JSON header and raw little-endian data)."""
    raw = Path(path).read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    data = raw[8 + n :]
    out = {}
    for name, t in header.items():
        if name == "__metadata__":
            continue
        if t["dtype"] != "F32":
            raise SystemExit(f"{path}: {name} is {t['dtype']}, expected F32")
        a, b = t["data_offsets"]
        out[name] = np.frombuffer(data[a:b], dtype="<f4").reshape(t["shape"])
    return out


def checkpoint(run, best):
    """The final policy: the newest complete checkpoint (as dribble-eval's Pendulum line), or
    `checkpoints/best.safetensors` with `--best`."""
    d = Path(run) / "checkpoints"
    if best:
        return d / "best.safetensors"
    done = sorted(p.with_suffix(".safetensors") for p in d.glob("ckpt-*.msgpack") if p.with_suffix(".safetensors").is_file())
    if not done:
        raise SystemExit(f"no complete checkpoint in {d}")
    return done[-1]


def actor(tensors):
    mean, var = tensors["actor.obs_norm.mean"], tensors["actor.obs_norm.var"]
    layers = []
    i = 0
    while f"actor.net.l{i}.weight" in tensors:
        layers.append((tensors[f"actor.net.l{i}.weight"], tensors[f"actor.net.l{i}.bias"]))
        i += 1
    out = (tensors["actor.net.out.weight"], tensors["actor.net.out.bias"])

    def act(obs):
        x = np.clip((obs - mean) / np.sqrt(var + 1e-8), -5.0, 5.0)
        for w, b in layers:
            x = x @ w.T + b
            x = np.where(x > 0, x, np.expm1(np.minimum(x, 0)))
        return x @ out[0].T + out[1]

    return act


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", help="Pendulum run directories")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="reset seed of the first episode (then +1 each)")
    ap.add_argument("--best", action="store_true", help="the run's best checkpoint instead of its final one")
    a = ap.parse_args()
    try:
        import gymnasium as gym
    except ImportError:
        sys.exit("gymnasium is not installed: bash scripts/setup.sh installs it")
    for run in a.runs:
        act = actor(read_safetensors(checkpoint(run, a.best)))
        env = gym.make("Pendulum-v1")
        returns = []
        for k in range(a.episodes):
            obs, _ = env.reset(seed=a.seed + k)
            total, done = 0.0, False
            while not done:
                u = np.clip(act(obs.astype(np.float32)), -2.0, 2.0)
                obs, r, term, trunc, _ = env.step(u)
                total += float(r)
                done = term or trunc
            returns.append(total)
        print(f"gym_pendulum_eval mean_return={np.mean(returns):.3f} min_return={np.min(returns):.3f} episodes={len(returns)} run={run}")


if __name__ == "__main__":
    main()
