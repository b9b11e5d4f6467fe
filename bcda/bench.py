"""Per-update thread CPU cost of every algorithm x critic, interleaved in one process.

The variants take turns update by update, so they share the machine's noise; each phase
(critic, actor, target) is timed with ``time.thread_time`` and summarised by its mean (the
amortised cost, which counts e.g. the periodic solves of ``bcn.solve_every``) and median.
Inputs are synthetic transitions of a task's observation and action sizes: the cost of an
update does not depend on the values.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import time
from typing import Iterable

import numpy as np
import pandas as pd
import torch
from torch.profiler import ProfilerActivity, profile

from .bcn import BroadFeatures, ridge
from .config import CONFIGS, with_overrides
from .critics import MLPCritic
from .envs import make_env
from .paper import PAPER_TABLE2, PAPER_TIME_RATIO
from .train import cpu_name, make_agent
from .utils import PhaseTimer, ReplayBuffer, keep_freed_memory, torch_device

DIMS = {"INP": (4, 1), "HCH": (17, 6), "HUM": (348, 17)}  # (obs, act) of Gymnasium -v5


def _buffer(obs_dim: int, act_dim: int, n: int = 5000, seed: int = 0) -> ReplayBuffer:
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(obs_dim, act_dim, n, seed)
    for _ in range(n):
        buf.add(rng.normal(size=obs_dim), rng.uniform(-1, 1, act_dim), rng.normal(),
                rng.normal(size=obs_dim), False)
    return buf


def _interleaved(agents: dict, buf: ReplayBuffer, batch_size: int, reps: int,
                 warmup: int) -> dict:
    """Update the agents in turn, update by update (so they share the machine's noise);
    per agent, a PhaseTimer summing its ``reps`` timed updates (after ``warmup``)."""
    timers = {k: PhaseTimer() for k in agents}
    for i in range(warmup + reps):
        for k, agent in agents.items():
            # even step: the actor updates too
            agent.update(buf.sample(batch_size), 2 * i + 2, timers[k] if i >= warmup
                         else PhaseTimer())
    return timers


def bench_updates(task: str = "HCH", algos: Iterable[str] = ("ddpg", "td3", "sac"),
                  critics: Iterable[str] = ("mlp", "bcn"), batch_size: int = 256,
                  reps: int = 100, warmup: int = 10, overrides: list[str] | None = None
                  ) -> pd.DataFrame:
    """Thread-CPU milliseconds per update phase; rows: algo, critic, phase, ms (mean),
    median_ms."""
    torch.set_num_threads(1)
    keep_freed_memory()  # as bcda.train: the runs' malloc setting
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
    rows = [{"task": task, "algo": a, "critic": c, "phase": p, "ms": statistics.fmean(v),
             "median_ms": statistics.median(v)} for (a, c, p), v in samples.items()]
    return pd.DataFrame(rows)


def ratios(frame: pd.DataFrame) -> pd.DataFrame:
    """Per algo and phase: MLP ms, BCN ms (means), and BCN / MLP."""
    wide = frame.pivot_table(index=["task", "algo", "phase"], columns="critic", values="ms")
    wide["bcn/mlp"] = wide["bcn"] / wide["mlp"]
    return wide.reset_index()


def _time(f, reps: int) -> float:
    """Median thread-CPU milliseconds of ``f()`` over ``reps`` calls (after one warm-up)."""

    f()
    out = []
    for _ in range(reps):
        t = time.thread_time()
        f()
        out.append(1000 * (time.thread_time() - t))
    return statistics.median(out)


def scaling(task: str = "HCH", nodes: Iterable[int] = (100, 250, 500, 1000, 2000),
            batches: Iterable[int] = (32, 64, 128, 256, 512, 1024), widths: Iterable[int] = (
                64, 128, 256, 512), reps: int = 15) -> pd.DataFrame:
    """How a critic update's cost grows: one ridge fit of a batch-rule BCN against
    the number of enhancement nodes (batch 256) and against the batch size (500 nodes), in
    the primal and the dual form, with the form the BCN would choose marked; and one Adam
    step of an MLP critic against its width (two hidden layers, batch 256).

    Rows: kind ("bcn-nodes", "bcn-batch", "mlp-width"), x, form, auto (the BCN's own
    choice), ms (median thread-CPU milliseconds).
    """

    torch.set_num_threads(1)
    keep_freed_memory()  # as bcda.train: the runs' malloc setting
    obs_dim, act_dim = DIMS[task]
    d = obs_dim + act_dim
    rows: list[dict] = []

    def bcn_fit(n_nodes: int, batch: int, kind: str, x_value: int) -> None:
        cfg = with_overrides(CONFIGS["ddpg"](critic="bcn"), [
            "bcn.rule=paper-literal", f"bcn.enhancement_nodes={n_nodes}"]).bcn
        feats = BroadFeatures(d, cfg, torch.Generator().manual_seed(0))
        x, y = torch.randn(batch, d, dtype=torch.float64), torch.randn(batch, 1)
        feats.calibrate(x)
        L = feats.width
        for form in ("primal", "dual"):
            ms = _time(lambda: ridge(feats(x), y, cfg.lam, form=form), reps)
            rows.append({"kind": kind, "x": x_value, "form": form,
                         "auto": form == ("primal" if L <= batch else "dual"), "ms": ms})

    for n in nodes:
        bcn_fit(n, 256, "bcn-nodes", n)
    for b in batches:
        bcn_fit(500, b, "bcn-batch", b)
    for w in widths:
        critic = MLPCritic(obs_dim, act_dim, 1, (w, w), 3e-4)
        obs, act, tgt = torch.randn(256, obs_dim), torch.randn(256, act_dim), torch.randn(256)
        ms = _time(lambda: critic.fit(obs, act, tgt, 0), reps)
        rows.append({"kind": "mlp-width", "x": w, "form": "adam", "auto": True, "ms": ms})
    return pd.DataFrame(rows)


# ops counted as "network arithmetic" in the headroom estimate: dense products and the
# ridge solve's factorisations (self CPU time under torch.profiler)
_ARITH_OPS = ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm", "aten::addmv",
              "aten::mv", "aten::matmul", "aten::linalg_cholesky_ex", "aten::cholesky_solve",
              "aten::linalg_solve_triangular", "aten::_linalg_svd", "aten::linalg_lstsq",
              "aten::_linalg_solve_ex")

STEP_VARIANTS = {  # name -> overrides of DDPGConfig, for the per-task step benchmark
    "DDPG": ["critic=mlp"],
    "BCDA-DDPG (default)": ["critic=bcn"],
    "BCDA-DDPG (one BCN)": ["critic=bcn", "bcn.ensemble=1"],
    "BCDA-DDPG (paper-literal)": ["critic=bcn", "bcn.rule=paper-literal"],
}


def env_step_ms(task: str, steps: int = 2000, seed: int = 0) -> float:
    """Mean thread-CPU milliseconds of one ``env.step`` (uniform random actions; resets on
    episode end are not counted): MuJoCo's own cost, the floor of a training step."""

    env = make_env(task)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    total = 0.0
    for _ in range(steps):
        a = env.action_space.sample()
        t = time.thread_time()
        _, _, term, trunc, _ = env.step(a)
        total += time.thread_time() - t
        if term or trunc:
            env.reset()
    env.close()
    return 1000 * total / steps


def _arith_fraction(agent, buf: ReplayBuffer, batch_size: int, reps: int) -> float:
    """Share of an update's profiled CPU time spent in :data:`_ARITH_OPS`."""

    timer = PhaseTimer()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for i in range(reps):
            agent.update(buf.sample(batch_size), 2 * i + 2, timer)
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    arith = sum(e.self_cpu_time_total for e in events if e.key in _ARITH_OPS)
    return arith / total if total else float("nan")


def step_costs(tasks: Iterable[str] = ("INP", "DIN", "REA", "PUS", "ANT", "HCH", "HUM"),
               variants: dict[str, list[str]] | None = None, batch_size: int = 256,
               reps: int = 60, warmup: int = 10, env_steps: int = 2000,
               profile_reps: int = 20, overrides: list[str] | None = None) -> pd.DataFrame:
    """Thread-CPU cost of one DDPG training step on each task, per critic variant.

    A training step is one ``env.step`` plus one update (critic, actor and target phases;
    DDPG updates the actor every step). The env cost is measured on the real MuJoCo task,
    the update on synthetic transitions of its sizes, the variants interleaved update by
    update as in :func:`bench_updates`. Evaluation and the loop's own bookkeeping are left
    out (they are the same for every critic). ``overrides`` apply to every variant.

    Rows: task, variant, obs_dim, act_dim, env_ms, critic_ms, actor_ms, target_ms,
    update_ms, step_ms (means), load (1-minute load average at the start), arith_frac (share of the update in dense products and ridge
    factorisations, under torch.profiler), headroom (share of the step outside the env and
    that arithmetic: what faster Python could still remove), mujoco_steps_per_s, allocator
    (:func:`bcda.utils.keep_freed_memory`), critic ("mlp" or the broad critic's
    construction, ``bcn.features``: a step cost is a fact about one construction).
    """

    torch.set_num_threads(1)
    allocator = keep_freed_memory()  # as bcda.train
    variants = variants or STEP_VARIANTS
    load = os.getloadavg()[0]
    rows = []
    for task in tasks:
        env = make_env(task)
        obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
        env.close()
        env_ms = env_step_ms(task, env_steps)
        low, high = -np.ones(act_dim), np.ones(act_dim)
        buf = _buffer(obs_dim, act_dim)
        configs = {name: with_overrides(CONFIGS["ddpg"](batch_size=batch_size),
                                        [*ov, *(overrides or [])])
                   for name, ov in variants.items()}
        agents = {name: make_agent(cfg, obs_dim, act_dim, low, high)
                  for name, cfg in configs.items()}
        sums = _interleaved(agents, buf, batch_size, reps, warmup)
        for name, agent in agents.items():
            ph = {p: 1000 * s / reps for p, s in sums[name].seconds.items()}
            update = sum(ph.values())
            frac = _arith_fraction(agent, buf, batch_size, profile_reps)
            step = env_ms + update
            rows.append({"task": task, "variant": name, "obs_dim": obs_dim, "act_dim": act_dim,
                         "env_ms": env_ms, "critic_ms": ph.get("critic", 0.0),
                         "actor_ms": ph.get("actor", 0.0), "target_ms": ph.get("target", 0.0),
                         "update_ms": update, "step_ms": step, "load": load,
                         "arith_frac": frac,
                         "headroom": (update * (1 - frac)) / step,
                         "mujoco_steps_per_s": 1000 / env_ms, "allocator": allocator,
                         "critic": critic_kind(configs[name])})
    return pd.DataFrame(rows)


def bcn_width(costs: pd.DataFrame, task: str = "HCH") -> int:
    """Nodes L of one default BCN (the columns of A, intercept included): the side of the
    Gram matrix each fit adds to its statistics, at the sizes of ``task`` as measured in a
    :func:`step_costs` frame. It does not depend on the task's sizes."""
    row = costs[costs["task"] == task].iloc[0]
    obs, act = int(row["obs_dim"]), int(row["act_dim"])
    cfg = CONFIGS["ddpg"]().bcn
    return BroadFeatures(obs + act, cfg, torch.Generator().manual_seed(0), act).width


def critic_kind(cfg) -> str:
    """"mlp", or the broad critic's construction (``bcn.features``)."""
    return cfg.bcn.features if cfg.critic == "bcn" else "mlp"


def constructions(costs: pd.DataFrame) -> str:
    """The broad-critic constructions a :func:`step_costs` frame measured, e.g. "v1"."""
    return ", ".join(sorted(set(_kinds(costs)) - {"mlp"}))


def _kinds(costs: pd.DataFrame) -> pd.Series:
    """Each row's critic; a file written before the ``critic`` column holds the first
    construction's costs ("v1")."""
    if "critic" in costs:
        return costs["critic"]
    return pd.Series(np.where(costs["variant"].str.startswith("BCDA"), "v1", "mlp"),
                     index=costs.index)


def of_construction(costs: pd.DataFrame, construction: str) -> pd.DataFrame:
    """The rows of :func:`step_costs` on the MLP and on one broad-critic construction, with
    their ``critic`` (:func:`_kinds`)."""
    kind = _kinds(costs)
    return costs.assign(critic=kind)[kind.isin(["mlp", construction])]


def step_ratios(costs: pd.DataFrame, baseline: str = "DDPG") -> pd.DataFrame:
    """Per task and BCN variant: step ms of the variant and of ``baseline``, their ratio,
    the paper's Table II ratio (BCDA-DDPG / DDPG training time) and whether ours is at or
    below it."""

    paper = PAPER_TABLE2["BCDA-DDPG"] / PAPER_TABLE2["DDPG"]
    base = costs[costs["variant"] == baseline].set_index("task")["step_ms"]
    rows = []
    for _, r in costs[costs["variant"] != baseline].iterrows():
        ratio = r["step_ms"] / base[r["task"]]
        p = float(paper.get(r["task"], np.nan))
        rows.append({"task": r["task"], "variant": r["variant"], "step_ms": r["step_ms"],
                     f"{baseline} step_ms": base[r["task"]], "ratio": ratio,
                     "paper ratio": p, "meets paper": bool(ratio <= p)})
    return pd.DataFrame(rows)


def ratio_ranges(ratios: pd.DataFrame) -> dict[str, tuple[float, float]]:
    """The lowest and highest step ratio over tasks (:func:`step_ratios`) of the literal
    rule, the default pair and one BCN of the default rule, and the paper's ratios."""
    out = {tag: (float(sub["ratio"].min()), float(sub["ratio"].max()))
           for tag, sub in ((tag, ratios[ratios["variant"].str.contains(key)])
                            for tag, key in (("literal", "literal"), ("default", "default"),
                                             ("one", "one BCN")))}
    out["paper"] = (float(ratios["paper ratio"].min()), float(ratios["paper ratio"].max()))
    return out


SPEED_OPTIONS = {  # name -> overrides of an MLP-critic config: the opt-in fast paths
    "float32": [],
    "fused Adam": ["fused_adam=true"],
    "bfloat16": ["precision=bfloat16"],
    "bfloat16 + fused Adam": ["precision=bfloat16", "fused_adam=true"],
}


def speed_options(task: str = "HCH", algos: Iterable[str] = ("ddpg", "td3", "sac"),
                  batch_size: int = 256, reps: int = 200, warmup: int = 20) -> pd.DataFrame:
    """Per-update thread-CPU ms of the MLP-critic algorithms under each of
    :data:`SPEED_OPTIONS`, interleaved update by update. Rows: task, algo, option, ms (mean
    of critic + actor + target), speedup (float32 ms over this option's)."""
    torch.set_num_threads(1)
    keep_freed_memory()  # as bcda.train: the runs' malloc setting
    obs_dim, act_dim = DIMS[task]
    low, high = -np.ones(act_dim), np.ones(act_dim)
    buf = _buffer(obs_dim, act_dim)
    agents = {(a, o): make_agent(with_overrides(CONFIGS[a](critic="mlp", batch_size=batch_size),
                                                ov), obs_dim, act_dim, low, high)
              for a in algos for o, ov in SPEED_OPTIONS.items()}
    sums = _interleaved(agents, buf, batch_size, reps, warmup)
    rows = [{"task": task, "algo": a, "option": o,
             "ms": 1000 * sum(t.seconds.values()) / reps} for (a, o), t in sums.items()]
    frame = pd.DataFrame(rows)
    base = frame[frame["option"] == "float32"].set_index("algo")["ms"]
    frame["speedup"] = [base[a] / ms for a, ms in zip(frame["algo"], frame["ms"])]
    return frame


def fused_options(tasks: Iterable[str] = ("INP", "HCH", "HUM"), batch_size: int = 256,
                  reps: int = 100, warmup: int = 10) -> pd.DataFrame:
    """Per-update thread-CPU ms of BCDA-DDPG (its default pair) on the reference path and on
    the ``bcn.fused`` fast path (the default), interleaved update by update, at each task's sizes. Rows: task,
    option, critic_ms, actor_ms, ms (all phases), speedup (reference ms over this option's)."""
    torch.set_num_threads(1)
    keep_freed_memory()  # as bcda.train: the runs' malloc setting
    rows = []
    for task in tasks:
        obs_dim, act_dim = DIMS[task]
        low, high = -np.ones(act_dim), np.ones(act_dim)
        buf = _buffer(obs_dim, act_dim)
        base_cfg = CONFIGS["ddpg"](critic="bcn", batch_size=batch_size)
        agents = {o: make_agent(with_overrides(base_cfg, {"bcn.fused": o == "fused"}),
                                obs_dim, act_dim, low, high) for o in ("reference", "fused")}
        sums = _interleaved(agents, buf, batch_size, reps, warmup)
        for o, t in sums.items():
            rows.append({"task": task, "option": o,
                         "critic_ms": 1000 * t.seconds["critic"] / reps,
                         "actor_ms": 1000 * t.seconds["actor"] / reps,
                         "ms": 1000 * sum(t.seconds.values()) / reps})
    frame = pd.DataFrame(rows)
    base = frame[frame["option"] == "reference"].set_index("task")["ms"]
    frame["speedup"] = [base[t] / ms for t, ms in zip(frame["task"], frame["ms"])]
    return frame


ALLOCATOR_VARIANTS = {"DDPG": ["critic=mlp"], "BCDA-DDPG (default)": ["critic=bcn"]}


def _allocator_child(task: str, reps: int, warmup: int) -> None:
    """In a fresh process: the allocator in force (``BCDA_KEEP_FREED_MEMORY``), then the
    DDPG updates of each of :data:`ALLOCATOR_VARIANTS` in turn (page faults and system time
    are counted per thread, so the variants cannot share one window): one JSON row per
    variant on stdout."""

    torch.set_num_threads(1)
    allocator = keep_freed_memory()
    obs_dim, act_dim = DIMS[task]
    low, high = -np.ones(act_dim), np.ones(act_dim)
    buf = _buffer(obs_dim, act_dim)
    agents = {name: make_agent(with_overrides(CONFIGS["ddpg"](), ov), obs_dim, act_dim, low, high)
              for name, ov in ALLOCATOR_VARIANTS.items()}
    for name, agent in agents.items():  # warm up, then time each variant in turn
        for i in range(warmup):
            agent.update(buf.sample(256), 2 * i + 2, PhaseTimer())
    for name, agent in agents.items():
        timer = PhaseTimer()
        r0, t0 = resource.getrusage(resource.RUSAGE_THREAD), time.thread_time()
        for i in range(reps):
            agent.update(buf.sample(256), 2 * i + 2, timer)
        r1, t1 = resource.getrusage(resource.RUSAGE_THREAD), time.thread_time()
        print(json.dumps({"task": task, "variant": name, "allocator": allocator,
                          "update_ms": 1000 * (t1 - t0) / reps,
                          "sys_ms": 1000 * (r1.ru_stime - r0.ru_stime) / reps,
                          "faults": (r1.ru_minflt - r0.ru_minflt) / reps}))


def allocator_ab(tasks: Iterable[str] = ("INP", "HCH", "HUM"), rounds: int = 3,
                 reps: int = 100, warmup: int = 10) -> pd.DataFrame:
    """What :func:`bcda.utils.keep_freed_memory` saves: DDPG and BCDA-DDPG updates timed in
    fresh processes with glibc's default malloc and with freed memory kept, alternating
    (the order swapped every round) so both settings share the machine's drift. The
    setting is process-wide and irreversible, so it cannot be interleaved in one process.

    Rows: task, variant, allocator, round, update_ms (thread CPU per update, mean of
    ``reps``), sys_ms (its system part: page faults, mostly), faults (minor page faults per
    update)."""

    rows = []
    for rnd in range(rounds):
        for task in tasks:
            for flag in (("0", "1") if rnd % 2 == 0 else ("1", "0")):
                code = (f"from bcda.bench import _allocator_child; "
                        f"_allocator_child({task!r}, {reps}, {warmup})")
                out = subprocess.run([sys.executable, "-c", code], check=True, text=True,
                                     capture_output=True,
                                     env={**os.environ, "BCDA_KEEP_FREED_MEMORY": flag})
                rows += [{**json.loads(line), "round": rnd} for line in out.stdout.splitlines()
                         if line.startswith("{")]
    return pd.DataFrame(rows)


def allocator_summary(frame: pd.DataFrame) -> pd.DataFrame:
    """Per task and variant: median update ms, system ms and page faults under each
    allocator setting, and the speed-up of keeping freed memory (default ms / kept ms)."""
    med = frame.groupby(["task", "variant", "allocator"], sort=False)[
        ["update_ms", "sys_ms", "faults"]].median().unstack("allocator")
    out = pd.DataFrame({
        "default ms": med[("update_ms", "default")], "kept ms": med[("update_ms", "keep freed")],
        "default sys ms": med[("sys_ms", "default")], "kept sys ms": med[("sys_ms", "keep freed")],
        "default faults": med[("faults", "default")], "kept faults": med[("faults", "keep freed")],
    })
    out["speed-up"] = out["default ms"] / out["kept ms"]
    return out.reset_index()


GPU_VARIANTS = {  # label -> (algorithm, overrides)
    "DDPG": ("ddpg", ["critic=mlp"]),
    "BCDA-DDPG": ("ddpg", ["critic=bcn"]),
    "BCDA-DDPG (paper-literal)": ("ddpg", ["critic=bcn", "bcn.rule=paper-literal"]),
    "TD3": ("td3", ["critic=mlp"]),
    "BCDA-TD3": ("td3", ["critic=bcn"]),
    "SAC": ("sac", ["critic=mlp"]),
    "BCDA-SAC": ("sac", ["critic=bcn"]),
}


def device_name(device: str) -> str:
    """The GPU's name for 'cuda[:N]', the CPU model for 'cpu'."""

    if device.startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(device))
    return cpu_name()


def device_steps(device: str = "cuda", tasks: Iterable[str] = ("INP", "DIN", "REA", "PUS",
                 "ANT", "HCH", "HUM"), batch_size: int = 256, reps: int = 50, warmup: int = 10,
                 variants: dict[str, tuple[str, list[str]]] | None = None) -> pd.DataFrame:
    """Wall milliseconds of one update (critic, actor, target) per algorithm and critic on
    each task's sizes, on ``device``, interleaved update by update after ``warmup``. On a
    GPU each update ends with ``torch.cuda.synchronize()``, so the time is the kernels',
    not their launch. Rows: task, variant, device, device_name, obs_dim, act_dim, update_ms
    (mean), median_ms, ratio (to the variant's MLP algorithm), paper_ratio (Table II, DDPG)."""

    dev = torch_device(device)
    sync = torch.cuda.synchronize if dev.type == "cuda" else (lambda: None)
    torch.set_num_threads(1)
    variants = variants or GPU_VARIANTS
    rows = []
    for task in tasks:
        env = make_env(task)
        obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
        env.close()
        low, high = -np.ones(act_dim), np.ones(act_dim)
        buf = _buffer(obs_dim, act_dim)
        agents = {name: make_agent(with_overrides(CONFIGS[algo](batch_size=batch_size,
                                                                device=device), ov),
                                   obs_dim, act_dim, low, high)
                  for name, (algo, ov) in variants.items()}
        for agent in agents.values():
            agent.critic.calibrate(*buf.filled("obs", "act", device=dev))
        times: dict[str, list[float]] = {k: [] for k in agents}
        for i in range(warmup + reps):
            for name, agent in agents.items():
                batch = buf.sample(batch_size, dev)
                sync()
                t0 = time.perf_counter()
                agent.update(batch, 2 * i + 2, PhaseTimer())
                sync()
                if i >= warmup:
                    times[name].append(1000 * (time.perf_counter() - t0))
        for name, ts in times.items():
            rows.append({"task": task, "variant": name, "device": device,
                         "device_name": device_name(device), "obs_dim": obs_dim,
                         "act_dim": act_dim, "batch_size": batch_size, "reps": reps,
                         "update_ms": float(np.mean(ts)), "median_ms": float(np.median(ts))})
    frame = pd.DataFrame(rows)
    base = {"BCDA-DDPG": "DDPG", "BCDA-DDPG (paper-literal)": "DDPG", "BCDA-TD3": "TD3",
            "BCDA-SAC": "SAC"}
    ms = frame.set_index(["task", "variant"])["update_ms"]
    frame["ratio"] = [r / ms[(t, base[v])] if v in base and (t, base[v]) in ms else np.nan
                      for t, v, r in zip(frame["task"], frame["variant"], frame["update_ms"])]
    frame["paper_ratio"] = [PAPER_TIME_RATIO.get(t, np.nan) if v.startswith("BCDA-DDPG")
                            else np.nan for t, v in zip(frame["task"], frame["variant"])]
    return frame


# ------------------------------------------------------------------ the performance page's tables
def scaling_table(scaling: pd.DataFrame) -> pd.DataFrame:
    """The fit-cost sweep (``bench --scaling``) as (kind, x) x form: milliseconds per fit."""
    return scaling.pivot_table(index=["kind", "x"], columns="form", values="ms").round(3)


def scaling_facts(scaling: pd.DataFrame) -> dict[str, float | int]:
    """What the performance page says of the sweep: in how many of the BCN settings the
    automatic form is the faster one (``agree`` of ``settings``), and at the paper's size
    (500 enhancement nodes) the literal fit's ms (``literal_ms``) against a 256-256 MLP
    critic's Adam step (``mlp_ms``)."""
    bcn = scaling[scaling["kind"] != "mlp-width"]
    best = bcn.loc[bcn.groupby(["kind", "x"])["ms"].idxmin()]
    return {"agree": int(best["auto"].sum()), "settings": len(best),
            "mlp_ms": float(scaling.query("kind == 'mlp-width' and x == 256")["ms"].iloc[0]),
            "literal_ms": float(bcn.query("kind == 'bcn-nodes' and x == 500 and auto")["ms"].iloc[0])}


def headroom_table(steps: pd.DataFrame) -> pd.DataFrame:
    """Per task (in the benchmark's order): MuJoCo's own steps per second and each
    variant's headroom, the share of a training step outside the env and the dense
    arithmetic (``bench --steps``)."""
    order = list(dict.fromkeys(steps["task"]))
    head = steps.pivot_table(index="task", columns="variant", values="headroom").loc[order]
    head.insert(0, "mujoco steps/s", steps.groupby("task")["mujoco_steps_per_s"].first().loc[order])
    return head.round(3)


def options_table(options: pd.DataFrame) -> pd.DataFrame:
    """The opt-in fast paths (``bench --options``) as option x algorithm: the speed-up of
    an update, options in the benchmark's order."""
    return options.pivot_table(index="option", columns="algo", values="speedup").loc[
        list(dict.fromkeys(options["option"]))].round(3)


def fused_table(fused: pd.DataFrame) -> pd.DataFrame:
    """The broad critic's two rounding paths (``bench --fused``) per task: ms per update on
    the reference and the fused path, and the speed-up of the fused one."""
    table = fused.pivot_table(index="task", columns="option", values="ms", sort=False)[
        ["reference", "fused"]]
    table["speed-up"] = table["reference"] / table["fused"]
    return table.round(3)
