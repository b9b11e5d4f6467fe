"""Probe (issue 36): during a learning run, how does the critic's Q compare with its TD
targets and with its own policy's Monte-Carlo return?

Every 2,500 steps after learning starts, on 2,048 transitions of the last 25,600 (what the
accumulated fit remembers): the TD fit's NMSE and bias, Q at the policy's action minus Q at
the replay's, the mean |dQ/da| there, and Q over the Monte-Carlo return of 5 noise-free
episodes of the current actor. The probe reads the agent only, so the run's returns are
the stored run's (checked on Fig. 3's DIN seed 0). Updates data/diagnostics/online_probe.csv.

For a broad critic it also splits the TD fit's error into lag and capacity: the last
25,600 transitions' TD targets (the current target critic's) are fitted afresh by one ridge
solve (:func:`fresh_fits`). The online weights were solved on statistics of older targets;
if a fresh solve on the same nodes fits the current targets far better, the accumulated
fit's lag is the error; if not, the nodes are, and the fresh solves on recalibrated or
more nodes say which change would help.

    python scripts/online_probe.py DIN bcn 30000 'BCDA-DDPG (v2 pair)'
    python scripts/online_probe.py DIN mlp 30000 'DDPG (MLP)'
    python scripts/online_probe.py DIN bcn 30000 'BCDA-DDPG (v2 pair + state block)' \
        bcn.state_windows=5 bcn.state_enhancement_nodes=250 bcn.enhancement_nodes=250
(about 15, 5 and 20 CPU minutes). On REA: the first two, and one BCN
(bcn.ensemble=1 bcn.actor_lr=none, label 'BCDA-DDPG (one v2 BCN)'; about 15, 5 and 8).
"""

import copy
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from bcda.bcn import BCN, DTYPE, ridge
from bcda.capability import Sample, mlp_regressor
from bcda.config import DDPGConfig, with_overrides
from bcda.critics import BCNCritic, combine
from bcda.diagnostics import action_gradient, monte_carlo, td_targets
from bcda.envs import TASKS
from bcda.train import train
from bcda.utils import Batch

OUT = Path(__file__).resolve().parent.parent / "data" / "diagnostics" / "online_probe.csv"
EVERY = 2_500


def online_q(critic, obs, act):
    """The first critic's Q on its online weights (a BCN's actor reads its target weights)."""
    if isinstance(critic, BCNCritic):
        return critic.q_online(obs, act, 1)[0]
    return critic.q(obs, act, 1)[0]


def recalibrated(m, x):
    """A copy of BCN ``m`` with its random weights and its input and enhancement scales
    measured afresh on ``x``."""
    m = copy.deepcopy(m)
    m.features.recalibrate(x)
    return m


def fresh_fits(critic, cfg, act_dim, x, y, held, warmup):
    """NMSE on ``held`` of fresh ridge solves of the TD targets ``y`` on inputs ``x``:

    * ``fresh_nmse_in`` / ``fresh_nmse``: each member's own nodes, combined as the critic
      combines, fitted on all of x (as the online weights, which saw ``held`` too) / on x
      but ``held``; in an MLP run, the nodes of a fresh broad critic of ``cfg`` (the default
      pair) calibrated on the warm-up, so that both are fitted to the targets of a run that
      learns;
    * ``recal_nmse_in`` / ``recal_nmse``: the same random weights with their scales measured
      on x instead of the warm-up;
    * ``lam1_nmse``: the members' own nodes at lam = 1;
    * ``wide_nmse`` / ``wide_recal_nmse``: a fresh BCN of 3,000 enhancement nodes, lam = 1,
      calibrated on the warm-up inputs ``warmup`` as the members were / on x;
      ``wide_lam_nmse``: the first at the members' lam (which of the two helps);
    * ``mlp_nmse``: the capability tests' reference MLP regressor (256-256, 3,000 Adam
      steps), fitted on x but ``held``, under its own random stream (the run's is kept).
    """
    rest = torch.ones(len(y), dtype=torch.bool)
    rest[held] = False
    every = torch.ones(len(y), dtype=torch.bool)
    y = y.to(DTYPE).reshape(-1, 1)

    def solve(m, rows, lam):
        with torch.no_grad():
            A = m.features(x).to(DTYPE)
            W, _ = ridge(A[rows], y[rows], lam)
            return (A[held] @ W).squeeze(-1)

    def nmse(q):
        return float(((q - y[held, 0]) ** 2).mean() / y[held, 0].var())

    def members(nets, rows, lam=None):
        qs = torch.stack([solve(m, rows, m.cfg.lam if lam is None else lam) for m in nets])
        return nmse(combine(qs, cfg.ensemble_q))

    if isinstance(critic, BCNCritic):
        own = list(critic.qf[0])
    else:
        with torch.random.fork_rng():  # the run's random stream is kept
            fresh = BCNCritic(x.shape[1] - act_dim, act_dim, 1, cfg)
        fresh.calibrate(warmup[:, :-act_dim], warmup[:, -act_dim:])
        own = list(fresh.qf[0])
    recal = [recalibrated(m, x) for m in own]
    wide = BCN(x.shape[1], dataclasses.replace(cfg, enhancement_nodes=3000),
               torch.Generator().manual_seed(0), act_dim)
    wide.features.calibrate(warmup)
    wide_recal = recalibrated(wide, x)
    with torch.random.fork_rng():
        train = Sample(x[rest, :-act_dim], x[rest, -act_dim:], y[rest, 0], None, None)
        mlp = mlp_regressor()(train, y[rest, 0])(x[held]).detach()
    return {"mlp_nmse": nmse(mlp),
            "fresh_nmse_in": members(own, every), "fresh_nmse": members(own, rest),
            "recal_nmse_in": members(recal, every), "recal_nmse": members(recal, rest),
            "lam1_nmse": members(own, rest, 1.0),
            "wide_nmse": nmse(solve(wide, rest, 1.0)),
            "wide_lam_nmse": nmse(solve(wide, rest, cfg.lam)),
            "wide_recal_nmse": nmse(solve(wide_recal, rest, 1.0))}


def main(task, critic, steps, label, sets):
    torch.set_num_threads(1)
    env_id = TASKS[task]
    cfg = with_overrides(DDPGConfig(env_id=env_id, critic=critic, seed=0, steps=steps,
                                    progress=False), sets)
    rows = []

    def probe(p):
        if p.step % EVERY or p.step <= cfg.learning_starts:
            return False
        agent, b = p.agent, p.buffer
        recent = np.arange(max(0, b.size - 25_600), b.size)
        held = np.random.default_rng(p.step).choice(len(recent), 2048, replace=False)
        batch = Batch(*(torch.from_numpy(np.asarray(a)[recent]) for a in
                        (b.obs, b.act, b.rew, b.next_obs, b.done)))
        y_all = td_targets(agent.critic, batch, agent.actor_target, cfg.gamma)  # DDPG's target
        x_all = torch.cat([batch.obs, batch.act], dim=1)
        n0 = cfg.learning_starts
        warmup = torch.cat([torch.from_numpy(np.asarray(b.obs)[:n0]),
                            torch.from_numpy(np.asarray(b.act)[:n0])], dim=1)
        extra = fresh_fits(agent.critic, cfg.bcn, batch.act.shape[1], x_all, y_all,
                           torch.from_numpy(held), warmup)
        obs, act, y = batch.obs[held], batch.act[held], y_all[held]
        with torch.no_grad():
            q_online = online_q(agent.critic, obs, act)
            q_actor = agent.critic.q(obs, act, 1)[0]
            pi = agent.actor(obs)
            q_pi = agent.critic.q(obs, pi, 1)[0]
        grad = action_gradient(agent.critic, obs, pi)
        mc = monte_carlo(agent.actor, env_id, 5, cfg.gamma)
        with torch.no_grad():
            q_mc = agent.critic.q(mc.obs, mc.act, 1)[0]
        rows.append({
            "task": task, "critic": label, "step": p.step, "return": p.mean_return,
            "td_target_mean": float(y.mean()), "td_target_sd": float(y.std()),
            "fit_nmse": float(((q_online - y) ** 2).mean() / y.var()),
            "fit_bias_sd": float((q_online - y).mean() / y.std()),
            "q_pi_minus_q_replay": float((q_pi - q_actor).mean()),
            "grad_norm": float(grad.norm(dim=1).mean()),
            "episode_length": len(mc.ret) / 5, "q_over_mc": float(q_mc.mean() / mc.ret.mean()),
            "q_mc_corr": float(np.corrcoef(q_mc.numpy(), mc.ret.numpy())[0, 1]), **extra})
        print(rows[-1], flush=True)
        return False

    train(cfg, stop=probe)
    new = pd.DataFrame(rows)
    if OUT.exists():
        old = pd.read_csv(OUT)
        new = pd.concat([old[(old.task != task) | (old.critic != label)], new], ignore_index=True)
    new.to_csv(OUT, index=False)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    task, critic, steps, label, *sets = sys.argv[1:]
    main(task, critic, int(steps), label, sets)
