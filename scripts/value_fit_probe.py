"""Probe (issue 36): can the broad critic fit how Q depends on the state as well as an MLP,
and keep dQ/da right underneath it?

On each task's random-policy samples (bcda.capability), the target is the capability
tests' bowl in the action plus a state value V(s) (a fixed random 32-unit tanh map of the
standardised state) scaled to ``ratio`` times the bowl's standard deviation. Once a policy
learns, Q's state dependence dwarfs its action dependence; a regressor whose residual in V
moves with a bends dQ/da. Scored: held-out NMSE, and the cosine of dQ/da with the bowl's
true gradient. (The fit of a replay's observed return, held out by episode, is
``scripts/policy_replay_probe.py``'s.)

Writes data/diagnostics/value_fit.csv; ``--only NAME,...`` recomputes those regressors' rows
and keeps the others.
    python scripts/value_fit_probe.py      (about 15 CPU minutes)
    python scripts/value_fit_probe.py --only v4
"""

import argparse
from pathlib import Path

import pandas as pd
import torch

from bcda.capability import (STATE_BLOCK, V1, V2, V4, bcn_regressor, mlp_regressor,
                             random_policy_sample, value_bowl_score)
from bcda.config import BCNConfig

OUT = Path(__file__).resolve().parent.parent / "data" / "diagnostics" / "value_fit.csv"
RATIOS = (0, 3, 10, 30)


def regressors():
    yield "MLP", mlp_regressor()
    yield "v1", bcn_regressor(V1)
    yield "v2", bcn_regressor(V2)
    yield "v2 + state block", bcn_regressor(STATE_BLOCK)
    yield "v2, 3,000 enhancement nodes, λ = 1", bcn_regressor(
        BCNConfig(ensemble=1, enhancement_nodes=3000, lam=1.0))
    yield "v4", bcn_regressor(V4)


def chosen(pairs, only):
    return ((name, fit) for name, fit in pairs if only is None or name in only)


def value_bowl(task, only=None):
    train_s, test = random_policy_sample(task, 12_000).split(10_000)
    for ratio in RATIOS:
        for name, fit in chosen(regressors(), only):
            yield {"probe": "value_bowl", "task": task, "regressor": name, "ratio": ratio,
                   **value_bowl_score(fit, train_s, test, ratio)}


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
    table = pd.DataFrame(rows)
    if only and OUT.exists():  # keep the other regressors' stored rows
        old = pd.read_csv(OUT)
        table = pd.concat([old[~old["regressor"].isin(only)], table], ignore_index=True)
    table.to_csv(OUT, index=False)
    print(table.tail(5).round(3).to_string())
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
