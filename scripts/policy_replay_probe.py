"""Probe (issue 36): does the broad critic generalise across the episodes of a policy that
learns, as an MLP does?

The data are InvertedDoublePendulum replays, seed 0: MLP-DDPG's first 20k steps (the policy
learns from about 12k, so they hold its climb) and BCDA-DDPG's own (default config, 15k
steps). The target is the observed discounted return-to-go of each step; the tails of
truncated trajectories (their last 300 steps: the return there depends on a time left that
the state does not hold) are dropped. The learned-phase episodes are split by
``bcda.capability.episode_split`` (80 % fitted, 20 % scored, whole episodes). Each
regressor is fitted on the learned phase's fitted episodes alone, and with the warm-up too
(the buffer a run's fits sample). The broad critics calibrate on the warm-up buffer, as in a
run, or, where named, on the data they fit.

Writes data/diagnostics/policy_replay.csv and keeps the replays in
data/diagnostics/din_{mlp,bcn}_replay.npz (the capability test's data).
    python scripts/policy_replay_probe.py            (about 15 CPU minutes)
    python scripts/policy_replay_probe.py --collect  (the replays again first)
"""

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from bcda.capability import (V1, V4, Sample, bcn_regressor, episode_split, joined,
                             mlp_regressor, replay)
from bcda.config import BCNConfig, DDPGConfig
from bcda.train import train

HERE = Path(__file__).resolve().parent.parent / "data" / "diagnostics"
OUT = HERE / "policy_replay.csv"
REPLAYS = {"MLP-DDPG, 20k steps": ("mlp", 20_000, HERE / "din_mlp_replay.npz"),
           "BCDA-DDPG, 15k steps": ("bcn", 15_000, HERE / "din_bcn_replay.npz")}
TAIL = 300


def collect(critic: str, steps: int) -> dict[str, np.ndarray]:
    """One run's replay buffer at ``steps``: states, actions, return-to-go, episode ids, and
    which steps are warm-up and which are kept (not a truncated trajectory's tail)."""
    kept = {}

    def keep(p):
        kept.update(agent=p.agent, buffer=p.buffer)
        return p.step >= steps

    cfg = DDPGConfig(env_id="InvertedDoublePendulum-v5", critic=critic, seed=0, steps=steps,
                     progress=False)
    train(cfg, stop=keep)
    b, agent = kept["buffer"], kept["agent"]
    n = b.size
    obs, act, rew, nxt, done = (np.asarray(a[:n]) for a in
                                (b.obs, b.act, b.rew, b.next_obs, b.done))
    done = done.reshape(n).astype(bool)
    end = done | np.r_[np.any(nxt[:-1] != obs[1:], axis=1), True]
    ret, left, g, k = np.zeros(n), np.zeros(n, dtype=int), 0.0, 0
    for i in range(n - 1, -1, -1):  # G_t = r_t + gamma G_{t+1} within each trajectory
        if end[i]:
            g, k = 0.0, (10**9 if done[i] else 0)  # a terminated trajectory has no tail
        g = rew.reshape(n)[i] + cfg.gamma * g
        ret[i], left[i], k = g, k, k + 1
    episode = np.r_[0, np.cumsum(end[:-1])]
    return {"obs": obs, "act": act, "ret": ret, "episode": episode,
            "warm": np.arange(n) < cfg.learning_starts, "kept": left >= TAIL,
            "low": agent.low.cpu().numpy(), "high": agent.high.cpu().numpy()}


def regressors(warm):
    yield "MLP", mlp_regressor()
    yield "MLP, 20,000 steps", mlp_regressor(steps=20_000)
    yield "v1", bcn_regressor(V1, warm=warm)
    for lam in (2**-30, 2**-10, 2**-4, 1.0, 16.0):
        yield f"v2, λ = 2^{np.log2(lam):.0f}", bcn_regressor(BCNConfig(ensemble=1, lam=lam),
                                                            warm=warm)
    for lam in (2**-4, 1.0):
        yield f"v2, 3,000 enhancement nodes, λ = 2^{np.log2(lam):.0f}", bcn_regressor(
            BCNConfig(ensemble=1, enhancement_nodes=3000, lam=lam), warm=warm)
    yield "v4", bcn_regressor(V4, warm=warm)
    yield "v2, scales from the fitted data", bcn_regressor(BCNConfig(ensemble=1))
    yield "v4, scales from the fitted data", bcn_regressor(V4)


def nmse(predict, s: Sample) -> float:
    """Squared error of ``predict`` against ``s``'s return-to-go, over its variance."""
    with torch.no_grad():
        return float(((predict(s.x) - s.rew) ** 2).mean() / s.rew.var())


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--collect", action="store_true", help="collect the replays again")
    args = p.parse_args()
    torch.set_num_threads(1)
    rows = []
    for source, (critic, steps, path) in REPLAYS.items():
        if args.collect or not path.exists():
            np.savez_compressed(path, **collect(critic, steps))
        warm, learned, test = episode_split(replay(path))
        for fitted, fit_s in (("learned phase", learned),
                              ("warm-up and learned phase", joined(warm, learned))):
            for name, fit in regressors(warm):
                predict = fit(fit_s, fit_s.rew)
                rows.append({"replay": source, "fitted": fitted, "regressor": name,
                             "nmse": nmse(predict, test), "train_nmse": nmse(predict, learned),
                             "fitted_steps": len(fit_s.rew), "scored_steps": len(test.rew)})
                print(pd.DataFrame(rows[-1:]).round(3).to_string(header=len(rows) == 1),
                      flush=True)
    pd.DataFrame(rows).to_csv(OUT, index=False)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
