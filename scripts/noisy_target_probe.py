"""Probe (issue 36): how the ridge parameter lambda of one v2 BCN shapes its fit, and its
action gradient, when the targets carry noise, as TD targets do.

On each task's random-policy sample (bcda.capability: 10,000 steps to fit, the next 2,000 to
score), the bowl and -|a|^2 targets get Gaussian noise of 0, 1 and 3 times their own standard
deviation. Each lambda's fit is scored against the clean target on held-out samples: NMSE and
the cosine of dQ/da with the true gradient. Writes data/diagnostics/noisy_targets.csv: the
rows of the tasks probed replace theirs, other tasks' rows are kept.

    python scripts/noisy_target_probe.py REA HCH     (about 3 CPU minutes)
"""

import dataclasses
import sys
from pathlib import Path

import pandas as pd
import torch

from bcda.capability import HELD_OUT, TRAIN, V2, bcn_regressor, random_policy_sample, score

LAMS = (2**-30, 2**-10, 1.0, 16.0, 256.0, 4096.0)
OUT = Path(__file__).resolve().parent.parent / "data" / "diagnostics" / "noisy_targets.csv"


def main(tasks: list[str]) -> None:
    torch.set_num_threads(1)
    rows = []
    for task in tasks:
        train, test = random_policy_sample(task, TRAIN + HELD_OUT).split(TRAIN)
        for name in ("bowl", "action_cost"):
            for noise in (0.0, 1.0, 3.0):
                for lam in LAMS:
                    got = score(bcn_regressor(dataclasses.replace(V2, lam=lam)), train, test,
                                name, noise=noise)
                    rows.append({"task": task, "target": name, "noise_sd": noise, "lam": lam,
                                 **got})
                print(task, name, noise, [f"{r['cosine']:.2f}" for r in rows[-len(LAMS):]],
                      flush=True)
    new = pd.DataFrame(rows)
    if OUT.exists():
        old = pd.read_csv(OUT)
        new = pd.concat([old[~old["task"].isin(tasks)], new], ignore_index=True)
    new.drop_duplicates(["task", "target", "noise_sd", "lam"], keep="last").to_csv(OUT, index=False)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main(sys.argv[1:] or ["REA", "HCH"])
