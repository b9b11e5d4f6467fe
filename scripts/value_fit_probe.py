"""Probe (issue 36): can the broad critic fit how Q depends on the state as well as an MLP,
and keep dQ/da right underneath it?

1. ``value_bowl``: on each task's random-policy samples (bcda.capability), the target is the
   capability tests' bowl in the action plus a state value V(s) (a fixed random 32-unit tanh
   map of the standardised state) scaled to ``ratio`` times the bowl's standard deviation.
   Once a policy learns, Q's state dependence dwarfs its action dependence; a regressor whose
   residual in V moves with a bends dQ/da. Scored: held-out NMSE, and the cosine of dQ/da
   with the bowl's true gradient.
2. ``own_replay``: BCDA-DDPG's own InvertedDoublePendulum replay (default config, seed 0,
   15k steps), the observed discounted return-to-go of its trajectories as the target, fitted
   on 80 % of the learned policy's steps (calibrated on the warm-up, as in a run), scored on
   the rest.

Writes data/diagnostics/value_fit.csv; ``--only NAME,...`` recomputes those regressors' rows
and keeps the others.
    python scripts/value_fit_probe.py      (about 15 CPU minutes)
    python scripts/value_fit_probe.py --only v4
"""

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from bcda.capability import (DTYPE, STATE_BLOCK, V1, V2, V4, Sample, bcn_regressor,
                             mlp_regressor, random_policy_sample, value_bowl_score)
from bcda.config import BCNConfig, DDPGConfig
from bcda.train import train

OUT = Path(__file__).resolve().parent.parent / "data" / "diagnostics" / "value_fit.csv"
RATIOS = (0, 3, 10, 30)


def regressors(warm=None):
    yield "MLP", mlp_regressor()
    yield "v1", bcn_regressor(V1, warm=warm)
    yield "v2", bcn_regressor(V2, warm=warm)
    yield "v2 + state block", bcn_regressor(STATE_BLOCK, warm=warm)
    yield "v2, 3,000 enhancement nodes, λ = 1", bcn_regressor(
        BCNConfig(ensemble=1, enhancement_nodes=3000, lam=1.0), warm=warm)
    yield "v4", bcn_regressor(V4, warm=warm)


def nmse(predict, sample):
    """Squared error of ``predict`` against ``sample``'s targets, over their variance."""
    with torch.no_grad():
        return float(((predict(sample.x) - sample.rew) ** 2).mean() / sample.rew.var())


def chosen(pairs, only):
    return ((name, fit) for name, fit in pairs if only is None or name in only)


def value_bowl(task, only=None):
    train_s, test = random_policy_sample(task, 12_000).split(10_000)
    for ratio in RATIOS:
        for name, fit in chosen(regressors(), only):
            yield {"probe": "value_bowl", "task": task, "regressor": name, "ratio": ratio,
                   **value_bowl_score(fit, train_s, test, ratio)}


def own_replay(steps=15_000, only=None):
    kept = {}

    def keep(p):
        kept.update(agent=p.agent, buffer=p.buffer)
        return p.step >= steps

    cfg = DDPGConfig(env_id="InvertedDoublePendulum-v5", critic="bcn", seed=0, steps=steps,
                     progress=False)
    train(cfg, stop=keep)
    b, agent = kept["buffer"], kept["agent"]
    n = b.size
    obs, act, rew, nxt, done = (np.asarray(a[:n]) for a in
                                (b.obs, b.act, b.rew, b.next_obs, b.done))
    end = done.reshape(n).astype(bool) | np.r_[np.any(nxt[:-1] != obs[1:], axis=1), True]
    ret, g = np.zeros(n), 0.0
    for i in range(n - 1, -1, -1):  # G_t = r_t + gamma G_{t+1} within each trajectory
        g = rew.reshape(n)[i] + cfg.gamma * (0.0 if end[i] else g)
        ret[i] = g
    low, high = (torch.as_tensor(v, dtype=DTYPE) for v in (agent.low.cpu(), agent.high.cpu()))

    def sample(i):
        return Sample(torch.as_tensor(obs[i], dtype=DTYPE), torch.as_tensor(act[i], dtype=DTYPE),
                      torch.as_tensor(ret[i], dtype=DTYPE), low, high)

    learned = np.random.default_rng(0).permutation(np.arange(cfg.learning_starts, n))
    cut = int(0.8 * len(learned))
    fit_s, test = sample(learned[:cut]), sample(learned[cut:])
    warm = sample(np.arange(cfg.learning_starts))
    for name, fit in chosen(regressors(warm), only):
        predict = fit(fit_s, fit_s.rew)
        yield {"probe": "own_replay", "task": "DIN", "regressor": name, "ratio": np.nan,
               "nmse": nmse(predict, test), "train_nmse": nmse(predict, fit_s)}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--only", help="comma-separated regressors to recompute (default: all)")
    args = p.parse_args()
    only = set(args.only.split(",")) if args.only else None
    known = [name for name, _ in regressors()]
    if only and only - set(known):
        p.error(f"--only: unknown {', '.join(sorted(only - set(known)))}; known: "
                f"{', '.join(known)}")
    torch.set_num_threads(1)
    rows = []
    for task in ("INP", "DIN", "REA", "HCH"):
        rows += list(value_bowl(task, only))
        print(pd.DataFrame(rows).tail(len(RATIOS) * 5).round(3).to_string(), flush=True)
    rows += list(own_replay(only=only))
    table = pd.DataFrame(rows)
    if only and OUT.exists():  # keep the other regressors' stored rows
        old = pd.read_csv(OUT)
        table = pd.concat([old[~old["regressor"].isin(only)], table], ignore_index=True)
    table.to_csv(OUT, index=False)
    print(table.tail(5).round(3).to_string())
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
