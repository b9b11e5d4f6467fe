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
# # Fig. 8: incremental learning on Reacher
#
# ```{glue:any} score_box_il
# :doc: scorecard.ipynb
# ```
#
# **What to look at:** the four schemes' final returns against the untrained actor's
# return.
#
# **The paper's claim** (Section III-D). On Reacher (REA), BCDA-DDPG with incremental
# learning (IL) Scheme-3 (+5 feature nodes, +300 enhancement nodes) "achieves the highest
# average reward". Scheme-1 (the base BCN, no IL) underfits, Scheme-2 (+5, +100)
# converges more slowly, and Scheme-4 (+10, +300) "increases variance and destabilizes
# training".
#
# **What we compute.** The spec `bcda/specs/fig8.toml`: BCDA-DDPG on `Reacher-v5`, the
# four schemes, 5 seeds, 100,000 steps. The paper does not say when IL adds its nodes;
# the specs add them once, at `bcn.il_step` (20,000 steps by default), and refit the
# output weights exactly (`bcda.bcn.ridge_add_columns`). The table gives, per scheme, the maximum
# average reward (`bcda.results.max_average_reward`), the final smoothed return (last
# 10 evaluations) and the across-seed variance over the second half of training
# (`bcda.results.seed_variance`). Each comes with a 95 % interval over seeds (a
# t-interval for the returns, the chi-square interval for the variance: `bcda.stats`), so
# one can see whether five seeds rank the schemes at all.

# %% tags=["parameters", "remove-cell"]
tasks = None  # paper abbreviations to show; None: all tasks of the spec (fig8: REA only)
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/fig8_incremental
run_missing = False  # True: train the missing runs first with the runner (CPU hours)
allow_partial = True  # True: show what is stored and list missing runs; False: raise if any is missing
overrides = {}  # config overrides for every run, e.g. {"hidden": "32,32"} for quick checks
workers = 2  # parallel training processes when run_missing is True
scheme = [1, 2, 3, 4]  # IL schemes to show: an integer 1-4 or a list of them
window = 10  # moving-average window in evaluations (paper: 10)
intervals = True  # 95 % intervals over seeds (bcda.stats: t and chi-square); False: none

# %% tags=["hide-input"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
import numpy as np
from myst_nb import glue

from bcda import nbparams, plots, tables

p = nbparams.params("fig8", "fig8_incremental", tasks=tasks, seeds=seeds, steps=steps,
                    data_dir=data_dir, out_dir=out_dir, run_missing=run_missing,
                    allow_partial=allow_partial, overrides=overrides, workers=workers)
variants = nbparams.scheme_variants(p.spec, scheme)
intervals = nbparams.boolean("intervals", intervals)
sel = nbparams.load(p, variants, window=window)

# %% [markdown]
# ## Learning curves
#
# One axis, one line per scheme, as in the paper.

# %% tags=["hide-input"]
fig = plots.learning_curves(sel.curves, p.tasks, lines=variants,
                            titles={"REA": "REA (Reacher-v5): IL schemes"},
                            suptitle="Fig. 8 reproduced: BCDA-DDPG on REA")
plots.save_figure(fig, p.out, "fig8_curves")
plt.show()

# %% [markdown]
# ## Schemes compared
#
# A diverged run is left out of the values (a `not_ok` column then counts it). Training
# times compare on one CPU model and rounding path only (`bcda.results.timed_runs`). The
# CSV counts the seeds behind each value (`ok`) and the runs behind each time (`timed`,
# with their `timing CPU` and the broad critic's rounding `path`).

# %% tags=["nbval-check-output", "hide-input"]
table, values = tables.variants_table(sel.curves, sel.runs, variants, intervals=intervals, path=True)
plots.save_table(table, p.out, "fig8_schemes")
best = table["max average reward"].dropna()
if len(best):
    top = best[best == best.max()].index.tolist()
    print(f"highest max average reward: {top[0]} (paper: Scheme-3)" if len(top) == 1 else
          f"highest max average reward: a tie of {', '.join(top)} (paper: Scheme-3)")
else:
    print("no stored run: no ranking (paper: Scheme-3 highest)")
tables.reader_view(table)

# %% tags=["nbval-check-output", "hide-input"]
for n in (1, 2, 3, 4):
    label = next(v.label for v in p.spec.variants if v.label.startswith(f"Scheme-{n} "))
    for name, tag in (("max average reward", "max"), ("final smoothed return", "final"),
                      ("seed variance, 2nd half", "var")):
        glue(f"fig8_{tag}_s{n}", float(table[name].get(label, np.nan)), display=False)
glue("fig8_best_scheme", int(best.idxmax().split()[0][-1]) if len(best) else 0, display=False)
glue("fig8_runs_stored", len(sel.expected) - len(sel.missing), display=False)
glue("fig8_runs_expected", len(sel.expected), display=False)

# %% [markdown]
# ## When each maximum comes
#
# The maximum average reward is the maximum over evaluations of the seed-mean curve. It
# need not come from training: until `learning_starts` the agent acts at random and
# nothing is updated, so every evaluation up to then measures the same untrained actor, and
# their maximum is the best of ten noisy looks at it. The table gives the step of each
# scheme's maximum, the maximum up to `learning_starts` (the untrained actor's) and the
# maximum after `bcn.il_step`, when IL has added its nodes.

# %% tags=["nbval-check-output", "hide-input"]
from bcda.config import BCNConfig, DDPGConfig

start, il_step = DDPGConfig().learning_starts, BCNConfig().il_step  # fig8.toml sets neither
when = tables.maximum_steps(sel.curves, variants, start, il_step)
untrained = int((when["at step"] <= start).sum())
glue("fig8_n_max_untrained", untrained, display=False)
glue("fig8_learning_starts", start, display=False)
glue("fig8_n_schemes", int(when["at step"].notna().sum()), display=False)
when

# %% [markdown]
# {glue:text}`fig8_n_max_untrained` of the {glue:text}`fig8_n_schemes` schemes stored reach
# their maximum average reward with the untrained actor (at or before step
# {glue:text}`fig8_learning_starts:,.0f`).
#
# **Reading the ranking.** The {doc}`scorecard <scorecard>` gives each difference of final
# return against Scheme-3 with its 95 % interval, and the claim's verdict. The paper's own
# statistic, the maximum average reward, can be the untrained actor's: a maximum in the
# table above at or before `learning_starts` (step {glue:text}`fig8_learning_starts:,.0f`)
# came before any update, so before IL. And IL ranks broad critics only where they learn:
# set the schemes against MLP-DDPG on Reacher (the {doc}`Fig. 3 <fig3_ddpg>` page). On the
# first broad critic (`v1`) none did (the {doc}`ablation page <v1_ablation>`).

# %% [markdown]
# ## Runs still missing
#
# The runs of this page not yet stored, per cell, and the command that computes them.

# %% tags=["hide-input"]
print(nbparams.missing_report(sel))
