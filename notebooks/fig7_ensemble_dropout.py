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
# # Fig. 7: ensemble of BCNs with dropout
#
# ```{glue:any} score_box_ensemble
# :doc: scorecard.ipynb
# ```
#
# **What to look at:** how far the ensemble's seeds spread, and the return they settle at.
#
# **The paper's claim** (Section III-C). On InvertedPendulum (INP), with
# $\lambda = 2^{-20}$, "an ensemble of 5 architecturally similar BCNs" whose Q-value is
# the median of their outputs, plus dropout (rate 0.2) on the enhancement nodes,
# "achieve the lowest variance in long-term INP trials". Fig. 7(b) "shows a clear
# reduction of variation in the average reward after the point of convergence". The
# paper gives no number for this reduction.
#
# **What we compute.** The spec `bcda/specs/fig7.toml`: BCDA-DDPG on
# `InvertedPendulum-v5` with $\lambda = 2^{-20}$, (a) alone (the same runs as Fig. 6's
# $2^{-20}$ arm: our default critic, a pair of BCNs whose $Q$ is their minimum) and (b)
# with `bcn.ensemble = 5`, `bcn.ensemble_q = median` and `bcn.dropout = 0.2`, 5 seeds,
# 100,000 steps. The reduction of variation is measured by `bcda.results.seed_variance`:
# the across-seed variance of the evaluation return over the second half of training.
# Its 95 % interval, the chi-square interval of a variance of normal seeds
# (`bcda.stats.variance_interval`), shows whether five seeds can separate the two at all.

# %% tags=["parameters", "remove-cell"]
tasks = None  # paper abbreviations to show; None: all tasks of the spec (fig7: INP only)
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/fig7_ensemble_dropout
run_missing = False  # True: train the missing runs first with the runner (CPU hours)
allow_partial = True  # True: show what is stored and list missing runs; False: raise if any is missing
overrides = {}  # config overrides for every run, e.g. {"hidden": "32,32"} for quick checks
workers = 2  # parallel training processes when run_missing is True
window = 10  # moving-average window in evaluations (paper: 10)
intervals = True  # 95 % intervals over seeds (bcda.stats: t and chi-square); False: none

# %% tags=["hide-input"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
from myst_nb import glue

from bcda import nbparams, plots, tables

p = nbparams.params("fig7", "fig7_ensemble_dropout", tasks=tasks, seeds=seeds, steps=steps,
                    data_dir=data_dir, out_dir=out_dir, run_missing=run_missing,
                    allow_partial=allow_partial, overrides=overrides, workers=workers)
intervals = nbparams.boolean("intervals", intervals)
sel = nbparams.load(p, window=window)
variants = [v.label for v in p.spec.variants]
plain, ensemble = variants

# %% [markdown]
# ## Learning curves
#
# As in the paper, (a) $\lambda = 2^{-20}$ alone and (b) with the ensemble and dropout;
# then both on one axis.

# %% tags=["hide-input"]
titles = plots.lettered(variants, lambda v: "$\\lambda = 2^{-20}$" if v == plain else
                        "$\\lambda = 2^{-20}$, ensemble of 5 BCNs, dropout 0.2")
fig = plots.learning_curves(sel.curves, variants, panel_by="variant", titles=titles, ncols=2,
                            suptitle="Fig. 7 reproduced: BCDA-DDPG on INP")
plots.save_figure(fig, p.out, "fig7_panels")
plt.show()

# %% tags=["hide-input"]
fig = plots.learning_curves(sel.curves, p.tasks, lines=variants,
                            titles={"INP": "INP: plain against ensemble + dropout"})
plots.save_figure(fig, p.out, "fig7_overlay")
plt.show()

# %% [markdown]
# ## Variance after convergence
#
# `ratio` is the ensemble's value divided by the plain BCN's; below 1 supports the
# paper's claim. A diverged run is left out of the values (a `not_ok` column then counts
# it). Training times compare on one CPU model only (`bcda.results.timed_runs`). The CSV
# counts the seeds behind each value (`ok`) and the runs behind each time (`timed`, on
# `timing CPU`). The paper has no numbers for Fig. 7, so there is no paper column.

# %% tags=["nbval-check-output", "hide-input"]
table, values = tables.variants_table(sel.curves, sel.runs, variants, intervals=intervals,
                                     ratio=(ensemble, plain, "ratio (ensemble / plain)"))
plots.save_table(table, p.out, "fig7_variance")
tables.reader_view(table)

# %% tags=["nbval-check-output", "hide-input"]
for v, tag in ((plain, "plain"), (ensemble, "ensemble")):
    glue(f"fig7_var_{tag}", float(values.loc[v, "var"]), display=False)
    glue(f"fig7_cpu_s_{tag}", float(values.loc[v, "cpu_s"]), display=False)
    glue(f"fig7_final_{tag}", float(values.loc[v, "final"]), display=False)
    glue(f"fig7_timed_{tag}", float(table.loc[v, "timed"]), display=False)
glue("fig7_var_ratio", float(values.loc[ensemble, "var"] / values.loc[plain, "var"]), display=False)
first_1000 = tables.first_at_least(sel.curves, ensemble, 1000)  # seeds that reach 1000
glue("fig7_ens_seeds_ok", int(table.loc[ensemble, "ok"]), display=False)
glue("fig7_ens_seeds_1000", len(first_1000), display=False)
glue("fig7_ens_last_first_1000", int(first_1000.max()) if len(first_1000) else 0, display=False)
glue("fig7_runs_stored", len(sel.expected) - len(sel.missing), display=False)
glue("fig7_runs_expected", len(sel.expected), display=False)

# %% [markdown]
# **Reading the variance.** A lower seed variance is only a steadier *policy* if the seeds
# also agree at a good return: seeds that all fall back to a low return agree too. Hence
# the final smoothed return beside the variance in the table above (InvertedPendulum's best
# return is 1000); the {doc}`scorecard <scorecard>` calls a lower variance *hollow* where the
# final return is lower over its whole 95 % interval.

# %% [markdown]
# ## Runs still missing
#
# The runs of this page not yet stored, per cell, and the command that computes them.

# %% tags=["hide-input"]
print(nbparams.missing_report(sel))
