"""The book's notebooks: paired files in sync, parameters validated, papermill end to end."""

import json
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot  # noqa: E402

import jupytext
import nbformat
import numpy as np
import pandas as pd
import papermill
import pytest

from bcda import nbparams, plots, tables
from bcda import runner, runs
from bcda.config import ConfigError

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ["fig3_ddpg", "table1_max_reward", "table2_training_time", "fig4_td3", "fig5_sac",
             "fig6_lambda", "fig7_ensemble_dropout", "fig8_incremental"]
SHARED = {"tasks", "seeds", "steps", "data_dir", "out_dir", "run_missing", "allow_partial",
          "overrides"}
DIAGNOSTICS = "bcn_diagnostics"  # reads data/diagnostics/, not the runner's runs
EVERY = NOTEBOOKS + [DIAGNOSTICS, "scorecard", "provenance", "performance",
                     "critic_capability", "v1_ablation"]  # all committed
QUICK = {"learning_starts": "100", "eval_every": "100", "eval_episodes": "2",
         "batch_size": "64", "hidden": "32,32"}


def _cells(nb, kind):
    return [(c.source.strip(), sorted(c.metadata.get("tags", []))) for c in nb.cells
            if c.cell_type == kind]


# ------------------------------------------------------------------ pairs and parameters
@pytest.mark.parametrize("name", EVERY)
def test_notebook_and_its_py_pair_have_the_same_cells(name):
    ipynb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    py = jupytext.read(ROOT / "notebooks" / f"{name}.py")
    assert ipynb.metadata["jupytext"]["formats"] == "ipynb,py:percent"
    assert _cells(ipynb, "code") == _cells(py, "code"), (
        f"{name}.ipynb and {name}.py differ: run `jupytext --sync notebooks/{name}.ipynb`")
    assert _cells(ipynb, "markdown") == _cells(py, "markdown")


@pytest.mark.parametrize("name", EVERY)
def test_every_glue_key_of_a_committed_notebook_is_unique(name):
    """myst-nb warns on a repeated glue key and the book builds with -W, so a duplicate fails
    the build, an hour into CI; this finds it in the stored outputs in a second."""
    nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    keys = [o["metadata"]["scrapbook"]["name"] for c in nb.cells if c.cell_type == "code"
            for o in c.outputs if "scrapbook" in o.get("metadata", {})]
    assert keys, "no glued values: the notebook is not executed"
    assert len(keys) == len(set(keys)), sorted({k for k in keys if keys.count(k) > 1})


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_parameters_cell_is_tagged_commented_and_readable_by_papermill(name):
    path = ROOT / "notebooks" / f"{name}.ipynb"
    nb = nbformat.read(path, as_version=4)
    tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1
    lines = [ln for ln in tagged[0].source.splitlines() if ln.strip()]
    assert all("  # " in ln for ln in lines), "every parameter needs a comment"
    found = papermill.inspect_notebook(str(path))  # fails to see a line with '=' in its comment
    assert SHARED <= set(found), SHARED - set(found)
    assert all(found[k]["help"] for k in found)
    plotting = [c.source for c in nb.cells if c.cell_type == "code" and "save_figure(" in c.source]
    assert all(s.strip().endswith("plt.show()") for s in plotting)


def test_diagnostics_parameters_cell_is_tagged_commented_and_readable_by_papermill():
    path = ROOT / "notebooks" / f"{DIAGNOSTICS}.ipynb"
    nb = nbformat.read(path, as_version=4)
    tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1
    assert all("  # " in ln for ln in tagged[0].source.splitlines() if ln.strip())
    found = papermill.inspect_notebook(str(path))
    assert {"data_dir", "out_dir"} <= set(found) and all(found[k]["help"] for k in found)
    plotting = [c.source for c in nb.cells if c.cell_type == "code" and "save_figure(" in c.source]
    assert plotting and all(s.strip().endswith("plt.show()") for s in plotting)


# ------------------------------------------------------------------ validators
@pytest.mark.parametrize("value,expected", [
    (2**-20, [2**-20]), ("2**-20", [2**-20]), (" 2 ** -30 ", [2**-30]), ("1e-6", [1e-6]),
    (3, [3.0]), ([2**-20, "2**-30"], [2**-20, 2**-30]), ("[2**-20, 2**-30]", [2**-20, 2**-30]),
    ("2**-20,2**-40", [2**-20, 2**-40]), (["2**-20", "2**-20"], [2**-20])])
def test_lam_list_accepts_numbers_powers_of_two_and_lists(value, expected):
    assert nbparams.lam_list(value) == expected


@pytest.mark.parametrize("bad", ["__import__('os').system('id')", "nan", "-1", "0", "inf", "",
                                 "[]", "[2**-20, nan]", "2**-20; 1", float("nan"), -1.0, None,
                                 True, [[2**-20]], {"lam": 1}, "[__import__('os')]"])
def test_lam_list_rejects_naming_lam(bad):
    with pytest.raises(ConfigError, match="^lam: "):
        nbparams.lam_list(bad)


def test_lam_outside_the_spec_is_refused_with_the_values_it_has():
    spec = runs.load_spec("fig6")
    assert nbparams.lam_variants(spec, "2**-20") == ["lam=2**-20"]
    assert nbparams.lam_variants(spec, [2**-20, 2**-40]) == ["lam=2**-40", "lam=2**-20"]
    with pytest.raises(ConfigError, match=r"^lam: 2\*\*-25 is not in spec fig6"):
        nbparams.lam_variants(spec, "2**-25")


def test_other_validators():
    fig3, fig8 = runs.load_spec("fig3"), runs.load_spec("fig8")
    assert nbparams.task_list(None, fig3) == list(fig3.tasks)
    assert nbparams.task_list("[HUM, 'inp']", fig3) == ["INP", "HUM"]
    assert nbparams.task_list("Reacher-v5", fig3) == ["REA"]
    assert nbparams.scheme_list("[3, 1]") == [3, 1] and nbparams.scheme_list(2) == [2]
    assert len(nbparams.scheme_variants(fig8, [1, 3])) == 2
    assert nbparams.seeds_count("5") == 5 and nbparams.steps_count("100_000") == 100_000
    assert nbparams.boolean("run_missing", "False") is False
    assert nbparams.overrides_dict('{"hidden": "32,32"}') == {"hidden": "32,32"}
    for call, name in [(lambda: nbparams.task_list("HCH", runs.load_spec("fig6")), "tasks"),
                       (lambda: nbparams.scheme_list(5), "scheme"),
                       (lambda: nbparams.scheme_list("1; 2"), "scheme"),
                       (lambda: nbparams.seeds_count(0), "seeds"),
                       (lambda: nbparams.seeds_count(True), "seeds"),
                       (lambda: nbparams.steps_count("1e5"), "steps"),
                       (lambda: nbparams.boolean("allow_partial", "maybe"), "allow_partial"),
                       (lambda: nbparams.overrides_dict("hidden=32"), "overrides")]:
        with pytest.raises(ConfigError, match=f"^{name}: "):
            call()


# ------------------------------------------------------------------ plots
def _curve(task, variant, seed, n, status="ok"):
    steps = np.arange(1, n + 1) * 100
    ret = np.linspace(0, 10, n) + seed
    return pd.DataFrame({"task": task, "variant": variant, "seed": seed, "step": steps,
                         "return": ret, "smoothed": ret, "status": status})


def test_diverged_runs_are_drawn_and_counted_and_empty_panels_named(capsys):
    curves = pd.concat([_curve("INP", "A", 0, 10), _curve("INP", "A", 1, 10),
                        _curve("INP", "A", 2, 4, "diverged"), _curve("INP", "B", 0, 10)])
    fig = plots.learning_curves(curves, ["INP", "REA"], titles={"REA": "(b) REA"})
    out = capsys.readouterr().out
    assert out == "no stored runs, so not drawn: (b) REA\n"
    (ax,) = fig.axes
    (legend,) = fig.legends  # one legend for the figure, below its only panel
    assert [t.get_text() for t in legend.get_texts()] == ["A", "B"]
    assert [t.get_text() for t in ax.texts] == ["A: 2 in band, 1 diverged (×)"]
    fig_c = plots.learning_curves(curves, ["INP"], lines=["A", "C"])
    assert fig_c.axes[0].texts[0].get_text().endswith("C: no run stored yet")
    fig_p = plots.learning_curves(curves, ["INP"], lines=["A", "C"], planned={"INP": ["A"]})
    assert "C:" not in fig_p.axes[0].texts[0].get_text()  # C is not meant for this panel
    matplotlib.pyplot.close(fig_c), matplotlib.pyplot.close(fig_p)
    assert ax.xaxis.get_major_formatter()(100_000, 0) == "100k"
    stats = tables.cell_stats(curves, lambda m: float(m.max()), intervals=False)
    with pytest.raises(ValueError, match="no interval is defined"):  # not in tables.INTERVALS
        tables.cell_stats(curves, lambda m: float(m.max()))
    assert stats.set_index("variant").loc["A", ["ok", "not_ok"]].tolist() == [2, 1]
    assert plots.learning_curves(curves, ["REA"]) is None
    # an interval where one was computed, "" where none (one seed) or the cell is absent
    ci = pd.DataFrame({"ci_lo": [1.234, np.nan], "ci_hi": [5.678, np.nan]}, index=["A", "B"])
    assert tables.ci_text(ci, ["A", "B", "C"]) == ["[1.2, 5.7]", "", ""]
    assert tables.ci_text(ci, ["A"], digits=2) == ["[1.23, 5.68]"]
    matplotlib.pyplot.close(fig)


def test_panels_of_one_tasks_variants_take_their_overlay_colours():
    curves = pd.concat([_curve("INP", v, 0, 10) for v in ("A", "B", "C")])
    panels = plots.learning_curves(curves, ["A", "B", "C"], panel_by="variant")
    overlay = plots.learning_curves(curves, ["INP"], lines=["A", "B", "C"])
    by_panel = [ax.lines[0].get_color() for ax in panels.axes if ax.lines]
    assert by_panel == [ln.get_color() for ln in overlay.axes[0].lines]
    assert len(set(by_panel)) == 3
    assert not panels.legends  # the panel titles name the lines
    matplotlib.pyplot.close(panels), matplotlib.pyplot.close(overlay)


def test_a_one_panel_figure_is_drawn_wide_enough_to_read_at_the_pages_width():
    curves = pd.concat([_curve("REA", v, 0, 10) for v in ("A", "B", "C", "D")])
    fig = plots.learning_curves(curves, ["REA"])
    assert fig.get_size_inches()[0] >= 7  # a 4.4-inch panel shows at half the page's width
    matplotlib.pyplot.close(fig)


def test_the_probe_figure_colours_its_highlighted_arms_and_greys_the_rest():
    arms = [f"arm {k}" for k in range(6)]
    curves = pd.DataFrame({"arm": np.repeat(arms, 2), "step": [500, 1000] * 6,
                           "return": np.arange(1.0, 13.0)})
    fig = plots.probe_curves_figure({"DIN": curves, "REA": curves}, ["arm 4", "arm 1", "gone"])
    colours = [matplotlib.colors.to_hex(ln.get_color()) for ln in fig.axes[0].lines]
    assert len(set(colours)) == 3 and colours.count(matplotlib.colors.to_hex("0.6")) == 4
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["arm 4", "arm 1", "the other 4 broad-critic arms (table below)"]
    matplotlib.pyplot.close(fig)


def test_spread_table_answers_within_above_below_and_so_far():
    base = [_curve(t, "B", k, 10) for t in ("X", "Y", "Z") for k in (0, 1, 2)]  # finals 10-12
    broad = [_curve("X", "A", 0, 10), _curve("X", "A", 1, 10),  # mean 10.5: within
             _curve("Y", "A", 5, 10),  # 15: above
             _curve("Z", "A", 0, 10), _curve("Z", "A", 1, 4, "diverged")]  # one diverged: no
    curves = pd.concat(base + broad)
    got = tables.spread_table(curves, ["X", "Y", "Z", "W"], "A", "B", seeds=2,
                              learning_starts=100)
    assert got["within the spread"].tolist() == ["yes", "above (so far)", "no", "not measured"]
    assert got.loc["X", "B seeds, lowest"] == 10 and got.loc["X", "B seeds, highest"] == 12
    assert got.loc["Z", "A runs"] == "2 of 2, 1 diverged"
    low = pd.concat(base + [_curve("X", "A", 0, 10).assign(smoothed=9.0)])
    got = tables.spread_table(low, ["X"], "A", "B", seeds=1, learning_starts=100)
    assert got.loc["X", "within the spread"] == "no"
    # an untrained actor that scores above both learners (Ant: standing still) makes a yes hollow
    still = pd.concat([c.assign(**{"return": np.where(c["step"] == 100, 50.0, c["return"])})
                       for c in base[:3] + broad[:2]])
    got = tables.spread_table(still, ["X"], "A", "B", seeds=2, learning_starts=100).loc["X"]
    assert got["untrained actor"] == 50.0
    assert got["within the spread"] == "yes, below the untrained actor"
    assert tables.spread_table(curves, ["X"], "A", "B", seeds=2,
                              learning_starts=100).loc["X", "untrained actor"] < 10


def test_spread_answered_counts_only_the_tasks_whose_seeds_are_all_in():
    spread = pd.DataFrame({"within the spread": [
        "no", "yes (so far)", "yes, below the untrained actor", "not measured", "above", "no"]},
        index=["INP", "DIN", "REA", "PUS", "ANT", "HCH"])
    got = tables.spread_answered(spread, "DDPG", {"INP": "InvertedPendulum-v5", "REA": "Reacher-v5"})
    assert got == {"tasks": 6, "complete": 4,
                   "complete_names": "InvertedPendulum, Reacher, ANT and HCH",
                   "complete_answers": "below DDPG's lowest seed on 2, above the spread on 1"
                                       " and within the spread but below the untrained actor"
                                       " on 1 of them"}
    none = tables.spread_answered(spread.iloc[[1, 3]], "DDPG")
    assert none["complete"] == 0 and none["complete_names"] == "none"
    assert none["complete_answers"] == "none yet"
    answers = {rows: tables.spread_answered(spread.iloc[list(rows)], "TD3")["complete_answers"]
               for rows in ((0, 5), (2,))}
    assert answers == {(0, 5): "below TD3's lowest seed on both",
                       (2,): "within the spread but below the untrained actor on it"}
    hollow = spread.iloc[[4]].assign(**{"within the spread": "above" + tables.HOLLOW})
    assert tables.spread_answered(hollow, "DDPG")["complete_answers"] == (
        "above the spread but below the untrained actor on it")
    with pytest.raises(ValueError, match="cannot read"):
        tables.spread_answered(spread.iloc[[0]].assign(**{"within the spread": "maybe"}), "DDPG")
    four = spread.iloc[[0, 1, 5, 4]].assign(**{"within the spread": "no"})
    assert tables.spread_answered(four, "SAC")["complete_answers"] == "below SAC's lowest seed on all 4"


def test_time_stats_name_the_malloc_settings_behind_each_mean():
    runs = pd.DataFrame({"task": "INP", "variant": ["A", "A", "A", "B"],
                         "status": ["ok", "ok", "diverged", "ok"], "cpu_s": [10.0, 20.0, 1.0, 5.0],
                         "allocator": ["default", "keep freed", "keep freed", "keep freed"]})
    t = tables.time_stats(runs).set_index("variant")
    assert t.loc["A", "mean"] == 15.0 and t.loc["A", "allocator"] == "default, keep freed"
    assert t.loc["B", "allocator"] == "keep freed"
    older = tables.time_stats(runs.drop(columns="allocator")).set_index("variant")
    assert older.loc["A", "allocator"] == "default"  # runs stored before the setting


def test_run_counts_take_seeds_from_the_returns_and_timed_runs_from_the_times():
    # A: 5 seeds behind its returns, only 2 of them timed (the others on another CPU)
    stats = pd.DataFrame({"variant": ["A", "B"], "ok": [5, 3], "not_ok": [0, 1]}).set_index("variant")
    times = pd.DataFrame({"variant": ["A", "B"], "ok": [2, 3], "cpu": ["amd", "amd"],
                          "bcn_path": ["fused", "reference"]}).set_index("variant")
    c = tables.run_counts(stats, times, ["A", "B", "C"], path=True)
    assert c.loc["A", ["ok", "not_ok", "timed", "timing CPU", "path"]].tolist() == [5, 0, 2, "amd", "fused"]
    assert c.loc["B", ["ok", "not_ok", "timed"]].tolist() == [3, 1, 3]
    assert c.loc["C", ["ok", "not_ok", "timed", "timing CPU", "path"]].tolist() == [0, 0, 0, "", ""]
    assert "path" not in tables.run_counts(stats, times, ["A"])


def test_time_stats_compare_run_times_on_one_cpu_per_task():
    # INP: A has 2 runs on "amd" and 3 on "xeon", B 5 on "amd": only "amd" has both arms
    runs = pd.DataFrame({"task": "INP", "variant": list("AAAAABBBBB"), "status": "ok",
                         "cpu": ["amd"] * 2 + ["xeon"] * 3 + ["amd"] * 5,
                         "cpu_s": [10.0, 20.0, 50.0, 50.0, 50.0] + [4.0] * 5})
    runs = pd.concat([runs, runs.assign(task="REA", cpu="xeon")])  # REA: all on "xeon"
    t = tables.time_stats(runs).set_index(["task", "variant"])
    assert t.loc[("INP", "A"), ["mean", "ok", "other_cpu", "cpu"]].tolist() == [15.0, 2, 3, "amd"]
    assert t.loc[("INP", "B"), ["ok", "other_cpu"]].tolist() == [5, 0]
    assert t.loc[("REA", "A"), ["mean", "ok", "other_cpu", "cpu"]].tolist() == [36.0, 5, 0, "xeon"]
    assert tables.time_stats(runs.drop(columns="cpu")).loc[0, "ok"] == 5  # one CPU: all timed


def test_update_spread_compares_one_configs_update_phases_across_its_runs():
    # A: three runs on "amd", one of them under another allocator (a group of its own); B: one
    runs = pd.DataFrame({"task": "INP", "variant": list("AAAB"), "status": "ok", "cpu": "amd",
                         "cpu_s": 99.0, "critic_cpu_s": [10.0, 15.0, 40.0, 5.0],
                         "actor_cpu_s": [2.0, 3.0, 1.0, 1.0],
                         "allocator": ["keep freed", "keep freed", "default", "keep freed"],
                         "bcn_path": "-"})
    got = tables.update_spread(runs)
    assert got.index.tolist() == [("INP", "A")]  # B's one run compares with nothing
    assert got.loc[("INP", "A")].tolist() == [2, 1.5]  # (15 + 3) / (10 + 2)
    assert tables.update_spread(runs.assign(status="diverged")).empty
    other_code = runs.assign(commit=["a", "b", "a", "a"])  # run 2 is another commit's
    assert tables.update_spread(other_code).empty


def test_side_by_side_puts_ours_next_to_the_paper():
    ours = pd.DataFrame({"DDPG": [999.0]}, index=pd.Index(["INP"], name="task"))
    t = tables.side_by_side(ours, tables.PAPER_TABLE1.loc[["INP", "DIN"]], ["DDPG"])
    assert list(t.columns) == ["DDPG (ours)", "DDPG (paper)", "DDPG (ours - paper)"]
    assert t.loc["INP"].tolist() == [999.0, 1000.0, -1.0] and np.isnan(t.loc["DIN", "DDPG (ours)"])
    assert tables.PAPER_TABLE3.loc["lam=2**-20", "%"] == pytest.approx(-45.88, abs=0.01)
    assert tables.PAPER_TABLE3.loc["lam=2**-40", "%"] == pytest.approx(57.59, abs=0.01)



def _cell(task, variant, seed, returns, status="ok"):
    r = np.asarray(returns, float)
    return pd.DataFrame({"task": task, "variant": variant, "seed": seed,
                         "step": np.arange(1, len(r) + 1) * 100, "return": r, "smoothed": r,
                         "status": status})


def test_table1_marks_an_untrained_peak_and_whether_the_intervals_separate():
    # INP: DDPG climbs to ~1000; BCDA-DDPG peaks at step 100, before learning_starts = 200
    up, down = np.linspace(100, 1000, 5), np.r_[50.0, 10, 10, 10, 10]
    curves = pd.concat([_cell("INP", "DDPG", s, up + s) for s in range(3)]
                       + [_cell("INP", "BCDA-DDPG", s, down + s) for s in range(3)]
                       + [_cell("INP", "BCDA-DDPG", 3, down, "diverged")])
    literal = _cell("INP", "BCDA-DDPG (paper-literal)", 0, down)  # one seed: no interval
    full, compact, sign, ours, peak = tables.table1(
        pd.concat([curves, literal]), ["INP"], ["DDPG", "BCDA-DDPG", "BCDA-DDPG (paper-literal)"],
        learning_starts=200)
    assert ours.loc["INP", "DDPG"] == pytest.approx(1001.0) and peak.loc["INP", "DDPG"] == 500
    assert full.loc["INP", "BCDA-DDPG peak step (ours)"] == "100 (untrained)"
    assert full.loc["INP", "DDPG peak step (ours)"] == "500"
    assert full.loc["INP", ["BCDA-DDPG ok", "BCDA-DDPG not_ok"]].tolist() == [3, 1]
    assert sign.loc["INP", "95% CIs overlap (ours)"] == "no"
    assert sign.loc["INP", "BCDA - DDPG (ours)"] == pytest.approx(51.0 - 1001.0)
    assert list(compact.columns) == ["DDPG: paper", "DDPG: ours [95 % CI]", "BCDA-DDPG: paper",
                                     "BCDA-DDPG: ours [95 % CI]",
                                     "BCDA-DDPG (paper-literal): ours [95 % CI]",
                                     "BCDA-DDPG: peak step"]


def test_variants_table_divides_one_variant_by_the_other_and_table3_compares_with_its_base():
    # A's seeds spread 0, 10, 20 around the curve, B's 0, 1, 2: variance ratio 1/100
    curves = pd.concat([_cell("INP", v, s, np.full(10, 100.0) + k * s)
                        for v, k in (("A", 10), ("B", 1)) for s in range(3)])
    runs = pd.DataFrame({"task": "INP", "variant": ["A"] * 3 + ["B"] * 3, "status": "ok",
                         "cpu_s": [10.0] * 3 + [30.0] * 3})
    table, values = tables.variants_table(curves, runs, ["A", "B"], intervals=False,
                                          ratio=("B", "A", "B / A"))
    assert values.loc["A", "var"] == pytest.approx(100.0) and values.loc["B", "var"] == pytest.approx(1.0)
    assert table.loc["B / A", "seed variance, 2nd half"] == pytest.approx(0.01)
    assert table.loc["B / A", "training time (s)"] == pytest.approx(3.0)
    assert table.loc["B / A", "ok"] == "" and table.loc["A", "ok"] == 3
    lam = pd.concat([curves.assign(variant=curves["variant"].map({"A": "lam=2**-30", "B": "lam=2**-20"}))])
    t3, compact, ours = tables.table3(lam, runs.assign(variant=runs["variant"].map(
        {"A": "lam=2**-30", "B": "lam=2**-20"})), ["lam=2**-30", "lam=2**-20"])
    assert ours.loc["lam=2**-20", "%"] == pytest.approx(-99.0) and np.isnan(ours.loc["lam=2**-30", "%"])
    assert t3.loc["lam=2**-20", "% (paper)"] == pytest.approx(-45.88, abs=0.01)
    # the page's view: a few columns, the variance's chi-square interval (2 df) in its cell
    assert list(compact.columns) == ["seeds", "time (s): ours", "time (s): paper",
                                     "variance: ours [95 % CI]", "variance: paper",
                                     "change %: ours", "change %: paper", "change %: paper's text"]
    assert compact.loc["lam=2**-30", "variance: ours [95 % CI]"] == "100 [27.1, 3,950]"
    assert compact.loc["lam=2**-20", ["change %: ours", "change %: paper's text"]].tolist() == [
        "-99.0", "-18.1"]


def test_maximum_steps_tells_the_untrained_maximum_from_the_trained_one():
    curves = pd.concat([_cell("REA", "S", s, [-5.0, -9, -8, -6, -7] ) for s in range(2)])
    when = tables.maximum_steps(curves, ["S", "absent"], learning_starts=200, il_step=300)
    assert when.loc["S"].tolist() == [-5.0, 100, -5.0, -6.0]
    assert when.loc["absent"].isna().all()
    assert tables.first_at_least(curves, "S", -6.5).tolist() == [100, 100]

# ------------------------------------------------------------------ papermill end to end
def _papermill(out_nb, *args, cwd):
    return subprocess.run([sys.executable, "-m", "papermill", "--no-progress-bar",
                           str(ROOT / "notebooks" / "fig6_lambda.ipynb"), str(out_nb), *args],
                          capture_output=True, text=True, cwd=cwd, timeout=120)


@pytest.fixture(scope="module")
def fake_data(tmp_path_factory):
    """The lam=2**-20 runs of fig6, trained by the runner with quick settings."""
    data = tmp_path_factory.mktemp("data")
    planned = runner.plan(["fig6"], 300, 2, overrides=QUICK)
    todo, _ = runner.unique_todo({"fig6": [r for r in planned["fig6"] if r.label == "lam=2**-20"]},
                             data)
    runner.check_data_dir(data)
    assert len(runner.execute(todo, data, workers=2, progress=False)) == 2
    return data


def test_papermill_runs_fig6_with_a_lam_string_and_writes_figures_and_tables(fake_data, tmp_path):
    out = tmp_path / "art"
    p = _papermill(tmp_path / "out.ipynb", "-p", "lam", "2**-20", "-p", "data_dir", str(fake_data),
                   "-p", "out_dir", str(out), "-p", "steps", "300", "-p", "seeds", "2",
                   "-p", "allow_partial", "False", "-y", json.dumps({"overrides": QUICK}),
                   cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    files = {f.name for f in out.iterdir()}
    assert {"fig6_panels.png", "fig6_panels.svg", "fig6_overlay.png", "table3.csv"} <= files
    t3 = pd.read_csv(out / "table3.csv", index_col=0)
    assert list(t3.index) == ["lam=2**-20"] and np.isfinite(t3.loc["lam=2**-20", "variance (ours)"])
    assert t3.loc["lam=2**-20", "ok"] == 2 and t3.loc["lam=2**-20", "timed"] == 2
    text = (tmp_path / "out.ipynb").read_text()
    assert "2 of 2 selected runs stored" in text and "MISSING" not in text


def test_papermill_with_run_missing_trains_the_missing_runs_and_caches_them(tmp_path):
    data, out = tmp_path / "data", tmp_path / "art"
    args = ["-p", "lam", "2**-20", "-p", "data_dir", str(data), "-p", "out_dir", str(out),
            "-p", "steps", "300", "-p", "seeds", "1", "-p", "run_missing", "True",
            "-p", "allow_partial", "False", "-p", "workers", "1",
            "-y", json.dumps({"overrides": QUICK})]
    p = _papermill(tmp_path / "out.ipynb", *args, cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    runs = sorted((data / "runs").glob("INP-ddpg-bcn-s0-*.json"))
    assert len(runs) == 1 and (out / "table3.csv").is_file()
    assert "1 of 1 selected runs stored" in (tmp_path / "out.ipynb").read_text()
    stamp = runs[0].stat().st_mtime_ns
    p = _papermill(tmp_path / "again.ipynb", *args, cwd=tmp_path)  # cached: nothing retrained
    assert p.returncode == 0 and runs[0].stat().st_mtime_ns == stamp


def test_papermill_without_allow_partial_fails_listing_missing_runs(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    p = _papermill(tmp_path / "out.ipynb", "-p", "data_dir", str(empty), "-p", "out_dir",
                   str(tmp_path / "art"), "-p", "allow_partial", "False", cwd=tmp_path)
    assert p.returncode != 0
    msg = p.stderr
    assert "ResultsError" in msg and "15 of 15 selected runs missing" in msg
    names = [r.name for r in runs.load_spec("fig6").runs(100_000, 5)]
    assert all(n in msg for n in names)


def _diagnostics_data(root):
    """A policy-evaluation file with the schema of ``python -m bcda diagnose`` and two trials."""
    rng = np.random.default_rng(0)

    def rep(bcn, ref=True):
        r = {k: float(rng.uniform(0.1, 2)) for k in
             ("fit_nmse", "q_mean", "grad_fd_rel", "grad_norm", "q_over_mc", "q_mc_corr")}
        if ref:
            r["grad_cos_ref"] = float(rng.uniform(-1, 1))
        if bcn:
            r.update(w_norm=float(rng.uniform(10, 1e5)), cond_A=float(rng.uniform(1e3, 1e8)))
        return r

    bcn_cfg = {"windows": 1, "feature_nodes": 10, "enhancement_nodes": 500, "lam": 2**-30,
               "fit": "batch", "forget": 0.99}
    critics = {name: {"rows": [{"update": u, **rep(name != "mlp")} for u in (10, 20)],
                      "config": cfg, "update_ms": float(ms)}
               for name, cfg, ms in [("mlp", {}, 5.0), ("bcn:paper-literal", bcn_cfg, 4.0),
                                     ("bcn:default", {**bcn_cfg, "windows": 10,
                                                      "fit": "accumulate"}, 15.0)]}
    pe = {"env_id": "InvertedPendulum-v5", "snapshot_step": 500, "updates": 20, "seed": 0,
          "snapshot_return": 9.0, "mc_mean_return": 5.0, "reference": rep(False, False),
          "critics": critics, "provenance": {"code_version": 1, "git_commit": "0" * 40}}
    trial = {"max": 1000.0, "steps": 30000, "critic_ms": 18.0, "actor_ms": 6.0, "code": "x",
             "curve": [10, 1000]}
    trials = {"what": "synthetic trials", "trials": [
        {**trial, "variant": "paper-literal", "seed": 0, "first900": 12000, "critic_ms": 6.0},
        {**trial, "variant": "default", "seed": 0, "first900": 7000},
        {**trial, "variant": "default", "seed": 1, "first900": None, "max": 228.0}]}
    d = root / "diagnostics"
    d.mkdir(parents=True)
    (d / "inp_policy_evaluation.json").write_text(json.dumps(pe))
    (d / "inp_rule_trials.json").write_text(json.dumps(trials))
    probes = lambda q: [{"step": s, "q_mean": q * s / 1e4, "w_norm": 10.0, "fit_nmse": 0.1}  # noqa: E731
                        for s in (7500, 10000)]
    qs = {"what": "synthetic probes", "trials": [
        {"label": "one BCN s0", "max": 850.0, "first900": None, "returns": [10.0, 850.0],
         "probes": probes(500.0)},
        {"label": "MLP critic s0", "max": 1000.0, "first900": 1000, "returns": [10.0, 1000.0],
         "probes": probes(50.0), "critic_ms": 3.0},
        {"label": "pair s0", "max": 1000.0, "first900": None, "returns": [10.0, 850.0],
         "probes": probes(120.0), "critic_ms": 18.0},
        {"label": "pair, actor lr 1e-4 (default) s0", "max": 1000.0, "first900": 1000,
         "returns": [10.0, 1000.0], "probes": probes(60.0), "critic_ms": 19.0}]}
    (d / "inp_q_scale.json").write_text(json.dumps(qs))
    return root


def test_q_scale_facts_count_each_groups_seeds_and_read_one_bcns_seed_0():
    from bcda import studies

    def trial(label, q, first, returns, w=10.0):
        return {"label": label, "max": max(returns), "first900": first, "returns": returns,
                "probes": [{"step": s, "q_mean": q * s / 1e4, "w_norm": w, "fit_nmse": 0.1}
                           for s in (7500, 10000)]}
    qs = {"trials": [trial("one BCN s0", 500.0, None, [10.0, 850.0], w=3e4),
                     trial("one BCN, lam=100 s0", 9.0, None, [10.0]),
                     trial("MLP critic s0", 50.0, 1000, [10.0, 1000.0]),
                     trial("pair s0", 120.0, None, [10.0, 850.0]),
                     trial("pair s1", 80.0, 2000, [950.0, 1000.0]),
                     trial("pair, actor lr 1e-4 (default) s0", 60.0, 1000, [10.0, 1000.0]),
                     trial("pair, actor lr 1e-4 (default) s1", 40.0, 12000, [900.0, 10.0])]}
    got = studies.q_scale_facts(studies.q_scale_table(qs, 7500))
    assert (got["qs_one_peak"], got["qs_one_wnorm"], got["qs_mlp_peak"]) == (500.0, 3e4, 50.0)
    assert (got["qs_pair_n"], got["qs_pair_reached"], got["qs_pair_above"]) == (2, 1, 1)
    assert (got["qs_pair_peak_min"], got["qs_pair_peak_max"]) == (80.0, 120.0)
    assert got["qs_pair_first"] == "2,000" and got["qs_pair_held"] == "0 and 2 of 2"
    assert (got["qs_dflt_n"], got["qs_dflt_reached"], got["qs_dflt_above"]) == (2, 2, 0)
    assert got["qs_dflt_first"] == "1,000 and 12,000" and got["qs_dflt_held"] == "1 and 1 of 2"


def test_papermill_runs_the_diagnostics_notebook_and_says_what_writes_a_missing_file(tmp_path):
    nb = ROOT / "notebooks" / f"{DIAGNOSTICS}.ipynb"
    data, out = _diagnostics_data(tmp_path / "data"), tmp_path / "art"

    def run(data_dir, out_nb):
        return subprocess.run([sys.executable, "-m", "papermill", "--no-progress-bar", str(nb),
                               str(out_nb), "-p", "data_dir", str(data_dir), "-p", "out_dir",
                               str(out)], capture_output=True, text=True, cwd=tmp_path,
                              timeout=120)

    p = run(data, tmp_path / "out.ipynb")
    assert p.returncode == 0, p.stderr[-3000:]
    assert {"diagnostics_last.csv", "diagnostics_policy_evaluation.png",
            "diagnostics_policy_evaluation.svg", "rule_trials.csv", "q_scale.png",
            "q_scale.csv"} <= {f.name for f in out.iterdir()}
    last = pd.read_csv(out / "diagnostics_last.csv", index_col=0)
    assert list(last.index) == ["mlp", "bcn:paper-literal", "bcn:default", "reference (joint MLP)"]
    assert last.loc["bcn:default", "update_ms"] == 15.0 and np.isnan(last.loc["mlp", "w_norm"])
    text = (tmp_path / "out.ipynb").read_text()
    assert "**NOT met**" in text and "seed 1: its clean run is not stored yet" in text
    assert "3.0x the MLP critic" in text
    assert "peaks at 500, 5x too large" in text and "stays below 100 (peak 50)" in text
    (data / "diagnostics" / "inp_policy_evaluation.json").unlink()
    p = run(data, tmp_path / "missing.ipynb")
    assert p.returncode != 0
    assert "FileNotFoundError" in p.stderr and "python -m bcda diagnose" in p.stderr


# ------------------------------------------------------------------ nbval
def _nbval(path, cwd):
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "--nbval-lax",
                           "--nbval-current-env", "-p", "no:cacheprovider", "--nbval-sanitize-with",
                           str(ROOT / "notebooks" / "nbval_sanitize.cfg"), str(path)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def test_nbval_checks_tagged_outputs_exactly_and_catches_a_changed_number(tmp_path):
    nb = nbformat.read(ROOT / "notebooks" / "provenance.ipynb", as_version=4)
    checked = [c for c in nb.cells if "nbval-check-output" in c.metadata.get("tags", [])]
    assert checked, "the provenance table cell must be checked exactly"
    assert _nbval(ROOT / "notebooks" / "provenance.ipynb", tmp_path).returncode == 0
    out = next(o for o in checked[0].outputs if o.output_type == "execute_result")
    out["data"]["text/plain"] = out["data"]["text/plain"].replace("fig3", "fig9", 1)
    bad = tmp_path / "provenance.ipynb"
    nbformat.write(nb, bad)
    p = _nbval(bad, tmp_path)
    assert p.returncode == 1 and "mismatch 'text/plain'" in p.stdout, p.stdout[-2000:]


@pytest.mark.parametrize("name", EVERY)
def test_every_code_cell_is_hidden_or_removed_on_the_page(name):
    """Results before code: a reader sees no code unless they open it."""
    nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    for c in nb.cells:
        if c.cell_type == "code":
            tags = c.metadata.get("tags", [])
            assert {"hide-input", "remove-cell"} & set(tags), c.source[:80]
            if "parameters" in tags:
                assert "remove-cell" in tags, c.source[:80]
            if any(o.output_type != "stream" for o in c.outputs):
                assert "remove-cell" not in tags, f"an output removed: {c.source[:80]}"


@pytest.mark.parametrize("name", EVERY)
def test_no_page_prints_where_it_saved_a_file(name):
    nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    for c in nb.cells:
        for o in c.outputs if c.cell_type == "code" else ():
            assert not (o.output_type == "stream" and "saved " in o.text), o.text[:120]


def test_public_figures_parse_as_bands():
    from bcda.paper import public_bands, public_range

    assert public_range("900-1000") == (900.0, 1000.0)
    assert public_range("-290 to 50") == (-290.0, 50.0)
    assert public_range("about -44") == (-44.0, -44.0)
    assert public_range("8300 (some seeds fail)") == (8300.0, 8300.0)
    assert public_range("no public figure") is None
    assert set(public_bands("DDPG")) == {"INP", "DIN", "REA", "ANT", "HCH", "HUM"}


def test_book_tables_print_no_nan_and_one_number_format():
    from bcda import show

    df = pd.DataFrame({"x": [167728.68, 0.527356, np.nan], "ok": [True, False, None],
                       "n": [1, 2000, 3]})
    html = show.frame_html(df)
    assert "NaN" not in html and "None" not in html and "167,729" in html and "0.527" in html
    assert ">—<" in html and ">yes<" in html and "2,000" in html
    text = show.frame_text(df)  # the plain text a notebook stores beside it, alike
    assert "NaN" not in text and "167,729" in text and "167728" not in text and "—" in text
    assert show.number(-0.0) == "0" and show.number(-0.25) == "-0.25"  # a rounded -0.001


def test_a_claim_box_without_a_statistic_prints_no_empty_clause():
    from bcda import show

    line = {"source": "Fig. 8", "paper says": "x", "verdict": "missing", "critic": "v2",
            "deciding number": "—", "statistic": "", "rows": "3 settings: 3 not run yet"}
    assert "(3 settings: 3 not run yet)" in show.claim_box_html(line)
    line["statistic"] = "early return"
    assert "(early return; 3 settings: 3 not run yet)" in show.claim_box_html(line)


@pytest.mark.parametrize("name", EVERY)
def test_every_table_cell_is_checked_by_nbval(name):
    nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    for c in nb.cells:
        if c.cell_type == "code" and any(o.output_type == "execute_result" for o in c.outputs):
            assert "nbval-check-output" in c.metadata.get("tags", []), c.source[:80]


def test_the_missing_report_names_few_files_and_points_to_the_dry_run_for_many(tmp_path):
    few = nbparams._select(nbparams.params("fig3", "fig3_ddpg", tasks=["INP"], seeds=1,
                                           data_dir=tmp_path), ("DDPG", "BCDA-DDPG"), 10)
    text = nbparams.missing_report(few)
    assert "MISSING: 2 of 2" in text and all(f"{r.name}.json" in text for r in few.missing)
    many = nbparams._select(nbparams.params("fig3", "fig3_ddpg", data_dir=tmp_path),
                            ("DDPG", "BCDA-DDPG"), 10)
    text = nbparams.missing_report(many)
    assert len(many.missing) > nbparams.SHOW_FILES
    assert not any(f"{r.name}.json" in text for r in many.missing)
    assert "--dry-run" in text and "HUM   BCDA-DDPG" in text  # the cells are all still named


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_a_page_shows_its_results_before_the_list_of_missing_runs(name):
    """The loading cell counts the missing runs in a few lines; the list itself is the
    page's last output (``nbparams.missing_report``), below every figure and table."""
    nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    load = next(c for c in code if "nbparams.load(" in c.source)
    printed = "".join(o.get("text", "") for o in load.outputs)
    assert "MISSING" not in printed and len(printed.splitlines()) <= 6, printed
    assert "nbparams.missing_report(sel)" in code[-1].source


def test_a_study_table_lists_only_the_variants_its_spec_plans_on_each_task():
    """lam_v2 plans the default pair on INP only (DIN's is Fig. 3's run): no empty DIN row."""
    from bcda.studies import rules_table
    t = rules_table(seeds=1, spec="lam_v2")
    pair = "BCDA-DDPG (pair, actor lr 1e-4)"
    assert ("INP", pair) in t.index and ("DIN", pair) not in t.index
    assert ("DIN", "BCDA-DDPG (pair, actor lr 1e-4, lam 512)") in t.index
