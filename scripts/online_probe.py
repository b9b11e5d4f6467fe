"""Probe (issue 36): during a learning run, how does the critic's Q compare with its TD
targets and with its own policy's Monte-Carlo return?

Every 2,500 steps after learning starts, on 2,048 transitions of the last 25,600 (what the
accumulated fit remembers): the TD fit's NMSE and bias, Q at the policy's action minus Q at
the replay's, the mean |dQ/da| there, and Q over the Monte-Carlo return of 5 noise-free
episodes of the current actor. The probe reads the agent only, so the run's returns are
the stored run's (checked on Fig. 3's DIN seed 0). Updates data/diagnostics/online_probe.csv.

    python scripts/online_probe.py DIN bcn 30000 'BCDA-DDPG (v2 pair)'
    python scripts/online_probe.py DIN mlp 30000 'DDPG (MLP)'
    python scripts/online_probe.py DIN bcn 30000 'BCDA-DDPG (v2 pair + state block)' \
        bcn.state_windows=5 bcn.state_enhancement_nodes=250 bcn.enhancement_nodes=250
(about 15, 5 and 20 CPU minutes). On REA: the first two, and one BCN
(bcn.ensemble=1 bcn.actor_lr=none, label 'BCDA-DDPG (one v2 BCN)'; about 15, 5 and 8).
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from bcda.config import DDPGConfig, with_overrides
from bcda.critics import BCNCritic
from bcda.diagnostics import action_gradient, monte_carlo, td_targets
from bcda.envs import TASKS
from bcda.train import train
from bcda.utils import Batch

OUT = Path(__file__).resolve().parent.parent / "data" / "diagnostics" / "online_probe.csv"
EVERY = 2_500


def online_q(critic, obs, act):
    """The first critic's Q on its online weights (a BCN's actor reads its target weights)."""
    if isinstance(critic, BCNCritic):
        return critic._q(obs, act, 1, target=False)[0]
    return critic.q(obs, act, 1)[0]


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
        idx = np.random.default_rng(p.step).integers(max(0, b.size - 25_600), b.size, 2048)
        batch = Batch(*(torch.from_numpy(np.asarray(a)[idx]) for a in
                        (b.obs, b.act, b.rew, b.next_obs, b.done)))
        obs, act = batch.obs, batch.act
        y = td_targets(agent.critic, batch, agent.actor_target, cfg.gamma)  # DDPG's target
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
            "q_mc_corr": float(np.corrcoef(q_mc.numpy(), mc.ret.numpy())[0, 1])})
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
