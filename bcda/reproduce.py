"""Experiments as data: one TOML spec per figure, expanded into runs and executed resumably.

A spec (``bcda/specs/figN.toml``) lists tasks and variants (algorithm, critic, ``set``
overrides); the runner crosses them with seeds. Each run is keyed by a hash of its full
config and :data:`CODE_VERSION`, so two specs that share a run compute it once, and a run
whose file exists is skipped. Each result is one JSON file under ``data/runs/``, written
atomically and carrying a checksum of its content.

Table II compares run times on one CPU model, and a spec's runs may have been stored on
several. ``reproduce --retime`` trains stored runs of other CPUs again on this one, for
their time only: each such result goes to ``data/retimes/NAME@CPU.json``
(:class:`Retime`), and the curves keep using the stored run.
"""

from __future__ import annotations

import csv
import fnmatch
import functools
import glob
import hashlib
import json
import os
import re
import shutil
import signal
import sys
import time
import tomllib
import warnings
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, replace
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Callable, Iterable


from .config import (BCN_ADDED_LATER, Config, ConfigError, config_class, config_from_dict,
                     with_overrides)
from .envs import ABBR, TASKS, check_env
from .train import CODE_VERSION, atomic_write, cpu_name

SPEC_DIR = Path(__file__).parent / "specs"
NON_SEMANTIC = ("progress", "threads")  # config fields that do not enter the run key
# Broad-critic fields that change how the same sums are rounded, not what is computed: like
# ``threads`` they stay out of the run key, so a stored run of either setting stands for
# the run. Each result records the setting it ran with (``SpecResults.runs()["bcn_path"]``).
# The Q-values of ``bcn.fused`` and the reference path differ after one fit by as much as
# those of one thread and two (tests/test_bcn.py).
ROUNDING_ONLY = ("fused",)
# Fields added after results were first written, with the behaviour those results had: at
# that value a field stays out of the key, so adding a knob does not orphan committed runs.
ADDED_LATER = {"precision": "float32", "fused_adam": False, "device": "cpu"}


@dataclass(frozen=True)
class Variant:
    label: str
    algo: str
    critic: str
    set: dict[str, Any]
    tasks: tuple[str, ...] | None = None  # None: every task of the spec


@dataclass(frozen=True)
class Spec:
    """A figure or table: its tasks and variants (seeds and steps come from the protocol)."""

    name: str
    description: str
    tasks: tuple[str, ...]
    variants: tuple[Variant, ...]
    bcn_features: str | None = None
    """The broad-critic construction (``bcn.features``) of every BCN variant; None: today's
    default. A spec stored on the v1 critic names "v1", so its runs keep their keys."""

    def runs(self, steps: int = 100_000, seeds: int = 5,
             overrides: dict[str, Any] | None = None) -> list["Run"]:
        """The spec's runs; ``overrides`` (e.g. for quick checks) apply to every run."""
        out = []
        for task in self.tasks:
            for v in self.variants:
                if v.tasks is not None and task not in v.tasks:
                    continue
                pin = ({"bcn.features": self.bcn_features}
                       if self.bcn_features and v.critic == "bcn" else {})
                for seed in range(seeds):
                    base = config_class(v.algo)(env_id=TASKS.get(task, task), progress=False)
                    cfg = with_overrides(base, {"critic": v.critic, "steps": steps, "seed": seed,
                                                **pin, **(overrides or {}), **v.set})
                    out.append(Run(self.name, v.label, cfg))
        return out


def spec_names() -> list[str]:
    """The paper's specs (one per figure): what ``reproduce`` runs without ``--only``."""
    return sorted(p.stem for p in SPEC_DIR.glob("*.toml"))


def study_names() -> list[str]:
    """Specs of our own studies (``specs/studies/``), run only when named in ``--only``."""
    return sorted(p.stem for p in (SPEC_DIR / "studies").glob("*.toml"))


def load_spec(name: str) -> Spec:
    """The spec of a figure, e.g. ``load_spec("fig6")``."""
    path = SPEC_DIR / f"{name}.toml"
    if not path.exists():
        path = SPEC_DIR / "studies" / f"{name}.toml"
    if not path.exists():
        raise ConfigError(f"spec: unknown name {name!r}; accepted: "
                          f"{', '.join(spec_names() + study_names())}")
    d = tomllib.loads(path.read_text())
    variants = tuple(Variant(v["label"], v["algo"], v["critic"], dict(v.get("set", {})),
                             tuple(v["tasks"]) if "tasks" in v else None)
                     for v in d["variants"])
    return Spec(name, d["description"], tuple(d["tasks"]), variants, d.get("bcn_features"))


def config_key(config: Config) -> str:
    """Hash of everything that determines a run's numbers."""
    d = {k: v for k, v in config.to_dict().items()
         if k not in NON_SEMANTIC and not (k in ADDED_LATER and v == ADDED_LATER[k])}
    if config.critic != "bcn":
        del d["bcn"]  # the broad-critic settings cannot change an MLP run
    else:
        if config.bcn.ensemble == 1:
            del d["bcn"]["ensemble_q"]  # nor can the combination of a single BCN
        for k, old in BCN_ADDED_LATER.items():
            if d["bcn"][k] == old or k in ROUNDING_ONLY:
                del d["bcn"][k]
    d["code_version"] = CODE_VERSION
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Run:
    """One (config, seed) cell of a spec."""

    spec: str
    label: str
    config: Config

    @property
    def key(self) -> str:
        return config_key(self.config)

    @property
    def name(self) -> str:
        c = self.config
        return f"{ABBR.get(c.env_id, c.env_id)}-{c.algo}-{c.critic}-s{c.seed}-{self.key}"

    def path(self, data: Path) -> Path:
        return Path(data) / "runs" / f"{self.name}.json"


RETIMES = "retimes"  # under data/: runs trained again on another CPU model, for their time


def cpu_slug(cpu: str) -> str:
    """A file-name form of a CPU model name, with a hash of the whole name (two names that
    differ only in punctuation stay apart): "Intel(R) Xeon(R) Processor @ 2.00GHz" ->
    "intel-xeon-processor-2.00ghz-" and six hex digits."""
    s = re.sub(r"[^a-z0-9.]+", "-", re.sub(r"\((r|tm)\)", "", cpu.lower())).strip("-")
    return f"{s[:48] or 'cpu'}-{hashlib.sha256(cpu.encode()).hexdigest()[:6]}"


@dataclass(frozen=True)
class Retime(Run):
    """A stored run trained again on the CPU model ``cpu``, for its time only. Its result
    file (``data/retimes/NAME@CPU.json``) is a whole result with the run's key; it is
    trained from the spec's config of today (a broad critic on today's rounding path, see
    :data:`ROUNDING_ONLY`), so its curve may differ from the stored one, which the curves
    keep using (:meth:`bcda.results.SpecResults.retimes`)."""

    cpu: str = ""

    @property
    def name(self) -> str:
        return f"{super().name}@{cpu_slug(self.cpu)}"

    def path(self, data: Path) -> Path:
        return Path(data) / RETIMES / f"{self.name}.json"


# ------------------------------------------------------------------ result files
def checksum(payload: dict[str, Any]) -> str:
    body = {k: v for k, v in payload.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def result_text(result, key: str) -> str:
    """The content of one result file: the run, its key and code version, and a checksum."""
    payload = {"key": key, "code_version": CODE_VERSION, **result.to_json()}
    payload["sha256"] = checksum(payload)
    return json.dumps(payload, separators=(",", ":"), allow_nan=True)


def write_result(path: Path, result, key: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, result_text(result, key))


def train_logged(config_dict: dict[str, Any], write: Callable[[str], Any],
                 checkpoint: Path | None = None, checkpoint_every: int = 10_000):
    """Train one run from its config dict, passing each line of its log to ``write``
    (resuming from ``checkpoint`` if it exists and saving it every ``checkpoint_every``
    steps, see :func:`bcda.train.train`)."""
    from .train import train

    resume = " (resuming from its checkpoint)" if checkpoint and checkpoint.exists() else ""
    write(f"start {time.strftime('%Y-%m-%d %H:%M:%S')}{resume} {json.dumps(config_dict)}\n")

    def note(p) -> bool:
        write(f"step {p.step} return {p.mean_return:.3f}\n")
        return False

    result = train(config_from_dict(config_dict), stop=note, checkpoint=checkpoint,
                   checkpoint_every=checkpoint_every)
    write(f"done {result.status} cpu_s {result.timing['cpu_s']:.1f}\n")
    return result


def checkpoint_path(result_path: Path) -> Path:
    """Where the run of a result file keeps its checkpoint: ``data/checkpoints/NAME.pt``."""
    return result_path.parent.parent / "checkpoints" / f"{result_path.stem}.pt"


def run_one(config_dict: dict[str, Any], path: str, key: str, log: str,
            checkpoint_every: int = 10_000) -> dict[str, Any]:
    """Train one run in a worker process and store it; returns a short summary.

    The run resumes from its checkpoint if there is one, and saves one every
    ``checkpoint_every`` steps (0: never on a schedule). On SIGTERM (the runner stopping)
    it checkpoints at the end of its current step and the worker exits."""
    from . import checkpoint as ckpt

    saved = checkpoint_path(Path(path))
    signal.signal(signal.SIGTERM, ckpt.request_stop)  # an idle worker keeps the default
    try:
        with open(log, "a" if saved.exists() else "w") as f:
            try:
                result = train_logged(config_dict, lambda line: (f.write(line), f.flush()), saved,
                                      checkpoint_every)
            except ckpt.CheckpointSaved as e:
                f.write(f"stopped: checkpoint of step {e.step} saved\n")
                f.flush()
                os._exit(143)  # the worker goes with its run: the runner is stopping
        write_result(Path(path), result, key)
        saved.unlink(missing_ok=True)
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        if ckpt.stop_requested():  # asked to stop after the run's last step: its result is stored
            os._exit(143)
    return {"path": path, "status": result.status, "cpu_s": result.timing["cpu_s"]}


# ------------------------------------------------------------------ planning
# Thread-CPU seconds per environment step, measured here (one thread, batch 256); used
# until data/ holds runs of the same kind.
DEFAULT_STEP_COST = {"ddpg": 0.0085, "td3": 0.0095, "sac": 0.016}
BENCH_STEPS = Path("bench") / "steps_7tasks.csv"  # under data/: python -m bcda bench --steps


# Fields of a broad critic that set its cost per step (its nodes, its fit, its IL); a run's
# ensemble size is rescaled instead (see :func:`step_cost`), lam and the like cost nothing.
COST_SHAPE = ("rule", "features", "feature_nodes", "windows", "action_windows",
              "enhancement_nodes", "fit", "solve_every",
              "precision", "il", "il_step", "il_feature_nodes", "il_enhancement_nodes", "fused")


def _shape(bcn: dict[str, Any], rounding: bool = True) -> tuple:
    """A broad critic's :data:`COST_SHAPE`; ``rounding=False`` leaves out the
    :data:`ROUNDING_ONLY` fields (what is computed, whatever the path)."""
    return tuple(bcn.get(k, BCN_ADDED_LATER.get(k)) for k in COST_SHAPE
                 if rounding or k not in ROUNDING_ONLY)


def _median(xs: list[float]) -> float:
    return sorted(xs)[len(xs) // 2]


def _run_cpu(d: dict[str, Any]) -> str | None:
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


@functools.lru_cache(maxsize=8)
def _cpu_factors(dirs: tuple[tuple[str, int], ...], here: str) -> dict[str, tuple[float, int]]:
    # A config is a run's key with its seed left out (what the run computes: fields added
    # later at their old value and an MLP run's broad-critic settings stay out, as in the
    # run key), plus a broad critic's rounding path, which the key leaves out but the time
    # depends on.
    per: dict[tuple[str, Any], dict[str, list[float]]] = {}  # config -> cpu -> s/step
    for p in (p for d, _ in dirs for p in Path(d).glob("*.json")):
        try:
            d = json.loads(p.read_text())
            config = config_from_dict(d["config"])
            cell = (config_key(replace(config, seed=0)),
                    config.bcn.fused if config.critic == "bcn" else None)
            cost = d["timing"]["cpu_s"] / max(d["timing"]["steps_done"], 1)
            cpu = _run_cpu(d)
        except (OSError, ValueError, KeyError, TypeError):  # ConfigError is a ValueError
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
                  speedup: float = 1.0, cpu: str | None = None) -> list[float]:
    """CPU seconds per step of up to 10 stored runs matching ``pattern`` (and, given
    ``shape``, a broad critic of that ``_shape(..., rounding)``); a broad critic's critic
    phase is rescaled from its stored ensemble size ``k`` to ``K``. Given ``fused`` (the
    path of the run to price), the update phases (critic, actor) of a run stored on the
    other path are divided (priced fused) or multiplied by ``speedup``
    (:func:`fused_speedup`). Runs timed on ``cpu`` (default: this machine's CPU model) are
    preferred: where there are any, runs of other CPUs are left out (a run's CPU time
    depends on the CPU: a BCDA-DDPG run on Reacher took 2.3 times as long on a 2.0 GHz Xeon
    as on an AMD EPYC).
    Where there are none, another CPU's run is converted by that CPU's measured factor
    (:func:`cpu_factors`), if there is one. Among the runs kept, those stored with ``K``
    BCNs per critic are preferred in the same way: a rescaled run underprices an ensemble
    (Fig. 7's ensemble of 5 with dropout was priced at 1.27 CPU h from the rescaled pairs of
    its task and took 1.53-1.66 on the same AMD EPYC).
    """
    costs: list[tuple[float, int]] = []  # (s per step, BCNs per critic) of other CPUs
    here: list[tuple[float, int]] = []  # ... and of `cpu`
    cpu = cpu or cpu_name()
    factors = cpu_factors(data, cpu)
    files = [*(Path(data) / "runs").glob(pattern), *(Path(data) / RETIMES).glob(pattern)]
    for p in sorted(files):  # retimes (NAME@CPU.json) are runs of their CPU too
        try:
            d = json.loads(p.read_text())
            if shape is not None and _shape(d["config"]["bcn"], rounding) != shape:
                continue
            t, steps = d["timing"], max(d["timing"]["steps_done"], 1)
            k = d["config"]["bcn"]["ensemble"] if bcn else 1
            critic = t["phases"]["critic"]["cpu_s"]
            scaled = critic * (K / k - 1)
            if fused is not None and d["config"]["bcn"].get("fused", BCN_ADDED_LATER["fused"]) != fused:
                update = critic * K / k + t["phases"].get("actor", {}).get("cpu_s", 0.0)
                scaled += update * ((1 / speedup if fused else speedup) - 1)
            cost = (t["cpu_s"] + scaled) / steps
            run_cpu = _run_cpu(d)
        except (OSError, ValueError, KeyError):
            continue
        if run_cpu == cpu:
            here.append((cost, k))
        else:
            costs.append((cost * factors.get(run_cpu or "", (1.0, 0))[0], k))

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


def measured_ratio(config: Config, data: Path, cpu: str | None = None) -> float | None:
    """A broad critic's measured cost over its MLP algorithm's, carried over from the other
    tasks where both are stored: per such task, the median BCN run (of this config's
    :data:`COST_SHAPE`, rescaled to its ensemble size) over the median MLP run of the same
    algorithm, times the benchmark's ratio here over its ratio there (:func:`bench_ratio`,
    when it has both tasks); the median over those tasks. ``None`` where no other task has
    both. E.g. BCDA-TD3 on Humanoid is priced from BCDA-TD3/TD3 measured on HalfCheetah
    (2.0), not from the benchmark's DDPG pair (3.0): the benchmark measures DDPG only."""
    task = ABBR.get(config.env_id, config.env_id)
    shape, loose = _shape(asdict(config.bcn)), _shape(asdict(config.bcn), False)
    here = bench_ratio(config, data)
    ratios = []
    for other, env_id in TASKS.items():
        if other == task:
            continue
        pattern = f"{other}-{config.algo}-bcn-*.json"
        bcn = (_stored_costs(pattern, data, config.bcn.ensemble, True, shape, cpu=cpu)
               or _stored_costs(pattern, data, config.bcn.ensemble, True, loose, False,
                                config.bcn.fused, _path_speedup(config, data, other), cpu))
        mlp = _stored_costs(f"{other}-{config.algo}-mlp-*.json", data, 1, False, cpu=cpu)
        if not (bcn and mlp):
            continue
        r = _median(bcn) / _median(mlp)
        there = bench_ratio(replace(config, env_id=env_id), data)
        ratios.append(r * here / there if here and there else r)
    return _median(ratios) if ratios else None


def step_cost(config: Config, data: Path, cpu: str | None = None) -> float:
    """Estimated CPU seconds per step: median of finished runs of this algo/critic/env.

    A broad critic is priced from stored runs of its :data:`COST_SHAPE` (same nodes, fit and
    incremental learning) where there are any, else from those of its shape on the other
    rounding path (their update phases rescaled by the benchmark's fused speed-up,
    :func:`fused_speedup`), else from any broad-critic run of the task
    (e.g. Fig. 8's IL schemes before one of them is stored). Its runs are rescaled to this
    config's ensemble size: the critic phase of a stored run with ``k`` BCNs per critic is
    multiplied by ``K / k`` (the ridge fits; the actor's pass through the BCNs is left as
    stored). With no stored broad-critic run of the
    task, the MLP estimate of the same algorithm and task is multiplied by the BCN/MLP
    ratio measured on other tasks (:func:`measured_ratio`), else by the benchmark's ratio
    for the task (:func:`bench_ratio`). With no stored MLP run of the task,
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
                                  speedup, cpu))
    else:
        costs = _stored_costs(pattern, data, 1, False, cpu=cpu)
    if costs:
        return _median(costs)
    mlp = _stored_costs(f"{stem}-mlp-*.json", data, 1, False, cpu=cpu)
    if mlp:
        base = _median(mlp)
    else:
        mlp_config = with_overrides(config, ["critic=mlp"]) if bcn else config
        base = DEFAULT_STEP_COST[config.algo] * (bench_ratio(mlp_config, data) or 1.0)
    ratio = (measured_ratio(config, data, cpu) or bench_ratio(config, data)) if bcn else None
    return base * ratio if ratio else base


def plan(names: Iterable[str], steps: int, seeds: int, critic: str | None = None,
         overrides: dict[str, Any] | None = None, tasks: list[str] | None = None,
         runs: list[str] | None = None) -> dict[str, list[Run]]:
    """Runs of each spec (optionally only one critic kind, some tasks, or the runs whose name
    matches one of the globs ``runs``, e.g. ``REA-ddpg-bcn-s1-d157*``), in spec order."""
    out = {}
    for name in names:
        out[name] = [r for r in load_spec(name).runs(steps, seeds, overrides)
                     if (critic is None or r.config.critic == critic)
                     and (tasks is None or ABBR.get(r.config.env_id) in tasks)
                     and (runs is None or any(fnmatch.fnmatchcase(r.name, g) for g in runs))]
    for g in runs or []:  # a glob that selects nothing is a typo, not an empty plan
        if not any(fnmatch.fnmatchcase(r.name, g) for rs in out.values() for r in rs):
            raise ConfigError(f"--runs: {g!r} matches no run of {', '.join(names)} (with the "
                              "other filters); run names are listed by --dry-run")
    return out


def _distinct(planned: dict[str, list[Run]]) -> list[Run]:
    """The planned runs, a run that two specs share once (under the first)."""
    seen: dict[str, Run] = {}
    for runs in planned.values():
        for r in runs:
            seen.setdefault(r.key, r)
    return list(seen.values())


def unique_todo(planned: dict[str, list[Run]], data: Path) -> tuple[list[Run], int]:
    """Distinct runs with no result yet, cheapest first; and the number of distinct runs."""
    seen = _distinct(planned)
    todo = [r for r in seen if not r.path(data).exists()]
    todo.sort(key=lambda r: (step_cost(r.config, data) * r.config.steps, r.name))
    return todo, len(seen)


def retime_todo(planned: dict[str, list[Run]], data: Path,
                cpu: str | None = None) -> tuple[list[Retime], int]:
    """The distinct stored runs to time again on ``cpu`` (default: this machine's CPU
    model), cheapest first: those that ended ok (a diverged run's time is not Table II's),
    on another CPU model, and not yet retimed on this one; and the number of distinct
    stored runs planned."""
    cpu = cpu or cpu_name()
    stored = [r for r in _distinct(planned) if r.path(data).exists()]
    todo = []
    for r in stored:
        try:
            d = json.loads(r.path(data).read_text())
        except (OSError, ValueError):
            continue  # a broken file is verify's to report; its time is no use
        t = Retime(r.spec, r.label, r.config, cpu)
        if d.get("status") == "ok" and _run_cpu(d) != cpu and not t.path(data).exists():
            todo.append(t)
    todo.sort(key=lambda r: (step_cost(r.config, data) * r.config.steps, r.name))
    return todo, len(stored)


def reference_cpu(data: Path) -> str | None:
    """The CPU model that timed the most stored runs (ties: the name): a CPU to price for
    that depends on ``data`` only, not on the machine reading it (the book's projection)."""
    counts: dict[str, int] = {}
    for p in (Path(data) / "runs").glob("*.json"):
        try:
            cpu = _run_cpu(json.loads(p.read_text()))
        except (OSError, ValueError):
            continue
        if cpu:
            counts[cpu] = counts.get(cpu, 0) + 1
    return min(counts, key=lambda c: (-counts[c], c)) if counts else None


def protocol_cost(data: Path, steps: int = 100_000, seeds: int = 5,
                  cpu: str | None = None) -> "pd.DataFrame":
    """Every distinct run of the paper's specs, with its CPU seconds: measured (the stored
    result's thread CPU time) or estimated (:func:`step_cost` x steps, priced for ``cpu``,
    default this machine's). Columns: spec (the first that plans it), run, task, algo,
    critic, ensemble, stored, cpu_s."""
    import pandas as pd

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


def check_data_dir(data: Path, need_mb: int = 50) -> None:
    """Fail before any run starts if ``data`` is not writable or nearly full."""
    try:
        (data / "runs").mkdir(parents=True, exist_ok=True)
        (data / "logs").mkdir(parents=True, exist_ok=True)
        probe = data / "runs" / ".write-test"
        probe.write_text("x")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"--data: cannot write to {str(data)!r} ({e.strerror})") from None
    free = shutil.disk_usage(data).free / 2**20
    if free < need_mb:
        raise ConfigError(f"--data: only {free:.0f} MB free on {str(data)!r}; need {need_mb} MB")


def dry_run_retime(planned: dict[str, list[Run]], data: Path) -> str:
    """The plan of ``reproduce --retime``: the stored runs to time again on this CPU."""
    todo, stored = retime_todo(planned, data)
    lines = [f"  [retime] {r.label:<45} {r.name}  "
             f"~{step_cost(r.config, data) * r.config.steps / 3600:.2f} CPU h" for r in todo]
    hours = sum(step_cost(r.config, data) * r.config.steps for r in todo) / 3600
    lines.append(f"to retime on this CPU ({cpu_name()}): {len(todo)} of {stored} stored runs, "
                 f"~{hours:.1f} CPU h")
    return "\n".join(lines)


def dry_run(planned: dict[str, list[Run]], data: Path) -> str:
    lines = []
    for name, runs in planned.items():
        have = sum(r.path(data).exists() for r in runs)
        hours = sum(step_cost(r.config, data) * r.config.steps for r in runs
                    if not r.path(data).exists()) / 3600
        lines.append(f"{name}: {len(runs)} runs, {have} in {data}, "
                     f"~{hours:.1f} CPU h for the rest")
        for r in runs:
            if r.path(data).exists():
                lines.append(f"  [done] {r.label:<45} {r.name}")
            else:  # with its estimated cost, so the plan says how long each missing run takes
                hours = step_cost(r.config, data) * r.config.steps / 3600
                paused = " (checkpointed)" if checkpoint_path(r.path(data)).exists() else ""
                lines.append(f"  [todo] {r.label:<45} {r.name}{paused}  ~{hours:.2f} CPU h")
    todo, total = unique_todo(planned, data)
    hours = sum(step_cost(r.config, data) * r.config.steps for r in todo) / 3600
    lines.append(f"distinct runs: {total}, ~{hours:.1f} CPU h left")
    for cpu, (factor, n) in sorted(cpu_factors(data).items()):
        lines.append(f"priced for this CPU ({cpu_name()}): runs of {cpu} x{factor:.2f} "
                     f"(measured on {n} config{'s' * (n != 1)} both ran)")
    lines.append(f"to run: {len(todo)} of {total}")
    return "\n".join(lines)


# ------------------------------------------------------------------ execution
class Terminated(KeyboardInterrupt):
    """SIGTERM to the runner: stopped like Ctrl-C (workers reaped, finished runs kept)."""


def _on_sigterm(signum, frame) -> None:
    raise Terminated()


DRAIN = signal.SIGUSR1  # "finish the runs in progress, start no more"


def execute(todo: list[Run], data: Path, workers: int, progress: bool = True,
            hours: float | None = None, checkpoint_every: int = 10_000) -> list[dict]:
    """Run ``todo`` on a local process pool; Ctrl-C (or SIGTERM) stops cleanly, keeping
    finished runs; SIGUSR1 drains the sweep: the runs in progress finish, no other starts.

    A run that raises is reported with status ``failed (...)``; the others go on. With
    ``hours``, a run starts only if its estimated CPU time (one thread, so about its wall
    time) ends within ``hours`` of the sweep's start; the others are reported as not started.
    A run saves a checkpoint every ``checkpoint_every`` steps (0: only on SIGTERM).
    """
    from tqdm.auto import tqdm

    done: list[dict] = []
    if not todo:
        return done
    cost = {r.key: step_cost(r.config, data) * r.config.steps for r in todo}
    left = sum(cost.values())
    deadline = None if hours is None else time.monotonic() + hours * 3600
    queue, late = list(todo), []
    _remove_dead_checkpoint_writes(todo, data)
    bar = tqdm(total=len(todo), disable=not progress, desc="runs", unit="run")
    futures: dict[Future, Run] = {}
    sigint = signal.getsignal(signal.SIGINT) or signal.SIG_DFL  # None: set outside Python
    sigterm = signal.signal(signal.SIGTERM, _on_sigterm)
    drained: list[Run] = []

    def drain(signum, frame) -> None:
        nonlocal left
        if queue:  # in progress: started and not done (one may be in its submit still)
            running = len(todo) - len(queue) - len(late) - len(drained) - len(done)
            print(f"\ndraining: {running} runs in progress finish, "
                  f"{len(queue)} will not start", file=sys.stderr, flush=True)
        left -= sum(cost[r.key] for r in queue)
        bar.total -= len(queue)
        bar.refresh()
        drained.extend(queue)
        queue.clear()

    sigdrain = signal.getsignal(DRAIN) or signal.SIG_DFL
    signal.signal(DRAIN, drain)

    def start_next() -> Future | None:
        nonlocal left
        while queue:
            r = queue.pop(0)
            if deadline is not None and time.monotonic() + cost[r.key] > deadline:
                late.append(r)
                left -= cost[r.key]
                bar.total -= 1
                bar.refresh()
                continue
            log = Path(data) / "logs" / f"{r.name}.log"
            # A worker spawned here inherits SIGINT ignored and SIGUSR1 blocked (dispositions
            # and the signal mask survive fork and exec; _init_worker then ignores both), so a
            # Ctrl-C or a drain sent to the whole process group does not kill it while it
            # imports. SIGUSR1 is blocked, not ignored (an ignored signal is discarded), so a
            # drain that arrives meanwhile is handled, not lost. A Ctrl-C then is lost (press
            # it again): handled inside the submit, it could leave a worker the pool misses.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, {DRAIN})
            try:
                fut = pool.submit(run_one, r.config.to_dict(), str(r.path(data)), r.key,
                                  str(log), checkpoint_every)
                futures[fut] = r
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
                signal.signal(signal.SIGINT, sigint)
            return fut
        return None

    try:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                                   initializer=_init_worker)
        pending = {f for f in (start_next() for _ in range(workers)) if f is not None}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                r = futures[fut]
                try:
                    summary = fut.result()
                except Exception as e:  # one broken run (or worker) must not sink the sweep
                    why = (str(e).splitlines() or [""])[0]
                    summary = {"path": str(r.path(data)), "cpu_s": 0.0,
                               "status": f"failed ({type(e).__name__}: {why})"}
                done.append(summary)
                left -= cost[r.key]
                bar.set_postfix_str(f"last {r.name} {summary['status']}, "
                                    f"ETA ~{left / workers / 3600:.1f} h", refresh=False)
                bar.update(1)
                nxt = start_next()
                if nxt is not None:
                    pending.add(nxt)
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut this short
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(DRAIN, signal.SIG_IGN)
        bar.close()
        _stop(pool)
        for r in todo:  # temp files of writes cut short; whole results stay
            pattern = glob.escape(f".{r.path(data).name}.") + "*.tmp"
            for tmp in r.path(data).parent.glob(pattern):
                tmp.unlink(missing_ok=True)
        kept = [r.name for r in todo if r.path(data).exists()]
        paused = [r.name for r in todo
                  if not r.path(data).exists() and checkpoint_path(r.path(data)).exists()]
        print(f"\ninterrupted: {len(kept)} of {len(todo)} runs finished and kept in "
              f"{todo[0].path(data).parent}" + "".join(f"\n  {n}" for n in kept)
              + (f"\n{len(paused)} checkpointed in {Path(data) / 'checkpoints'}, to resume:"
                 + "".join(f"\n  {n}" for n in paused) if paused else "")
              + "\nrerun the same command to continue", file=sys.stderr)
        raise
    finally:
        signal.signal(signal.SIGINT, sigint)
        signal.signal(signal.SIGTERM, sigterm)
        signal.signal(DRAIN, sigdrain)
    bar.close()
    pool.shutdown()
    if drained:
        print(f"not started, drained by SIGUSR1: {len(drained)} runs"
              + "".join(f"\n  {r.name}" for r in drained)
              + "\nrerun the same command to continue", file=sys.stderr)
    if late:
        print(f"not started, estimated to end after --hours {hours:g}: {len(late)} runs, "
              f"~{sum(cost[r.key] for r in late) / 3600:.1f} CPU h"
              + "".join(f"\n  {r.name}  ~{cost[r.key] / 3600:.2f} CPU h" for r in late),
              file=sys.stderr)
    return done


def _remove_dead_checkpoint_writes(todo: list[Run], data: Path) -> None:
    """Temporary checkpoint files of ``todo`` left by a killed writer (its pid, in the name,
    is gone); a live writer's, e.g. another runner's on this data/, are left alone."""
    for r in todo:
        saved = checkpoint_path(r.path(data))
        for tmp in saved.parent.glob(glob.escape(f".{saved.name}.") + "*.tmp"):
            try:
                os.kill(int(tmp.name.rsplit(".", 2)[-2]), 0)
            except ProcessLookupError:
                tmp.unlink(missing_ok=True)
            except (ValueError, PermissionError):
                continue


def _init_worker() -> None:
    import threading

    from tqdm.auto import tqdm

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(DRAIN, signal.SIG_IGN)  # a drain is the runner's business
    # tqdm's default lock is a multiprocessing semaphore; a worker stopped by Ctrl-C could not
    # release it, and the resource tracker would warn about it at exit
    tqdm.set_lock(threading.RLock())


def _stop(pool: ProcessPoolExecutor) -> None:
    """Stop every worker now (SIGTERM: its run checkpoints and it exits; SIGKILL after a
    minute) and reap it."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(60)
        if p.is_alive():
            p.kill()
            p.join()
    pool.shutdown(wait=True, cancel_futures=True)


def reproduce(only: list[str] | None, workers: int, steps: int, seeds: int, data: Path,
              backend: str = "local", dry: bool = False, critic: str | None = None,
              progress: bool = True, overrides: dict[str, Any] | None = None,
              address: str | None = None, tasks: list[str] | None = None,
              runs: list[str] | None = None, hours: float | None = None,
              checkpoint_every: int = 10_000, retime: bool = False) -> int:
    """The runner (``python -m bcda reproduce``): train the planned runs that have no
    result yet, or with ``retime``, time the stored runs of other CPU models again on this
    one (:class:`Retime`)."""
    names = only or spec_names()
    for n in names:
        load_spec(n)  # unknown names fail here, before anything runs
    for t in tasks or []:
        if t not in TASKS:
            raise ConfigError(f"--tasks: unknown task {t!r}; accepted: {', '.join(TASKS)}")
    if hours is not None and not hours > 0:
        raise ConfigError(f"--hours: expected a number of hours > 0, got {hours!r}")
    if hours is not None and backend == "ray":
        raise ConfigError("--hours: only with --backend local (a cluster schedules its own)")
    if isinstance(checkpoint_every, bool) or not isinstance(checkpoint_every, int) \
            or checkpoint_every < 0:
        raise ConfigError(f"--checkpoint-every: expected an integer >= 0, got {checkpoint_every!r}")
    if checkpoint_every != 10_000 and backend == "ray":
        raise ConfigError("--checkpoint-every: only with --backend local (Ray tasks keep no "
                          "checkpoints)")
    if retime and backend == "ray":
        raise ConfigError("--retime: only with --backend local (a cluster's machines are not "
                          "this CPU)")
    planned = plan(names, steps, seeds, critic, overrides, tasks, runs)
    if dry:
        print(dry_run_retime(planned, data) if retime else dry_run(planned, data))
        return 0
    if backend == "ray":
        try:
            from .ray_backend import execute_ray
        except ImportError as e:
            raise ConfigError(f"--backend ray: not available ({e})") from None
    check_data_dir(data)
    for env_id in sorted({r.config.env_id for runs in planned.values() for r in runs}):
        with warnings.catch_warnings():  # e.g. a --set env_id=... typo fails here, once
            warnings.simplefilter("ignore")
            check_env(env_id)
    if retime:
        todo, stored = retime_todo(planned, data)
        print(f"to retime on this CPU ({cpu_name()}): {len(todo)} of {stored} stored runs "
              f"({workers} workers)")
    else:
        todo, total = unique_todo(planned, data)
        print(f"to run: {len(todo)} of {total} ({workers} workers, backend {backend})")
    if backend == "ray":
        results = execute_ray(todo, data, address, progress, workers)
    else:
        results = execute(todo, data, workers, progress, hours, checkpoint_every)
    bad = [r for r in results if r["status"] != "ok"]
    print(f"finished {len(results)} runs; {len(bad)} not ok: "
          + ", ".join(f"{Path(r['path']).name} {r['status']}" for r in bad))
    return 1 if any(r["status"].startswith("failed") for r in results) else 0
