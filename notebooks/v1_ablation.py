# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.6
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Ablation: the broad critic without biases (`v1`)
#
# Every broad-critic run of the protocol was first trained on the construction `v1`: its
# random nodes had no effective bias and its readout no intercept, so its $Q$ was nearly
# an odd function of the input and could not fit a constant (the
# {doc}`capability page <critic_capability>`). Those 95 runs are kept, under the archived
# specs `bcda/specs/archive/figN_v1.toml`, and shown on this page only, beside the fixed
# critic (`v2`) on the same axes. The figure pages and the scorecard use the fixed
# critic's runs alone, as they land.
#
# **What changed, claim by claim.** The verdict on the `v1` runs and on the fixed
# critic's; "not measured" until every run of a claim is stored.

# %% tags=["parameters", "remove-cell"]
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/v1_ablation
window = 10  # moving-average window in evaluations (paper: 10)

# %% tags=["remove-cell"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import Markdown, display
from myst_nb import glue

from bcda import nbparams, plots, results, scorecard, tables
from bcda.runs import load_spec

data = nbparams.data_path(data_dir)
out = nbparams.out_path(out_dir, "v1_ablation")
steps, seeds = nbparams.steps_count(steps), nbparams.seeds_count(seeds)
window = nbparams.integer("window", window, 1)
curves = {s: results.construction_curves(s, data, steps, seeds, window)
          for s in scorecard.CARD_SPECS}

# %% tags=["nbval-check-output", "hide-input"]
verdicts = scorecard.before_after(data, steps, seeds)
plots.save_table(verdicts, out, "verdicts_v1_and_fixed")
with pd.option_context("display.max_colwidth", None):  # the paper's sentences in full
    glue("ablation_verdicts", verdicts, display=False)  # the status page's headline table
    display(verdicts)

# %% [markdown]
# **What the `v1` runs showed** (all 95 stored, 5 seeds of 100,000 steps). BCDA-DDPG
# learned InvertedPendulum but ended below DDPG: a final smoothed return of
# {glue:text}`abl_fig3_INP_v1:.0f` against {glue:text}`abl_fig3_INP_mlp:.0f`. It learned
# none of the other six tasks: on HalfCheetah it ended at {glue:text}`abl_fig3_HCH_v1:.0f`
# against {glue:text}`abl_fig3_HCH_mlp:.0f`, on Reacher at {glue:text}`abl_fig3_REA_v1:.1f`
# against {glue:text}`abl_fig3_REA_mlp:.1f`, where its actor's control cost grew until the
# return fell below the untrained actor's. BCDA-TD3 and BCDA-SAC learned neither
# HalfCheetah nor Humanoid (HalfCheetah: {glue:text}`abl_fig4_HCH_v1:.0f` against TD3's
# {glue:text}`abl_fig4_HCH_mlp:.0f`, {glue:text}`abl_fig5_HCH_v1:.0f` against SAC's
# {glue:text}`abl_fig5_HCH_mlp:.0f`).
#
# **The fixed critic so far** (the seed means of the runs stored, counted in the last
# table; the MLP baseline in brackets): {glue:md}`abl_fixed_so_far`
#
# **The rerun so far.** Broad-critic runs on the fixed critic stored, of those each spec
# expects, and the `v1` runs kept ("all" counts a run two specs share once).

# %% tags=["nbval-check-output", "hide-input"]
coverage = results.rerun_coverage(list(scorecard.CARD_SPECS), data, steps, seeds)
plots.save_table(coverage, out, "rerun_coverage")
glue("rerun_stored", int(coverage.loc["all", "fixed stored"]), display=False)
glue("rerun_expected", int(coverage.loc["all", "fixed expected"]), display=False)
coverage

# %% [markdown]
# ## Learning curves, v1 against the fixed critic
#
# Each line is the seed mean of the moving average over 10 evaluations, the band half a
# standard deviation across seeds. The MLP baseline's runs are the same for both critics.

# %% tags=["hide-input"]
for spec, algo, number in (("fig3", "DDPG", 3), ("fig4", "TD3", 4), ("fig5", "SAC", 5)):
    fig = plots.construction_figure(curves[spec], load_spec(spec), algo, number,
                                     ncols=2)
    plots.save_figure(fig, out, f"{spec}_v1_and_fixed")
    plt.show()

# %% [markdown]
# ## Final returns, every figure
#
# The final smoothed return (the seed mean of the last 10 evaluations' average) of each
# broad-critic cell on `v1` and on the fixed critic, the MLP baseline's where the figure has
# one, and the ok runs behind each (v1 / fixed).

# %% tags=["nbval-check-output", "hide-input"]
table = tables.construction_table(curves)
plots.save_table(table, out, "final_returns_v1_and_fixed")
variants = {"fig3": "BCDA-DDPG", "fig4": "BCDA-TD3", "fig5": "BCDA-SAC"}
for spec, variant in variants.items():
    for name, value in tables.construction_numbers(table, spec, variant).items():
        glue(name, value, display=False)  # quoted above
glue("abl_fixed_so_far", Markdown(tables.construction_sentence(table, variants)),
     display=False)
table
