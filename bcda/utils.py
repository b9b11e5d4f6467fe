"""What the algorithms share: replay buffer, per-phase CPU timer, seeding."""

from __future__ import annotations

import random
import time
from collections import defaultdict
from contextlib import contextmanager
from typing import Iterator, NamedTuple

import numpy as np
import torch
from torch import Tensor


class Batch(NamedTuple):
    """A minibatch of transitions; ``done`` is 1 only for true terminations."""

    obs: Tensor
    act: Tensor
    rew: Tensor
    next_obs: Tensor
    done: Tensor


class ReplayBuffer:
    """Fixed-capacity FIFO of float32 transitions, sampled uniformly with its own RNG."""

    def __init__(self, obs_dim: int, act_dim: int, capacity: int, seed: int):
        self.capacity = capacity
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.act = np.zeros((capacity, act_dim), dtype=np.float32)
        self.rew = np.zeros(capacity, dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.done = np.zeros(capacity, dtype=np.float32)
        self.size = 0
        self._i = 0
        self.rng = np.random.default_rng(seed)

    def add(self, obs: np.ndarray, act: np.ndarray, rew: float, next_obs: np.ndarray,
            done: bool) -> None:
        i = self._i
        self.obs[i], self.act[i], self.rew[i], self.next_obs[i], self.done[i] = (
            obs, act, rew, next_obs, done)
        self._i = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, n: int) -> Batch:
        idx = self.rng.integers(0, self.size, size=n)
        return Batch(*(torch.from_numpy(a[idx])
                       for a in (self.obs, self.act, self.rew, self.next_obs, self.done)))


class PhaseTimer:
    """Accumulates thread CPU time (``time.thread_time``) and calls per named phase."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)

    @contextmanager
    def __call__(self, phase: str) -> Iterator[None]:
        t0 = time.thread_time()
        try:
            yield
        finally:
            self.seconds[phase] += time.thread_time() - t0
            self.calls[phase] += 1

    def summary(self) -> dict[str, dict[str, float]]:
        return {p: {"cpu_s": self.seconds[p], "calls": self.calls[p]} for p in sorted(self.seconds)}


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy and torch; environments are seeded at their first reset."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
