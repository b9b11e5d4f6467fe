"""Notebook parameters, validated, and the stored runs they select.

papermill injects a command-line parameter as a string unless it reads as a bool, None,
int or float: ``-p lam 2**-20`` arrives as ``"2**-20"`` (``REFERENCE.md`` §8). Every
validator here accepts such strings and parses them with regular expressions and
:func:`bcda.config.parse_lam`, never with ``eval``. A bad value raises
:class:`~bcda.config.ConfigError` whose message starts with the parameter's name.

:func:`params` validates the parameters every notebook shares; :func:`load` reads the
runs they select (with ``run_missing``, after the runner has trained the missing ones:
:func:`bcda.runner.train_missing`) and either lists what is missing or raises.
"""

from __future__ import annotations

import json
import math
import re
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from .config import BCNConfig, ConfigError, parse_bool, parse_lam
from .envs import ABBR
from .costs import step_cost
from .results import DATA, ResultsError, SpecResults, first_update
from .runner import train_missing
from .runs import Run, Spec, load_spec
from .show import REPO, shown

ARTEFACTS = REPO / "_build" / "artefacts"
SCHEMES = (1, 2, 3, 4)  # Fig. 8's incremental-learning schemes
_INT = re.compile(r"^\s*[+]?\d[\d_]*\s*$")


# ------------------------------------------------------------------ scalar validators
def _items(name: str, value: Any) -> list[Any]:
    """A list from a list/tuple, a scalar, or a string such as ``"[a, b]"`` or ``"a,b"``."""
    if isinstance(value, (list, tuple)):
        items = list(value)
    elif isinstance(value, str):
        s = value.strip()
        if s[:1] + s[-1:] in ("[]", "()"):
            s = s[1:-1]
        items = [p.strip().strip("'\"").strip() for p in s.split(",")]
        items = [p for p in items if p]
    else:
        items = [value]
    if not items:
        raise ConfigError(f"{name}: expected at least one value, got {value!r}")
    if any(isinstance(v, (list, tuple, dict, set)) for v in items):
        raise ConfigError(f"{name}: expected a flat list, got {value!r}")
    return items


def _unique(xs: list[Any]) -> list[Any]:
    out: list[Any] = []
    for x in xs:
        if x not in out:
            out.append(x)
    return out


def lam_list(value: Any, name: str = "lam") -> list[float]:
    """Ridge lambdas: a number, ``"2**-N"``, a decimal string, or a list of these.

    A string list such as ``"[2**-20, 2**-30]"`` is split on commas, not evaluated.
    """
    try:
        return _unique([parse_lam(v) for v in _items(name, value)])
    except ConfigError as e:
        msg = str(e)
        raise ConfigError(msg if msg.startswith(f"{name}:") else f"{name}: {msg}") from None


def integer(name: str, value: Any, minimum: int = 1) -> int:
    """An integer >= ``minimum``, from an int or a digit string (``"100_000"`` too)."""
    if isinstance(value, bool):
        raise ConfigError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, str) and _INT.match(value):
        value = int(value.strip().replace("_", ""))
    if not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return value


def seeds_count(value: Any) -> int:
    """Seeds per cell: an integer >= 1 (paper: 5)."""
    return integer("seeds", value, 1)


def steps_count(value: Any) -> int:
    """Environment steps per run: an integer > 0 (paper: 100,000)."""
    return integer("steps", value, 1)


def boolean(name: str, value: Any) -> bool:
    """A bool, or one of the strings true/false, yes/no, on/off, 1/0."""
    return parse_bool(name, value)


def choice(name: str, value: Any, accepted: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value.strip() not in accepted:
        raise ConfigError(f"{name}: expected one of {', '.join(accepted)}, got {value!r}")
    return value.strip()


def scheme_list(value: Any) -> list[int]:
    """Fig. 8's IL schemes: an integer 1-4, or a list of them (``"[1, 3]"`` too)."""
    out = []
    for v in _items("scheme", value):
        try:
            n = integer("scheme", v, 1)
        except ConfigError:
            n = 0
        if n not in SCHEMES:
            raise ConfigError(f"scheme: expected an IL scheme 1-4 (or a list of them), got {value!r}")
        out.append(n)
    return _unique(out)


def task_list(value: Any, spec: Spec) -> list[str]:
    """A subset of the spec's tasks, as paper abbreviations in the spec's order.

    ``None`` selects all of them; Gymnasium ids (``"Reacher-v5"``) are accepted too.
    """
    if value is None:
        return list(spec.tasks)
    wanted = []
    for v in _items("tasks", value):
        t = ABBR.get(v, v.upper() if isinstance(v, str) else v)
        if t not in spec.tasks:
            raise ConfigError(f"tasks: {v!r} is not a task of {spec.name}; accepted: "
                              f"{', '.join(spec.tasks)} (or their Gymnasium ids)")
        wanted.append(t)
    return [t for t in spec.tasks if t in wanted]


def overrides_dict(value: Any) -> dict[str, Any]:
    """Config overrides for every run, ``{"hidden": "32,32", ...}``; a JSON string works too.

    The values are checked when the runs are built (``bcda.config.with_overrides``).
    """
    if value is None:
        return {}
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except ValueError:
            raise ConfigError(f"overrides: expected a dict or a JSON object, got {value!r}") from None
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise ConfigError(f"overrides: expected a dict of config field -> value, got {value!r}")
    for k, v in value.items():
        if not isinstance(v, (str, int, float, bool, list, tuple)):
            raise ConfigError(f"overrides: {k!r} has an unsupported value {v!r}")
    return dict(value)


def data_path(value: Any) -> Path:
    """The results directory; ``None`` is the package default :data:`bcda.results.DATA`."""
    if value is None:
        return DATA
    if not isinstance(value, (str, Path)) or not str(value).strip():
        raise ConfigError(f"data_dir: expected a directory path or None, got {value!r}")
    return Path(value).expanduser().resolve()


def read_bench(data_dir: Any, name: str, flag: str) -> tuple[Path, pd.DataFrame]:
    """A benchmark CSV of ``<data_dir>/bench/`` and its path, or an error naming the command
    that writes it (``python -m bcda bench --<flag> <path>``)."""
    path = data_path(data_dir) / "bench" / name
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist: `python -m bcda bench --{flag} {path}` "
                                "writes it")
    return path, pd.read_csv(path)


def out_path(value: Any, notebook: str) -> Path:
    """Where figures and tables go; ``None`` is ``<repo>/_build/artefacts/<notebook>``."""
    if value is None:
        return ARTEFACTS / notebook
    if not isinstance(value, (str, Path)) or not str(value).strip():
        raise ConfigError(f"out_dir: expected a directory path or None, got {value!r}")
    return Path(value).expanduser().resolve()


# ------------------------------------------------------------------ variant selection
def lam_variants(spec: Spec, value: Any) -> list[str]:
    """Labels of the spec's variants whose ridge lambda is one of ``lam_list(value)``."""
    lams = lam_list(value)
    have = {v.label: parse_lam(v.set.get("bcn.lam", BCNConfig.lam)) for v in spec.variants}
    out = []
    for lam in lams:
        hit = [lab for lab, x in have.items() if math.isclose(x, lam, rel_tol=1e-9)]
        if not hit:
            known = ", ".join(sorted({lam_text(x) for x in have.values()}, reverse=True))
            raise ConfigError(f"lam: {lam_text(lam)} is not in spec {spec.name} (it has {known}); "
                              f"add a variant to bcda/specs/{spec.name}.toml to run it")
        out += [h for h in hit if h not in out]
    return [v.label for v in spec.variants if v.label in out]


def scheme_variants(spec: Spec, value: Any) -> list[str]:
    """Labels of Fig. 8's variants for the schemes in ``scheme_list(value)``."""
    schemes = scheme_list(value)
    return [v.label for v in spec.variants
            if any(v.label.startswith(f"Scheme-{n} ") for n in schemes)]


def lam_text(x: float) -> str:
    """``2**-20`` for a power of two, else ``%g``."""
    m, e = math.frexp(x)
    return f"2**{e - 1}" if m == 0.5 else f"{x:g}"


# ------------------------------------------------------------------ shared parameters
@dataclass(frozen=True)
class Params:
    """The validated parameters every notebook shares."""

    spec: Spec
    notebook: str
    tasks: tuple[str, ...]
    seeds: int
    steps: int
    data: Path
    out: Path
    run_missing: bool
    allow_partial: bool
    overrides: dict[str, Any]
    workers: int


def params(spec: str, notebook: str, *, tasks: Any = None, seeds: Any = 5, steps: Any = 100_000,
           data_dir: Any = None, out_dir: Any = None, run_missing: Any = False,
           allow_partial: Any = True, overrides: Any = None, workers: Any = 2) -> Params:
    """Validate a notebook's shared parameters; the first bad one raises ConfigError."""
    s = load_spec(spec)
    return Params(
        spec=s, notebook=notebook, tasks=tuple(task_list(tasks, s)), seeds=seeds_count(seeds),
        steps=steps_count(steps), data=data_path(data_dir), out=out_path(out_dir, notebook),
        run_missing=boolean("run_missing", run_missing),
        allow_partial=boolean("allow_partial", allow_partial),
        overrides=overrides_dict(overrides), workers=integer("workers", workers, 1))


# ------------------------------------------------------------------ loading
@dataclass
class Selection:
    """The runs a notebook shows: expected, stored (curves, per-run facts) and missing."""

    params: Params
    variants: tuple[str, ...]
    results: SpecResults
    expected: list[Run]
    missing: list[Run]
    curves: pd.DataFrame
    runs: pd.DataFrame
    retimes: pd.DataFrame
    """Stored runs trained again on another CPU model, for their times (``--retime``)."""

    @property
    def complete(self) -> bool:
        return not self.missing

    @property
    def learning_starts(self) -> int:
        """The step of the selected runs' first update (the earliest, where they differ)."""
        return first_update(self.expected)


def _select(p: Params, variants: tuple[str, ...], window: int) -> Selection:
    res = SpecResults(p.spec.name, p.data, p.steps, p.seeds, list(p.tasks), p.overrides)
    keep = set(variants)
    curves, runs, retimes = res.curves(window), res.runs(), res.retimes()
    curves, runs, retimes = (f[f["variant"].isin(keep)].reset_index(drop=True) if len(f) else f
                             for f in (curves, runs, retimes))
    return Selection(p, variants, res, [r for r in res.expected if r.label in keep],
                     [r for r in res.missing if r.label in keep], curves, runs, retimes)


def reproduce_command(p: Params) -> str:
    """The runner command that computes this notebook's spec with its parameters."""
    args = ["python", "-m", "bcda", "reproduce", "--only", p.spec.name]
    if p.steps != 100_000:
        args += ["--steps", str(p.steps)]
    if p.seeds != 5:
        args += ["--seeds", str(p.seeds)]
    if p.data != DATA:
        args += ["--data", str(p.data)]
    for k, v in p.overrides.items():
        v = ",".join(map(str, v)) if isinstance(v, (list, tuple)) else v
        args += ["--set", f"{k}={v}"]
    return " ".join(shlex.quote(a) for a in args)


SHOW_FILES = 10
"""Missing run files a notebook names one by one; beyond that it points to the dry run."""


def missing_hours(sel: Selection) -> float:
    """The CPU hours the runner's cost model gives the selection's missing runs."""
    return sum(step_cost(r.config, sel.params.data) * r.config.steps for r in sel.missing) / 3600


def missing_report(sel: Selection) -> str:
    """A human-readable list of the selection's missing runs, for the end of a page: per
    cell, the seeds; the files themselves while there are few; one line when none is."""
    p, miss = sel.params, sel.missing
    if not miss:
        return f"Every one of the {len(sel.expected)} selected runs of {p.spec.name} is stored."
    cells: dict[tuple[str, str], list[int]] = {}
    for r in miss:
        cells.setdefault((ABBR.get(r.config.env_id, r.config.env_id), r.label), []).append(
            r.config.seed)
    hours, wide = missing_hours(sel), max(len(v) for _, v in cells)
    bar = "=" * 72
    lines = [bar, f"MISSING: {len(miss)} of {len(sel.expected)} selected runs of {p.spec.name} "
                  f"are not in {shown(p.data)}",
             f"  {'task':<5} {'variant':<{wide}} missing seeds"]
    lines += [f"  {t:<5} {v:<{wide}} {', '.join(map(str, s))}" for (t, v), s in cells.items()]
    lines += [f"Computing them costs about {hours:.1f} CPU h (one thread per run):",
              f"  {reproduce_command(p)}",
              "or rerun this notebook with run_missing=True."]
    if len(miss) <= SHOW_FILES:
        lines += ["Missing run files:"] + [f"  {r.name}.json  [{r.label}]" for r in miss]
    else:  # a rerun under way: the cells above say what is missing, the dry run names files
        lines += [f"The dry run names the {len(miss)} missing files:",
                  f"  {reproduce_command(p)} --dry-run"]
    lines.append(bar)
    return "\n".join(lines)


def load(p: Params, variants: list[str] | None = None, window: int = 10) -> Selection:
    """The selected runs; with ``p.run_missing``, the runner trains the missing ones first.

    With ``p.allow_partial`` the notebook goes on with what is stored, counting the missing
    runs here and listing them where it prints :func:`missing_report`; otherwise :class:`~bcda.results.ResultsError` names every one.
    """
    window = integer("window", window, 1)
    chosen = tuple(variants) if variants is not None else tuple(v.label for v in p.spec.variants)
    sel = _select(p, chosen, window)
    if p.run_missing and sel.missing:
        train_missing(sel.missing, p.data, p.workers)
        sel = _select(p, chosen, window)
    if not p.data.is_dir():
        print(f"note: the data directory {shown(p.data)} does not exist")
    stored = len(sel.expected) - len(sel.missing)
    bad = sel.runs[sel.runs["status"] != "ok"] if len(sel.runs) else sel.runs
    print(f"{p.spec.name}: {stored} of {len(sel.expected)} selected runs stored in "
          f"{shown(p.data)}; {len(bad)} not ok\n"
          f"  {p.steps} steps, {p.seeds} seed{'s' * (p.seeds != 1)}, {len(chosen)} variants; "
          f"tasks {', '.join(p.tasks)}")
    if len(bad):  # a line a cell
        for (task, variant), g in bad.groupby(["task", "variant"], sort=False):
            at = [str(int(s)) for s in g["diverged_step"] if pd.notna(s)]
            print(f"  NOT OK: {task} {variant} seed{'s' * (len(g) > 1)} "
                  f"{', '.join(str(s) for s in g['seed'])}: {', '.join(g['status'].unique())}"
                  + (f" at step{'s' * (len(at) > 1)} {', '.join(at)}" if at else ""))
    if sel.missing:
        if not p.allow_partial:
            names = ", ".join(r.name for r in sel.missing)
            raise ResultsError(
                f"{p.spec.name}: {len(sel.missing)} of {len(sel.expected)} selected runs missing "
                f"in {p.data} (allow_partial=False): {names}. Compute them with "
                f"`{reproduce_command(p)}` or rerun with run_missing=True")
        print(f"  {len(sel.missing)} missing (about {missing_hours(sel):.1f} CPU h): see "
              "'Runs still missing' at the end")
    return sel
