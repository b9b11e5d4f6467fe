"""Reacher-v5 under DDPG (MLP critic) and BCDA-DDPG (default pair): how large are the actor's
actions? At every evaluation (every 2,000 steps, seed 0) the deterministic actor is applied
to the last 5,000 replay states and the mean of sum(a^2) (Reacher's per-step control cost)
and the share of action components with |a| > 0.95 are recorded.

    python scripts/rea_actions.py data/diagnostics/rea_actions.json [STEPS]

The probe reads the agent and its buffer only; it does not change the run.
"""

from __future__ import annotations

import json
import sys

import torch

from bcda.config import DDPGConfig
from bcda.train import provenance, train


def probe(critic: str, steps: int) -> list[dict]:
    rows: list[dict] = []

    def at_eval(p) -> bool:
        obs = torch.as_tensor(p.buffer.obs[: p.buffer.size], dtype=torch.float32)[-5000:]
        with torch.no_grad():
            a = p.agent.actor(obs)
        rows.append({"step": p.step, "return": round(float(p.mean_return), 3),
                     "mean_sq_action": round(float((a ** 2).sum(1).mean()), 4),
                     "share_saturated": round(float((a.abs() > 0.95).float().mean()), 4)})
        print(critic, rows[-1], flush=True)
        return False

    cfg = DDPGConfig(env_id="Reacher-v5", critic=critic, seed=0, steps=steps, eval_every=2000,
                     progress=False)
    train(cfg, stop=at_eval)
    return rows


if __name__ == "__main__":
    torch.set_num_threads(1)
    out, steps = sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 16_000
    result = {"what": __doc__.split("\n\n")[0], "steps": steps, "seed": 0,
              "provenance": provenance(),
              "runs": {c: probe(c, steps) for c in ("mlp", "bcn")}}
    with open(out, "w") as f:
        json.dump(result, f, indent=1)
