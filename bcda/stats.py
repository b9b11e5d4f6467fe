"""The statistics of the scorecard and the tables, from scipy, each calibrated by simulation
(``tests/test_stats.py``).

Two arms of 5 seeds each:

* :func:`permutation_p`: the exact two-sided permutation test of any statistic of the two
  arms' seed matrices (every one of the C(10, 5) = 252 splits; ``scipy.stats.permutation_test``).
  It decides a row's verdict. Its false-positive rate is at most the nominal 5 %, whatever the
  distribution of the seeds.
* :func:`welch_interval`: Welch's t-interval of a difference of seed means, or of a ratio (on
  log values: a ratio of geometric means). It is the interval shown where a statistic is a mean
  over seeds.
* The percentile bootstrap over seeds used before is anti-conservative at 5 seeds: a test
  shows it (drawing it from ``scipy.stats.bootstrap``).

One cell of a table (a task and variant's seeds): the t-interval of a mean over seeds
(:func:`mean_interval`, :func:`peak_interval`) and the chi-square interval of a variance
(:func:`variance_interval`), in place of a percentile bootstrap, which at 5 seeds runs narrow
and cannot put a variance's point estimate inside its interval.

Across tasks (Agarwal et al., 2021), on scores normalised per task: the interquartile mean
(:func:`iqm_interval`), the probability of improvement (:func:`improvement_interval`) and the
performance profile (:func:`performance_profile`). The intervals are stratified bootstraps:
``scipy.stats.bootstrap`` resamples each task's runs on their own.
"""

from __future__ import annotations

import warnings
from typing import Callable

import numpy as np
from scipy import stats

Stat = Callable[[np.ndarray], float]
ALPHA = 0.05


def _combine(op: str) -> Callable[[float, float], float]:
    if op == "diff":
        return lambda x, y: x - y
    return lambda x, y: float(np.log(x) - np.log(y)) if x > 0 and y > 0 else np.nan


def permutation_p(a: np.ndarray, b: np.ndarray, stat: Stat, op: str = "diff") -> float:
    """Two-sided p-value of ``stat(a) - stat(b)`` (op "diff") or ``log stat(a) / stat(b)``
    ("ratio") under exchangeable seeds; rows of ``a`` and ``b`` are the seeds. The test
    permutes seed indices, so ``stat`` sees whole seed-by-evaluation matrices."""
    rows, f = _stack(a, b), _combine(op)
    res = stats.permutation_test(
        (np.arange(len(a)), np.arange(len(a), len(rows))),
        lambda i, j: f(stat(rows[i]), stat(rows[j])), permutation_type="independent",
        n_resamples=np.inf, alternative="two-sided", vectorized=False)
    return float(res.pvalue)


def _stack(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.concatenate([a.reshape(len(a), -1), b.reshape(len(b), -1)])


def welch_interval(a: np.ndarray, b: np.ndarray, op: str = "diff",
                   level: float = 1 - ALPHA) -> tuple[float, float]:
    """Welch's interval of ``mean(a) - mean(b)``, or for op "ratio" of the ratio of geometric
    means (the difference of log means, exponentiated). ``a``, ``b``: one value per seed."""
    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    if len(a) < 2 or len(b) < 2:
        return np.nan, np.nan
    if op == "ratio":
        if (a <= 0).any() or (b <= 0).any():
            return np.nan, np.nan
        a, b = np.log(a), np.log(b)
    with warnings.catch_warnings():  # an arm whose seeds agree exactly (InvertedPendulum held
        # at 1000) is data, not the precision loss scipy warns of: its variance is 0
        warnings.filterwarnings("ignore", "Precision loss occurred", RuntimeWarning)
        ci = stats.ttest_ind(a, b, equal_var=False).confidence_interval(level)
    lo, hi = float(ci.low), float(ci.high)
    return (np.exp(lo), np.exp(hi)) if op == "ratio" else (lo, hi)


def null_rejection_rate(test: Callable[[np.ndarray, np.ndarray], bool], draw: Callable,
                        n_sim: int = 1000, seeds: int = 5, seed: int = 0) -> float:
    """The share of ``n_sim`` simulated null experiments (both arms of ``seeds`` draws from
    ``draw(rng, size)``) in which ``test(a, b)`` rejects."""
    rng = np.random.default_rng(seed)
    hits = sum(bool(test(draw(rng, seeds), draw(rng, seeds))) for _ in range(n_sim))
    return hits / n_sim


# ------------------------------------------------------------------ one cell of a table
def mean_interval(x: np.ndarray, level: float = 1 - ALPHA) -> tuple[float, float]:
    """Student's t-interval of the mean of one value per seed (``scipy.stats.ttest_1samp``);
    NaN under two seeds, the value itself where the seeds agree exactly."""
    x = np.asarray(x, float).ravel()
    if len(x) < 2:
        return np.nan, np.nan
    if np.ptp(x) == 0:  # t is undefined; every seed gave the same return
        return float(x[0]), float(x[0])
    ci = stats.ttest_1samp(x, 0.0).confidence_interval(level)
    return float(ci.low), float(ci.high)


def peak_interval(m: np.ndarray, level: float = 1 - ALPHA) -> tuple[float, float]:
    """Table I's maximum average reward (the peak of the seed-mean curve of seeds x
    evaluations ``m``): the t-interval of the seeds' returns at the peak evaluation. It covers
    the expected return there; where evaluations tie within the noise, picking the highest
    biases the peak up and the interval covers less (``tests/test_stats.py``)."""
    return mean_interval(m[:, int(np.argmax(m.mean(0)))], level)


def variance_interval(variance: float, seeds: int, level: float = 1 - ALPHA
                      ) -> tuple[float, float]:
    """The chi-square interval (``seeds - 1`` df) of an across-seed variance of normal seeds.
    For Table III's variance (the mean over evaluations of the across-seed variance) it is
    exact where a seed keeps one offset at every evaluation and conservative where
    evaluations vary on their own, since averaging adds degrees of freedom."""
    if seeds < 2 or not np.isfinite(variance):
        return np.nan, np.nan
    df = seeds - 1
    return (float(df * variance / stats.chi2.ppf(1 - (1 - level) / 2, df)),
            float(df * variance / stats.chi2.ppf((1 - level) / 2, df)))


# ------------------------------------------------------------------ across tasks
def iqm_interval(per_task: list[np.ndarray], n: int = 2000, seed: int = 0
                 ) -> tuple[float, float, float]:
    """IQM of all runs' normalised scores (``scipy.stats.trim_mean``, 25 % cut each side) with
    a stratified percentile bootstrap (each task's runs resampled on their own; no interval
    while a task has one run)."""
    def iqm(*xs, axis=-1):
        return stats.trim_mean(np.concatenate(xs, axis=axis), 0.25, axis=axis)
    point = float(iqm(*per_task))
    if min(len(x) for x in per_task) < 2:  # a task of one run has nothing to resample
        return point, np.nan, np.nan
    res = stats.bootstrap(per_task, iqm, n_resamples=n, method="percentile", paired=False,
                          random_state=np.random.default_rng(seed))
    return point, float(res.confidence_interval.low), float(res.confidence_interval.high)


def improvement_interval(x: list[np.ndarray], y: list[np.ndarray], n: int = 2000,
                         seed: int = 0) -> tuple[float, float, float]:
    """P(X > Y): per task, the Mann-Whitney probability that a run of X beats a run of Y
    (ties count half), averaged over tasks; stratified percentile bootstrap (no interval
    while a task has one run of either)."""
    k = len(x)

    def poi(*xy, axis=-1):
        xs, ys = xy[:k], xy[k:]
        vals = [stats.mannwhitneyu(a, b, axis=axis).statistic / (a.shape[axis] * b.shape[axis])
                for a, b in zip(xs, ys)]
        return np.mean(vals, axis=0)
    point = float(poi(*x, *y))
    if min(len(a) for a in (*x, *y)) < 2:
        return point, np.nan, np.nan
    res = stats.bootstrap([*x, *y], poi, n_resamples=n, method="percentile", paired=False,
                          random_state=np.random.default_rng(seed))
    return point, float(res.confidence_interval.low), float(res.confidence_interval.high)


def performance_profile(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """The share of runs whose normalised score exceeds each ``tau`` (``scipy.stats.ecdf``'s
    survival function)."""
    sf = stats.ecdf(np.asarray(scores, float).ravel()).sf
    return np.asarray(sf.evaluate(taus))
