"""Diagnostics of a critic: does it fit Q, is its action-gradient sane, is its scale right?

Used by the book's diagnostics page and by the broad-critic rules study. All functions
take a critic behind the :class:`~bcda.critics.Critic` protocol, so the MLP and the BCN are
measured the same way on the same data.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch
from torch import Tensor

from .config import DDPGConfig, with_overrides
from .critics import BCNCritic, Critic, make_critic
from .envs import make_env
from .train import train
from .utils import Batch, ReplayBuffer

Policy = Callable[[Tensor], Tensor]


@dataclass
class MonteCarlo:
    """States and actions of the noise-free policy with their discounted returns-to-go."""

    obs: Tensor
    act: Tensor
    ret: Tensor


def monte_carlo(policy: Policy, env_id: str, episodes: int, gamma: float, seed: int = 123
                ) -> MonteCarlo:
    """Roll out ``policy``; G_t = sum_k gamma^k r_{t+k} to the episode's end."""
    env = make_env(env_id)
    obs_l, act_l, ret_l = [], [], []
    for ep in range(episodes):
        o, _ = env.reset(seed=seed + ep)
        obs, acts, rews = [], [], []
        done = False
        while not done:
            with torch.no_grad():
                a = policy(torch.as_tensor(o, dtype=torch.float32)[None])[0].numpy()
            obs.append(o)
            acts.append(a)
            o, r, term, trunc, _ = env.step(a)
            rews.append(r)
            done = term or trunc
        g, gs = 0.0, []
        for r in reversed(rews):
            g = r + gamma * g
            gs.append(g)
        obs_l += obs
        act_l += acts
        ret_l += gs[::-1]
    env.close()
    return MonteCarlo(torch.as_tensor(np.array(obs_l), dtype=torch.float32),
                      torch.as_tensor(np.array(act_l), dtype=torch.float32),
                      torch.as_tensor(np.array(ret_l), dtype=torch.float32))


def td_targets(critic: Critic, batch: Batch, policy: Policy, gamma: float) -> Tensor:
    """Eq. (2) corrected with the critic's own target network and a given target policy."""
    with torch.no_grad():
        next_q = critic.q_target(batch.next_obs, policy(batch.next_obs)).min(0).values
        return batch.rew + gamma * (1 - batch.done) * next_q


def action_gradient(critic: Critic, obs: Tensor, act: Tensor) -> Tensor:
    """dQ_1/da at (obs, act), by autograd through the critic."""
    a = act.clone().requires_grad_(True)
    return torch.autograd.grad(critic.q(obs, a, heads=1)[0].sum(), a)[0]


def finite_difference_gradient(critic: Critic, obs: Tensor, act: Tensor, eps: float = 1e-3
                               ) -> Tensor:
    """dQ_1/da by central differences, one action dimension at a time."""
    cols = []
    with torch.no_grad():
        for j in range(act.shape[1]):
            e = torch.zeros_like(act)
            e[:, j] = eps
            cols.append((critic.q(obs, act + e, 1)[0] - critic.q(obs, act - e, 1)[0]) / (2 * eps))
    return torch.stack(cols, dim=1)


def cosine(a: Tensor, b: Tensor) -> float:
    """Mean cosine similarity of per-sample vectors (rows)."""
    return float(torch.nn.functional.cosine_similarity(a, b, dim=1, eps=1e-12).mean())


def report(critic: Critic, buffer: ReplayBuffer, policy: Policy, gamma: float,
           mc: MonteCarlo | None = None, reference: Critic | None = None, n: int = 2048,
           seed: int = 0) -> dict[str, float]:
    """One row of diagnostics for ``critic`` on held-out replay samples.

    * ``fit_nmse``: squared error of Q against its TD targets, over the target variance;
    * ``grad_fd_rel``: relative error of the autograd dQ/da against finite differences;
    * ``grad_cos_ref``: cosine of dQ/da with the ``reference`` critic's (e.g. the MLP) at
      replay actions; ``grad_cos_ref_pi`` the same at the policy's actions;
    * ``q_over_mc`` / ``q_mc_corr``: Q(s, pi(s)) against Monte-Carlo returns of pi;
    * for a BCN: ``w_norm`` and ``cond_A`` (condition number of the node matrix).
    """
    rng = np.random.default_rng(seed)
    idx = torch.from_numpy(rng.integers(0, buffer.size, n))
    b = Batch(*(torch.from_numpy(a)[idx] for a in
                (buffer.obs, buffer.act, buffer.rew, buffer.next_obs, buffer.done)))
    y = td_targets(critic, b, policy, gamma)
    with torch.no_grad():
        q = critic.q(b.obs, b.act)[0]
    out = {"fit_nmse": float(((q - y) ** 2).mean() / (y.var() + 1e-12)),
           "q_mean": float(q.mean())}
    with torch.no_grad():
        pa = policy(b.obs)
    g = action_gradient(critic, b.obs, pa)
    fd = finite_difference_gradient(critic, b.obs, pa)
    out["grad_fd_rel"] = float((g - fd).norm() / (fd.norm() + 1e-12))
    out["grad_norm"] = float(g.norm(dim=1).mean())
    if reference is not None:
        # at replay actions (where the reference's gradient is informative) and at pi(s)
        # (where a jointly trained actor sits near the reference's maximum, so its
        # gradient there is small and its sign noisy)
        out["grad_cos_ref"] = cosine(action_gradient(critic, b.obs, b.act),
                                     action_gradient(reference, b.obs, b.act))
        out["grad_cos_ref_pi"] = cosine(g, action_gradient(reference, b.obs, pa))
    if mc is not None:
        with torch.no_grad():
            qmc = critic.q(mc.obs, mc.act, 1)[0]
        out["q_over_mc"] = float(qmc.mean() / mc.ret.mean())
        out["q_mc_corr"] = float(np.corrcoef(qmc.numpy(), mc.ret.numpy())[0, 1])
    if isinstance(critic, BCNCritic):
        net = critic.qf[0][0]
        with torch.no_grad():
            A = net.features(torch.cat([b.obs, b.act], 1))
            sv = torch.linalg.svdvals(A)
        out["w_norm"] = float(net.weight.norm())
        out["cond_A"] = float(sv[0] / sv[-1])
    return out


def policy_evaluation(critic: Critic, buffer: ReplayBuffer, policy: Policy, gamma: float,
                      tau: float, updates: int, batch_size: int, seed: int = 0,
                      every: int = 0, probe: Callable[[int], None] | None = None) -> None:
    """Fit ``critic`` to Q^pi of a fixed policy on a fixed buffer (no actor updates)."""
    buffer.rng = np.random.default_rng(seed)
    for i in range(1, updates + 1):
        b = buffer.sample(batch_size)
        critic.fit(b.obs, b.act, td_targets(critic, b, policy, gamma), step=i)
        critic.soft_update(tau)
        if probe is not None and every and i % every == 0:
            probe(i)


ABLATION = {
    # one property of the literal rule changed at a time (the diagnostics page's ablation)
    "literal, batch 2048 (N > L)": ["bcn.rule=paper-literal", "batch_size=2048"],
    "literal, std scaling": ["bcn.rule=custom", "bcn.fit=batch", "bcn.windows=1",
                             "bcn.enh_scale=std"],
    "literal, lam=1": ["bcn.rule=paper-literal", "bcn.lam=1"],
    "literal, accumulated fit": ["bcn.rule=custom", "bcn.fit=accumulate", "bcn.windows=1",
                                 "bcn.enh_scale=max"],
}
"""Variants of :func:`study` with ``ablation=True``: the literal rule with one change each."""


def study(env_id: str = "InvertedPendulum-v5", snapshot_step: int = 20_000, updates: int = 12_000,
          every: int = 3_000, seed: int = 0, rules: tuple[str, ...] = ("paper-literal", "default"),
          progress: bool = True, ablation: bool = False, v1: bool = False,
          variants: dict[str, list[str]] | None = None) -> dict:
    """The broad-critic study behind the book's diagnostics page.

    1. Train MLP-DDPG to ``snapshot_step`` and keep its actor, critic and replay buffer.
    2. With that actor fixed, fit fresh critics (an MLP and one BCN per rule) to Q^pi on
       the fixed buffer for ``updates`` steps, reporting :func:`report` every ``every``
       steps against Monte-Carlo returns of the actor and the jointly trained MLP critic.
    Returns a JSON-able dict; per-update thread CPU milliseconds included.
    """

    kept: dict = {}

    def keep(p) -> bool:
        kept.update(agent=p.agent, buffer=p.buffer)
        return p.step >= snapshot_step

    cfg = DDPGConfig(env_id=env_id, critic="mlp", seed=seed, steps=snapshot_step,
                     progress=progress)
    run = train(cfg, stop=keep)
    agent, buffer = kept["agent"], kept["buffer"]
    policy = agent.actor
    mc = monte_carlo(policy, env_id, 5, cfg.gamma)
    out = {"env_id": env_id, "snapshot_step": snapshot_step, "updates": updates, "seed": seed,
           "snapshot_return": run.returns[-1], "mc_mean_return": float(mc.ret.mean()),
           "reference": report(agent.critic, buffer, policy, cfg.gamma, mc), "critics": {}}
    obs_dim, act_dim = buffer.obs.shape[1], buffer.act.shape[1]
    fitted = {"mlp": DDPGConfig(critic="mlp")}
    # one BCN per rule (the study is of the fit, not the ensemble); float64 nodes: the
    # finite-difference check then measures the model, not rounding
    one = with_overrides(DDPGConfig(critic="bcn"), ["bcn.ensemble=1", "bcn.precision=float64"])
    for rule in rules:
        fitted[f"bcn:{rule}"] = with_overrides(one, [f"bcn.rule={rule}"])
    if v1:
        fitted["bcn:default, v1"] = with_overrides(one, ["bcn.features=v1",
                                                          "bcn.action_windows=0"])
    for name, sets in [*(ABLATION.items() if ablation else ()), *(variants or {}).items()]:
        fitted[f"bcn:{name}"] = with_overrides(one, sets)
    for name, vcfg in fitted.items():
        torch.manual_seed(seed)
        critic = make_critic(vcfg, obs_dim, act_dim, 1)
        rows: list[dict] = []
        probe_s = [0.0]

        def probe(i: int) -> None:
            t = time.thread_time()
            rows.append({"update": i, **report(critic, buffer, policy, cfg.gamma, mc, agent.critic)})
            probe_s[0] += time.thread_time() - t

        t0 = time.thread_time()
        policy_evaluation(critic, buffer, policy, cfg.gamma, cfg.tau, updates, vcfg.batch_size,
                          seed, every, probe)
        out["critics"][name] = {"rows": rows, "batch_size": vcfg.batch_size,
                                "config": vcfg.bcn.__dict__ if vcfg.critic == "bcn" else {},
                                "update_ms": 1000 * (time.thread_time() - t0 - probe_s[0]) / updates}
    return out
