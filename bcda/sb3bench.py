"""Ours against Stable-Baselines3: steps per second and final return.

SB3 is the implementation most users would pick instead, so it is the throughput yardstick.
Both sides get the same task, steps, seed list and hyperparameters (256-256 networks, batch
256, learning rate 3e-4, tau 0.005, gamma 0.99, 5000 random steps, Gaussian exploration
noise 0.1 of the action range for DDPG/TD3, TD3's delay 2 and smoothing 0.2 / 0.5, SAC's
automatic entropy), one torch thread each, one process at a time. Throughput is steps
(env step + update; the 5000 random warm-up steps included on both sides) per second of
thread CPU time, evaluation excluded; the final return is ``eval_episodes`` (5)
deterministic episodes of the same evaluation envs (:class:`bcda.envs.VectorEval`, seeds
``seed + 10000``). SB3 takes one learning rate: ours, actor_lr (= critic_lr, 3e-4).

``stable-baselines3`` is a benchmark-only dependency: nothing else in :mod:`bcda` imports it.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd
import torch

from .config import CONFIGS, Config, ConfigError, with_overrides
from .envs import TASKS, VectorEval, make_env
from .results import SpecResults
from .train import atomic_write, train
from .utils import keep_freed_memory


def _sb3_model(cfg: Config, env):
    from stable_baselines3 import DDPG, SAC, TD3
    from stable_baselines3.common.noise import NormalActionNoise

    n = env.action_space.shape[0]
    kw = dict(learning_rate=cfg.actor_lr, buffer_size=min(cfg.buffer_size, cfg.steps),
              learning_starts=cfg.learning_starts, batch_size=cfg.batch_size, tau=cfg.tau,
              gamma=cfg.gamma, train_freq=1, gradient_steps=1, seed=cfg.seed, device="cpu",
              policy_kwargs=dict(net_arch=list(cfg.hidden)), verbose=0)
    if cfg.algo == "sac":
        return SAC("MlpPolicy", env, ent_coef="auto", **kw)
    # SB3 adds the noise to actions scaled to [-1, 1]: sigma 0.1 there is 0.1 of the half-range
    kw["action_noise"] = NormalActionNoise(np.zeros(n), cfg.exploration_noise * np.ones(n))
    if cfg.algo == "td3":
        return TD3("MlpPolicy", env, policy_delay=cfg.policy_delay,
                   target_policy_noise=cfg.target_policy_noise,
                   target_noise_clip=cfg.target_noise_clip, **kw)
    return DDPG("MlpPolicy", env, **kw)


def run_sb3(cfg: Config) -> dict[str, float]:
    """Train SB3's version of ``cfg`` (an MLP-critic config) and evaluate it once."""
    torch.set_num_threads(1)
    keep_freed_memory()  # as bcda.train does for ours, so both run under the same malloc
    env = make_env(cfg.env_id)
    model = _sb3_model(cfg, env)
    t = time.thread_time()
    model.learn(total_timesteps=cfg.steps)
    cpu = time.thread_time() - t
    evaluator = VectorEval(cfg.env_id, cfg.eval_episodes, seed=cfg.seed + 10_000)
    rets = evaluator(lambda o: model.predict(o, deterministic=True)[0])
    evaluator.close()
    env.close()
    return {"cpu_s": cpu, "final_return": float(rets.mean())}


def run_ours(cfg: Config) -> dict[str, float]:
    """Train ours with one evaluation, at the end; the training CPU time excludes it."""
    r = train(cfg)
    cpu = r.timing["cpu_s"] - r.timing["phases"].get("eval", {}).get("cpu_s", 0.0)
    return {"cpu_s": cpu, "final_return": r.returns[-1] if r.returns else float("nan")}


FAST = ["precision=bfloat16", "fused_adam=true"]
"""Our opt-in fast paths (bench --options), as the ``bcda-fast`` side of :func:`compare`."""


def compare(tasks: Iterable[str] = ("HCH", "INP"), algos: Iterable[str] = ("ddpg", "td3", "sac"),
            seeds: Iterable[int] = (0,), steps: int = 10_000,
            overrides: list[str] | None = None, fast: bool = False) -> pd.DataFrame:
    """One row per (task, algo, seed, impl): cpu_s, steps_per_s, final_return.
    ``overrides`` (``KEY=VALUE``) apply to both sides, e.g. ``learning_starts=1000``.
    ``fast`` adds ours under :data:`FAST` (impl ``bcda-fast``), run in turn with the others."""
    rows = []
    for task in tasks:
        for algo in algos:
            for seed in seeds:
                cfg = with_overrides(CONFIGS[algo](
                    env_id=TASKS.get(task, task), critic="mlp", seed=seed, progress=False),
                    [*(overrides or []), f"steps={steps}", f"eval_every={steps}"])
                sides = [("bcda", run_ours, cfg), ("sb3", run_sb3, cfg)]
                if fast:
                    sides.append(("bcda-fast", run_ours, with_overrides(cfg, FAST)))
                for impl, fn, c in sides:
                    out = fn(c)
                    rows.append({"task": task, "algo": algo, "seed": seed, "impl": impl,
                                 "steps": steps, **out, "steps_per_s": steps / out["cpu_s"]})
    return pd.DataFrame(rows)


def summary(frame: pd.DataFrame) -> pd.DataFrame:
    """Per task and algo: steps/s of each impl (mean over seeds), the speed-up of ours, the
    issue's target (2x for DDPG and TD3, 1.5x for SAC), and the final returns (mean, std)."""
    g = frame.groupby(["task", "algo", "impl"])
    wide = g["steps_per_s"].mean().unstack("impl")
    ret = g["final_return"].agg(["mean", "std"]).unstack("impl")
    out = pd.DataFrame({"bcda steps/s": wide["bcda"], "sb3 steps/s": wide["sb3"]})
    out["speed-up"] = out["bcda steps/s"] / out["sb3 steps/s"]
    out["target"] = [1.5 if a == "sac" else 2.0 for _, a in out.index]
    out["meets target"] = out["speed-up"] >= out["target"]
    for impl in ("bcda", "sb3"):
        out[f"{impl} return"] = ret[("mean", impl)]
        out[f"{impl} return std"] = ret[("std", impl)]
    if "bcda-fast" in wide:  # compare(fast=True): the opt-in fast paths too
        out["fast steps/s"] = wide["bcda-fast"]
        out["fast speed-up"] = out["fast steps/s"] / out["sb3 steps/s"]
        out["fast meets target"] = out["fast speed-up"] >= out["target"]
    return out.reset_index()


# ------------------------------------------------------------------ full-length returns
# Which spec holds our stored protocol runs of each algorithm, and its MLP variant's label.
OURS = {"ddpg": ("fig3", "DDPG"), "td3": ("fig4", "TD3"), "sac": ("fig5", "SAC")}
LATE_FROM = 0.5  # "late return": the mean over common evaluations after this fraction of steps


def run_sb3_curve(cfg: Config) -> pd.DataFrame:
    """SB3's version of ``cfg`` (an MLP-critic config) trained for ``cfg.steps`` steps, its
    deterministic policy evaluated every ``cfg.eval_every`` steps as :func:`bcda.train.train`
    evaluates ours: one :class:`~bcda.envs.VectorEval` of ``cfg.eval_episodes`` envs seeded
    ``seed + 10000``, whose later episodes continue each env's random stream. Rows: step,
    return; ``cpu_s`` is the training's thread CPU time, evaluation excluded."""
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    keep_freed_memory()  # as bcda.train does for ours
    env = make_env(cfg.env_id)
    model = _sb3_model(cfg, env)
    evaluator = VectorEval(cfg.env_id, cfg.eval_episodes, seed=cfg.seed + 10_000)
    rows, eval_cpu = [], [0.0]

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % cfg.eval_every == 0:
                t = time.thread_time()
                rets = evaluator(lambda o: model.predict(o, deterministic=True)[0])
                rows.append({"step": self.num_timesteps, "return": float(rets.mean())})
                eval_cpu[0] += time.thread_time() - t
            return True

    t = time.thread_time()
    model.learn(total_timesteps=cfg.steps, callback=Evaluate())
    cpu = time.thread_time() - t - eval_cpu[0]
    evaluator.close()
    env.close()
    out = pd.DataFrame(rows)
    out["cpu_s"] = cpu
    return out


def full_length(out: Path, tasks: Iterable[str] = ("INP", "HCH"),
                algos: Iterable[str] = ("ddpg",), seeds: Iterable[int] = (0, 1, 2),
                steps: int = 100_000, eval_every: int = 5000,
                overrides: list[str] | None = None) -> pd.DataFrame:
    """SB3's curves at the protocol's length, for comparison with our stored protocol runs
    (:func:`full_length_table`). Resumable: a (task, algo, seed) already in ``out`` is
    skipped, and ``out`` is rewritten atomically after each run, so an interrupted call
    loses at most the run in progress. ``overrides`` (``KEY=VALUE``) as in :func:`compare`;
    they win over ``steps`` and ``eval_every``.
    Returns the whole file's frame."""

    out = Path(out)
    frame = pd.read_csv(out) if out.exists() else pd.DataFrame(
        columns=["task", "algo", "seed", "steps", "step", "return", "cpu_s"])
    done = set(zip(frame["task"], frame["algo"], frame["seed"]))
    for task in tasks:
        for algo in algos:
            for seed in seeds:
                if (task, algo, seed) in done:
                    continue
                cfg = with_overrides(CONFIGS[algo](
                    env_id=TASKS.get(task, task), critic="mlp", seed=seed, progress=False),
                    [f"steps={steps}", f"eval_every={eval_every}", *(overrides or [])])
                if cfg.steps % cfg.eval_every:
                    raise ConfigError(f"eval_every={cfg.eval_every} does not divide "
                                      f"steps={cfg.steps}: the last step would go unevaluated")
                curve = run_sb3_curve(cfg)
                curve.insert(0, "steps", cfg.steps)
                for col, value in (("seed", seed), ("algo", algo), ("task", task)):
                    curve.insert(0, col, value)
                frame = pd.concat([frame, curve], ignore_index=True)
                atomic_write(out, frame.to_csv(index=False))
                print(f"SB3 {algo} {task} seed {seed}: final return {curve['return'].iloc[-1]:.1f}, "
                      f"{curve['cpu_s'].iloc[0]:.0f} s CPU -> {out}", flush=True)
    return frame


def _late(curves: pd.DataFrame, steps: int, every: int) -> pd.Series:
    """Per seed: the mean return over evaluations at multiples of ``every`` after
    ``LATE_FROM * steps`` (the steps both sides evaluate at)."""
    late = curves[(curves["step"] > LATE_FROM * steps) & (curves["step"] % every == 0)]
    return late.groupby("seed")["return"].mean()


def stored_curves(data: Path, tasks: Iterable[str], algos: Iterable[str],
                  steps: int = 100_000) -> pd.DataFrame:
    """Our stored protocol runs with an MLP critic (the specs of :data:`OURS`), ok runs only:
    task, algo, seed, step, return."""

    frames = []
    for algo in algos:
        spec, label = OURS[algo]
        c = SpecResults(spec, data, steps=steps, tasks=list(tasks)).curves()
        c = c[(c["variant"] == label) & (c["status"] == "ok")]
        frames.append(c.assign(algo=algo)[["task", "algo", "seed", "step", "return"]])
    return pd.concat(frames, ignore_index=True)


def full_length_table(sb3: pd.DataFrame, ours: pd.DataFrame) -> pd.DataFrame:
    """Per task and algo: our runs (:func:`stored_curves`) against SB3's at the same length.
    ``final``: the last evaluation (5 episodes) at the last step; ``late``: the mean over the
    evaluations both sides make in the second half (:data:`LATE_FROM`). Each as mean and
    standard deviation over seeds; ``late diff / sd`` is the difference of the means over the
    root-mean-square of the two seed standard deviations: within the seed spread when its
    magnitude is at most 1."""
    rows = []
    for (task, algo), s in sb3.groupby(["task", "algo"], sort=False):
        steps = int(s["steps"].iloc[0])
        every = int(np.diff(np.unique(s["step"])).min())
        o = ours[(ours["task"] == task) & (ours["algo"] == algo)]
        row = {"task": task, "algo": algo, "steps": steps}
        for impl, c in (("ours", o), ("sb3", s)):
            final = c[c["step"] == steps].groupby("seed")["return"].mean()
            late = _late(c, steps, every)
            row.update({f"{impl} seeds": len(final), f"{impl} final": final.mean(),
                        f"{impl} final sd": final.std(), f"{impl} late": late.mean(),
                        f"{impl} late sd": late.std()})
        spread = np.sqrt((row["ours late sd"] ** 2 + row["sb3 late sd"] ** 2) / 2)
        row["late diff / sd"] = (row["ours late"] - row["sb3 late"]) / spread
        row["within seed spread"] = bool(abs(row["late diff / sd"]) <= 1)
        rows.append(row)
    return pd.DataFrame(rows)
