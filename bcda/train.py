"""The training loop of Algorithm 1, shared by every algorithm, and the result it writes.

Per step: act (random during the warm-up, else the actor plus exploration noise), store
the transition, and once past the warm-up update the agent on one minibatch. Every
``eval_every`` steps the noise-free policy runs ``eval_episodes`` episodes at once on
separately seeded envs. Thread CPU time is accumulated per phase: ``env`` (acting and
stepping), ``critic``, ``actor``, ``target`` and ``eval``.

A run whose targets, losses or weights become non-finite stops with status
``diverged``, the step, and the curve so far.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import json
import math
import os
import platform
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from tqdm.auto import tqdm

from . import checkpoint as ckpt
from .config import Config, ConfigError, SACConfig, config_from_dict
from .critics import Critic, make_critic
from .envs import VectorEval, make_env
from .sac import SAC
from .td3 import TD3
from .utils import PhaseTimer, ReplayBuffer, keep_freed_memory, seed_everything, torch_device

SCHEMA = 1
CODE_VERSION = 1
"""Bumped whenever a change alters the numbers a config produces; part of every run key."""


@dataclass
class RunResult:
    """One run: its evaluation curve, timing, status, full config and provenance."""

    config: dict[str, Any]
    steps: list[int] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)
    returns_std: list[float] = field(default_factory=list)
    status: str = "ok"
    diverged_step: int | None = None
    timing: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    schema: int = SCHEMA

    @property
    def final_return(self) -> float:
        return self.returns[-1] if self.returns else float("nan")

    def curve_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["step", "return", "return_std"])
        for s, r, sd in zip(self.steps, self.returns, self.returns_std):
            w.writerow([s, repr(r), repr(sd)])
        return buf.getvalue()

    def to_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        return {k: d[k] for k in ("schema", "status", "diverged_step", "config", "timing",
                                  "provenance", "steps", "returns", "returns_std")}

    def save(self, out: str | os.PathLike) -> Path:
        """Write ``out/curve.csv`` and ``out/run.json``, each atomically (temp file + rename)."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write(out / "curve.csv", self.curve_csv())
        atomic_write(out / "run.json", json.dumps(self.to_json(), indent=1, allow_nan=True))
        return out

    @classmethod
    def load(cls, path: str | os.PathLike) -> "RunResult":
        """Read a result from ``run.json`` (or the directory holding it)."""
        p = Path(path)
        d = json.loads((p / "run.json" if p.is_dir() else p).read_text())
        return cls(**{f.name: d[f.name] for f in dataclasses.fields(cls) if f.name in d})


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that a reader sees the old file or the new, never half."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; results are for everyone to read
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@functools.cache
def cpu_name() -> str:
    """This machine's CPU model (``/proc/cpuinfo``'s model name), as a run records it."""
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f
                        if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor()


@functools.cache
def cpu_id() -> str | None:
    """This machine's CPU family, model and stepping (``/proc/cpuinfo``), e.g. "family 6
    model 167 stepping 1": two machines whose model names read alike, such as "Intel(R)
    Xeon(R) Processor", may still differ in them. None where they are not listed."""
    fields = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if not line.strip():
                    break  # the first processor's block
                k, _, v = line.partition(":")
                fields[k.strip()] = v.strip()
    except OSError:
        return None
    parts = [f"{k.split()[-1]} {fields[k]}" for k in ("cpu family", "model", "stepping")
             if k in fields]
    return " ".join(parts) or None


@functools.cache
def provenance() -> dict[str, Any]:
    """Code version, package versions and machine of this process."""
    root = Path(__file__).resolve().parent.parent

    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", "-C", str(root), *args], capture_output=True,
                                  text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    versions = {}
    for pkg in ("bcda", "torch", "numpy", "gymnasium", "mujoco"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    return {
        "code_version": CODE_VERSION,
        "git_commit": git("rev-parse", "HEAD") or None,
        "git_dirty": bool(git("status", "--porcelain", "--", "bcda")),
        "python": platform.python_version(),
        "versions": versions,
        "machine": {"host": platform.node(), "cpu": cpu_name(), "cpu_id": cpu_id(),
                    "cores": os.cpu_count(), "platform": platform.platform()},
    }


def make_agent(config: Config, obs_dim: int, act_dim: int, low: np.ndarray, high: np.ndarray,
               critic_factory: Callable[..., Critic] = make_critic):
    cls = SAC if isinstance(config, SACConfig) else TD3
    return cls(config, obs_dim, act_dim, low, high, critic_factory)


def _finite_params(agent) -> bool:
    return all(bool(torch.isfinite(p).all()) for p in agent.actor.parameters())


def _numerical_failure(agent, batch, error: Exception) -> bool:
    """Whether ``error``, raised by an update, comes from non-finite numbers (e.g. a LAPACK
    solve fed NaN); anything else is a bug and is re-raised."""
    if isinstance(error, torch.linalg.LinAlgError):
        return True
    nets = [m for obj in (agent, agent.critic) for m in vars(obj).values()
            if isinstance(m, torch.nn.Module)]
    tensors = [*batch, *(t for m in nets for t in (*m.parameters(), *m.buffers()))]
    return not all(bool(torch.isfinite(t).all()) for t in tensors)


@dataclass
class Progress:
    """What a callback sees after each evaluation."""

    step: int
    mean_return: float
    agent: Any
    buffer: ReplayBuffer


def train(config: Config, stop: Callable[[Progress], bool] | None = None,
          checkpoint: Path | None = None, checkpoint_every: int = 10_000,
          critic_factory: Callable[..., Critic] = make_critic) -> RunResult:
    """Train one agent as configured and return its result (not saved).

    ``stop(progress)`` is called after each evaluation; returning True ends the run early
    (status ``stopped``), e.g. once a learning test has seen its threshold. It may also
    log, or inspect the agent and its replay buffer (see :mod:`bcda.diagnostics`).

    With ``checkpoint`` (a file), the run resumes from it if it exists (a checkpoint of
    another config, ``progress`` aside, is refused), saves it every ``checkpoint_every``
    steps (0: never on a schedule), and, once
    :func:`bcda.checkpoint.request_stop` was called, saves it at the end of the current
    step and raises :class:`bcda.checkpoint.CheckpointSaved`. A resumed run equals the
    uninterrupted one; its timing sums the segments, and ``provenance["resumed"]`` lists
    where each resumed segment started (step, commit). The caller deletes the file.

    ``critic_factory`` builds the critic (:func:`bcda.critics.make_critic`'s arguments); a
    probe may give its own (``scripts/split_probe.py``), which the stored runs never do.
    """

    if isinstance(checkpoint_every, bool) or not isinstance(checkpoint_every, int) \
            or checkpoint_every < 0:
        raise ConfigError(f"checkpoint_every: expected an integer >= 0 (steps; 0: only when "
                          f"asked to stop), got {checkpoint_every!r}")
    torch_device(config.device)  # a device that is not here fails before anything starts
    torch.set_num_threads(config.threads)
    allocator = keep_freed_memory()
    seed_everything(config.seed)
    env = make_env(config.env_id)
    evaluator = VectorEval(config.env_id, config.eval_episodes, seed=config.seed + 10_000)
    obs_dim = env.observation_space.shape[0]
    act_dim = env.action_space.shape[0]
    low, high = env.action_space.low, env.action_space.high
    agent = make_agent(config, obs_dim, act_dim, low, high, critic_factory)
    buffer = ReplayBuffer(obs_dim, act_dim, min(config.buffer_size, config.steps), config.seed + 1)
    env.action_space.seed(config.seed)
    obs, _ = env.reset(seed=config.seed)

    result = RunResult(config=config.to_dict(), provenance=provenance())
    timer = PhaseTimer()
    first, before = 1, {"cpu_s": 0.0, "wall_s": 0.0}  # a resumed run: its earlier segments
    if checkpoint is not None and Path(checkpoint).exists():
        state = ckpt.load(Path(checkpoint))
        # a knob added since the checkpoint reads as its old value (config_from_dict), as in
        # a stored result: adding one does not orphan a run in progress
        saved = config_from_dict({**state["config"], "progress": config.progress}).to_dict()
        if saved != result.config or state["code_version"] != CODE_VERSION:
            raise ValueError(f"{checkpoint}: a checkpoint of another config or code version")
        agent, buffer, obs = state["agent"], state["buffer"], state["obs"]
        ckpt.restore_env(env, state["env"])
        for e, s in zip(evaluator.envs, state["eval_envs"]):
            ckpt.restore_env(e, s)
        evaluator.seeds = state["eval_seeds"]
        result.steps, result.returns, result.returns_std = state["curve"]
        timer.seconds.update(state["timer"]["seconds"])
        timer.calls.update(state["timer"]["calls"])
        first, before = state["step"] + 1, state["timing"]
        result.provenance = {**result.provenance, "resumed": state["resumed"] + [
            {"step": state["step"], "git_commit": result.provenance.get("git_commit")}]}
        ckpt.restore_rngs(state["rngs"])

    def save_checkpoint(step: int) -> None:
        ckpt.save(Path(checkpoint), {
            "config": result.config, "code_version": CODE_VERSION, "step": step,
            "agent": agent, "buffer": buffer, "obs": obs, "env": ckpt.env_state(env),
            "eval_envs": [ckpt.env_state(e) for e in evaluator.envs],
            "eval_seeds": evaluator.seeds,
            "curve": (result.steps, result.returns, result.returns_std),
            "timer": {"seconds": dict(timer.seconds), "calls": dict(timer.calls)},
            "timing": {"cpu_s": before["cpu_s"] + time.thread_time() - cpu0,
                       "wall_s": before["wall_s"] + time.perf_counter() - wall0},
            "resumed": result.provenance.get("resumed", []), "rngs": ckpt.rng_states()})

    wall0, cpu0 = time.perf_counter(), time.thread_time()
    calibrated = False
    recal = config.bcn.recalibrate_every if config.critic == "bcn" else 0
    bar = tqdm(total=config.steps, initial=first - 1, disable=not config.progress,
               mininterval=1.0, desc=f"{config.algo}-{config.critic} {config.env_id} s{config.seed}")
    for step in range(first, config.steps + 1):
        with timer("env"):
            if step <= config.learning_starts:
                action = env.action_space.sample()
            else:
                action = agent.act(obs[None], explore=True)[0]
            next_obs, reward, terminated, truncated, _ = env.step(action)
            buffer.add(obs, action, reward, next_obs, terminated)
            obs = env.reset()[0] if terminated or truncated else next_obs
        if step > config.learning_starts and buffer.size >= config.batch_size:
            if not calibrated:  # the critic's input statistics, from the warm-up buffer
                agent.critic.calibrate(*buffer.filled("obs", "act", device=agent.device))
                calibrated = True
            elif recal and step % recal == 0:  # bcn.recalibrate_every: the nodes re-placed
                with timer("recalibrate"):
                    agent.critic.recalibrate(*buffer.subsample(
                        config.bcn.recalibrate_window, "obs", "act", device=agent.device))
            batch = buffer.sample(config.batch_size, agent.device)
            try:
                info = agent.update(batch, step, timer)
            except (RuntimeError, ValueError) as e:
                if not _numerical_failure(agent, batch, e):
                    raise
                info = {"update": math.nan}
            if not all(math.isfinite(v) for v in info.values()):
                result.status, result.diverged_step = "diverged", step
                break
        if step % config.eval_every == 0:
            with timer("eval"):
                if not _finite_params(agent):
                    result.status, result.diverged_step = "diverged", step
                    break
                rets = evaluator(lambda o: agent.act(o, explore=False))
            if not np.isfinite(rets).all():
                result.status, result.diverged_step = "diverged", step
                break
            result.steps.append(step)
            result.returns.append(float(rets.mean()))
            result.returns_std.append(float(rets.std()))
            bar.set_postfix(ret=f"{rets.mean():.1f}", refresh=False)
            if stop is not None and stop(Progress(step, result.returns[-1], agent, buffer)):
                result.status = "stopped"
                break
        if checkpoint is not None and (ckpt.stop_requested() or (
                checkpoint_every and step % checkpoint_every == 0 and step < config.steps)):
            save_checkpoint(step)
            if ckpt.stop_requested():
                bar.close()
                raise ckpt.CheckpointSaved(Path(checkpoint), step)
        if step % 100 == 0:
            bar.update(100)
    bar.close()
    env.close()
    evaluator.close()
    result.timing = {
        "phases": timer.summary(),
        "cpu_s": before["cpu_s"] + time.thread_time() - cpu0,
        "wall_s": before["wall_s"] + time.perf_counter() - wall0,
        "steps_done": step,
        "allocator": allocator,  # utils.keep_freed_memory; absent in runs stored before it
    }
    return result


def train_logged(config_dict: dict[str, Any], write: Callable[[str], Any],
                 checkpoint: Path | None = None, checkpoint_every: int = 10_000):
    """Train one run from its config dict, passing each line of its log to ``write``
    (resuming from ``checkpoint`` if it exists and saving it every ``checkpoint_every``
    steps, see :func:`bcda.train.train`)."""
    resume = " (resuming from its checkpoint)" if checkpoint and checkpoint.exists() else ""
    write(f"start {time.strftime('%Y-%m-%d %H:%M:%S')}{resume} {json.dumps(config_dict)}\n")

    def note(p) -> bool:
        write(f"step {p.step} return {p.mean_return:.3f}\n")
        return False

    result = train(config_from_dict(config_dict), stop=note, checkpoint=checkpoint,
                   checkpoint_every=checkpoint_every)
    write(f"done {result.status} cpu_s {result.timing['cpu_s']:.1f}\n")
    return result
