"""Probe (issue 36): does the action gradient the actor climbs keep its direction from one
evaluation to the next?

Static fits cannot tell the MLP critic, which learns InvertedDoublePendulum, from the broad
one, which does not (the capability page). One thing they cannot see is time: a ridge
re-solve can turn dQ/da around between two evaluations even where each fit is good, and an
actor that climbs a gradient whose sign flips goes nowhere. Here, every evaluation (500
steps) of a seed-0 run, the gradient of the Q the actor ascends is taken at 256 states of the
warm-up buffer and the actor's current actions there. Recorded per check: the return, the
mean sign agreement of each action dimension's gradient with the previous check's
(``2 P(same sign) - 1``: 1 is a steady direction, 0 chance), and how far the actor's actions
moved (mean |a_t - a_{t-1}| over the action half-width).

Writes data/diagnostics/gradient_drift.csv.
    python scripts/gradient_drift_probe.py     (about 15 CPU minutes)
"""

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from bcda.config import DDPGConfig
from bcda.train import train

OUT = Path(__file__).resolve().parent.parent / "data" / "diagnostics" / "gradient_drift.csv"
ARMS = {"MLP-DDPG": {"critic": "mlp"}, "BCDA-DDPG (v2 pair)": {"critic": "bcn"}}


def drift(task: str, arm: str, steps: int) -> list[dict]:
    rows, last = [], {}

    def check(p) -> bool:
        agent = p.agent
        if "obs" not in last:  # the probe states: the start of the warm-up buffer
            last["obs"] = torch.as_tensor(np.asarray(p.buffer.obs[:256]), device=agent.device)
        obs = last["obs"]
        with torch.no_grad():
            act = agent.actor(obs)
        a = act.clone().requires_grad_(True)
        grad = torch.autograd.grad(agent.critic.q(obs, a, heads=1)[0].sum(), a)[0]
        half = (agent.high - agent.low) / 2
        row = {"task": task, "arm": arm, "step": p.step, "return": p.mean_return}
        if "grad" in last:
            row["sign_agreement"] = float((torch.sign(grad) == torch.sign(last["grad"]))
                                          .float().mean() * 2 - 1)
            row["action_move"] = float(((act - last["act"]).abs() / half).mean())
        last.update(grad=grad, act=act)
        rows.append(row)
        return p.step >= steps

    env_id = {"DIN": "InvertedDoublePendulum-v5", "REA": "Reacher-v5"}[task]
    train(DDPGConfig(env_id=env_id, seed=0, steps=steps, progress=False, **ARMS[arm]),
          stop=check)
    return rows


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=20_000)
    args = p.parse_args()
    torch.set_num_threads(1)
    rows = []
    for arm in ARMS:
        rows += drift("DIN", arm, args.steps)
        print(pd.DataFrame(rows).groupby("arm").tail(3).round(3).to_string(), flush=True)
    pd.DataFrame(rows).to_csv(OUT, index=False)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
