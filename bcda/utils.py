"""What the algorithms share: replay buffer, per-phase CPU timer, seeding."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import random
import time
from collections import defaultdict
from contextlib import contextmanager
from typing import Iterator, NamedTuple

import numpy as np
import torch
from torch import Tensor

from .config import ConfigError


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

    _ARRAYS = ("obs", "act", "rew", "next_obs", "done")

    def __getstate__(self) -> dict:
        """For checkpoints: the filled rows only (a buffer is allocated at full capacity)."""
        state = dict(self.__dict__)
        for name in self._ARRAYS:
            state[name] = state[name][:self.size].copy()
        return state

    def __setstate__(self, state: dict) -> None:
        for name in self._ARRAYS:
            rows = state[name]
            full = np.zeros((state["capacity"], *rows.shape[1:]), dtype=rows.dtype)
            full[:len(rows)] = rows
            state[name] = full
        self.__dict__.update(state)

    def filled(self, *names: str, device: torch.device | None = None) -> tuple[Tensor, ...]:
        """The stored rows of the named arrays, as tensors (on ``device``; no copy on the CPU)."""
        return tuple(torch.from_numpy(getattr(self, n)[:self.size]).to(device) for n in names)

    def subsample(self, n: int, *names: str, device: torch.device | None = None
                  ) -> tuple[Tensor, ...]:
        """``n`` distinct stored rows (all, if fewer), drawn uniformly, of the named arrays."""
        idx = np.sort(self.rng.choice(self.size, size=min(n, self.size), replace=False))
        return tuple(torch.from_numpy(getattr(self, a)[idx]).to(device) for a in names)

    def sample(self, n: int, device: torch.device | None = None) -> Batch:
        """``n`` transitions drawn uniformly with replacement, as tensors on ``device``."""
        idx = self.rng.integers(0, self.size, size=n)
        return Batch(*(torch.from_numpy(a[idx]).to(device)
                       for a in (self.obs, self.act, self.rew, self.next_obs, self.done)))


def torch_device(name: str) -> torch.device:
    """The torch device of ``Config.device``; a ConfigError where it is not here."""

    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ConfigError(f"device: {name!r} asked for, but this torch "
                              f"({torch.__version__}) sees no CUDA GPU; use --device cpu")
        index = int(name.split(":")[1]) if ":" in name else 0
        if index >= torch.cuda.device_count():
            raise ConfigError(f"device: {name!r} asked for, but only "
                              f"{torch.cuda.device_count()} CUDA GPU(s) are visible")
    return torch.device(name)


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


KEEP_FREED = 1 << 30
"""glibc's mmap and trim thresholds under :func:`keep_freed_memory` (bytes)."""


def keep_freed_memory() -> str:
    """Let glibc's malloc keep freed memory for reuse instead of returning it to the system.

    A broad-critic update allocates and frees several float64 blocks of 1-3 MB per step
    (the Gram matrix ``A^T A``, its copy, the Cholesky factor). Above glibc's mmap
    threshold each such block is a fresh ``mmap``, and every page of it faults on first
    touch, which costs system time on every update (``bench --allocator``). Raising the
    mmap and trim thresholds to :data:`KEEP_FREED` serves the blocks from the heap again. Only where memory comes from changes, never a number
    (``tests/test_algos.py`` checks a run is bit-identical either way). Process-wide and
    irreversible; set ``BCDA_KEEP_FREED_MEMORY=0`` to leave malloc alone. Returns the
    setting in force, recorded in every run's ``timing["allocator"]``: "keep freed" or
    "default" (opted out, or not glibc).
    """
    if os.environ.get("BCDA_KEEP_FREED_MEMORY", "1") == "0":
        return "default"
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h
        ok = (libc.mallopt(M_MMAP_THRESHOLD, KEEP_FREED)
              and libc.mallopt(M_TRIM_THRESHOLD, KEEP_FREED))
    except (OSError, AttributeError):
        return "default"
    return "keep freed" if ok else "default"


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy and torch; environments are seeded at their first reset."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
