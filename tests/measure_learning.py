"""The runs behind ``tests/test_learning.py``, measured on this CPU: the first step at which
the average evaluation return reaches 50/100/200/500/900 (the run stops at 900, as the tests
do), and thread-CPU ms per step. One JSON line per run, e.g.

    python tests/measure_learning.py ddpg bcn 1 1 bcn.ensemble=1 bcn.actor_lr=none \
        >> data/bench/learning_tests.jsonl

(algo, critic, seed, fused, then any config overrides). Each line records its overrides,
the run's config key (:func:`bcda.runs.config_key`, which holds the code version) and the
broad critic's construction, so a line says which critic it measured; lines written before
these fields name only algo, critic, seed and fused. The tests' docstrings quote the lines.
"""
import json
import sys
import time

import torch

import bcda
from bcda.config import CONFIGS, with_overrides
from bcda.runs import config_key
from bcda.train import cpu_name

torch.set_num_threads(1)
algo, critic, seed, fused = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4] == "1"
overrides = sys.argv[5:]
cfg = CONFIGS[algo](env_id="InvertedPendulum-v5", critic=critic, seed=seed, steps=30_000,
                    progress=False)
if critic == "bcn":
    cfg = with_overrides(cfg, {"bcn.fused": fused})
cfg = with_overrides(cfg, overrides)
t0 = time.thread_time()
r = bcda.train(cfg, stop=lambda p: p.mean_return >= 900)
cpu = time.thread_time() - t0
first = {th: next((s for s, x in zip(r.steps, r.returns) if x >= th), None)
         for th in (50, 100, 200, 500, 900)}
print(json.dumps({"algo": algo, "critic": critic, "seed": seed, "fused": fused,
                  "overrides": overrides, "key": config_key(cfg),
                  "features": cfg.bcn.features if critic == "bcn" else None,
                  "cpu": cpu_name(), "status": r.status, "best": max(r.returns),
                  "last_step": r.steps[-1], "first": first, "cpu_s": round(cpu, 1),
                  "ms_step": round(1000 * cpu / r.steps[-1], 2)}))
