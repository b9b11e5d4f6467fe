"""Probe (issues 36 and 39): how strongly the ridge parameter acts on one BCN's fit
(bcda.capability.lambda_strength), on 25,600 random-policy samples of each task, about the
sample count the default rule's forgotten sums weigh (forget 0.99 x batch 256), for the v1
and v2 constructions, Fig. 6's three lambdas and 512. Writes
data/diagnostics/lambda_strength.csv.

    python scripts/lambda_strength.py INP REA HCH     (about 2 CPU minutes)
"""

import sys
from pathlib import Path

import pandas as pd
import torch

from bcda.capability import lambda_strength, random_policy_sample
from bcda.config import BCNConfig

LAMS = (2**-30, 2**-40, 2**-20, 512.0)
OUT = Path(__file__).resolve().parent.parent / "data" / "diagnostics" / "lambda_strength.csv"


def main(tasks: list[str]) -> None:
    torch.set_num_threads(1)
    rows = []
    for task in tasks:
        sample = random_policy_sample(task, 25_600)
        for features, windows in (("v1", 0), ("v2", 10)):
            cfg = BCNConfig(ensemble=1, features=features, action_windows=windows)
            for r in lambda_strength(sample, cfg, LAMS):
                rows.append({"task": task, "features": features, **r})
                print(rows[-1], flush=True)
    pd.DataFrame(rows).to_csv(OUT, index=False)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main(sys.argv[1:] or ["INP", "REA", "HCH"])
