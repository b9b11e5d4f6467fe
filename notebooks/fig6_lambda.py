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
# # Fig. 6 and Table III: the ridge parameter λ
#
# ```{glue:any} score_box_lambda
# :doc: scorecard.ipynb
# ```
#
# **What to look at:** whether the three panels differ by more than the spread of their
# seeds.
#
# **The paper's claim** (Section III-C). On InvertedPendulum (INP), BCDA-DDPG with the
# stronger regularisation $\lambda = 2^{-20}$ "reduces post-convergence reward variance
# by 18.12 % compared to the baseline ($\lambda = 2^{-30}$)", at a slight cost in
# learning speed, while the weaker $\lambda = 2^{-40}$ "induces instability". Fig. 6
# has one panel per $\lambda$; Table III gives the training time and the "variance of
# the reward among 5 seeds".
#
# **What we compute.** The spec `bcda/specs/fig6.toml`: BCDA-DDPG on
# `InvertedPendulum-v5`, three values of $\lambda$, 5 seeds, 100,000 steps. The curves
# are the seed mean of the moving average (10 evaluations) with a band of half a
# standard deviation. The paper does not define its variance. We take
# `bcda.results.seed_variance`: over the second half of training, the across-seed
# variance of the evaluation return, averaged over evaluations. Training time is the mean
# over seeds of a run's thread CPU seconds. The paper's times come from TensorFlow on a
# GPU, so only their ratios compare.
#
# The paper's percentage column does not follow from its own numbers. Its variances
# give a 45.9 % decrease for $2^{-20}$ (it states 18.12 %) and a 57.6 % increase for
# $2^{-40}$ (it states 89.59 %). The table shows both columns.

# %% tags=["parameters", "remove-cell"]
tasks = None  # paper abbreviations to show; None: all tasks of the spec (fig6: INP only)
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/fig6_lambda
run_missing = False  # True: train the missing runs first with the runner (CPU hours)
allow_partial = True  # True: show what is stored and list missing runs; False: raise if any is missing
overrides = {}  # config overrides for every run, e.g. {"hidden": "32,32"} for quick checks
workers = 2  # parallel training processes when run_missing is True
lam = [2**-40, 2**-30, 2**-20]  # ridge lambdas to show: a float, "2**-N", or a list (spec values only)
window = 10  # moving-average window in evaluations (paper: 10)
intervals = True  # 95 % intervals over seeds (bcda.stats: t and chi-square); False: none

# %% tags=["hide-input"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
import numpy as np
from myst_nb import glue

from bcda import nbparams, plots, tables

p = nbparams.params("fig6", "fig6_lambda", tasks=tasks, seeds=seeds, steps=steps,
                    data_dir=data_dir, out_dir=out_dir, run_missing=run_missing,
                    allow_partial=allow_partial, overrides=overrides, workers=workers)
variants = nbparams.lam_variants(p.spec, lam)
intervals = nbparams.boolean("intervals", intervals)
sel = nbparams.load(p, variants, window=window)


def lam_title(label):
    return "$\\lambda = 2^{" + label.split("**")[1] + "}$"


# %% [markdown]
# ## Learning curves
#
# As in the paper: one panel per $\lambda$ (a) $2^{-40}$, (b) $2^{-30}$, (c) $2^{-20}$;
# then all of them on one axis.

# %% tags=["hide-input"]
titles = plots.lettered([v.label for v in p.spec.variants], lam_title)
fig = plots.learning_curves(sel.curves, variants, panel_by="variant", titles=titles, ncols=2,
                            suptitle="Fig. 6 reproduced: BCDA-DDPG on INP")
plots.save_figure(fig, p.out, "fig6_panels")
plt.show()

# %% tags=["hide-input"]
fig = plots.learning_curves(sel.curves, p.tasks, lines=variants,
                            titles={"INP": "INP: all selected $\\lambda$"})
plots.save_figure(fig, p.out, "fig6_overlay")
plt.show()

# %% [markdown]
# ## Table III
#
# Ours next to the paper's numbers. `change %` is the change of the variance relative to
# $\lambda = 2^{-30}$ (negative: a decrease): ours, the paper's recomputed from its
# variances, and the percentage its text states. `seeds` counts the ok runs behind the
# variance (diverged runs are left out and counted in `diverged`); the interval is the
# chi-square interval of a variance of normal seeds (`bcda.stats.variance_interval`),
# wide at few seeds. Training times are seed means on one CPU model
# (`bcda.results.timed_runs`); the CSV has the run counts and the CPU model.

# %% tags=["nbval-check-output", "hide-input"]
table3, compact, ours = tables.table3(sel.curves, sel.runs, variants, intervals=intervals)
plots.save_table(table3, p.out, "table3")
compact

# %% tags=["nbval-check-output", "hide-input"]
for label in (v.label for v in p.spec.variants):
    tag = label.replace("lam=2**-", "lam2m")
    glue(f"fig6_var_{tag}", float(ours["variance"].get(label, np.nan)), display=False)
    glue(f"fig6_cpu_s_{tag}", float(ours["training time (s)"].get(label, np.nan)), display=False)
    glue(f"fig6_pct_{tag}", float(ours["%"].get(label, np.nan)), display=False)
glue("fig6_runs_stored", len(sel.expected) - len(sel.missing), display=False)
glue("fig6_runs_expected", len(sel.expected), display=False)

# %% [markdown]
# ## How strongly λ acts
#
# A ridge parameter far below the smallest eigenvalue of the Gram matrix $A^\top A$ leaves
# the output weights $W$ as they are, and then Fig. 6 compares one algorithm with itself.
# On 25,600 random-policy samples of InvertedPendulum (about what the default rule's
# forgotten sums weigh), one BCN's fit of the reward, per construction
# (`scripts/lambda_strength.py`, `bcda.capability.lambda_strength`): the Gram matrix's
# conditioning, λ over its largest eigenvalue, and how far $W$ moves from its value at
# $\lambda = 2^{-30}$. On the stored (`v1`) critic, $2^{-20}$ moves $W$ by
# {glue:text}`fig6_w_change_v1_2m20:.1e` of its norm: the three arms are one algorithm.
# On `v2`, whose action windows make the Gram matrix singular on this one-action task,
# $W$ is not determined by the data at these λ, and its norm follows λ.
#
# `v2`'s Gram matrix is singular, so only λ makes $A^\top A + \lambda I$ definite. At
# $2^{-40}$, λ is {glue:text}`fig6_lam_over_largest_2m40:.1e` of the largest eigenvalue,
# below float64's resolution ({glue:text}`fig6_float64_eps:.1e`): the matrix does not
# factorise ("Cholesky factorises" reads no; `v1`'s, not singular, does), and every
# solve of the run falls back to SVD least squares (`bcda.bcn.gram_solve`), whose
# minimum-norm solution regularises in λ's place. So on the fixed critic the $2^{-40}$ arm
# tests that fallback, not a weaker λ.

# %% tags=["nbval-check-output", "hide-input"]
from bcda.studies import lambda_strength_table

strength = lambda_strength_table("INP")
glue("fig6_w_change_v1_2m20", float(strength.loc[("v1", "2**-20"), "relative change of W"]),
     display=False)
glue("fig6_lam_over_largest_2m40",
     float(strength.loc[("v2", "2**-40"), "lam / largest eigenvalue"]), display=False)
glue("fig6_float64_eps", float(np.finfo(np.float64).eps), display=False)
strength

# %% [markdown]
# ## Runs still missing
#
# The runs of this page not yet stored, per cell, and the command that computes them.

# %% tags=["hide-input"]
print(nbparams.missing_report(sel))
