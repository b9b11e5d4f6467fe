"""Scores of the v1, v2, v3 and v4 broad critics and the MLP reference on the capability tests.

Writes data/diagnostics/capability.json (one row per task, target and regressor): the
numbers behind bcda.capability.BOUNDS and the book's capability figure.
Run: python scripts/capability_scores.py [--regressors v1,v2,v3,v4,mlp] [--tasks INP,REA]
"""
import argparse
import json
import time
from pathlib import Path

import torch

from bcda.capability import (TARGETS, bcn_regressor, mlp_regressor, random_policy_sample,
                             score, TRAIN, HELD_OUT, V1, V2, V3, V4)
from bcda.envs import TASKS

p = argparse.ArgumentParser()
p.add_argument("--regressors", default="v1,v2,v3,v4,mlp")
p.add_argument("--tasks", default=",".join(TASKS))
p.add_argument("--out", default="data/diagnostics/capability.json")
args = p.parse_args()
torch.set_num_threads(1)
regs = {"v1": bcn_regressor(V1), "v2": bcn_regressor(V2), "v3": bcn_regressor(V3),
        "v4": bcn_regressor(V4), "mlp": mlp_regressor()}
out = Path(args.out)
rows = json.loads(out.read_text())["rows"] if out.exists() else []
for task in args.tasks.split(","):
    train, test = random_policy_sample(task, TRAIN + HELD_OUT).split(TRAIN)
    for reg in args.regressors.split(","):
        for name in TARGETS:
            t0 = time.process_time()
            s = score(regs[reg], train, test, name)
            rows = [r for r in rows if (r["task"], r["regressor"], r["target"]) != (task, reg, name)]
            rows.append({"task": task, "regressor": reg, "target": name, **s,
                         "cpu_s": round(time.process_time() - t0, 2)})
            print(task, reg, name, s, flush=True)
    out.write_text(json.dumps({"train": TRAIN, "held_out": HELD_OUT, "rows": rows}, indent=1))
