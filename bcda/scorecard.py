"""The scorecard: every claim of the paper, our measurement, a 95 % interval and a verdict.

Each claim compares two cells (or a cell with the paper's number) that the paper names in
words, on the stored runs of its spec. One row per task or setting:

* ``ours``: the measured quantity (a difference or a ratio of the two arms' statistics);
  ``p``: the exact two-sided permutation test of it over the seeds
  (:func:`bcda.stats.permutation_p`), which decides the verdict; ``ci_lo`` / ``ci_hi``:
  Welch's 95 % interval where the statistic is a mean over seeds (final and early return,
  run time), else empty. Both keep their nominal 5 % in simulation at 5 seeds per arm, and
  the percentile bootstrap used before does not (``tests/test_stats.py``);
* ``runs``: stored / expected runs of both arms; ``diverged``: the diverged runs of the
  claimed arm and of the baseline. A diverged run is stored but left out of the statistics;
* ``verdict``: ``yes`` (p < 0.05, on the claimed side), ``no`` (p < 0.05, on the other side),
  ``inconclusive`` (p >= 0.05: five seeds do not separate the arms), ``partly`` (Table II:
  faster, but not by the paper's factor), ``hollow`` (a yes that is not the paper's claim:
  the claimed arm's final return is below the baseline's (permutation p < 0.05), or no
  better than its own untrained actor's; for Table I's maximum, its curve peaks at or before
  its first update) or ``missing`` (a run not stored yet).

:func:`summary` folds the rows of a claim into one verdict, by its scope (the paper's
wording: "on every task" or "on several tasks"): **holds** (every row yes; for "several", at
least two), **partly holds** (some rows yes or partly), and where no row is a yes: **does not
hold** (a row no), **hollow** (a row hollow), **inconclusive** (every row inconclusive);
**not measured** while a row is missing. :data:`RULES` states them for the book.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from . import show
from .bench import of_construction, step_ratios
from .config import BCNConfig
from .envs import ABBR, TASKS
from .paper import PAPER_TIME_RATIO, PAPER_VAR_RATIO
from .results import (ARCHIVE, DATA, SpecResults, max_average_reward, moving_average, peak_step,
                      seed_matrix, seed_variance, timed_runs, untrained_return)
from .runs import load_spec
from .stats import ALPHA, improvement_interval, iqm_interval, permutation_p, welch_interval

Stat = Callable[[np.ndarray], float]



@dataclass(frozen=True)
class Claim:
    """One sentence of the paper, and how we test it."""

    id: str
    source: str
    text: str
    measure: str
    scope: str = "every"
    """'every': holds only if every row is a yes; 'several': if at least two are."""
    page: str = "scorecard"
    """The notebook (in ``notebooks/``) that shows the claim's evidence."""

    @property
    def spec(self) -> str:
        """The spec whose broad critic the claim's verdict rests on."""
        return PAGE_SPEC[self.page]


PAGE_SPEC = {"fig3_ddpg": "fig3", "table1_max_reward": "fig3", "table2_training_time": "fig3",
             "performance": "fig3", "fig4_td3": "fig4", "fig5_sac": "fig5",
             "fig6_lambda": "fig6", "fig7_ensemble_dropout": "fig7", "fig8_incremental": "fig8"}


CLAIMS = [
    Claim("speed-ddpg", "Fig. 3", "BCDA-DDPG has a significantly steeper learning curve in the "
          "initial timesteps than DDPG, on every task",
          "early return: mean evaluation return over the first quarter of the run, "
          "BCDA-DDPG minus DDPG", page="fig3_ddpg"),
    Claim("accuracy-ddpg", "Table I", "BCDA-DDPG offers a higher maximum average reward "
          "(without compromising accuracy)",
          "max average reward (max over evaluations of the seed-mean curve), BCDA-DDPG minus "
          "DDPG; hollow where BCDA-DDPG's curve peaks at or before its first update",
          "several", page="table1_max_reward"),
    Claim("time-ddpg", "Table II", "BCDA-DDPG trains in 0.32-0.78 of DDPG's time "
          "(its Table II ratios)",
          "mean run CPU time, BCDA-DDPG over DDPG; yes if at or below the paper's ratio, "
          "partly if below 1", page="table2_training_time"),
    Claim("time-step", "Table II", "BCDA-DDPG trains in 0.32-0.78 of DDPG's time: per "
          "training step, measured side by side",
          "thread CPU ms of one training step (env step + update), BCDA-DDPG over DDPG, "
          "from the interleaved benchmark (data/bench/steps_7tasks.csv); yes if at or below "
          "the paper's ratio, partly if below 0.95, inconclusive within 5 % of 1",
          page="performance"),
    Claim("td3", "Fig. 4", "BCDA-TD3 achieves higher accuracy and a faster learning rate than TD3",
          "final return (mean of the last 10 evaluations) and early return, BCDA-TD3 minus TD3",
          page="fig4_td3"),
    Claim("td3-variance", "Fig. 4", "BCDA-TD3 shows reduced fluctuations in reward variance",
          "seed variance over the second half (Table III's statistic), BCDA-TD3 over TD3",
          page="fig4_td3"),
    Claim("sac", "Fig. 5", "BCDA-SAC improves efficiency and accuracy over SAC",
          "final return and early return, BCDA-SAC minus SAC", page="fig5_sac"),
    Claim("lambda", "Fig. 6 / Table III", "lam=2**-20 has lower post-convergence variance than "
          "2**-30; 2**-40 is unstable (higher variance)",
          "seed variance over the second half, over that of lam=2**-30 (how little these "
          "lambdas move the fit's weights: the Fig. 6 page)", page="fig6_lambda"),
    Claim("ensemble", "Fig. 7", "an ensemble of 5 BCNs with dropout 0.2 reduces the variation "
          "after convergence", "seed variance over the second half, ensemble over plain",
          page="fig7_ensemble_dropout"),
    Claim("il", "Fig. 8", "Scheme-3 (+5 feature, +300 enhancement nodes) achieves the highest "
          "average reward on REA", "final return, Scheme-3 minus each other scheme",
          page="fig8_incremental"),
]


# ------------------------------------------------------------------ statistics
def early_return(m: np.ndarray) -> float:
    """Seed mean of the mean return over the first quarter of evaluations."""
    q = max(m.shape[1] // 4, 1)
    return float(m[:, :q].mean())


def final_return(m: np.ndarray) -> float:
    """Seed mean of the mean return over the last 10 evaluations."""
    return float(m[:, -10:].mean())


def early_per_seed(m: np.ndarray) -> np.ndarray:
    """Each seed's mean return over the first quarter of evaluations."""
    return m[:, :max(m.shape[1] // 4, 1)].mean(1)


def final_per_seed(m: np.ndarray) -> np.ndarray:
    """Each seed's mean return over its last 10 evaluations."""
    return m[:, -10:].mean(1)


PER_SEED = {early_return: early_per_seed, final_return: final_per_seed}
"""Statistics that are a mean over seeds, with their per-seed values (for Welch's interval)."""


def compare(a: np.ndarray, b: np.ndarray, stat: Stat, op: str,
            per_seed: Callable[[np.ndarray], np.ndarray] | None = None
            ) -> tuple[float, float, float, float]:
    """``stat(a) - stat(b)`` (op "diff") or ``stat(a) / stat(b)`` ("ratio"), Welch's 95 %
    interval where ``per_seed`` gives the statistic seed by seed, and the exact permutation
    p-value; NaN where an arm has fewer than two seeds."""
    value = stat(a) - stat(b) if op == "diff" else _ratio(stat(a), stat(b))
    if len(a) < 2 or len(b) < 2:
        return value, np.nan, np.nan, np.nan
    per_seed = per_seed or PER_SEED.get(stat)
    lo, hi = welch_interval(per_seed(a), per_seed(b), op) if per_seed else (np.nan, np.nan)
    return value, lo, hi, permutation_p(a, b, stat, op)


def _ratio(x: float, y: float) -> float:
    """``x / y`` with IEEE semantics for ``y == 0`` (±inf, or NaN for 0 / 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.float64(x) / np.float64(y))


def _verdict(p: float, value: float, null: float, better: str) -> str:
    """yes / no / inconclusive from the permutation p-value and the side of ``value``."""
    if np.isnan(p) or np.isnan(value):
        return "missing"
    if p >= ALPHA:
        return "inconclusive"
    claimed = value > null if better == "higher" else value < null
    return "yes" if claimed else "no"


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
        return peak_step(sub) <= self.res.learning_starts

    def untrained(self, task: str, variant: str) -> float:
        """The seed-mean return of the cell's evaluations at or before its first update."""
        return untrained_return(self._ok(self.curves, task, variant), self.res.learning_starts)

    def stored(self, task: str, variant: str) -> tuple[int, int]:
        """Runs of a cell stored (ok or diverged), and expected."""
        exp = [r for r in self.res.expected if r.label == variant and _task(r) == task]
        return sum(r.path(self.res.data).exists() for r in exp), len(exp)

    def diverged(self, task: str, variant: str) -> int:
        r = self.runs
        return int(((r["task"] == task) & (r["variant"] == variant)
                    & (r["status"] != "ok")).sum()) if len(r) else 0


def _task(r) -> str:
    return ABBR.get(r.config.env_id, r.config.env_id)


def _row(claim: str, setting: str, stat_name: str, cells: _Cells, task: str, a: str, b: str,
         stat: Stat, op: str, better: str, paper: float = np.nan,
         matrices: Callable | None = None, must_train: bool = False,
         per_seed: Callable | None = None) -> dict:
    """One row of the card, ``a`` the claimed arm and ``b`` the baseline. A yes is
    ``hollow`` where ``a``'s final return is below ``b``'s (permutation p < 0.05), or no
    better than its untrained actor's; with ``must_train`` (Table I's maximum) also where
    ``a``'s seed-mean curve peaks before training (``cells.peaks_untrained``)."""
    get = matrices or cells.matrix
    ma, mb = get(task, a), get(task, b)
    (ha, ea), (hb, eb) = cells.stored(task, a), cells.stored(task, b)
    row = {"claim": claim, "setting": setting, "statistic": stat_name, "paper": paper,
           "ours": np.nan, "ci_lo": np.nan, "ci_hi": np.nan, "p": np.nan,
           "runs": f"{ha + hb}/{ea + eb}",
           "diverged": f"{cells.diverged(task, a)}/{cells.diverged(task, b)}",
           "verdict": "missing"}
    if ma is None or mb is None:
        return row
    if matrices is not None:  # run times: those of one CPU model (_Cells.cpu)
        ok = [len(cells._ok(cells.runs, task, x)) for x in (a, b)]
        if [len(ma), len(mb)] != ok:
            row["runs"] += f" (timed {len(ma)}+{len(mb)}: one CPU)"
    v, lo, hi, p = compare(ma, mb, stat, op, per_seed)
    row.update(ours=v, ci_lo=lo, ci_hi=hi, p=p)
    if ha < ea or hb < eb:  # provisional: the verdict waits for every run
        return row
    verdict = _verdict(p, v, 0.0 if op == "diff" else 1.0, better)
    if claim == "time-ddpg" and verdict == "yes":
        verdict = "yes" if np.isfinite(paper) and hi <= paper else "partly"
    if verdict in ("yes", "partly") and _hollow(cells, task, a, b, must_train):
        verdict = "hollow"
    row["verdict"] = verdict
    return row


def _hollow(cells: _Cells, task: str, a: str, b: str, must_train: bool) -> bool:
    """Whether arm ``a``'s win is not the paper's claim (see :func:`_row`)."""
    ca, cb = cells.matrix(task, a), cells.matrix(task, b)
    if ca is None or cb is None:
        return False
    worse = final_return(ca) < final_return(cb) and permutation_p(ca, cb, final_return) < ALPHA
    untrained = final_return(ca) <= cells.untrained(task, a)
    return bool(worse or untrained or (must_train and cells.peaks_untrained(task, a)))


STEP_FILES = {False: "steps_7tasks.csv", True: "steps_7tasks_v1.csv"}
"""The step benchmark (``bench --steps``) on today's critic, and the one kept from v1."""


def _step_rows(path: Path, tasks, construction: str) -> list[dict]:
    """The per-step rows of Table II's claim, from the benchmark file's rows on the broad
    critic ``construction`` (one measurement per cell, interleaved: no seeds to resample,
    so no interval; a ratio within 5 % of 1 is inconclusive, since two runs of the
    benchmark agreed within about 2 %)."""
    costs = of_construction(pd.read_csv(path), construction) if path.is_file() else None
    ratios = step_ratios(costs) if costs is not None and (costs["critic"] != "mlp").any() \
        else None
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
                           "inconclusive" if abs(v - 1) < 0.05 else "partly" if v < 1 else "no")
            rows.append(row)
    return rows


def scorecard(data: Path = DATA, steps: int = 100_000, seeds: int = 5,
              archive: bool = False) -> pd.DataFrame:
    """One row per (claim, setting); see the module docstring for the columns. ``archive``:
    on the figures' archived ``v1`` runs (``fig3_v1``, ...) and the step benchmark's v1
    rows instead: the card before the rerun."""
    suffix = ARCHIVE if archive else ""
    rows: list[dict] = []
    f3 = _Cells("fig3" + suffix, data, steps, seeds)
    for t in f3.res.spec.tasks:
        rows.append(_row("speed-ddpg", t, "early return, BCDA - DDPG", f3, t, "BCDA-DDPG",
                         "DDPG", early_return, "diff", "higher"))
    for t in f3.res.spec.tasks:
        rows.append(_row("accuracy-ddpg", t, "max average reward, BCDA - DDPG", f3, t,
                         "BCDA-DDPG", "DDPG", max_average_reward, "diff",
                         "higher", must_train=True))
    for t in f3.res.spec.tasks:
        rows.append(_row("time-ddpg", t, "CPU time, BCDA / DDPG", f3, t, "BCDA-DDPG", "DDPG",
                         lambda m: float(m.mean()), "ratio", "lower",
                         paper=PAPER_TIME_RATIO[t], matrices=f3.cpu,
                         per_seed=lambda m: m[:, 0]))
    rows.extend(_step_rows(Path(data) / "bench" / STEP_FILES[archive], f3.res.spec.tasks,
                           f3.res.spec.bcn_features or BCNConfig().features))
    for spec, algo in (("fig4", "TD3"), ("fig5", "SAC")):
        c = _Cells(spec + suffix, data, steps, seeds)
        claim = algo.lower()
        for t in c.res.spec.tasks:
            rows.append(_row(claim, f"{t} final", f"final return, BCDA-{algo} - {algo}", c, t,
                             f"BCDA-{algo}", algo, final_return, "diff", "higher"))
            rows.append(_row(claim, f"{t} early", f"early return, BCDA-{algo} - {algo}", c, t,
                             f"BCDA-{algo}", algo, early_return, "diff", "higher"))
            if algo == "TD3":
                rows.append(_row("td3-variance", t, "seed variance, BCDA-TD3 / TD3", c, t,
                                 "BCDA-TD3", "TD3", seed_variance, "ratio", "lower"))
    f6 = _Cells("fig6" + suffix, data, steps, seeds)
    rows.append(_row("lambda", "2**-20 vs 2**-30", "seed variance ratio", f6, "INP", "lam=2**-20",
                     "lam=2**-30", seed_variance, "ratio", "lower",
                     paper=PAPER_VAR_RATIO["lam=2**-20"]))
    rows.append(_row("lambda", "2**-40 vs 2**-30", "seed variance ratio", f6, "INP", "lam=2**-40",
                     "lam=2**-30", seed_variance, "ratio", "higher",
                     paper=PAPER_VAR_RATIO["lam=2**-40"]))
    f7 = _Cells("fig7" + suffix, data, steps, seeds)
    labels7 = [v.label for v in f7.res.spec.variants]
    rows.append(_row("ensemble", "INP", "seed variance ratio, ensemble / plain", f7, "INP",
                     labels7[1], labels7[0], seed_variance, "ratio", "lower"))
    f8 = _Cells("fig8" + suffix, data, steps, seeds)
    labels8 = [v.label for v in f8.res.spec.variants]
    best = next(v for v in labels8 if v.startswith("Scheme-3"))
    for other in labels8:
        if other != best:
            rows.append(_row("il", f"vs {other.split(' ')[0]}", "final return, Scheme-3 - other",
                             f8, "REA", best, other, final_return, "diff", "higher"))
    return pd.DataFrame(rows)


RULES = pd.DataFrame(
    [("holds", "every row yes; for a claim on several tasks, at least two rows yes"),
     ("partly holds", "some rows yes (or Table II's partly), not enough to hold"),
     ("inconclusive", "no row yes, no or hollow: five seeds per arm do not separate the arms"),
     ("does not hold", "no row yes, and at least one no: the data contradict the claim"),
     ("hollow", "no row yes or no, but a row hollow: better on the statistic, yet worse in "
                "final return or no better than the untrained actor"),
     ("not measured", "a run of the claim is not stored yet")],
    columns=["verdict", "rule"]).set_index("verdict")
"""The claim-level verdicts and their rules, for the book."""


def claim_verdict(rows: list[str], scope: str = "every") -> str:
    """One verdict from a claim's row verdicts (:data:`RULES`)."""
    if not rows or "missing" in rows:
        return "not measured"
    yes, partly = rows.count("yes"), rows.count("partly")
    if (scope == "every" and yes == len(rows)) or (scope == "several" and yes >= 2):
        return "holds"
    if yes + partly:
        return "partly holds"
    if "no" in rows:
        return "does not hold"
    return "hollow" if "hollow" in rows else "inconclusive"


ROW_ORDER = ("yes", "partly", "hollow", "inconclusive", "no", "missing")
"""The order in which :func:`row_counts` counts a claim's row verdicts."""


def row_counts(rows: list[str]) -> str:
    """A claim's row verdicts counted in words, e.g. "4 settings: 1 hollow, 1 no, 2 not run
    yet"."""
    words = {"missing": "not run yet"}
    n = [f"{rows.count(k)} {words.get(k, k)}" for k in ROW_ORDER if rows.count(k)]
    return f"{len(rows)} setting{'s' * (len(rows) != 1)}: " + ", ".join(n)


def summary(card: pd.DataFrame) -> pd.DataFrame:
    """One verdict per claim, by :func:`claim_verdict`."""
    out = []
    for c in CLAIMS:
        v = card.loc[card["claim"] == c.id, "verdict"].tolist()
        out.append({"claim": c.id, "source": c.source, "paper says": c.text,
                    "we measure": c.measure, "scope": c.scope,
                    "verdict": claim_verdict(v, c.scope),
                    "rows": row_counts(v)})
    return pd.DataFrame(out)


def before_after(data: Path = DATA, steps: int = 100_000, seeds: int = 5) -> pd.DataFrame:
    """Each claim's verdict on the archived ``v1`` runs and on the fixed critic's, side by
    side (:func:`summary` of both cards): what the rerun changed, claim by claim."""
    before = summary(scorecard(data, steps, seeds, archive=True)).set_index("claim")
    after = summary(scorecard(data, steps, seeds)).set_index("claim")
    return pd.DataFrame({"paper says": after["paper says"], "v1 critic": before["verdict"],
                         "fixed critic": after["verdict"]})


def shown_rows(card: pd.DataFrame) -> pd.DataFrame:
    """The card as its page shows it: ours with its interval in one column, the run counts
    left to the CSV."""
    out = card[["claim", "setting", "statistic", "paper"]].copy()
    out["ours [95 % CI]"] = [show.interval(r) for _, r in card.iterrows()]
    out["p"] = card["p"]
    out["verdict"] = card["verdict"]
    return out.set_index(["claim", "setting"])


def deciding_row(rows: pd.DataFrame, verdict: str) -> pd.Series | None:
    """The row behind a claim's verdict: the weakest yes of a claim that holds, the
    strongest no of one that does not, the first hollow row, else the smallest p."""
    if verdict in ("holds", "partly holds"):
        pick = rows[rows["verdict"].isin(["yes", "partly"])].sort_values("p", ascending=False)
    elif verdict == "does not hold":
        pick = rows[rows["verdict"] == "no"].sort_values("p")
    elif verdict == "hollow":
        pick = rows[rows["verdict"] == "hollow"]
    else:
        pick = rows[rows["ours"].notna()].sort_values("p")
    return pick.iloc[0] if len(pick) else None


def _features(runs) -> str:
    return ", ".join(sorted({r.config.bcn.features for r in runs if r.config.critic == "bcn"}))


def critic_versions(spec: str, steps: int = 100_000, seeds: int = 5) -> str:
    """The broad-critic construction(s) of a spec's runs (``bcn.features``), e.g. "v1"."""
    return _features(load_spec(spec).runs(steps, seeds))


def headline(card: pd.DataFrame, data: Path = DATA, steps: int = 100_000,
             seeds: int = 5) -> pd.DataFrame:
    """One line per claim for the landing page: the paper's sentence, the verdict, the
    number that decides it (:func:`deciding_row`) with its 95 % interval ("so far" while
    the claim is not measured), the rows' verdicts, and the broad critic behind it
    (:func:`critic_versions`)."""
    critic = {name: critic_versions(name, steps, seeds) for name in set(PAGE_SPEC.values())}
    out = []
    for c, (_, s) in zip(CLAIMS, summary(card).iterrows()):
        row = deciding_row(card[card["claim"] == c.id], s["verdict"])
        number = "—" if row is None else f"{row['setting']}: {show.interval(row)}"
        if row is not None and s["verdict"] == "not measured":  # partial runs decide nothing
            number = f"so far, {number}"
        out.append({"claim": c.id, "source": c.source, "paper says": c.text,
                    "verdict": s["verdict"], "deciding number": number,
                    "statistic": "" if row is None else row["statistic"], "rows": s["rows"],
                    "critic": critic[c.spec], "page": c.page})
    return pd.DataFrame(out)


CARD_SPECS = ("fig3", "fig4", "fig5", "fig6", "fig7", "fig8")


def caveats(data: Path = DATA, steps: int = 100_000, seeds: int = 5) -> list[str]:
    """What a verdict here rests on, read from the runs behind the card: the broad critic's
    construction, the CPUs the runs were timed on, and the task versions."""
    features, cpus, envs = set(), set(), set()
    for name in CARD_SPECS:
        res = SpecResults(name, data, steps, seeds)
        features |= set(_features(res.expected).split(", "))
        envs |= {r.config.env_id for r in res.expected}
        runs = res.runs()
        cpus |= set(runs["cpu"]) if len(runs) else set()
    versions = sorted({e.rsplit("-", 1)[-1] for e in envs})
    critic = ", ".join(sorted(features))
    return [f"BCDA here means our broad critic, construction {critic}"
            + (" (without effective biases or intercept: its verdicts are on that critic, not"
               " on the method)" if features == {"v1"} else ""),
            f"runs on CPU ({len(cpus)} models: {', '.join(sorted(cpus))}), not the paper's GPU",
            f"Gymnasium MuJoCo tasks, version {', '.join(versions)} (the paper does not name "
            "its Gym version)"]


TABLE1_DEFINITIONS = {
    "max of the seed-mean curve": lambda m: float(m.mean(0).max()),
    "mean of the per-seed maxima": lambda m: float(m.max(1).mean()),
    "max of the smoothed seed-mean curve": lambda m: float(moving_average(m.mean(0)).max()),
}
"""Readings of Table I's "maximum average reward", which the paper does not define."""


def definition_sensitivity(data: Path = DATA, steps: int = 100_000, seeds: int = 5
                           ) -> pd.DataFrame:
    """Table I's row verdicts (BCDA-DDPG minus DDPG) under each reading of its statistic,
    and whether the claim's verdict flips between them."""
    f3 = _Cells("fig3", data, steps, seeds)
    rows = []
    for name, stat in TABLE1_DEFINITIONS.items():
        for t in f3.res.spec.tasks:
            r = _row("accuracy-ddpg", t, name, f3, t, "BCDA-DDPG", "DDPG", stat, "diff",
                     "higher", must_train=True)
            rows.append({"definition": name, "task": t, "ours": r["ours"], "p": r["p"],
                         "verdict": r["verdict"]})
    frame = pd.DataFrame(rows)
    claim = {d: claim_verdict(g["verdict"].tolist(), "several")
             for d, g in frame.groupby("definition", sort=False)}
    frame["claim verdict"] = frame["definition"].map(claim)
    frame["flips"] = len(set(claim.values())) > 1
    return frame


# ------------------------------------------------------------------ across tasks
def normalised(final: np.ndarray, untrained: float, reference: float) -> np.ndarray:
    """A task's returns on a shared scale: 0 at the untrained actor's return, one unit the
    size of the reference's (DDPG's mean final) change from it. Where the reference ends
    below the untrained actor (Ant) it sits at -1, not +1, so a higher return always
    scores higher and the cross-task statistics keep their direction. Raises where the
    reference has not moved from the untrained actor: the task then has no unit."""
    unit = abs(reference - untrained)
    if not unit > 0:
        raise ValueError(f"normalised: the reference's return ({reference:.4g}) is the untrained"
                         f" actor's ({untrained:.4g}), so the task has no unit to scale by")
    return (np.asarray(final, float) - untrained) / unit


def _scales(data: Path, steps: int, seeds: int, arms: tuple[str, ...]):
    """Per Fig. 3 task with every arm stored: the task, the arms' matrices, the untrained
    actor's return (seed mean of the evaluations before the first update, the same actor
    for every arm) and the first arm's mean final return: :func:`normalised`'s 0 and ±1."""
    f3 = _Cells("fig3", data, steps, seeds)
    for t in f3.res.spec.tasks:
        ms = [f3.matrix(t, a) for a in arms]
        if all(m is not None for m in ms):
            yield t, ms, f3.untrained(t, arms[0]), final_return(ms[0])


def normalised_finals(data: Path = DATA, steps: int = 100_000, seeds: int = 5,
                      arms: tuple[str, str] = ("DDPG", "BCDA-DDPG")) -> dict[str, list[np.ndarray]]:
    """Fig. 3's final returns, :func:`normalised` per task against the untrained actor and
    DDPG's mean final return (:func:`_scales`). Per arm, one array of seeds per task."""
    out: dict[str, list[np.ndarray]] = {a: [] for a in arms}
    for _, ms, low, high in _scales(data, steps, seeds, arms):
        for a, m in zip(arms, ms):
            out[a].append(normalised(final_per_seed(m), low, high))
    return out


def reference_falls(data: Path = DATA, steps: int = 100_000, seeds: int = 5,
                    reference: str = "DDPG") -> list[str]:
    """Fig. 3's tasks (Gymnasium names) on which ``reference``'s mean final return ends
    below the untrained actor's: where :func:`normalised` puts the reference at -1."""
    return [TASKS.get(t, t).split("-v")[0]
            for t, _, low, high in _scales(data, steps, seeds, (reference,)) if high < low]


def aggregates(scores: dict[str, list[np.ndarray]], n: int = 2000) -> pd.DataFrame:
    """The IQM of each arm's normalised scores and the probability that a BCDA-DDPG run
    beats a DDPG run on the same task, each with a stratified 95 % bootstrap interval; NaN
    while no task has runs of both arms."""
    (a, xa), (b, xb) = list(scores.items())[:2]
    if not xa:
        names = [f"IQM, {a}", f"IQM, {b}", f"P({b} > {a})"]
        return pd.DataFrame({"value": np.nan, "ci_lo": np.nan, "ci_hi": np.nan},
                            index=pd.Index(names, name="statistic"))
    rows = [{"statistic": f"IQM, {name}", "value": v, "ci_lo": lo, "ci_hi": hi}
            for name, x in ((a, xa), (b, xb)) for v, lo, hi in [iqm_interval(x, n)]]
    v, lo, hi = improvement_interval(xb, xa, n)
    rows.append({"statistic": f"P({b} > {a})", "value": v, "ci_lo": lo, "ci_hi": hi})
    return pd.DataFrame(rows).set_index("statistic")
