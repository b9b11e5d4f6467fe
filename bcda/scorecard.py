"""The scorecard: every claim of the paper, our measurement, a 95 % interval and a verdict.

Each claim is a comparison of two cells (or of a cell with the paper's number) that the
paper makes in words. We measure it on the stored runs of its spec and bootstrap over
seeds (each arm resampled on its own). One row per task or setting:

* ``ours``: the measured quantity (a difference, a ratio), ``ci_lo`` / ``ci_hi`` its 95 %
  percentile-bootstrap interval (two or more seeds per arm). They are computed on the runs
  stored so far, so a row with runs missing already shows a provisional value;
* ``runs``: stored / expected runs of both arms; ``diverged``: the diverged runs of the
  claimed arm and of the baseline ("1/0"). A diverged run is stored but left out of the
  statistics (its curve ends where it diverged);
* ``verdict``: ``yes`` (the interval is on the claimed side), ``no`` (on the other side),
  ``tie`` (the interval straddles the no-effect value: five seeds do not separate the
  arms), ``missing`` (a run is not stored yet, or fewer than two runs of an arm are ok) or
  ``partly`` (Table II: faster, but not by the paper's factor) or ``hollow`` (a yes that
  is not the paper's claim: for a variance claim, the claimed arm's seed variance is lower
  but its final return is below the baseline's over the whole interval, so the seeds agree
  because they fail alike, and a policy that does not learn has nothing to fluctuate about;
  for Table I's max average reward, the claimed arm's seed-mean curve peaks at or before
  its first update, so its maximum is its untrained actor's).

:func:`summary` folds the rows of a claim into one verdict: **holds** (every row yes),
**does not hold** (no row yes; a hollow row is not a yes), **partly holds** (some rows
yes), **not measured** (a row missing). Every number comes from ``data/`` through :mod:`bcda.results`; nothing is typed
in, except the paper's own values, quoted from its tables.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from .paper import PAPER_TIME_RATIO, PAPER_VAR_RATIO
from .results import (DATA, SpecResults, max_average_reward, peak_step, seed_matrix,
                      seed_variance, timed_runs)

Stat = Callable[[np.ndarray], float]



@dataclass(frozen=True)
class Claim:
    """One sentence of the paper, and how we test it."""

    id: str
    source: str
    text: str
    measure: str


CLAIMS = [
    Claim("speed-ddpg", "Fig. 3", "BCDA-DDPG has a significantly steeper learning curve in the "
          "initial timesteps than DDPG, on every task",
          "early return: mean evaluation return over the first quarter of the run, "
          "BCDA-DDPG minus DDPG"),
    Claim("accuracy-ddpg", "Table I", "BCDA-DDPG offers a higher maximum average reward "
          "(without compromising accuracy)",
          "max average reward (max over evaluations of the seed-mean curve), BCDA-DDPG minus DDPG; "
          "hollow where BCDA-DDPG's curve peaks at or before its first update"),
    Claim("time-ddpg", "Table II", "BCDA-DDPG trains in 0.32-0.78 of DDPG's time "
          "(its Table II ratios)",
          "mean run CPU time, BCDA-DDPG over DDPG; yes if at or below the paper's ratio, "
          "partly if below 1"),
    Claim("time-step", "Table II", "BCDA-DDPG trains in 0.32-0.78 of DDPG's time: per "
          "training step, measured side by side",
          "thread CPU ms of one training step (env step + update), BCDA-DDPG over DDPG, "
          "from the interleaved benchmark (data/bench/steps_7tasks.csv); yes if at or below "
          "the paper's ratio, partly if below 0.95, tie within 5 % of 1"),
    Claim("td3", "Fig. 4", "BCDA-TD3 achieves higher accuracy and a faster learning rate than TD3",
          "final return (mean of the last 10 evaluations) and early return, BCDA-TD3 minus TD3"),
    Claim("td3-variance", "Fig. 4", "BCDA-TD3 shows reduced fluctuations in reward variance",
          "seed variance over the second half (Table III's statistic), BCDA-TD3 over TD3"),
    Claim("sac", "Fig. 5", "BCDA-SAC improves efficiency and accuracy over SAC",
          "final return and early return, BCDA-SAC minus SAC"),
    Claim("lambda", "Fig. 6 / Table III", "lam=2**-20 has lower post-convergence variance than "
          "2**-30; 2**-40 is unstable (higher variance)",
          "seed variance over the second half, over that of lam=2**-30"),
    Claim("ensemble", "Fig. 7", "an ensemble of 5 BCNs with dropout 0.2 reduces the variation "
          "after convergence", "seed variance over the second half, ensemble over plain"),
    Claim("il", "Fig. 8", "Scheme-3 (+5 feature, +300 enhancement nodes) achieves the highest "
          "average reward on REA", "final return, Scheme-3 minus each other scheme"),
]


# ------------------------------------------------------------------ statistics
def early_return(m: np.ndarray) -> float:
    """Seed mean of the mean return over the first quarter of evaluations."""
    q = max(m.shape[1] // 4, 1)
    return float(m[:, :q].mean())


def final_return(m: np.ndarray) -> float:
    """Seed mean of the mean return over the last 10 evaluations."""
    return float(m[:, -10:].mean())


def two_sample(a: np.ndarray, b: np.ndarray, stat: Stat, op: str, n: int = 2000,
               seed: int = 0) -> tuple[float, float, float]:
    """``stat(a) - stat(b)`` (op "diff") or ``stat(a) / stat(b)`` (op "ratio"), with a 95 %
    percentile bootstrap that resamples the seeds (rows) of each arm independently.

    A ratio over a zero is infinite (0 / 0 is NaN and left out of the interval): a resample
    that draws one seed for every row has a seed variance of 0, about once in 625 resamples
    of five seeds, and an interval whose upper end is infinite says the data do not bound it."""
    f = (lambda x, y: x - y) if op == "diff" else _ratio
    value = f(stat(a), stat(b))
    if n == 0 or len(a) < 2 or len(b) < 2:
        return value, np.nan, np.nan
    rng = np.random.default_rng(seed)
    vals = [f(stat(a[rng.integers(0, len(a), len(a))]), stat(b[rng.integers(0, len(b), len(b))]))
            for _ in range(n)]
    return value, _quantile(vals, 0.025), _quantile(vals, 0.975)


def _quantile(vals: list[float], q: float) -> float:
    """NumPy's linear quantile of the non-NaN values, where an infinite neighbour makes the
    quantile that infinity (NumPy's interpolation gives NaN there, from inf - inf)."""
    v = np.sort(np.asarray(vals, dtype=float)[~np.isnan(vals)])
    if len(v) == 0:
        return float("nan")
    if np.isfinite(v).all():
        return float(np.quantile(v, q))
    pos = q * (len(v) - 1)
    lo, hi = v[int(np.floor(pos))], v[int(np.ceil(pos))]
    if lo == hi or not np.isfinite(lo):
        return float(lo)
    return float(hi) if not np.isfinite(hi) else float(lo + (hi - lo) * (pos - np.floor(pos)))


def _ratio(x: float, y: float) -> float:
    """``x / y`` with IEEE semantics for ``y == 0`` (±inf, or NaN for 0 / 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.float64(x) / np.float64(y))


def _verdict(lo: float, hi: float, null: float, better: str) -> str:
    """yes / no / tie for an interval against the no-effect value ``null``; an end may be
    infinite (a ratio the data do not bound), a NaN end means not measured."""
    if np.isnan(lo) or np.isnan(hi):
        return "missing"
    above, below = lo > null, hi < null
    if better == "higher":
        return "yes" if above else "no" if below else "tie"
    return "yes" if below else "no" if above else "tie"


# ------------------------------------------------------------------ the card
class _Cells:
    """Seeds x evaluations matrices of the ok runs of one spec, by (task, variant)."""

    def __init__(self, spec: str, data: Path, steps: int, seeds: int):
        self.res = SpecResults(spec, data, steps, seeds)
        self.curves = self.res.curves()
        self.runs = self.res.runs()
        self.retimes = self.res.retimes()

    def _ok(self, df: pd.DataFrame, task: str, variant: str) -> pd.DataFrame:
        return df[(df["task"] == task) & (df["variant"] == variant) & (df["status"] == "ok")] \
            if len(df) else df

    def matrix(self, task: str, variant: str) -> np.ndarray | None:
        """The stored ok runs' curves (None if there is none)."""
        sub = self._ok(self.curves, task, variant)
        return seed_matrix(sub)[1] if len(sub) else None

    def cpu(self, task: str, variant: str) -> np.ndarray | None:
        """The run CPU seconds of a cell, on the task's timing CPU only
        (:func:`bcda.results.timed_runs`: times of two CPU models do not compare)."""
        sub = self._ok(timed_runs(self.runs, self.retimes), task, variant)
        return sub["cpu_s"].to_numpy()[:, None] if len(sub) else None

    def peaks_untrained(self, task: str, variant: str) -> bool:
        """Whether the seed-mean curve of the cell's ok runs peaks at or before the first
        update (``learning_starts``): a maximum its untrained actor reached."""
        sub = self._ok(self.curves, task, variant)
        if not len(sub):
            return False
        return peak_step(sub) <= min(r.config.learning_starts for r in self.res.expected)

    def stored(self, task: str, variant: str) -> tuple[int, int]:
        """Runs of a cell stored (ok or diverged), and expected."""
        exp = [r for r in self.res.expected if r.label == variant and _task(r) == task]
        return sum(r.path(self.res.data).exists() for r in exp), len(exp)

    def diverged(self, task: str, variant: str) -> int:
        r = self.runs
        return int(((r["task"] == task) & (r["variant"] == variant)
                    & (r["status"] != "ok")).sum()) if len(r) else 0


def _task(r) -> str:
    from .reproduce import ABBR

    return ABBR.get(r.config.env_id, r.config.env_id)


def _row(claim: str, setting: str, stat_name: str, cells: _Cells, task: str, a: str, b: str,
         stat: Stat, op: str, better: str, n_boot: int, paper: float = np.nan,
         matrices: Callable | None = None, must_learn: bool = False,
         must_train: bool = False) -> dict:
    """One row of the card, ``a`` the claimed arm and ``b`` the baseline. ``must_learn``
    (the claims of lower variance) turns a yes into ``hollow`` where ``a``'s final return is
    below ``b``'s over the whole 95 % interval; ``must_train`` (Table I's maximum) turns it
    into ``hollow`` where ``a``'s seed-mean curve peaks before training
    (``cells.peaks_untrained``)."""
    get = matrices or cells.matrix
    ma, mb = get(task, a), get(task, b)
    (ha, ea), (hb, eb) = cells.stored(task, a), cells.stored(task, b)
    row = {"claim": claim, "setting": setting, "statistic": stat_name, "paper": paper,
           "ours": np.nan, "ci_lo": np.nan, "ci_hi": np.nan, "runs": f"{ha + hb}/{ea + eb}",
           "diverged": f"{cells.diverged(task, a)}/{cells.diverged(task, b)}",
           "verdict": "missing"}
    if ma is None or mb is None:
        return row
    if matrices is not None:  # run times: those of one CPU model (_Cells.cpu)
        ok = [len(cells._ok(cells.runs, task, x)) for x in (a, b)]
        if [len(ma), len(mb)] != ok:
            row["runs"] += f" (timed {len(ma)}+{len(mb)}: one CPU)"
    v, lo, hi = two_sample(ma, mb, stat, op, n_boot)
    row.update(ours=v, ci_lo=lo, ci_hi=hi)
    if ha < ea or hb < eb:  # provisional: the verdict waits for every run
        return row
    null = 0.0 if op == "diff" else 1.0
    verdict = _verdict(lo, hi, null, better)
    if claim == "time-ddpg" and verdict in ("yes", "tie"):
        verdict = "yes" if np.isfinite(paper) and hi <= paper else \
            "partly" if hi < 1 else "tie"
    if must_learn and verdict == "yes":
        _, _, worse_hi = two_sample(ma, mb, final_return, "diff", n_boot)
        if worse_hi < 0:
            verdict = "hollow"
    if must_train and verdict == "yes" and cells.peaks_untrained(task, a):
        verdict = "hollow"
    row["verdict"] = verdict
    return row


def _step_rows(path: Path, tasks) -> list[dict]:
    """The per-step rows of Table II's claim, from the benchmark file (one measurement per
    cell, interleaved: no seeds to resample, so no interval; a ratio within 5 % of 1 is a
    tie, since two runs of the benchmark agreed within about 2 %)."""
    from .bench import step_ratios

    ratios = step_ratios(pd.read_csv(path)) if path.is_file() else None
    rows = []
    for t in tasks:
        for rule in ("default", "paper-literal"):
            row = {"claim": "time-step", "setting": f"{t} ({rule} rule)",
                   "statistic": "step CPU, BCDA / DDPG", "paper": PAPER_TIME_RATIO[t],
                   "ours": np.nan, "ci_lo": np.nan, "ci_hi": np.nan, "runs": "bench",
                   "diverged": "", "verdict": "missing"}
            r = None if ratios is None else ratios[
                (ratios["task"] == t) & ratios["variant"].str.contains(f"({rule})", regex=False)]
            if r is not None and len(r):
                v = float(r["ratio"].iloc[0])
                row.update(ours=v, verdict="yes" if v <= PAPER_TIME_RATIO[t] else
                           "tie" if abs(v - 1) < 0.05 else "partly" if v < 1 else "no")
            rows.append(row)
    return rows


def scorecard(data: Path = DATA, steps: int = 100_000, seeds: int = 5, n_boot: int = 2000
              ) -> pd.DataFrame:
    """One row per (claim, setting); see the module docstring for the columns."""
    rows: list[dict] = []
    f3 = _Cells("fig3", data, steps, seeds)
    for t in f3.res.spec.tasks:
        rows.append(_row("speed-ddpg", t, "early return, BCDA - DDPG", f3, t, "BCDA-DDPG",
                         "DDPG", early_return, "diff", "higher", n_boot))
    for t in f3.res.spec.tasks:
        rows.append(_row("accuracy-ddpg", t, "max average reward, BCDA - DDPG", f3, t,
                         "BCDA-DDPG", "DDPG", max_average_reward, "diff",
                         "higher", n_boot, must_train=True))
    for t in f3.res.spec.tasks:
        rows.append(_row("time-ddpg", t, "CPU time, BCDA / DDPG", f3, t, "BCDA-DDPG", "DDPG",
                         lambda m: float(m.mean()), "ratio", "lower", n_boot,
                         paper=PAPER_TIME_RATIO[t], matrices=f3.cpu))
    rows.extend(_step_rows(Path(data) / "bench" / "steps_7tasks.csv", f3.res.spec.tasks))
    for spec, algo in (("fig4", "TD3"), ("fig5", "SAC")):
        c = _Cells(spec, data, steps, seeds)
        claim = algo.lower()
        for t in c.res.spec.tasks:
            rows.append(_row(claim, f"{t} final", f"final return, BCDA-{algo} - {algo}", c, t,
                             f"BCDA-{algo}", algo, final_return, "diff", "higher", n_boot))
            rows.append(_row(claim, f"{t} early", f"early return, BCDA-{algo} - {algo}", c, t,
                             f"BCDA-{algo}", algo, early_return, "diff", "higher", n_boot))
            if algo == "TD3":
                rows.append(_row("td3-variance", t, "seed variance, BCDA-TD3 / TD3", c, t,
                                 "BCDA-TD3", "TD3", seed_variance, "ratio", "lower", n_boot,
                                 must_learn=True))
    f6 = _Cells("fig6", data, steps, seeds)
    rows.append(_row("lambda", "2**-20 vs 2**-30", "seed variance ratio", f6, "INP", "lam=2**-20",
                     "lam=2**-30", seed_variance, "ratio", "lower", n_boot,
                     paper=PAPER_VAR_RATIO["lam=2**-20"], must_learn=True))
    rows.append(_row("lambda", "2**-40 vs 2**-30", "seed variance ratio", f6, "INP", "lam=2**-40",
                     "lam=2**-30", seed_variance, "ratio", "higher", n_boot,
                     paper=PAPER_VAR_RATIO["lam=2**-40"]))
    f7 = _Cells("fig7", data, steps, seeds)
    labels7 = [v.label for v in f7.res.spec.variants]
    rows.append(_row("ensemble", "INP", "seed variance ratio, ensemble / plain", f7, "INP",
                     labels7[1], labels7[0], seed_variance, "ratio", "lower", n_boot,
                     must_learn=True))
    f8 = _Cells("fig8", data, steps, seeds)
    labels8 = [v.label for v in f8.res.spec.variants]
    best = next(v for v in labels8 if v.startswith("Scheme-3"))
    for other in labels8:
        if other != best:
            rows.append(_row("il", f"vs {other.split(' ')[0]}", "final return, Scheme-3 - other",
                             f8, "REA", best, other, final_return, "diff", "higher", n_boot))
    return pd.DataFrame(rows)


def summary(card: pd.DataFrame) -> pd.DataFrame:
    """One verdict per claim: holds, partly holds, does not hold or not measured."""
    out = []
    for c in CLAIMS:
        v = card.loc[card["claim"] == c.id, "verdict"].tolist()
        if not v or "missing" in v:
            word = "not measured"
        elif all(x == "yes" for x in v):
            word = "holds"
        elif any(x in ("yes", "partly") for x in v):
            word = "partly holds"
        else:
            word = "does not hold"
        n = {k: v.count(k) for k in ("yes", "partly", "hollow", "tie", "no", "missing")}
        out.append({"claim": c.id, "source": c.source, "paper says": c.text,
                    "we measure": c.measure, "verdict": word,
                    "rows": ", ".join(f"{k} {x}" for k, x in n.items() if x)})
    return pd.DataFrame(out)
