"""Can cheap changes to the v2 critic close its capability gaps (PUS, HCH and HUM bowls,
HCH reward)? Each variant is one BCN fitted as in bcda.capability, on the same samples.

Writes data/diagnostics/capability_variants.csv: task, variant, nodes L, target, nmse,
cosine, passes (against the MLP bounds of data/diagnostics/capability.json).
Run: python scripts/capability_variants.py [--tasks HCH,PUS,HUM,REA,INP]
"""
import argparse
from pathlib import Path

import pandas as pd
import torch

from bcda.bcn import ridge
from bcda.capability import (DTYPE, HELD_OUT, TARGETS, TRAIN, bounds, calibrated_bcn, passes,
                             random_policy_sample, reference_rows, score)
from bcda.config import BCNConfig

VARIANTS = {  # name -> (BCNConfig overrides, extra columns of A)
    "v2": ({}, ()),
    "action_scale 0.5": ({"action_scale": 0.5}, ()),
    "shrink 0.4": ({"shrink": 0.4}, ()),
    "1,000 enhancement nodes": ({"enhancement_nodes": 1000}, ()),
    "20 nodes per window": ({"feature_nodes": 20}, ()),
    "20 per window, 1,000 enhancement": ({"feature_nodes": 20, "enhancement_nodes": 1000}, ()),
    "+ direct links x": ({}, ("x",)),
    "+ direct links x, a^2": ({}, ("x", "a2")),
}


def regressor(cfg: BCNConfig, extra: tuple[str, ...]):
    """A BCN of bcda.capability.calibrated_bcn whose A is widened by the standardised inputs
    (RVFL's direct links) and the squared standardised actions where ``extra`` says."""
    def fit(train, y):
        k = train.act.shape[1]
        f = calibrated_bcn(cfg, train).features

        def nodes(x):
            xs = (x - f.mean) / f.std
            parts = [f(x).to(DTYPE)] + [xs] * ("x" in extra) + [xs[:, -k:] ** 2] * ("a2" in extra)
            return torch.cat(parts, 1)
        with torch.no_grad():
            W, _ = ridge(nodes(train.x), y, cfg.lam)
        fit.width = nodes(train.x[:2]).shape[1]
        return lambda x: (nodes(x) @ W).squeeze(1)
    return fit


p = argparse.ArgumentParser()
p.add_argument("--tasks", default="HCH,PUS,HUM,REA,INP")
p.add_argument("--out", default="data/diagnostics/capability_variants.csv")
args = p.parse_args()
torch.set_num_threads(1)
ref, rows = reference_rows(), []
for task in args.tasks.split(","):
    train, test = random_policy_sample(task, TRAIN + HELD_OUT).split(TRAIN)
    for name, (kw, extra) in VARIANTS.items():
        fit = regressor(BCNConfig(ensemble=1, **kw), extra)
        for target in TARGETS:
            s = score(fit, train, test, target)
            rows.append({"task": task, "variant": name, "nodes": fit.width, "target": target,
                         **s, "passes": passes(s, bounds(task, target, ref))})
        print(task, name, flush=True)
Path(args.out).write_text(pd.DataFrame(rows).to_csv(index=False))
print("wrote", args.out)
