"""Probe (issue 36): is it the broad critic's values or its action gradient that keeps
BCDA-DDPG from a task the MLP critic learns?

BCDA-DDPG's run (the default pair, its slower actor, seed 0) with an MLP critic beside the
pair, both fitted at every update to the same targets. Which critic does which job:

* ``bcn-actor``: the MLP's target network gives the TD targets, the actor ascends the pair.
  If this learns, the pair's action gradient is good enough given good targets, and what
  fails is bootstrapping on its own values.
* ``mlp-actor``: the pair's target weights give the TD targets, the actor ascends the MLP.
  If this learns, the pair's values are good enough, and what fails is its gradient.
* ``mlp-mlp``, the control: the MLP gives both, the pair is fitted beside it unused. It
  is MLP-DDPG under BCDA-DDPG's slower actor, so it says whether the harness and that
  actor learn at all.

Every 2,500 steps it also records how often the two critics' action gradients at the
policy's actions agree (the mean cosine; for one action, 2 P(same sign) - 1).
Updates data/diagnostics/split_probe.csv, one set of rows per task, mode and broad-critic
construction (``--set bcn.features=v4``; other ``--set`` fields must keep the default rule).

    python scripts/split_probe.py DIN bcn-actor 30000
    python scripts/split_probe.py DIN mlp-actor 30000
    python scripts/split_probe.py DIN mlp-mlp 30000
    python scripts/split_probe.py DIN bcn-actor 30000 --set bcn.features=v4
(about 10 CPU minutes each).
"""

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from bcda.config import DDPGConfig, with_overrides
from bcda.critics import BCNCritic, MLPCritic
from bcda.diagnostics import action_gradient, cosine
from bcda.envs import TASKS
from bcda.train import train

OUT = Path(__file__).resolve().parent.parent / "data" / "diagnostics" / "split_probe.csv"
EVERY = 2_500
MODES = ("bcn-actor", "mlp-actor", "mlp-mlp")


class SplitCritic:
    """A BCN pair and an MLP critic fitted to the same targets; ``mode`` says which one the
    actor ascends and which one's target network gives the targets (the other)."""

    def __init__(self, cfg, obs_dim, act_dim, n, device, mode):
        self.n = n
        self.bcn = BCNCritic(obs_dim, act_dim, n, cfg.bcn, device)
        self.mlp = MLPCritic(obs_dim, act_dim, n, cfg.hidden, cfg.critic_lr, device=device)
        self.actor_critic, self.target_critic = {
            "bcn-actor": (self.bcn, self.mlp), "mlp-actor": (self.mlp, self.bcn),
            "mlp-mlp": (self.mlp, self.mlp)}[mode]

    def q(self, obs, act, heads=None):
        return self.actor_critic.q(obs, act, heads)

    def q_target(self, obs, act):
        return self.target_critic.q_target(obs, act)

    def fit(self, obs, act, target, step):
        info = self.bcn.fit(obs, act, target, step)
        info["mlp_loss"] = self.mlp.fit(obs, act, target, step)["critic_loss"]
        return info

    def soft_update(self, tau):
        self.bcn.soft_update(tau)
        self.mlp.soft_update(tau)

    def calibrate(self, obs, act):
        self.bcn.calibrate(obs, act)

    def recalibrate(self, obs, act):
        self.bcn.recalibrate(obs, act)


def main(task, mode, steps, overrides=()):
    torch.set_num_threads(1)
    cfg = with_overrides(DDPGConfig(env_id=TASKS[task], critic="bcn", seed=0, steps=steps,
                                    progress=False), list(overrides))
    construction = cfg.bcn.features
    rows = []

    def probe(p):
        if p.step % EVERY == 0 and p.step > cfg.learning_starts:
            agent, b = p.agent, p.buffer
            idx = np.random.default_rng(p.step).integers(0, b.size, 2048)
            obs = torch.from_numpy(b.obs[idx])
            with torch.no_grad():
                pi = agent.actor(obs)
            g_bcn = action_gradient(agent.critic.bcn, obs, pi)
            g_mlp = action_gradient(agent.critic.mlp, obs, pi)
            rows.append({"task": task, "mode": mode, "construction": construction,
                         "step": p.step, "return": p.mean_return,
                         "grad_cosine": cosine(g_bcn, g_mlp)})
            print(rows[-1], flush=True)
        return False

    result = train(cfg, stop=probe, critic_factory=lambda config, obs_dim, act_dim, n, device=None:
                   SplitCritic(config, obs_dim, act_dim, n, device, mode))
    curve = pd.DataFrame({"task": task, "mode": mode, "construction": construction,
                          "step": result.steps, "return": result.returns})
    new = curve.merge(pd.DataFrame(rows)[["step", "grad_cosine"]] if rows else
                      pd.DataFrame(columns=["step", "grad_cosine"]), on="step", how="left")
    new["git_commit"] = result.provenance["git_commit"]
    new["git_dirty"] = result.provenance["git_dirty"]
    if OUT.exists():
        old = pd.read_csv(OUT)
        if "construction" not in old:  # rows written before the column: the v2 critic
            old.insert(2, "construction", "v2")
        same = (old.task == task) & (old["mode"] == mode) & (old["construction"] == construction)
        new = pd.concat([old[~same], new], ignore_index=True)
    new.to_csv(OUT, index=False)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description="the split probe (module docstring)")
    p.add_argument("task", choices=list(TASKS))
    p.add_argument("mode", choices=MODES)
    p.add_argument("steps", type=int)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a config override, e.g. bcn.features=v4")
    args = p.parse_args()
    main(args.task, args.mode, args.steps, args.set)
