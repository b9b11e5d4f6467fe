"""Checkpoints of a run in progress, so that an interrupted run resumes where it stopped.

A checkpoint holds everything the rest of a run depends on: the agent (networks,
optimizers, broad-critic statistics and generators), the replay buffer, the training and
evaluation environments (MuJoCo's whole ``MjData``, the envs' random streams, the time
limit's step count), the global random states, the curve so far and the phase timer. A
resumed run therefore equals the uninterrupted one, bit for bit (tests/test_checkpoint.py).

:func:`bcda.train.train` writes one every ``checkpoint_every`` steps and when
:func:`request_stop` was called (the runner's workers call it on SIGTERM); the runner keeps
them in ``data/checkpoints/`` and deletes each when its run is stored.
"""

from __future__ import annotations

import io
import os
import random
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import torch

_stop_requested = False


class CheckpointSaved(Exception):
    """Raised by ``train`` after it saved a checkpoint because a stop was requested."""

    def __init__(self, path: Path, step: int):
        super().__init__(f"checkpoint of step {step} saved to {path}")
        self.path, self.step = path, step


def request_stop(*_: Any) -> None:
    """Ask the running ``train`` to checkpoint at the end of its current step and stop
    (:class:`CheckpointSaved`); usable as a signal handler."""
    global _stop_requested
    _stop_requested = True


def stop_requested() -> bool:
    return _stop_requested


def _time_limit(env: gym.Env) -> gym.Env | None:
    w = env
    while isinstance(w, gym.Wrapper):
        if hasattr(w, "_elapsed_steps"):
            return w
        w = w.env
    return None


def env_state(env: gym.Env) -> dict[str, Any]:
    """The state an env's future depends on: MuJoCo's ``MjData`` (integration state and the
    derived quantities the next reward reads, e.g. positions before the step), the env's and
    its action space's random streams, and the time limit's count."""
    u, limit = env.unwrapped, _time_limit(env)
    return {"data": u.data, "np_random": u.np_random.bit_generator.state,
            "action_rng": env.action_space.np_random.bit_generator.state,
            "elapsed": getattr(limit, "_elapsed_steps", None)}


def restore_env(env: gym.Env, state: dict[str, Any]) -> None:
    """Put ``state`` (:func:`env_state`) into ``env``, an env of the same id."""
    u, limit = env.unwrapped, _time_limit(env)
    mujoco.mj_copyData(u.data, u.model, state["data"])
    u.np_random.bit_generator.state = state["np_random"]
    env.action_space.np_random.bit_generator.state = state["action_rng"]
    if limit is not None:
        limit._elapsed_steps = state["elapsed"]


def rng_states() -> dict[str, Any]:
    return {"python": random.getstate(), "numpy": np.random.get_state(),
            "torch": torch.get_rng_state()}


def restore_rngs(states: dict[str, Any]) -> None:
    random.setstate(states["python"])
    np.random.set_state(states["numpy"])
    torch.set_rng_state(states["torch"])


def save(path: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` to ``path`` atomically (a temporary file, then a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    torch.save(payload, buf)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(buf.getbuffer())
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load(path: Path) -> dict[str, Any]:
    """A checkpoint written by :func:`save` (our own files: full unpickling)."""
    return torch.load(path, weights_only=False)
