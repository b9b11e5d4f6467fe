"""Probe (issues 36 and 37): one v2 BCN fitted on the actions a learning actor takes, not on
the uniform warm-up, and scored where the actor's gradient is used.

On each task's random-policy states (bcda.capability: 2,000 warm-up steps calibrate the BCN,
as in a run; the next 8,000 are fitted, the 2,000 after scored), the actions are those of a
smooth policy plus DDPG's exploration noise (``capability.near_policy``). The target is the
bowl, with Gaussian noise of 0 or 1 of its standard deviations. Scored on held-out states
with the same policy's actions ("same policy") and with another policy's ("another
policy": where an actor's update moves, off the replay's actions). Writes
data/diagnostics/policy_actions.csv.

    python scripts/policy_action_probe.py INP DIN REA HCH     (about 10 CPU minutes)
"""

import dataclasses
import sys
from pathlib import Path

import pandas as pd
import torch

from bcda.capability import (V2, bcn_regressor, mlp_regressor, near_policy, random_policy_sample,
                             score)

LAMS = (2**-30, 1.0, 16.0, 512.0)
OUT = Path(__file__).resolve().parent.parent / "data" / "diagnostics" / "policy_actions.csv"


def regressors(warm):
    yield "MLP", None, mlp_regressor()
    for lam in LAMS:
        yield "v2", lam, bcn_regressor(dataclasses.replace(V2, lam=lam), warm=warm)
    yield "v2, no action windows", 2**-30, bcn_regressor(
        dataclasses.replace(V2, action_windows=0), warm=warm)


def main(tasks: list[str]) -> None:
    torch.set_num_threads(1)
    rows = []
    for task in tasks:
        warm, rest = random_policy_sample(task, 12_000).split(2_000)
        train, test = rest.split(8_000)
        fitted = near_policy(train, warm, seed=1)
        scored = {"same policy": near_policy(test, warm, seed=2),
                  "another policy": near_policy(test, warm, seed=2, policy=6)}
        for noise in (0.0, 1.0):
            for label, lam, fit in regressors(warm):
                for where, test_sample in scored.items():
                    got = score(fit, fitted, test_sample, "bowl", noise=noise)
                    rows.append({"task": task, "regressor": label, "lam": lam,
                                 "noise_sd": noise, "scored_on": where, **got})
                print(task, noise, label, lam, [f"{r['nmse']:.2f}/{r['cosine']:.2f}"
                                                for r in rows[-2:]], flush=True)
    new = pd.DataFrame(rows)
    if OUT.exists():
        old = pd.read_csv(OUT)
        new = pd.concat([old[~old["task"].isin(tasks)], new], ignore_index=True)
    new.to_csv(OUT, index=False)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main(sys.argv[1:] or ["INP", "DIN", "REA", "HCH"])
