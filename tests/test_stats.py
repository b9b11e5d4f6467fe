"""The scorecard's statistics keep their nominal level in simulation (issue 39): at 5 seeds
per arm, a true null is rejected 3-7 % of the time at nominal 5 % by the permutation test
and Welch's interval, from normal and from heavy-tailed seeds; the percentile bootstrap
used before rejects it more than 7 % of the time. And the verdict rules, word by word."""

import warnings

import numpy as np
import pytest
from scipy import stats

from bcda import stats as S
from bcda.results import seed_variance
from bcda.scorecard import claim_verdict, final_per_seed, final_return

DRAWS = {
    "normal": lambda rng, n: rng.normal(size=(n, 20)),
    "heavy-tailed (t, 2 df)": lambda rng, n: rng.standard_t(2, size=(n, 20)),
}


def _permutation(a, b):
    return S.permutation_p(a, b, final_return) < 0.05


def _welch(a, b):
    lo, hi = S.welch_interval(final_per_seed(a), final_per_seed(b))
    return lo > 0 or hi < 0


def _old_bootstrap(a, b):
    """The former interval: a 95 % percentile bootstrap of the difference of final returns,
    each arm's seeds resampled on their own."""
    ci = stats.bootstrap((final_per_seed(a), final_per_seed(b)),
                         lambda x, y, axis=-1: x.mean(axis) - y.mean(axis), n_resamples=1000,
                         method="percentile", random_state=np.random.default_rng(0)
                         ).confidence_interval
    return ci.low > 0 or ci.high < 0


@pytest.mark.slow
@pytest.mark.parametrize("draw", DRAWS)
@pytest.mark.parametrize("test,n_sim", [(_permutation, 1000), (_welch, 2000)],
                         ids=["permutation", "welch"])
def test_the_new_tests_reject_a_true_null_at_their_nominal_rate(test, n_sim, draw):
    rate = S.null_rejection_rate(test, DRAWS[draw], n_sim)
    assert 0.03 <= rate <= 0.07, rate


@pytest.mark.slow
@pytest.mark.parametrize("draw", DRAWS)
def test_the_old_percentile_bootstrap_rejects_a_true_null_too_often(draw):
    rate = S.null_rejection_rate(_old_bootstrap, DRAWS[draw], 300)
    assert rate > 0.07, rate


def test_the_stratified_iqm_interval_covers_the_true_iqm():
    """7 tasks x 5 runs, each run N(0, 1): the pooled IQM is 0; its 95 % interval covers it
    in about 95 % of simulated experiments (percentile bootstraps run a little narrow)."""
    rng = np.random.default_rng(0)
    hits = 0
    for i in range(200):
        per_task = [rng.normal(size=5) for _ in range(7)]
        _, lo, hi = S.iqm_interval(per_task, n=500, seed=i)
        hits += lo <= 0 <= hi
    assert 0.88 <= hits / 200 <= 0.99, hits / 200


def test_the_probability_of_improvement_is_a_half_between_equals_and_one_when_all_win():
    x = [np.arange(5.0) + 10 for _ in range(3)]
    assert S.improvement_interval(x, [np.arange(5.0)] * 3, n=200)[0] == 1.0
    same = [np.arange(5.0)] * 3
    assert S.improvement_interval(same, same, n=200)[0] == 0.5


def test_a_task_of_one_run_gives_a_point_and_no_interval():
    one = [np.array([1.0]), np.array([2.0, 3.0])]
    point, lo, hi = S.iqm_interval(one, n=50)
    assert np.isfinite(point) and np.isnan(lo) and np.isnan(hi)
    assert np.isnan(S.improvement_interval(one, [np.array([0.0]), np.array([0.0, 1.0])])[1])


def test_the_permutation_test_of_5_against_5_is_exact():
    a, b = np.arange(5.0)[:, None] + 100, np.arange(5.0)[:, None]
    assert S.permutation_p(a, b, final_return) == pytest.approx(2 / 252)  # the two extremes


@pytest.mark.parametrize("rows,scope,word", [
    (["yes", "yes"], "every", "holds"),
    (["yes", "no"], "every", "partly holds"),
    (["yes", "yes", "no"], "several", "holds"),
    (["yes", "inconclusive"], "several", "partly holds"),
    (["inconclusive", "no"], "every", "does not hold"),
    (["hollow", "inconclusive"], "every", "hollow"),
    (["inconclusive", "inconclusive"], "every", "inconclusive"),
    (["yes", "missing"], "every", "not measured"),
])
def test_a_claim_verdict_follows_its_rows_and_its_scope(rows, scope, word):
    assert claim_verdict(rows, scope) == word


# ------------------------------------------------------------------ one cell's intervals
def _coverage(interval, draw, truth, n_sim=2000, seed=0):
    rng = np.random.default_rng(seed)
    hits = 0
    for _ in range(n_sim):
        lo, hi = interval(draw(rng))
        hits += lo <= truth <= hi
    return hits / n_sim


@pytest.mark.parametrize("seeds", [2, 5])
def test_the_t_interval_of_a_seed_mean_covers_the_true_mean_at_its_nominal_rate(seeds):
    cover = _coverage(S.mean_interval, lambda rng: rng.normal(3.0, 2.0, seeds), 3.0)
    assert 0.93 <= cover <= 0.97, cover


@pytest.mark.parametrize("seeds", [2, 4, 5])
def test_the_chi_square_interval_of_the_seed_variance_covers_it_at_least_nominally(seeds):
    """Table III's variance of 2-5 seeds x 20 evaluations, true across-seed variance 4: the
    interval is exact where each seed keeps one offset, conservative where every
    evaluation varies on its own; the point estimate lies inside it."""
    def interval(m):
        v = seed_variance(m)
        lo, hi = S.variance_interval(v, len(m))
        assert lo < v < hi
        return lo, hi
    offset = _coverage(interval, lambda rng: rng.normal(0, 2, (seeds, 1)) + np.zeros(20), 4.0)
    assert 0.93 <= offset <= 0.97, offset
    noise = _coverage(interval, lambda rng: rng.normal(0, 2, (seeds, 20)), 4.0, n_sim=500)
    assert noise >= 0.97, noise


def test_the_peak_interval_covers_a_distinct_peak_and_says_where_a_plateau_biases_it():
    """5 seeds x 30 evaluations: a curve with one clear peak (the others are 10 standard
    errors below) is covered at the nominal rate; a flat plateau is not, since the highest
    of 30 tied seed means is biased up (the docstring's caveat)."""
    peak = np.r_[np.zeros(15), 10.0, np.zeros(14)]
    cover = _coverage(S.peak_interval, lambda rng: rng.normal(peak, 2.0, (5, 30)), 10.0)
    assert 0.93 <= cover <= 0.97, cover
    flat = _coverage(S.peak_interval, lambda rng: rng.normal(0, 2.0, (5, 30)), 0.0, n_sim=500)
    assert flat < 0.8, flat


def test_a_cell_interval_is_none_under_two_seeds_and_a_point_where_the_seeds_agree():
    assert all(np.isnan(S.mean_interval([4.0])))
    assert S.mean_interval([1000.0] * 5) == (1000.0, 1000.0)
    assert all(np.isnan(S.variance_interval(1.0, 1)))


def test_welch_interval_takes_an_arm_of_identical_seeds_as_data_without_a_warning():
    held = np.full(5, 1000.0)  # InvertedPendulum's seeds all at 1000
    other = np.array([990.0, 1000.0, 960.0, 1000.0, 980.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lo, hi = S.welch_interval(other, held)
        rlo, rhi = S.welch_interval(held * 0.5, held, "ratio")
    # with one arm's variance 0, Welch's interval is the other arm's one-sample t-interval
    one = stats.ttest_1samp(other - 1000.0, 0.0).confidence_interval()
    assert (lo, hi) == pytest.approx((one.low, one.high))
    assert rlo == pytest.approx(0.5) and rhi == pytest.approx(0.5)
