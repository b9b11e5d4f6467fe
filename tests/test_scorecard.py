"""The scorecard's statistics and verdicts, on matrices whose answer is known."""

import numpy as np
import pandas as pd
import pytest

from bcda import scorecard as sc


def _arm(mean, n_seeds=5, n_evals=40, sd=1.0, seed=0):
    rng = np.random.default_rng(seed)
    return mean + sd * rng.standard_normal((n_seeds, n_evals))


def test_compare_separates_clearly_different_arms_and_not_equal_ones():
    better, worse = _arm(10.0, seed=1), _arm(0.0, seed=2)
    v, lo, hi, p = sc.compare(better, worse, sc.final_return, "diff")
    assert lo > 0 and hi > lo and v == pytest.approx(sc.final_return(better) - sc.final_return(worse))
    assert p == pytest.approx(2 / 252)  # every seed of one arm above every seed of the other
    assert sc._verdict(p, v, 0.0, "higher") == "yes"
    assert sc._verdict(p, -v, 0.0, "higher") == "no"
    # the same seeds in another order: no difference, nothing to reject
    a = _arm(5.0, sd=20, seed=3)
    v, lo, hi, p = sc.compare(a, a[[1, 2, 3, 4, 0]], sc.final_return, "diff")
    assert v == pytest.approx(0.0, abs=1e-9) and p > 0.9
    assert lo < 0 < hi and sc._verdict(p, v, 0.0, "higher") == "inconclusive"


def test_ratio_interval_and_lower_is_better():
    fast, slow = np.full((5, 1), 30.0) + _arm(0, n_evals=1, seed=5), np.full((5, 1), 100.0)
    v, lo, hi, p = sc.compare(fast, slow, lambda m: float(m.mean()), "ratio",
                              per_seed=lambda m: m[:, 0])
    assert 0.25 < lo <= v <= hi < 0.35
    assert sc._verdict(p, v, 1.0, "lower") == "yes"


def test_a_variance_ratio_has_a_permutation_p_value_and_no_welch_interval():
    a, b = _arm(0.0, n_seeds=5, sd=2.0, seed=6), _arm(0.0, n_seeds=5, sd=1.0, seed=7)
    v, lo, hi, p = sc.compare(a, b, sc.seed_variance, "ratio")
    assert v == pytest.approx(sc.seed_variance(a) / sc.seed_variance(b))
    assert np.isnan(lo) and np.isnan(hi) and 0 < p <= 1


def test_early_and_final_return_read_the_right_ends():
    m = np.tile(np.arange(40.0), (3, 1))
    assert sc.early_return(m) == pytest.approx(np.arange(10).mean())
    assert sc.final_return(m) == pytest.approx(np.arange(30, 40).mean())


def test_a_comparison_needs_two_seeds_per_arm():
    v, lo, hi, p = sc.compare(_arm(1, n_seeds=1), _arm(0), sc.final_return, "diff")
    assert np.isfinite(v) and np.isnan(lo) and np.isnan(hi) and np.isnan(p)
    assert sc._verdict(p, v, 0.0, "higher") == "missing"


def test_summary_folds_rows_into_one_verdict_per_claim():
    card = pd.DataFrame({"claim": ["speed-ddpg"] * 3 + ["accuracy-ddpg"] * 2 + ["time-ddpg"] * 2,
                         "verdict": ["yes", "yes", "yes", "yes", "inconclusive", "no",
                                     "missing"]})
    got = sc.summary(card).set_index("claim")["verdict"]
    assert got["speed-ddpg"] == "holds"
    assert got["accuracy-ddpg"] == "partly holds"  # 'several tasks': one yes is not enough
    assert got["time-ddpg"] == "not measured"
    assert got["lambda"] == "not measured"  # no row at all
    card = pd.DataFrame({"claim": ["sac", "sac"], "verdict": ["inconclusive", "no"]})
    assert sc.summary(card).set_index("claim").loc["sac", "verdict"] == "does not hold"


def test_scorecard_on_an_empty_data_dir_is_all_missing(tmp_path):
    card = sc.scorecard(tmp_path)
    assert len(card) == 37 + 14 and set(card["verdict"]) == {"missing"}
    assert set(sc.summary(card)["verdict"]) == {"not measured"}
    # the paper's own ratios come from its tables, not from typing
    assert card.set_index(["claim", "setting"]).loc[("time-ddpg", "INP"), "paper"] == \
        pytest.approx(429.12 / 1324.22)


def test_per_step_rows_read_the_benchmark_against_table_ii(tmp_path):
    # DDPG 10 ms per step everywhere; the BCN variants at chosen ratios
    ratios = {"INP": (0.30, 1.02), "HUM": (0.90, 1.20)}
    rows = []
    for task, (default, literal) in ratios.items():
        for variant, r in (("DDPG", 1.0), ("BCDA-DDPG (default)", default),
                           ("BCDA-DDPG (paper-literal)", literal)):
            rows.append({"task": task, "variant": variant, "step_ms": 10.0 * r,
                         "critic": "mlp" if variant == "DDPG" else "v2"})
    (tmp_path / "bench").mkdir()
    csv = tmp_path / "bench" / "steps_7tasks.csv"
    pd.DataFrame(rows).to_csv(csv, index=False)
    # the card reads the rows of its own construction only: none of v1 here
    (tmp_path / "bench" / sc.STEP_FILES[True]).write_text(csv.read_text())
    assert set(sc.scorecard(tmp_path, archive=True).query("claim == 'time-step'")["verdict"]) \
        == {"missing"}
    (tmp_path / "bench" / sc.STEP_FILES[True]).unlink()
    card = sc.scorecard(tmp_path).set_index(["claim", "setting"])
    got = lambda s: card.loc[("time-step", s)]  # noqa: E731
    assert got("INP (default rule)")["verdict"] == "yes"  # 0.30 <= the paper's 0.32
    assert got("INP (default rule)")["ours"] == pytest.approx(0.30)
    assert got("INP (paper-literal rule)")["verdict"] == "inconclusive"  # within 5 % of 1
    assert got("HUM (default rule)")["verdict"] == "partly"  # below 1, above the paper's 0.78
    assert got("HUM (paper-literal rule)")["verdict"] == "no"
    assert got("ANT (default rule)")["verdict"] == "missing"  # not in the file
    # a file written before the critic column holds v1's costs: the fixed card has none
    pd.DataFrame(rows).drop(columns="critic").to_csv(csv, index=False)
    assert set(sc.scorecard(tmp_path).query("claim == 'time-step'")["verdict"]) == {"missing"}
    csv.rename(tmp_path / "bench" / sc.STEP_FILES[True])  # the archived card's file
    old = sc.scorecard(tmp_path, archive=True).set_index(["claim", "setting"])
    assert old.loc[("time-step", "INP (default rule)"), "verdict"] == "yes"


class _FakeCells:
    """Two arms with chosen matrices, stored counts and diverged counts."""

    def __init__(self, arms):
        self.arms = arms  # variant -> (matrix or None, stored, expected, diverged)

    def matrix(self, task, v):
        return self.arms[v][0]

    def stored(self, task, v):
        return self.arms[v][1:3]

    def diverged(self, task, v):
        return self.arms[v][3]

    def untrained(self, task, v):
        return -np.inf  # no arm is as bad as its untrained actor unless a test says so

    def peaks_untrained(self, task, v):
        return False


def test_a_row_is_provisional_until_every_run_is_stored_and_leaves_out_diverged_runs():
    good, base = _arm(10.0, n_seeds=4, seed=1), _arm(0.0, seed=2)
    row = lambda cells: sc._row("speed-ddpg", "INP", "x", cells, "INP", "A", "B",  # noqa: E731
                                sc.final_return, "diff", "higher")
    partial = row(_FakeCells({"A": (good[:1], 1, 5, 0), "B": (base, 5, 5, 0)}))
    assert partial["ours"] == pytest.approx(sc.final_return(good[:1]) - sc.final_return(base))
    assert np.isnan(partial["ci_lo"]) and partial["verdict"] == "missing"
    assert partial["runs"] == "6/10"
    two = row(_FakeCells({"A": (good[:2], 2, 5, 0), "B": (base, 5, 5, 0)}))
    assert two["ci_lo"] > 0 and two["verdict"] == "missing"  # an interval, but no verdict yet
    assert two["p"] == pytest.approx(2 / 21)  # 2 against 5 seeds: no p below 0.095
    # all five stored, one diverged: the verdict is reached on the four ok runs
    done = row(_FakeCells({"A": (good, 5, 5, 1), "B": (base, 5, 5, 0)}))
    assert done["verdict"] == "yes" and done["diverged"] == "1/0" and done["runs"] == "10/10"
    none = row(_FakeCells({"A": (None, 0, 5, 0), "B": (base, 5, 5, 0)}))
    assert np.isnan(none["ours"]) and none["verdict"] == "missing"


def test_seed_variance_of_one_seed_is_undefined_without_a_warning():
    import warnings

    from bcda.results import seed_variance

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(seed_variance(_arm(1.0, n_seeds=1)))
    assert seed_variance(np.array([[0.0, 0.0, 1.0, 3.0], [0.0, 0.0, 3.0, 1.0]])) == pytest.approx(2.0)


def test_table_ii_row_times_runs_of_one_cpu_only(tmp_path):
    from bcda import runner, runs
    from bcda.train import RunResult, provenance

    planned = runner.plan(["fig3"], 100_000, 2, tasks=["INP"])["fig3"]
    # DDPG: 2 runs on "amd" (100 s); BCDA-DDPG: one on "amd" (50 s), one on "xeon" (500 s)
    for run in planned:
        bcn = run.config.critic == "bcn"
        cpu = "xeon" if bcn and run.config.seed == 1 else "amd"
        cpu_s = {"xeon": 500.0, "amd": 50.0 if bcn else 100.0}[cpu]
        timing = {"cpu_s": cpu_s, "wall_s": cpu_s, "steps_done": 100_000,
                  "phases": {"critic": {"cpu_s": 1.0, "calls": 1}}}
        prov = provenance()
        prov = {**prov, "machine": {**prov["machine"], "cpu": cpu}}
        res = RunResult(config=run.config.to_dict(), steps=list(range(500, 100_001, 500)),
                        returns=[1.0] * 200, returns_std=[0.0] * 200, timing=timing,
                        provenance=prov)
        runs.write_result(run.path(tmp_path), res, run.key)
    card = sc.scorecard(tmp_path, seeds=2).set_index(["claim", "setting"])
    row = card.loc[("time-ddpg", "INP")]
    assert row["ours"] == pytest.approx(0.5)  # 50 / 100, not 275 / 100
    assert row["runs"] == "4/4 (timed 1+2: one CPU)"


def test_lower_variance_of_an_arm_that_fails_to_learn_is_hollow_not_yes():
    rng = np.random.default_rng(3)
    # the baseline learns (returns near 4000, seeds spread); the variant fails alike (-500)
    base = 4000.0 + 600.0 * rng.standard_normal((5, 1)) + 50.0 * rng.standard_normal((5, 40))
    failed = -500.0 + 5.0 * rng.standard_normal((5, 40))
    steady = 4000.0 + 5.0 * rng.standard_normal((5, 40))  # learns, and agrees across seeds
    row = lambda a: sc._row("td3-variance", "HCH", "x",  # noqa: E731
                            _FakeCells({"A": (a, 5, 5, 0), "B": (base, 5, 5, 0)}),
                            "HCH", "A", "B", sc.seed_variance, "ratio", "lower")
    assert row(failed)["p"] < 0.05 and row(failed)["verdict"] == "hollow"
    assert row(steady)["verdict"] == "yes"  # a learned, steadier arm keeps its yes
    card = pd.DataFrame({"claim": ["td3-variance"] * 2, "verdict": ["hollow", "no"]})
    summ = sc.summary(card).set_index("claim").loc["td3-variance"]
    assert summ["verdict"] == "does not hold" and summ["rows"] == "2 settings: 1 hollow, 1 no"


def test_a_win_no_better_than_the_untrained_actor_is_hollow():
    base, better = _arm(-20.0, seed=8), _arm(-12.0, seed=9)  # REA-like: both below -11.6

    class Cells(_FakeCells):
        def untrained(self, task, v):
            return -11.6

    row = sc._row("il", "vs Scheme-1", "x", Cells({"A": (better, 5, 5, 0), "B": (base, 5, 5, 0)}),
                  "REA", "A", "B", sc.final_return, "diff", "higher")
    assert row["p"] < 0.05 and row["verdict"] == "hollow"


def test_a_higher_maximum_that_the_untrained_actor_reached_is_hollow_not_yes():
    base = _arm(0.0, seed=4)
    high = _arm(10.0, seed=5)  # clearly higher everywhere, so the bare verdict is yes

    class Cells(_FakeCells):
        def __init__(self, arms, untrained):
            super().__init__(arms)
            self.at_start = untrained

        def peaks_untrained(self, task, v):
            return self.at_start

    row = lambda untrained, must: sc._row(  # noqa: E731
        "accuracy-ddpg", "ANT", "x", Cells({"A": (high, 5, 5, 0), "B": (base, 5, 5, 0)}, untrained),
        "ANT", "A", "B", sc.max_average_reward, "diff", "higher", must_train=must)
    assert row(False, True)["verdict"] == "yes"
    assert row(True, False)["verdict"] == "yes"  # the bare statistic
    assert row(True, True)["verdict"] == "hollow"


def test_peaks_untrained_reads_the_step_of_the_seed_mean_maximum(tmp_path):
    from bcda import runner, runs
    from bcda.train import RunResult, provenance

    planned = runner.plan(["fig3"], 20_000, 2, tasks=["INP"])["fig3"]
    steps = list(range(500, 20_001, 500))
    for run in planned:
        early = run.config.critic == "bcn"  # BCDA peaks at step 1,000, DDPG at the end
        rets = [5.0 if (s == 1000 if early else s == 20_000) else 1.0 for s in steps]
        res = RunResult(config=run.config.to_dict(), steps=steps, returns=rets,
                        returns_std=[0.0] * len(steps),
                        timing={"cpu_s": 1.0, "wall_s": 1.0, "steps_done": 20_000, "phases": {}},
                        provenance=provenance())
        runs.write_result(run.path(tmp_path), res, run.key)
    cells = sc._Cells("fig3", tmp_path, 20_000, 2)
    assert cells.peaks_untrained("INP", "BCDA-DDPG")
    assert not cells.peaks_untrained("INP", "DDPG")
    assert not cells.peaks_untrained("REA", "BCDA-DDPG")  # no run stored


# ------------------------------------------------------------------ the v1 ablation
def test_every_broad_critic_run_of_the_figures_is_on_the_fixed_critic_and_v1_is_archived():
    from bcda.config import BCNConfig
    from bcda.runs import load_spec
    for name in sc.CARD_SPECS:
        now = [r for r in load_spec(name).runs() if r.config.critic == "bcn"]
        old = [r for r in load_spec(name + "_v1").runs() if r.config.critic == "bcn"]
        assert {r.config.bcn.features for r in now} == {BCNConfig().features} != {"v1"}
        assert {r.config.bcn.features for r in old} == {"v1"} and len(old) == len(now)
        mlp = lambda runs: {r.key for r in runs if r.config.critic == "mlp"}  # noqa: E731
        assert mlp(load_spec(name).runs()) == mlp(load_spec(name + "_v1").runs())


def test_the_archived_card_reads_the_v1_runs():
    old = sc.scorecard(archive=True)
    runs = old[old["claim"] != "time-step"]["runs"].str.extract(r"^(\d+)/(\d+)")
    assert len(runs) and (runs[0] == runs[1]).all(), runs  # every run stored
    ba = sc.before_after()
    assert ba["v1 critic"].tolist() == sc.summary(old)["verdict"].tolist()
    assert "does not hold" in set(ba["v1 critic"])


def test_the_ablation_frames_put_v1_beside_the_fixed_critic_without_doubling_the_baseline():
    from bcda import tables
    from bcda.results import SpecResults, construction_curves, rerun_coverage
    c = construction_curves("fig4")
    mlp = c[c["critic"] == "mlp"]
    assert set(mlp["variant"]) == {"TD3"}
    assert not mlp.duplicated(["task", "seed", "step"]).any()
    v1 = c[c["critic"] == "v1"]
    assert set(v1["variant"]) == {"BCDA-TD3, v1"} and set(v1["label"]) == {"BCDA-TD3"}
    # the table's v1 column is the archived figure's final return, by another path
    arch = SpecResults("fig4_v1").curves()
    ref = tables.final_table(arch, ["HCH", "HUM"], ["TD3", "BCDA-TD3"], "TD3")
    t = tables.construction_table({"fig4": c})
    for task in ("HCH", "HUM"):
        assert t.loc[("fig4", task, "BCDA-TD3"), "v1"] == ref.loc[task, "BCDA-TD3 final (ours)"]
        assert t.loc[("fig4", task, "BCDA-TD3"), "MLP baseline"] == ref.loc[task, "TD3 final (ours)"]
    cov = rerun_coverage(list(sc.CARD_SPECS))
    assert cov.loc["all", "v1 stored"] == cov.loc["all", "v1 expected"] == 95
    assert cov.loc["all", "fixed expected"] == 95
    assert cov.drop("all")["fixed expected"].sum() > 95  # figures share runs, counted once


@pytest.mark.parametrize("untrained,ddpg", [(-60.0, -42.0), (985.0, 180.0)],
                         ids=["ddpg-improves", "ddpg-ends-below-the-untrained-actor"])
def test_a_higher_return_scores_higher_on_the_shared_scale(untrained, ddpg):
    """Ant's DDPG ends below its untrained actor (985 against about 180): a scale with 1 at
    DDPG's mean would there score a better return lower, and the IQM, the probability of
    improvement and the profile would count BCDA-DDPG's higher Ant returns as worse."""
    returns = np.sort(np.random.default_rng(0).uniform(-2000, 2000, 50))
    scores = sc.normalised(returns, untrained, ddpg)
    assert np.all(np.diff(scores) > 0)
    assert sc.normalised(untrained, untrained, ddpg) == 0
    assert sc.normalised(ddpg, untrained, ddpg) == (1 if ddpg > untrained else -1)


def test_the_shared_scale_refuses_a_task_without_a_unit():
    """Where DDPG's mean equals the untrained actor's return the scale would divide by zero
    and put inf or NaN into the IQM; it says why instead."""
    with pytest.raises(ValueError, match="no unit"):
        sc.normalised(np.array([1.0, 2.0]), 985.0, 985.0)


def test_the_across_task_numbers_wait_for_runs_instead_of_failing():
    """Before any fixed-critic run is stored, the aggregates are NaN and the profile names
    the arm without a line (the pages build while a rerun is under way)."""
    import matplotlib
    matplotlib.use("Agg")
    from bcda import plots
    agg = sc.aggregates({"DDPG": [], "BCDA-DDPG": []})
    assert len(agg) == 3 and agg.isna().all().all()
    fig = plots.performance_profile({"DDPG": [np.array([0.5, 1.5])], "BCDA-DDPG": []})
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["DDPG", "BCDA-DDPG (no task stored)"]


def test_the_headline_marks_a_partial_number_so_far_and_a_decided_one_not(tmp_path):
    """A claim with a run still missing is 'not measured': its deciding number reads from
    the rows stored so far and must say so; a decided claim's number must not."""
    nan = float("nan")
    card = pd.DataFrame({
        "claim": ["speed-ddpg", "speed-ddpg", "sac"], "setting": ["INP", "REA", "HCH"],
        "statistic": ["early return"] * 3, "verdict": ["yes", "missing", "no"],
        "ours": [126.0, nan, -3.0], "ci_lo": [100.0, nan, -4.0], "ci_hi": [150.0, nan, -2.0],
        "p": [0.01, nan, 0.02]})
    lines = sc.headline(card, tmp_path).set_index("claim")
    assert lines.loc["speed-ddpg", "verdict"] == "not measured"
    assert lines.loc["speed-ddpg", "deciding number"] == "so far, INP: 126 [100, 150]"
    assert lines.loc["sac", "verdict"] == "does not hold"
    assert lines.loc["sac", "deciding number"].startswith("HCH: ")
    assert lines.loc["lambda", "deciding number"] == "—"


def test_the_ablation_sentence_names_only_the_stored_fixed_critic_cells():
    from bcda import tables
    idx = pd.MultiIndex.from_tuples([("fig3", "INP", "BCDA-DDPG"), ("fig3", "DIN", "BCDA-DDPG"),
                                     ("fig3", "REA", "BCDA-DDPG"), ("fig4", "HCH", "BCDA-TD3")],
                                    names=["figure", "task", "variant"])
    t = pd.DataFrame({"v1": [388.0, 156.0, -62.6, -503.0], "v2": [917.0, np.nan, -7.79, np.nan],
                      "MLP baseline": [1000.0, 9122.0, -4.67, 3628.0]}, index=idx)
    got = tables.construction_sentence(t, {"fig3": "BCDA-DDPG", "fig4": "BCDA-TD3"})
    assert got == "BCDA-DDPG ends at **917** on INP (1,000) and **-7.79** on REA (-4.67)."
    assert tables.construction_sentence(t, {"fig4": "BCDA-TD3"}) == "no run is stored yet."


def test_the_tasks_where_ddpg_falls_are_those_it_scores_below_zero_on():
    """The pages name the tasks where the shared scale puts DDPG at -1; on the stored runs
    they are exactly the tasks whose normalised DDPG mean is negative."""
    falls = sc.reference_falls()
    finals = sc.normalised_finals()
    f3 = sc._Cells("fig3", sc.DATA, 100_000, 5)
    tasks = [t for t in f3.res.spec.tasks
             if f3.matrix(t, "DDPG") is not None and f3.matrix(t, "BCDA-DDPG") is not None]
    negative = [sc.TASKS[t].split("-v")[0] for t, x in zip(tasks, finals["DDPG"]) if x.mean() < 0]
    both = {sc.TASKS[t].split("-v")[0] for t in tasks}
    assert falls and set(falls) & both == set(negative)
