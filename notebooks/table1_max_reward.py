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
# # Table I: maximum average reward
#
# ```{glue:any} score_box_accuracy_ddpg
# :doc: scorecard.ipynb
# ```
#
# **What to look at:** the difference column, and the step of each peak: a maximum reached
# before the first update is the untrained actor's.
#
# **The paper's claim** (Section III-B, Table I). "BCDA-DDPG offers a higher maximum
# average reward on several control tasks". Table I gives, for DDPG and BCDA-DDPG on
# the seven tasks, the "maximum average reward over 5 trials". Its caption says 10,000
# timesteps; the text says 100,000.
#
# **What we compute.** The runs of [Fig. 3](fig3_ddpg.ipynb) (spec
# `bcda/specs/fig3.toml`). The statistic is `bcda.results.max_average_reward`: the
# maximum over evaluations of the seed-mean curve of raw evaluation returns (not
# smoothed). The paper does not define it further. The 95 % interval is the t-interval of the
# seeds' returns at the peak evaluation (`bcda.stats.peak_interval`); the paper gives none.
#
# Two entries in the paper are suspect. ANT 995.51 for both methods is about the healthy
# bonus of an Ant that stands still for 1000 steps, so neither method learned to walk.
# HUM 928.1 for DDPG at 100k steps is about ten times what public DDPG reaches (70-110).

# %% tags=["parameters", "remove-cell"]
tasks = None  # paper abbreviations to show, e.g. ["INP", "REA"]; None: all seven
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/table1_max_reward
run_missing = False  # True: train the missing runs first with the runner (CPU hours)
allow_partial = True  # True: show what is stored and list missing runs; False: raise if any is missing
overrides = {}  # config overrides for every run, e.g. {"hidden": "32,32"} for quick checks
workers = 2  # parallel training processes when run_missing is True
intervals = True  # 95 % intervals over seeds (bcda.stats: t and chi-square); False: none

# %% tags=["hide-input"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import numpy as np
from myst_nb import glue

from bcda import nbparams, plots, tables

p = nbparams.params("fig3", "table1_max_reward", tasks=tasks, seeds=seeds, steps=steps,
                    data_dir=data_dir, out_dir=out_dir, run_missing=run_missing,
                    allow_partial=allow_partial, overrides=overrides, workers=workers)
intervals = nbparams.boolean("intervals", intervals)
sel = nbparams.load(p)

# %% [markdown]
# ## Ours against the paper
#
# A run that diverged is left out of the value; the CSV counts the seeds behind each of
# our values (`ok`) and the diverged runs (`not_ok`). `peak step` is the evaluation at which the
# seed-mean curve reaches its maximum; `(untrained)` marks one before the first update
# (the config's `learning_starts`), where the maximum is the untrained actor's return,
# not a result of training.

# %% tags=["nbval-check-output", "hide-input"]
variants = [v.label for v in p.spec.variants]
learning_starts = min(r.config.learning_starts for r in sel.expected)
table1, compact, sign, ours, peak = tables.table1(sel.curves, p.tasks, variants,
                                                  learning_starts, intervals=intervals)
plots.save_table(table1, p.out, "table1")  # every column, for download
compact

# %% [markdown]
# ## Which method is higher
#
# The paper's claim is a ranking, so this table keeps only the difference BCDA-DDPG
# minus DDPG, in the paper and in ours, and whether our two 95 % intervals overlap. If
# they overlap, five seeds do not separate the methods.

# %% tags=["nbval-check-output", "hide-input"]
plots.save_table(sign, p.out, "table1_sign")
sign

# %% tags=["nbval-check-output", "hide-input"]
tags = {"DDPG": "ddpg", "BCDA-DDPG": "bcda"}
for t in p.spec.tasks:
    for v, tag in tags.items():
        val = ours.loc[t, v] if t in ours.index else np.nan
        glue(f"table1_{tag}_{t}", float(val), display=False)
        if t in peak.index and np.isfinite(peak.loc[t, v]):  # where its maximum lies
            glue(f"table1_peak_step_{tag}_{t}", int(peak.loc[t, v]), display=False)
glue("table1_learning_starts", learning_starts, display=False)  # the first update
glue("table1_runs_stored", len(sel.expected) - len(sel.missing), display=False)
glue("table1_runs_expected", len(sel.expected), display=False)

# %% [markdown]
# ## Runs still missing
#
# The runs of this page not yet stored, per cell, and the command that computes them.

# %% tags=["hide-input"]
print(nbparams.missing_report(sel))
