"""The learner's PPO update (learner/src/ppo.rs) written in PyTorch, timed on the same synthetic
batch shapes as `target/release/ppo-bench`, so the two can be compared in one run.

Usage: .venv/bin/python scripts/ppo_bench_torch.py [--envs 4096 --steps 24 --epochs 1 ...]
"""
import argparse
import math
import time

import torch
from torch import nn


def mlp(inp, hidden, out, gain):
    layers, d = [], inp
    for h in hidden:
        lin = nn.Linear(d, h)
        nn.init.orthogonal_(lin.weight, math.sqrt(2)); nn.init.zeros_(lin.bias)
        layers += [lin, nn.ELU()]
        d = h
    lin = nn.Linear(d, out)
    nn.init.orthogonal_(lin.weight, gain); nn.init.zeros_(lin.bias)
    return nn.Sequential(*layers, lin)


class Norm(nn.Module):
    def __init__(self, d):
        super().__init__()
        self.register_buffer("mean", torch.zeros(d)); self.register_buffer("var", torch.ones(d))
        self.register_buffer("count", torch.zeros(1))

    def forward(self, x):
        return ((x - self.mean) / (self.var + 1e-8).sqrt()).clamp(-5, 5)

    @torch.no_grad()
    def update(self, b):
        n = b.shape[0]; c = self.count.item(); tot = c + n
        m, v = b.mean(0), b.var(0, unbiased=False)
        delta = m - self.mean
        m2 = self.var * c + v * n + delta.square() * (c * n / tot)
        self.mean += delta * (n / tot); self.var.copy_(m2 / tot); self.count.fill_(tot)


def log_prob(mean, log_std, a):
    var = (log_std * 2).exp()
    return (-((a - mean).square() / (2 * var)) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)


def main():
    p = argparse.ArgumentParser()
    for k, v in dict(obs=87, critic_obs=121, act=14, envs=4096, steps=24, epochs=1, minibatches=4, repeats=3, threads=2).items():
        p.add_argument("--" + k.replace("_", "-"), type=int, default=v)
    p.add_argument("--device", choices=["cpu", "cuda"], default="cpu",
                   help="where the update runs; the batch stays on the CPU and is copied over in each update")
    a = p.parse_args()
    if a.device == "cuda" and not torch.cuda.is_available():
        raise SystemExit("--device cuda: torch sees no CUDA device on this machine")
    dev = torch.device(a.device)
    torch.set_num_threads(a.threads); torch.manual_seed(0)
    actor = mlp(a.obs, [512, 256, 128], a.act, 0.01).to(dev); critic = mlp(a.critic_obs, [768, 256, 128], 1, 1.0).to(dev)
    anorm, cnorm = Norm(a.obs).to(dev), Norm(a.critic_obs).to(dev)
    log_std = nn.Parameter(torch.zeros(a.act, device=dev))
    opt = torch.optim.Adam(list(actor.parameters()) + list(critic.parameters()) + [log_std], lr=1e-3)
    T, N = a.steps, a.envs
    obs = torch.randn(T, N, a.obs); cobs = torch.randn(T, N, a.critic_obs); ncobs = torch.randn(T, N, a.critic_obs)
    act = torch.randn(T, N, a.act); old_lp = torch.randn(T, N) - 20; rew = torch.randn(T, N)
    term = torch.zeros(T, N); trunc = torch.zeros(T, N)
    gamma, lam, eps = 0.994, 0.95, 0.2

    cpu_batch = (obs, cobs, ncobs, act, old_lp, rew, term, trunc)

    def update():
        obs, cobs, ncobs, act, old_lp, rew, term, trunc = (x.to(dev) for x in cpu_batch)
        with torch.no_grad():
            v = critic(cnorm(cobs.view(T * N, -1))).view(T, N)
            nv = critic(cnorm(ncobs.view(T * N, -1))).view(T, N)
            delta = rew + nv * (1 - term) * gamma - v
            not_done = (1 - (term + trunc)).clamp(0, 1)
            adv = torch.zeros(T, N, device=dev); last = torch.zeros(N, device=dev)
            for t in reversed(range(T)):
                last = delta[t] + not_done[t] * last * (gamma * lam); adv[t] = last
            ret = adv + v
        total = T * N; o = obs.view(total, -1); c = cobs.view(total, -1); ac = act.view(total, -1)
        olp = old_lp.view(total); ad = adv.view(total); rt = ret.view(total); ov = v.view(total)
        mb = total // a.minibatches
        for _ in range(a.epochs):
            perm = torch.randperm(total, device=dev)
            for k in range(a.minibatches):
                idx = perm[k * mb:(k + 1) * mb]
                madv = ad[idx]; madv = (madv - madv.mean()) / (madv.std() + 1e-8)
                mean = actor(anorm(o[idx])); lp = log_prob(mean, log_std, ac[idx])
                lr_ = lp - olp[idx]; ratio = lr_.exp()
                pl = torch.max(-madv * ratio, -madv * ratio.clamp(1 - eps, 1 + eps)).mean()
                vv = critic(cnorm(c[idx])).squeeze(-1); mov = ov[idx]
                vc = mov + (vv - mov).clamp(-eps, eps)
                vl = 0.5 * torch.max((vv - rt[idx]).square(), (vc - rt[idx]).square()).mean()
                ent = (log_std + 0.5 * (1 + math.log(2 * math.pi))).sum()
                loss = pl + vl
                opt.zero_grad(); loss.backward()
                nn.utils.clip_grad_norm_(list(actor.parameters()) + list(critic.parameters()) + [log_std], 1.0)
                opt.step()
                with torch.no_grad():
                    _kl = ((ratio - 1) - lr_).mean().item(); _cf = ((ratio - 1).abs() > eps).float().mean().item()
                    _ = (pl.item(), vl.item(), ent.item())
        anorm.update(o); cnorm.update(c)

    update()
    times = []
    for _ in range(a.repeats):
        s = time.perf_counter(); update(); times.append(time.perf_counter() - s)
    times.sort(); med = times[len(times) // 2]
    print(f"torch update ({a.device}): {T * N} samples x {a.epochs} epochs, {a.minibatches} minibatches, median {med:.3f} s -> {T * N * a.epochs / med:.0f} samples*epochs/s")


if __name__ == "__main__":
    main()
