"""Load stored runs into tidy pandas frames and compute the paper's statistics.

Statistics (Section III-B, Tables I-III):

* curves are smoothed by a moving average over 10 evaluations (trailing window, shorter at
  the start), and drawn with a band of half a standard deviation across seeds;
* **max average reward** (Table I): the maximum over evaluations of the seed-mean curve
  (raw evaluations, not smoothed);
* **training time** (Table II): the mean over seeds of a run's thread CPU seconds (wall
  seconds are kept too). Each run records the malloc setting it was timed under
  (``allocator``, :func:`bcda.utils.keep_freed_memory`; "default" for runs stored before
  it): keeping freed memory removes a broad-critic update's page-fault system time
  (``bench --allocator``) and leaves an MLP update about as cheap, so
  :func:`bcda.tables.time_stats` names the settings behind every mean, and the broad
  critic's rounding path (``bcn_path``: "fused" or "reference"), which
  computes the same sums faster (``bench --fused``);
* **reward variance among seeds** (Table III): for each evaluation step in the second half
  of training, the variance (ddof=1) across seeds of the evaluation return; averaged over
  those steps. The paper does not define it; this is our definition.
* 95 % intervals over seeds come from :mod:`bcda.stats` (the paper has none).

Every file is checked (schema, checksum) on load; a broken file raises
:class:`ResultsError` naming it. Runs that diverged stay in the frames with their status.
"""

from __future__ import annotations

import glob
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .config import BCN_ADDED_LATER
from .envs import ABBR
from .runs import RETIMES, Run, archive_names, checksum, load_spec, spec_names
from .train import CODE_VERSION, SCHEMA

DATA = Path(__file__).resolve().parent.parent / "data"
VERSIONED = ("torch", "gymnasium", "mujoco")  # packages whose version may change the numbers


class ResultsError(RuntimeError):
    """Stored results are corrupt, incomplete or mixed; the message names the files."""


def read_run(path: Path) -> dict[str, Any]:
    """One result file, verified."""
    try:
        d = json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise ResultsError(f"{path}: unreadable or truncated result file ({e})") from None
    if not isinstance(d, dict):
        raise ResultsError(f"{path}: not a result file (JSON {type(d).__name__}, not an object)")
    missing = {"key", "sha256", "schema", "config", "steps", "returns", "status"} - set(d)
    if missing:
        raise ResultsError(f"{path}: not a result file (missing {', '.join(sorted(missing))})")
    if d["schema"] != SCHEMA:
        raise ResultsError(f"{path}: schema {d['schema']}, this code reads schema {SCHEMA}")
    if checksum(d) != d["sha256"]:
        raise ResultsError(f"{path}: checksum mismatch (file edited or corrupted)")
    return d


def read_result(path: Path) -> dict[str, Any]:
    """A stored result of either kind: a runner file (``data/runs/*.json``, verified by
    :func:`read_run`) or the ``run.json`` of ``train --out`` (no checksum; a directory
    holding it may be given). The curve's shape and types are checked too."""
    p = Path(path)
    p = p / "run.json" if p.is_dir() else p
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError) as e:
        raise ResultsError(f"{p}: unreadable or truncated result file ({e})") from None
    if isinstance(d, dict) and ("sha256" in d or "key" in d):
        d = read_run(p)
    if not isinstance(d, dict):
        raise ResultsError(f"{p}: not a result file (JSON {type(d).__name__}, not an object)")
    missing = {"schema", "config", "steps", "returns", "returns_std", "status"} - set(d)
    if missing:
        raise ResultsError(f"{p}: not a result file (missing {', '.join(sorted(missing))})")
    if d["schema"] != SCHEMA:
        raise ResultsError(f"{p}: schema {d['schema']}, this code reads schema {SCHEMA}")
    curve = (d["steps"], d["returns"], d["returns_std"])
    number = (int, float)
    if (not all(isinstance(c, list) for c in curve) or len({len(c) for c in curve}) != 1
            or not all(type(s) is int for s in d["steps"])
            or not all(isinstance(x, number) and not isinstance(x, bool)
                       for x in d["returns"] + d["returns_std"])):
        raise ResultsError(f"{p}: malformed curve (steps, returns, returns_std must be "
                           "equally long lists of numbers)")
    if not isinstance(d["config"], dict) or not isinstance(d["status"], str):
        raise ResultsError(f"{p}: malformed config or status")
    return d


def _same(a: float, b: float) -> bool:
    """Bitwise equality of two floats as stored (NaN equals NaN; 0.0 differs from -0.0)."""
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b and math.copysign(1, a) == math.copysign(1, b)


def compare_runs(stored: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """How ``new`` differs from ``stored`` (both as in run.json): the first evaluation whose
    step, return or return std differs, and the status. Empty when bitwise identical."""
    out = []
    a = list(zip(stored["steps"], stored["returns"], stored["returns_std"]))
    b = list(zip(new["steps"], new["returns"], new["returns_std"]))
    for i, (x, y) in enumerate(zip(a, b)):
        if x[0] != y[0] or not (_same(x[1], y[1]) and _same(x[2], y[2])):
            out.append(f"first mismatch at evaluation {i + 1} of {len(a)}: stored step {x[0]} "
                       f"return {x[1]!r} (std {x[2]!r}), new step {y[0]} return {y[1]!r} "
                       f"(std {y[2]!r})")
            break
    else:
        if len(a) != len(b):
            i = min(len(a), len(b))
            extra = (a if len(a) > len(b) else b)[i]
            out.append(f"first mismatch at evaluation {i + 1}: stored has {len(a)} "
                       f"evaluations, new has {len(b)} "
                       f"({'stored' if len(a) > len(b) else 'new'} step {extra[0]} "
                       f"return {extra[1]!r})")
    status = [(r["status"], r.get("diverged_step")) for r in (stored, new)]
    if status[0] != status[1]:
        out.append("status: " + ", ".join(
            f"{who} {s!r}" + (f" at step {at}" if at is not None else "")
            for who, (s, at) in zip(("stored", "new"), status)))
    return out


def provenance_diff(stored: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Provenance fields that differ (code, package versions, machine): likely causes of a
    mismatch. ``git_dirty`` is listed when either side had uncommitted changes."""
    def facts(p: dict[str, Any]) -> dict[str, Any]:
        p = p or {}
        return {"code_version": p.get("code_version"), "git commit": p.get("git_commit"),
                **{v: (p.get("versions") or {}).get(v)
                   for v in ("torch", "numpy", "gymnasium", "mujoco")},
                "python": p.get("python"), "cpu": (p.get("machine") or {}).get("cpu")}

    a, b = facts(stored), facts(new)
    out = [f"{k}: stored {a[k]!r}, now {b[k]!r}" for k in a if a[k] != b[k]]
    dirty = [who for who, p in (("stored", stored), ("now", new)) if (p or {}).get("git_dirty")]
    if dirty:
        out.append(f"uncommitted changes in bcda/ ({' and '.join(dirty)}): the commit "
                   "does not pin the code")
    return out


def first_update(runs: list[Run]) -> int:
    """The step of the runs' first update (the earliest, where their configs differ)."""
    return min(r.config.learning_starts for r in runs)


class SpecResults:
    """The stored runs of one spec: curves, per-run facts and what is missing."""

    def __init__(self, name: str, data: Path = DATA, steps: int = 100_000, seeds: int = 5,
                 tasks: list[str] | None = None, overrides: dict[str, Any] | None = None):
        self.spec = load_spec(name)
        self.data = Path(data)
        expected = [r for r in self.spec.runs(steps, seeds, overrides)
                    if tasks is None or _abbr(r) in tasks or r.config.env_id in tasks]
        self.expected: list[Run] = expected
        self.missing: list[Run] = [r for r in expected if not r.path(self.data).exists()]
        self.raw: dict[str, dict[str, Any]] = {
            r.key: read_run(r.path(self.data)) for r in expected if r.path(self.data).exists()}
        self.retimed: dict[str, list[tuple[Path, dict[str, Any]]]] = {}
        for r in expected:  # trained again on another CPU model (reproduce --retime)
            for p in sorted((self.data / RETIMES).glob(glob.escape(r.name) + "@*.json")):
                self.retimed.setdefault(r.key, []).append((p, read_run(p)))
        self._check_mix()

    def _check_mix(self) -> None:
        """Refuse a file whose key or code version is not its name's, and a spec whose
        files (retimes included: their times are Table II's) ran on mixed versions of
        :data:`VERSIONED` packages."""
        seen: dict[str, tuple[str, str]] = {}
        for r in self.expected:
            files = ([(r.path(self.data), self.raw[r.key])] if r.key in self.raw else []) \
                + self.retimed.get(r.key, [])
            for path, d in files:
                if d["code_version"] != CODE_VERSION or d["key"] != r.key:
                    raise ResultsError(f"{path}: key/code version do not match its name")
                for pkg in VERSIONED:
                    v = d["provenance"]["versions"].get(pkg)
                    if pkg in seen and seen[pkg][0] != v:
                        raise ResultsError(
                            f"{self.spec.name}: mixed {pkg} versions: {seen[pkg][1]} has "
                            f"{seen[pkg][0]}, {path.name} has {v}")
                    seen.setdefault(pkg, (v, path.name))

    @property
    def complete(self) -> bool:
        return not self.missing

    @property
    def learning_starts(self) -> int:
        return first_update(self.expected)

    def require_complete(self) -> None:
        """Raise, listing what is missing, unless every run of the spec is stored."""
        if self.missing:
            names = ", ".join(r.name for r in self.missing[:6])
            more = f" and {len(self.missing) - 6} more" if len(self.missing) > 6 else ""
            raise ResultsError(f"{self.spec.name}: {len(self.missing)} of {len(self.expected)} "
                               f"runs missing in {self.data}: {names}{more}. Run "
                               f"`python -m bcda reproduce --only {self.spec.name}`")

    def runs(self) -> pd.DataFrame:
        """One row per stored run: task, variant, seed, status, timing, final return."""
        return pd.DataFrame([_row(r, self.raw[r.key], r.path(self.data).name, False)
                             for r in self.expected if r.key in self.raw])

    def retimes(self) -> pd.DataFrame:
        """One row per retime (a stored run trained again on another CPU model for its time,
        ``reproduce --retime``), with the columns of :meth:`runs` (``retime`` True),
        ``stored_file`` (the stored run's file, its row in :meth:`runs`) and ``same_curve``:
        whether its evaluation returns equal the stored run's, bit for bit (on another CPU
        the rounding may differ). Only the times count (:func:`timed_runs`); the curves are
        the stored runs'."""
        return pd.DataFrame([
            {**_row(r, d, p.name, True), "stored_file": r.path(self.data).name,
             "same_curve": d["returns"] == (self.raw.get(r.key) or {}).get("returns")}
            for r in self.expected for p, d in self.retimed.get(r.key, [])])

    def curves(self, window: int = 10) -> pd.DataFrame:
        """Tidy curves: task, variant, seed, step, return, smoothed (moving average)."""
        frames = []
        for r in self.expected:
            d = self.raw.get(r.key)
            if d is None:
                continue
            f = pd.DataFrame({"step": d["steps"], "return": d["returns"]})
            f["smoothed"] = moving_average(f["return"].to_numpy(), window)
            f["task"], f["variant"], f["seed"], f["status"] = _abbr(r), r.label, r.config.seed, d["status"]
            frames.append(f)
        cols = ["task", "variant", "seed", "step", "return", "smoothed", "status"]
        return pd.concat(frames, ignore_index=True)[cols] if frames else pd.DataFrame(columns=cols)


ARCHIVE = "_v1"
"""Suffix of a figure's archived spec: its runs on the first broad critic (``fig3_v1``)."""


def construction_curves(spec: str, data: Path = DATA, steps: int = 100_000, seeds: int = 5,
                        window: int = 10) -> pd.DataFrame:
    """:meth:`SpecResults.curves` of ``spec`` and of its archived ``v1`` runs on one frame,
    with a ``critic`` column ("mlp" or the construction, ``bcn.features``) and the spec's
    ``label``. Each broad variant's name adds its construction ("BCDA-DDPG, v1"); the MLP
    runs, the same in both specs, come once. The ablation page's frame: v1 beside the
    fixed critic."""
    frames = []
    for name in (spec, spec + ARCHIVE):
        res = SpecResults(name, data, steps, seeds)
        kind = {r.label: (r.config.bcn.features if r.config.critic == "bcn" else "mlp")
                for r in res.expected}
        c = res.curves(window)
        c["critic"], c["label"] = c["variant"].map(kind), c["variant"]
        if name != spec:
            c = c[c["critic"] != "mlp"]
        bcn = c["critic"] != "mlp"
        c.loc[bcn, "variant"] = c.loc[bcn, "variant"] + ", " + c.loc[bcn, "critic"]
        frames.append(c)
    return pd.concat(frames, ignore_index=True)


def rerun_coverage(specs: list[str], data: Path = DATA, steps: int = 100_000,
                   seeds: int = 5) -> pd.DataFrame:
    """Per spec, and for all of them ("all", each run counted once): the broad-critic runs
    on today's construction stored and expected, and those on ``v1`` archived. A spec's
    count includes runs it shares with another (fig6's 2**-30 arm is fig3's BCDA-DDPG)."""
    rows, now, old = [], {}, {}
    for name in specs:
        counts = {}
        for tag, spec, seen in (("fixed", name, now), ("v1", name + ARCHIVE, old)):
            here = {r.key: r.path(data).exists() for r in load_spec(spec).runs(steps, seeds)
                    if r.config.critic == "bcn"}
            seen.update(here)
            counts[f"{tag} stored"], counts[f"{tag} expected"] = sum(here.values()), len(here)
        rows.append({"spec": name, **counts})
    rows.append({"spec": "all", "fixed stored": sum(now.values()), "fixed expected": len(now),
                 "v1 stored": sum(old.values()), "v1 expected": len(old)})
    return pd.DataFrame(rows).set_index("spec")


def _row(r: Run, d: dict[str, Any], file: str, retime: bool) -> dict[str, Any]:
    t = d["timing"]
    return {
        "task": _abbr(r), "variant": r.label, "seed": r.config.seed,
        "status": d["status"], "diverged_step": d["diverged_step"],
        "cpu_s": t["cpu_s"], "wall_s": t["wall_s"], "steps_done": t["steps_done"],
        "allocator": allocator(d), "bcn_path": bcn_path(d), "cpu": cpu_model(d),
        **{f"{p}_cpu_s": v["cpu_s"] for p, v in t["phases"].items()},
        **{f"{p}_calls": v["calls"] for p, v in t["phases"].items()},
        "final_return": d["returns"][-1] if d["returns"] else np.nan,
        "commit": d["provenance"].get("git_commit"), "file": file, "retime": retime,
    }


def _abbr(r: Run) -> str:

    return ABBR.get(r.config.env_id, r.config.env_id)


# ------------------------------------------------------------------ statistics
def moving_average(x: np.ndarray, window: int = 10) -> np.ndarray:
    """Trailing moving average; the first points average what is there."""
    c = np.cumsum(np.insert(np.asarray(x, dtype=float), 0, 0.0))
    n = np.arange(1, len(x) + 1)
    lo = np.maximum(n - window, 0)
    return (c[n] - c[lo]) / (n - lo)


def seed_matrix(curves: pd.DataFrame, column: str = "return") -> tuple[np.ndarray, np.ndarray]:
    """(steps, array seeds x steps) for one task/variant; runs cut to the shortest curve."""
    wide = curves.pivot_table(index="seed", columns="step", values=column)
    wide = wide.dropna(axis=1)
    return wide.columns.to_numpy(), wide.to_numpy()


def band(curves: pd.DataFrame) -> pd.DataFrame:
    """Seed mean of the smoothed curve with a half-standard-deviation band."""
    steps, m = seed_matrix(curves, "smoothed")
    mean, sd = m.mean(0), m.std(0, ddof=1) if len(m) > 1 else np.zeros(m.shape[1])
    return pd.DataFrame({"step": steps, "mean": mean, "lo": mean - sd / 2, "hi": mean + sd / 2})


def max_average_reward(m: np.ndarray) -> float:
    """Table I: max over evaluations of the seed-mean curve (seeds x steps)."""
    return float(np.max(m.mean(0)))


def peak_step(curves: pd.DataFrame) -> int:
    """The evaluation step of Table I's maximum: where the seed-mean curve of one
    task/variant's runs peaks (at or before ``learning_starts``: the untrained actor's)."""
    steps, m = seed_matrix(curves)
    return int(steps[np.argmax(m.mean(0))])


def untrained_return(curves: pd.DataFrame, learning_starts: int) -> float:
    """The untrained actor's return: the mean of the evaluations at or before the first
    update (``learning_starts``), over the runs in ``curves``; NaN where there are none."""
    early = curves[curves["step"] <= learning_starts]["return"] if len(curves) else curves
    return float(early.mean()) if len(early) else np.nan


def seed_variance(m: np.ndarray) -> float:
    """Table III: mean over the second half of evaluations of the across-seed variance
    (undefined, NaN, for a single seed)."""
    if m.shape[0] < 2:
        return float("nan")
    half = m[:, m.shape[1] // 2:]
    return float(np.mean(np.var(half, axis=0, ddof=1)))


def provenance_table(data: Path = DATA, steps: int = 100_000, seeds: int = 5) -> pd.DataFrame:
    """Per spec, the archived ones (``fig3_v1``, ...) included: runs stored / expected, CPU
    hours, and the commits, versions and machines the stored runs came from (the book's
    provenance page)."""
    rows = []
    for name in spec_names() + archive_names():
        res = SpecResults(name, data, steps, seeds)
        prov = [d["provenance"] for d in res.raw.values()]

        def each(f) -> str:
            return distinct(f(p) for p in prov) or "-"

        rows.append({
            "spec": name, "stored": len(res.raw), "expected": len(res.expected),
            "diverged": sum(d["status"] != "ok" for d in res.raw.values()),
            "CPU h": round(sum(d["timing"]["cpu_s"] for d in res.raw.values()) / 3600, 2),
            "commits": each(lambda p: p["git_commit"][:7] + ("+dirty" if p.get("git_dirty") else "")),
            "code version": each(lambda p: p["code_version"]),
            **{pkg: each(lambda p, k=pkg: p["versions"].get(k)) for pkg in
               ("torch", "numpy", "gymnasium", "mujoco")},
            "machines": each(lambda p: f"{p['machine']['cpu']} x{p['machine']['cores']}"),
            "allocator": distinct(allocator(d) for d in res.raw.values()) or "-",
            "bcn_path": distinct(bcn_path(d) for d in res.raw.values()
                                 if d["config"].get("critic") == "bcn") or "-",
        })
    return pd.DataFrame(rows).set_index("spec")


def distinct(values) -> str:
    """The distinct values, sorted and comma-joined (e.g. the malloc settings of a cell)."""
    return ", ".join(sorted({str(v) for v in values}))


def cpu_model(result: dict[str, Any]) -> str:
    """The CPU a stored run was timed on (``/proc/cpuinfo``'s model name). Run times are
    compared only among runs of one CPU (:func:`timed_runs`)."""
    return (result["provenance"].get("machine") or {}).get("cpu") or "unknown"


def timed_runs(runs: pd.DataFrame, retimes: pd.DataFrame | None = None) -> pd.DataFrame:
    """The ``ok`` runs whose CPU times may be compared: per task, those timed on the task's
    timing CPU, the CPU model that holds the most ok runs of every variant of the task with
    any (the largest smallest count over those variants, then the most runs, then the name).
    ``retimes`` (:meth:`SpecResults.retimes`) add their times on their CPU model: a run
    counts at most once per CPU, as it is retimed only on CPUs other than its own.

    A run's thread CPU time depends on the CPU model (the provenance page compares them).
    Its return does not depend on it in distribution (each seed is a sample
    either way), so every run counts in the curves, and only the timing CPU's in Table II.
    ``runs`` is :meth:`SpecResults.runs` (a frame without a ``cpu`` column is one CPU)."""
    if retimes is not None and len(retimes):
        runs = pd.concat([runs, retimes], ignore_index=True) if len(runs) else retimes
    ok = runs[runs["status"] == "ok"] if len(runs) else runs
    if not len(ok) or "cpu" not in ok:
        return ok
    keep = []
    for task, sub in ok.groupby("task", sort=False):
        counts = sub.groupby(["cpu", "variant"]).size().unstack(fill_value=0)
        best = max(counts.index, key=lambda c: (counts.loc[c].min(), counts.loc[c].sum(), c))
        keep.append(sub[sub["cpu"] == best])
    return pd.concat(keep)


def allocator(result: dict[str, Any]) -> str:
    """The malloc setting a stored run was timed under (:func:`bcda.utils.keep_freed_memory`);
    "default" for runs stored before it was recorded (they ran under glibc's default)."""
    return result["timing"].get("allocator", "default")


def bcn_path(result: dict[str, Any]) -> str:
    """The broad critic's rounding path a stored run took (``bcn.fused``): "fused" or
    "reference" (runs stored before the field, which ran the reference path); "-" for an
    MLP critic. The two compute the same sums in another order (the fused path faster,
    ``bench --fused``): a cell of both is the same experiment, timed on two paths."""
    c = result["config"]
    if c.get("critic") != "bcn":
        return "-"
    return "fused" if c["bcn"].get("fused", BCN_ADDED_LATER["fused"]) else "reference"


def cost_table(data: Path = DATA, steps: int = 100_000, seeds: int = 5) -> pd.DataFrame:
    """Measured cost of the stored protocol runs, the archived ones included, per task and
    variant (the first spec that plans a run names it, a figure's before its archive; a run
    two specs share is counted once): runs, mean thread-CPU
    hours per run, thread-CPU ms per step, and the malloc settings they ran under; one row
    per CPU model the runs were timed on (:func:`cpu_model`). A retime (a stored run trained
    again on another CPU model, ``reproduce --retime``) is a timing of its CPU: ``runs``
    counts the stored runs of a row and ``retimed`` its retimes, and the means take both."""
    seen: dict[str, list[dict[str, Any]]] = {}
    for name in spec_names() + archive_names():
        res = SpecResults(name, data, steps, seeds)
        for r in res.expected:
            d = res.raw.get(r.key)
            if d is None or r.key in seen:
                continue
            timings = [(d, False)] + [(t, True) for _, t in res.retimed.get(r.key, [])]
            seen[r.key] = [{"task": _abbr(r), "variant": f"{name}: {r.label}",
                            "cpu_h": t["timing"]["cpu_s"] / 3600,
                            "ms_step": 1000 * t["timing"]["cpu_s"]
                            / max(t["timing"]["steps_done"], 1),
                            "allocator": allocator(t), "bcn_path": bcn_path(t),
                            "cpu": cpu_model(t), "retime": retime}
                           for t, retime in timings if not retime or t["status"] == "ok"]
    cols = ["task", "variant", "cpu", "runs", "retimed", "cpu_h", "ms_step", "allocator",
            "bcn_path"]
    if not seen:
        return pd.DataFrame(columns=cols)
    f = pd.DataFrame([e for entries in seen.values() for e in entries])
    f["stored"] = ~f["retime"]
    out = f.groupby(["task", "variant", "cpu"], sort=False).agg(
        runs=("stored", "sum"), retimed=("retime", "sum"), cpu_h=("cpu_h", "mean"),
        ms_step=("ms_step", "mean"), allocator=("allocator", distinct),
        bcn_path=("bcn_path", distinct))
    return out.reset_index()[cols]
