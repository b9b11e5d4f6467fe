"""Per-update thread CPU cost of every algorithm x critic, interleaved in one process.

The variants take turns update by update, so they share the machine's noise; each phase
(critic, actor, target) is timed with ``time.thread_time`` and summarised by its median.
Inputs are synthetic transitions of a task's observation and action sizes: the cost of an
update does not depend on the values.
"""

from __future__ import annotations

import statistics
from typing import Iterable

import numpy as np
import pandas as pd
import torch

from .config import CONFIGS, with_overrides
from .train import make_agent
from .utils import PhaseTimer, ReplayBuffer

DIMS = {"INP": (4, 1), "HCH": (17, 6), "HUM": (348, 17)}  # (obs, act) of Gymnasium -v5


def _buffer(obs_dim: int, act_dim: int, n: int = 5000, seed: int = 0) -> ReplayBuffer:
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(obs_dim, act_dim, n, seed)
    for _ in range(n):
        buf.add(rng.normal(size=obs_dim), rng.uniform(-1, 1, act_dim), rng.normal(),
                rng.normal(size=obs_dim), False)
    return buf


def bench_updates(task: str = "HCH", algos: Iterable[str] = ("ddpg", "td3", "sac"),
                  critics: Iterable[str] = ("mlp", "bcn"), batch_size: int = 256,
                  reps: int = 100, warmup: int = 10, overrides: list[str] | None = None
                  ) -> pd.DataFrame:
    """Median thread-CPU milliseconds per update phase; rows: algo, critic, phase, ms."""
    torch.set_num_threads(1)
    obs_dim, act_dim = DIMS[task]
    low, high = -np.ones(act_dim), np.ones(act_dim)
    buf = _buffer(obs_dim, act_dim)
    agents = {}
    for algo in algos:
        for critic in critics:
            cfg = with_overrides(CONFIGS[algo](critic=critic, batch_size=batch_size),
                                 overrides or [])
            agents[(algo, critic)] = make_agent(cfg, obs_dim, act_dim, low, high)
    samples: dict[tuple[str, str, str], list[float]] = {}
    for i in range(warmup + reps):
        for key, agent in agents.items():
            timer = PhaseTimer()
            agent.update(buf.sample(batch_size), 2 * i + 2, timer)  # even step: actor updates
            if i >= warmup:
                for phase, s in timer.seconds.items():
                    samples.setdefault((*key, phase), []).append(1000 * s)
    rows = [{"task": task, "algo": a, "critic": c, "phase": p, "ms": statistics.median(v)}
            for (a, c, p), v in samples.items()]
    return pd.DataFrame(rows)


def ratios(frame: pd.DataFrame) -> pd.DataFrame:
    """Per algo and phase: MLP ms, BCN ms, and BCN / MLP."""
    wide = frame.pivot_table(index=["task", "algo", "phase"], columns="critic", values="ms")
    wide["bcn/mlp"] = wide["bcn"] / wide["mlp"]
    return wide.reset_index()
