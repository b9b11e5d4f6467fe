"""Gymnasium environments: construction with clear errors, and vectorised evaluation."""

from __future__ import annotations

from typing import Callable

import gymnasium as gym
import numpy as np

from .config import ConfigError

TASKS = {  # the paper's abbreviations (Section III-A) -> Gymnasium ids
    "INP": "InvertedPendulum-v5",
    "DIN": "InvertedDoublePendulum-v5",
    "REA": "Reacher-v5",
    "PUS": "Pusher-v5",
    "ANT": "Ant-v5",
    "HCH": "HalfCheetah-v5",
    "HUM": "Humanoid-v5",
}
ABBR = {v: k for k, v in TASKS.items()}  # Gymnasium id -> the paper's abbreviation


def make_env(env_id: str) -> gym.Env:
    """A Gymnasium env with a continuous (Box) action space, or a ConfigError."""
    env_id = TASKS.get(env_id, env_id)
    if env_id not in gym.registry:
        mujoco = ", ".join(TASKS.values())
        raise ConfigError(f"env_id: unknown Gymnasium id {env_id!r}; e.g. {mujoco}")
    try:
        env = gym.make(env_id, disable_env_checker=True)
    except (ImportError, gym.error.Error) as e:
        first = (str(e).splitlines() or [""])[0][:200]
        raise ConfigError(f"env_id: {env_id!r} cannot be made here ({first})") from None
    if not isinstance(env.action_space, gym.spaces.Box):
        env.close()
        raise ConfigError(f"env_id: {env_id!r} has a {type(env.action_space).__name__} action "
                          "space; BCDA needs continuous (Box) actions")
    return env


def check_env(env_id: str) -> None:
    """Raise ConfigError now for an env id the run could not use."""
    make_env(env_id).close()


class VectorEval:
    """``n`` evaluation envs stepped together, the policy batched over the live ones.

    Each env is seeded once, at its first reset (``seed + i``); later episodes continue
    its random stream, so an evaluation schedule is reproducible.
    """

    def __init__(self, env_id: str, n: int, seed: int):
        self.envs = [make_env(env_id) for _ in range(n)]
        self.seeds: list[int | None] = [seed + i for i in range(n)]

    def __call__(self, policy: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """Run one episode per env with ``policy``; return the episode returns."""
        obs = np.stack([e.reset(seed=s)[0] for e, s in zip(self.envs, self.seeds)])
        self.seeds = [None] * len(self.envs)
        returns = np.zeros(len(self.envs))
        alive = np.ones(len(self.envs), dtype=bool)
        while alive.any():
            live = np.flatnonzero(alive)
            actions = policy(obs[live])
            for a, i in zip(actions, live):
                o, r, term, trunc, _ = self.envs[i].step(a)
                obs[i] = o
                returns[i] += r
                alive[i] = not (term or trunc)
        return returns

    def close(self) -> None:
        for e in self.envs:
            e.close()
