"""Ours against Stable-Baselines3 (issue 6): steps per second and final return.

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
from typing import Iterable

import numpy as np
import pandas as pd
import torch

from .config import CONFIGS, Config, with_overrides
from .envs import TASKS, VectorEval, make_env
from .train import train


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


def compare(tasks: Iterable[str] = ("HCH", "INP"), algos: Iterable[str] = ("ddpg", "td3", "sac"),
            seeds: Iterable[int] = (0,), steps: int = 10_000,
            overrides: list[str] | None = None) -> pd.DataFrame:
    """One row per (task, algo, seed, impl): cpu_s, steps_per_s, final_return.
    ``overrides`` (``KEY=VALUE``) apply to both sides, e.g. ``learning_starts=1000``."""
    rows = []
    for task in tasks:
        for algo in algos:
            for seed in seeds:
                cfg = with_overrides(CONFIGS[algo](
                    env_id=TASKS.get(task, task), critic="mlp", seed=seed, progress=False),
                    [*(overrides or []), f"steps={steps}", f"eval_every={steps}"])
                for impl, fn in (("bcda", run_ours), ("sb3", run_sb3)):
                    out = fn(cfg)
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
    return out.reset_index()
