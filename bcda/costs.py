"""What runs cost: CPU seconds per step, priced from stored runs and benchmarks.

A planned run is priced from stored runs of the same algorithm, critic, task and broad-
critic shape, timed on this CPU model where there are any, else converted from another
CPU by their measured ratio (:func:`cpu_factors`); with none stored, from related tasks
or the committed benchmarks. The dry run, ``--hours`` and the book's projection use it.
"""

from __future__ import annotations

import csv
import functools
import json
from collections.abc import Iterator
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import pandas as pd

from .config import (BCN_ADDED_LATER, BCNConfig, Config, config_from_dict, cost_fields,
                     rounding_fields, with_overrides)
from .envs import ABBR, TASKS
from .runs import RETIMES, config_key, load_spec, spec_names
from .train import cpu_name

# Thread-CPU seconds per environment step, measured here (one thread, batch 256); used
# until data/ holds runs of the same kind.
DEFAULT_STEP_COST = {"ddpg": 0.0085, "td3": 0.0095, "sac": 0.016}
BENCH_STEPS = Path("bench") / "steps_7tasks.csv"  # under data/: python -m bcda bench --steps


COST_SHAPE = cost_fields(BCNConfig)
"""Fields of a broad critic that set its cost per step (``knob(cost=True)``); a run's
ensemble size is rescaled instead (see :func:`step_cost`), lam and the like cost nothing."""
ROUNDING_ONLY = rounding_fields(BCNConfig)


def _shape(bcn: dict[str, Any], rounding: bool = True) -> tuple:
    """A broad critic's :data:`COST_SHAPE`; ``rounding=False`` leaves out the fields that
    change the rounding only (what is computed, whatever the path)."""
    return tuple(bcn.get(k, BCN_ADDED_LATER.get(k)) for k in COST_SHAPE
                 if rounding or k not in ROUNDING_ONLY)


def _median(xs: list[float]) -> float:
    return sorted(xs)[len(xs) // 2]


def run_cpu(d: dict[str, Any]) -> str | None:
    return ((d.get("provenance") or {}).get("machine") or {}).get("cpu")


def cpu_factors(data: Path, cpu: str | None = None) -> dict[str, tuple[float, int]]:
    """For each other CPU model with stored runs: (the time per step of ``cpu`` (default:
    this machine's) over that CPU's, the number of configs it is measured on). A config is
    a run's full config but its seed; the factor is the median over the configs stored on
    both CPUs of the ratio of their median times per step. Empty where no config is shared.
    Retimed runs (:class:`Retime`) count as runs of their CPU: a retime shares its config,
    seed included, with the stored run (the provenance page lists the factors)."""
    dirs = [d for d in (Path(data) / "runs", Path(data) / RETIMES) if d.is_dir()]
    if not dirs:
        return {}
    return _cpu_factors(tuple((str(d), d.stat().st_mtime_ns) for d in dirs), cpu or cpu_name())


def _stored(paths) -> Iterator[tuple[Path, dict[str, Any]]]:
    """Each readable result file of ``paths`` with its contents, in name order; an
    unreadable or half-written one is skipped (a price, not a verdict, rests on it)."""
    for p in sorted(paths):
        try:
            yield p, json.loads(p.read_text())
        except (OSError, ValueError):
            continue


@functools.lru_cache(maxsize=8)
def _cpu_factors(dirs: tuple[tuple[str, int], ...], here: str) -> dict[str, tuple[float, int]]:
    # A config is a run's key with its seed left out (what the run computes: fields added
    # later at their old value and an MLP run's broad-critic settings stay out, as in the
    # run key), plus a broad critic's rounding path, which the key leaves out but the time
    # depends on.
    per: dict[tuple[str, Any], dict[str, list[float]]] = {}  # config -> cpu -> s/step
    for _, d in _stored(p for d, _ in dirs for p in Path(d).glob("*.json")):
        try:
            config = config_from_dict(d["config"])
            cell = (config_key(replace(config, seed=0)),
                    config.bcn.fused if config.critic == "bcn" else None)
            cost = d["timing"]["cpu_s"] / max(d["timing"]["steps_done"], 1)
            cpu = run_cpu(d)
        except (KeyError, TypeError, ValueError):  # ConfigError is a ValueError
            continue
        if cpu and d.get("status") == "ok":
            per.setdefault(cell, {}).setdefault(cpu, []).append(cost)
    ratios: dict[str, list[float]] = {}
    for by_cpu in per.values():
        if here in by_cpu:
            for cpu, costs in by_cpu.items():
                if cpu != here:
                    ratios.setdefault(cpu, []).append(_median(by_cpu[here]) / _median(costs))
    return {cpu: (_median(r), len(r)) for cpu, r in ratios.items()}


def _stored_costs(pattern: str, data: Path, K: int, bcn: bool, shape: tuple | None = None,
                  rounding: bool = True, fused: bool | None = None,
                  speedup: float = 1.0, cpu: str | None = None,
                  features: str | None = None) -> list[float]:
    """CPU seconds per step of up to 10 stored runs matching ``pattern`` (and, given
    ``shape``, a broad critic of that ``_shape(..., rounding)``; given ``features``, of that
    construction, ``bcn.features``: a v1 run does not price a v2 one); a broad critic's critic
    phase is rescaled from its stored ensemble size ``k`` to ``K``. Given ``fused`` (the
    path of the run to price), the update phases (critic, actor) of a run stored on the
    other path are divided (priced fused) or multiplied by ``speedup``
    (:func:`fused_speedup`). Runs timed on ``cpu`` (default: this machine's CPU model) are
    preferred, as a run's CPU time depends on the CPU model: where there are none, another
    CPU's run is converted by that CPU's measured factor (:func:`cpu_factors`). Among the
    runs kept, those stored with ``K`` BCNs per critic are preferred in the same way: a
    rescaled run underprices an ensemble (the provenance page gives the numbers).
    """
    costs: list[tuple[float, int]] = []  # (s per step, BCNs per critic) of other CPUs
    here: list[tuple[float, int]] = []  # ... and of `cpu`
    cpu = cpu or cpu_name()
    factors = cpu_factors(data, cpu)
    files = [*(Path(data) / "runs").glob(pattern), *(Path(data) / RETIMES).glob(pattern)]
    for _, d in _stored(files):  # retimes (NAME@CPU.json) are runs of their CPU too
        try:
            if shape is not None and _shape(d["config"]["bcn"], rounding) != shape:
                continue
            if features is not None and d["config"]["bcn"].get(
                    "features", BCN_ADDED_LATER["features"]) != features:
                continue
            t, steps = d["timing"], max(d["timing"]["steps_done"], 1)
            k = d["config"]["bcn"]["ensemble"] if bcn else 1
            critic = t["phases"]["critic"]["cpu_s"]
            scaled = critic * (K / k - 1)
            if fused is not None and d["config"]["bcn"].get("fused", BCN_ADDED_LATER["fused"]) != fused:
                update = critic * K / k + t["phases"].get("actor", {}).get("cpu_s", 0.0)
                scaled += update * ((1 / speedup if fused else speedup) - 1)
            cost = (t["cpu_s"] + scaled) / steps
            timed_on = run_cpu(d)
        except (KeyError, TypeError, ValueError):
            continue
        if timed_on == cpu:
            here.append((cost, k))
        else:
            costs.append((cost * factors.get(timed_on or "", (1.0, 0))[0], k))

    def kept(found: list[tuple[float, int]]) -> list[float]:
        same = [c for c, k in found if k == K]
        return (same or [c for c, _ in found])[:10]

    return kept(here) or kept(costs)


BENCH_FUSED = Path("bench") / "bcn_fused.csv"  # under data/: python -m bcda bench --fused


def fused_speedup(data: Path, task: str) -> float:
    """A BCDA-DDPG update's reference-path time over its fused-path time on ``task``, from
    the committed benchmark (``data/bench/bcn_fused.csv``): the task's own row, else the
    smallest measured (a cautious price); 1.0 without the benchmark."""
    path = Path(data) / BENCH_FUSED
    if not path.exists():
        return 1.0
    speedups = _fused_speedups(path, path.stat().st_mtime_ns)
    return speedups.get(task, min(speedups.values(), default=1.0))


@functools.lru_cache(maxsize=8)
def _fused_speedups(path: Path, mtime_ns: int) -> dict[str, float]:
    """Per task, reference ms over fused ms of the fused benchmark; cached per file version
    (a dry run asks once per planned run), as :func:`_bench_rows`."""
    with path.open() as f:
        rows = {(r["task"], r["option"]): float(r["ms"]) for r in csv.DictReader(f)}
    return {t: rows[(t, "reference")] / ms for (t, option), ms in rows.items()
            if option == "fused" and (t, "reference") in rows}


def _path_speedup(config: Config, data: Path, task: str) -> float:
    """:func:`fused_speedup` where the fused path applies to the Gram matrix (fit='accumulate'),
    1.0 otherwise (a batch fit fuses the window products only)."""
    return fused_speedup(data, task) if config.bcn.fit == "accumulate" else 1.0


@functools.lru_cache(maxsize=8)
def _bench_rows(path: Path, mtime_ns: int) -> tuple[tuple[str, str, float], ...]:
    """(task, variant, step_ms) of a benchmark CSV; cached per file version (a dry run asks
    for it once per planned run)."""
    with path.open() as f:
        return tuple((r["task"], r["variant"], float(r["step_ms"])) for r in csv.DictReader(f))


def _bench_ms(data: Path, task: str) -> dict[str, float]:
    """The committed 7-task benchmark's CPU ms per step of each DDPG variant on ``task``."""
    path = Path(data) / BENCH_STEPS
    if not path.exists():
        return {}
    rows = _bench_rows(path, path.stat().st_mtime_ns)
    return {variant: ms for t, variant, ms in rows if t == task}


def bench_ratio(config: Config, data: Path) -> float | None:
    """Per-step CPU of this config over the reference the defaults are priced at, from the
    committed 7-task benchmark (``data/bench/steps_7tasks.csv``); ``None`` without one.

    A broad critic: its variant's row over DDPG's on the same task. The benchmark measures
    DDPG's variants only: a paper-literal BCN is read as its literal row, any other config
    with one BCN in all its critics as its one-BCN row, and one with two or more (the
    default pair, BCDA-TD3's twins) as the default row. An MLP critic: DDPG on the task over
    DDPG on InvertedPendulum (the scale of :data:`DEFAULT_STEP_COST`)."""
    task = ABBR.get(config.env_id, config.env_id)
    rows = _bench_ms(data, task)
    if not rows.get("DDPG"):
        return None
    if config.critic == "mlp":
        ref = _bench_ms(data, "INP").get("DDPG")
        return rows["DDPG"] / ref if ref else None
    total = config.bcn.ensemble * getattr(config, "n_critics", 1)
    label = ("BCDA-DDPG (paper-literal)" if config.bcn.rule == "paper-literal" else
             "BCDA-DDPG (one BCN)" if total == 1 else "BCDA-DDPG (default)")
    return rows[label] / rows["DDPG"] if label in rows else None


def _outside_update(pattern: str, data: Path, cpu: str | None = None) -> float | None:
    """CPU seconds per step outside the critic and actor updates (the env, evaluation, the
    target update, the loop) of the median stored run matching ``pattern``, preferring runs
    timed on ``cpu`` (default: this machine's CPU model)."""
    cpu = cpu or cpu_name()
    here, other = [], []
    for _, d in _stored((Path(data) / "runs").glob(pattern)):
        try:
            t, phases = d["timing"], d["timing"]["phases"]
            update = sum(phases.get(k, {}).get("cpu_s", 0.0) for k in ("critic", "actor"))
            cost = (t["cpu_s"] - update) / max(t["steps_done"], 1)
        except (KeyError, TypeError, ValueError):
            continue
        (here if run_cpu(d) == cpu else other).append(cost)
    found = here or other
    return _median(found) if found else None


def measured_shift(config: Config, data: Path, cpu: str | None = None) -> float | None:
    """A broad critic's CPU seconds per step on a task where none is stored, carried over
    from the other tasks where both critics are: per such task, its median run (of this
    config's :data:`COST_SHAPE`, rescaled to its ensemble size) plus what this task's MLP
    runs spend outside the updates minus what that task's do (:func:`_outside_update`: the
    env and evaluation, which a broad critic does not change, while its update costs about
    the same on every task); the median over those tasks. ``None`` where no other task has
    both, or this task no MLP run."""
    task = ABBR.get(config.env_id, config.env_id)
    here = _outside_update(f"{task}-{config.algo}-mlp-*.json", data, cpu)
    if here is None:
        return None
    shape, loose = _shape(asdict(config.bcn)), _shape(asdict(config.bcn), False)
    prices = []
    for other in TASKS:
        if other == task:
            continue
        pattern = f"{other}-{config.algo}-bcn-*.json"
        bcn = (_stored_costs(pattern, data, config.bcn.ensemble, True, shape, cpu=cpu)
               or _stored_costs(pattern, data, config.bcn.ensemble, True, loose, False,
                                config.bcn.fused, _path_speedup(config, data, other), cpu))
        there = _outside_update(f"{other}-{config.algo}-mlp-*.json", data, cpu)
        if bcn and there is not None:
            prices.append(_median(bcn) + here - there)
    return _median(prices) if prices else None


def step_cost(config: Config, data: Path, cpu: str | None = None) -> float:
    """Estimated CPU seconds per step: median of finished runs of this algo/critic/env.

    A broad critic is priced from stored runs of its :data:`COST_SHAPE` (same nodes, fit and
    incremental learning) where there are any, else from those of its shape on the other
    rounding path (their update phases rescaled by the benchmark's fused speed-up,
    :func:`fused_speedup`), else from any broad-critic run of the task on its construction
    (e.g. Fig. 8's IL schemes before one of them is stored). Its runs are rescaled to this
    config's ensemble size: the critic phase of a stored run with ``k`` BCNs per critic is
    multiplied by ``K / k`` (the ridge fits; the actor's pass through the BCNs is left as
    stored). With no stored broad-critic run of the
    task, it is carried over from the other tasks' (:func:`measured_shift`), else the MLP
    estimate of the same algorithm and task is multiplied by the benchmark's ratio for the
    task (:func:`bench_ratio`). With no stored MLP run of the task,
    the algorithm's default cost (:data:`DEFAULT_STEP_COST`, InvertedPendulum's scale) is
    scaled by the benchmark's task ratio."""
    bcn = config.critic == "bcn"
    task = ABBR.get(config.env_id, config.env_id)
    stem = f"{task}-{config.algo}"
    K = config.bcn.ensemble if bcn else 1
    pattern = f"{stem}-{config.critic}-*.json"
    if bcn:  # its shape on its path, its shape on the other path, any broad critic
        shape, loose = _shape(asdict(config.bcn)), _shape(asdict(config.bcn), False)
        speedup = _path_speedup(config, data, task)
        costs = (_stored_costs(pattern, data, K, True, shape, cpu=cpu)
                 or _stored_costs(pattern, data, K, True, loose, False, config.bcn.fused,
                                  speedup, cpu)
                 or _stored_costs(pattern, data, K, True, None, True, config.bcn.fused,
                                  speedup, cpu, config.bcn.features))
    else:
        costs = _stored_costs(pattern, data, 1, False, cpu=cpu)
    if costs:
        return _median(costs)
    shifted = measured_shift(config, data, cpu) if bcn else None
    if shifted is not None:
        return shifted
    mlp = _stored_costs(f"{stem}-mlp-*.json", data, 1, False, cpu=cpu)
    if mlp:
        base = _median(mlp)
    else:
        mlp_config = with_overrides(config, ["critic=mlp"]) if bcn else config
        base = DEFAULT_STEP_COST[config.algo] * (bench_ratio(mlp_config, data) or 1.0)
    ratio = bench_ratio(config, data) if bcn else None
    return base * ratio if ratio else base



def reference_cpu(data: Path) -> str | None:
    """The CPU model that timed the most stored runs (ties: the name): a CPU to price for
    that depends on ``data`` only, not on the machine reading it (the book's projection)."""
    counts: dict[str, int] = {}
    for _, d in _stored((Path(data) / "runs").glob("*.json")):
        cpu = run_cpu(d)
        if cpu:
            counts[cpu] = counts.get(cpu, 0) + 1
    return min(counts, key=lambda c: (-counts[c], c)) if counts else None


def protocol_cost(data: Path, steps: int = 100_000, seeds: int = 5,
                  cpu: str | None = None) -> pd.DataFrame:
    """Every distinct run of the paper's specs, with its CPU seconds: measured (the stored
    result's thread CPU time) or estimated (:func:`step_cost` x steps, priced for ``cpu``,
    default this machine's). Columns: spec (the first that plans it), run, task, algo,
    critic, ensemble, stored, cpu_s."""
    rows, seen = [], set()
    for name in spec_names():
        for r in load_spec(name).runs(steps, seeds):
            if r.key in seen:
                continue
            seen.add(r.key)
            path = r.path(data)
            cpu = None
            if path.exists():
                try:
                    cpu = json.loads(path.read_text())["timing"]["cpu_s"]
                except (OSError, ValueError, KeyError):
                    cpu = None
            rows.append({"spec": name, "run": r.name, "task": ABBR.get(r.config.env_id),
                         "algo": r.config.algo, "critic": r.config.critic,
                         "ensemble": r.config.bcn.ensemble if r.config.critic == "bcn" else 0,
                         "stored": cpu is not None,
                         "cpu_s": cpu if cpu is not None
                         else step_cost(r.config, data, cpu) * r.config.steps})
    return pd.DataFrame(rows)


def protocol_summary(data: Path) -> tuple[pd.DataFrame, dict[str, float]]:
    """The protocol's projected cost per spec (runs, stored, CPU h, wall h on 2 workers),
    priced for :func:`reference_cpu` so that it depends on ``data`` only; and its totals
    (``cpu_h``, ``wall_h``, ``left_h``, ``stored``, ``runs``, and runs and CPU h of each
    critic: ``bcn_runs``, ``bcn_h``, ``mlp_runs``, ``mlp_h``)."""
    cost = protocol_cost(data, cpu=reference_cpu(data))
    per_spec = cost.groupby("spec").agg(runs=("run", "size"), stored=("stored", "sum"),
                                        cpu_h=("cpu_s", lambda s: s.sum() / 3600))
    per_spec.loc["all"] = [len(cost), int(cost["stored"].sum()), cost["cpu_s"].sum() / 3600]
    per_spec["wall_h (2 workers)"] = per_spec["cpu_h"] / 2
    hours = cost.groupby("critic")["cpu_s"].sum() / 3600
    count = cost["critic"].value_counts()
    per_spec = per_spec.round(2)
    total = per_spec.loc["all"]
    numbers = {"cpu_h": total["cpu_h"], "wall_h": total["wall_h (2 workers)"],
               "left_h": cost.loc[~cost["stored"], "cpu_s"].sum() / 3600,
               "stored": int(cost["stored"].sum()), "runs": len(cost),
               "bcn_runs": int(count.get("bcn", 0)), "bcn_h": float(hours.get("bcn", 0.0)),
               "mlp_runs": int(count.get("mlp", 0)), "mlp_h": float(hours.get("mlp", 0.0))}
    return per_spec, {k: float(v) for k, v in numbers.items()}


def cpu_factor_table(data: Path) -> pd.DataFrame:
    """Each pair of CPU models that ran a config in common: the time per step of one over
    the other's (:func:`cpu_factors`) and the number of configs it is measured on."""
    models = set()
    for _, d in _stored((Path(data) / "runs").glob("*.json")):
        models.add(run_cpu(d) or "unknown")
    rows = [{"CPU model": a, "against": b, "time per step ratio": round(f, 2),
             "configs compared": n}
            for a in sorted(models)
            for b, (f, n) in sorted(cpu_factors(data, a).items()) if a < b]
    return pd.DataFrame(rows, columns=["CPU model", "against", "time per step ratio",
                                       "configs compared"])
