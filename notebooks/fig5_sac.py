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
# # Fig. 5: SAC against BCDA-SAC
#
# ```{glue:any} score_box_sac
# :doc: scorecard.ipynb
# ```
#
# **What to look at:** the final returns of the two algorithms on each task.
#
# **The paper's claim** (Section III-B). The learning curves of BCDA-SAC and SAC on
# HalfCheetah (HCH) and Humanoid (HUM) "validate that the BCDA framework improves both
# efficiency and accuracy even under advanced actor-critic algorithms like SAC and TD3".
#
# **What we compute.** The spec `bcda/specs/fig5.toml`: SAC with twin MLP critics
# against BCDA-SAC with twin BCNs fitted to the entropy-augmented target of Eq. (17)-(18),
# with alpha tuned automatically toward $-\dim(A)$ (`HalfCheetah-v5`, `Humanoid-v5`), 5 seeds,
# 100,000 steps. The panels are drawn as in Fig. 3. The table puts the final smoothed
# returns (the last 10 evaluations) next to what public SAC reaches at about 100k steps
# (Tianshou, Spinning Up), with the across-seed variance of the second half of training
# (`bcda.results.seed_variance`).

# %% tags=["parameters", "remove-cell"]
tasks = None  # paper abbreviations to show: HCH, HUM; None: both
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/fig5_sac
run_missing = False  # True: train the missing runs first with the runner (CPU hours)
allow_partial = True  # True: show what is stored and list missing runs; False: raise if any is missing
overrides = {}  # config overrides for every run, e.g. {"hidden": "32,32"} for quick checks
workers = 2  # parallel training processes when run_missing is True
window = 10  # moving-average window in evaluations (paper: 10)

# %% tags=["hide-input"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
from myst_nb import glue

from bcda import nbparams, plots, tables

SPEC, NOTEBOOK, ALGO = "fig5", "fig5_sac", "SAC"
p = nbparams.params(SPEC, NOTEBOOK, tasks=tasks, seeds=seeds, steps=steps,
                    data_dir=data_dir, out_dir=out_dir, run_missing=run_missing,
                    allow_partial=allow_partial, overrides=overrides, workers=workers)
sel = nbparams.load(p, window=window)
variants = [v.label for v in p.spec.variants]

# %% [markdown]
# ## Learning curves

# %% tags=["hide-input"]
fig = plots.versus_curves(sel.curves, p.tasks, p.spec, ALGO, 5)
plots.save_figure(fig, p.out, f"{SPEC}_curves")
plt.show()

# %% [markdown]
# ## Final returns and seed variance
#
# `ok` counts the seeds behind each value. A diverged run is left out and counted in
# `not_ok`.

# %% tags=["nbval-check-output", "hide-input"]
table = tables.final_table(sel.curves, p.tasks, variants, ALGO, variance=True)
plots.save_table(table, p.out, f"{SPEC}_final_returns")
tables.reader_view(table)

# %% tags=["nbval-check-output", "hide-input"]
numbers = tables.final_numbers(table, SPEC, p.spec.tasks, variants, ALGO,
                              len(sel.expected) - len(sel.missing), len(sel.expected))
for name, value in numbers.items():  # quoted by this page and the scorecard
    glue(name, value, display=False)

# %% [markdown]
# ## Does BCDA-SAC end within SAC's seed spread?
#
# Per task at the last evaluation: the lowest and highest of SAC's per-seed final
# returns, and BCDA-SAC's seed-mean final return. *Yes* where that mean is at or above
# SAC's lowest seed and no BCDA-SAC run diverged; *so far* until both have every
# seed.
# *Untrained actor* is the mean return of both arms' evaluations before their first
# update. Where it is above BCDA-SAC's final, the answer says so: a yes there
# is hollow.

# %% tags=["nbval-check-output", "hide-input"]
spread = tables.spread_table(sel.curves, p.tasks, f"BCDA-{ALGO}", ALGO, p.seeds,
                             sel.learning_starts)
plots.save_table(spread, p.out, f"{SPEC}_spread")
glue(f"{SPEC}_spread", spread, display=False)  # the status page quotes it
spread

# %% [markdown]
# ## Runs still missing
#
# The runs of this page not yet stored, per cell, and the command that computes them.

# %% tags=["hide-input"]
print(nbparams.missing_report(sel))
