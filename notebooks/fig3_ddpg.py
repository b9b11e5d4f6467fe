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
# # Fig. 3: DDPG against BCDA-DDPG on seven tasks
#
# ```{glue:any} score_box_speed_ddpg
# :doc: scorecard.ipynb
# ```
#
# **What to look at:** in each panel, the BCDA-DDPG band against DDPG's over the first
# quarter of the run, and the dashed lines: the paper's own Table I maxima.
#
# **The paper's claim** (Section III-B). "In all control tasks, the BCDA-DDPG algorithm
# exhibits a significantly steeper learning curve during the initial timesteps compared
# to the DDPG algorithm". Neither method reaches the optimal reward on ANT, HCH and HUM
# within $10^5$ steps. Fig. 3 (a)-(g) shows INP, DIN, REA, PUS, ANT, HCH and HUM.
#
# **What we compute.** The spec `bcda/specs/fig3.toml`: DDPG with an MLP critic against
# BCDA-DDPG on the fixed broad critic (`v2`) with the default rule, a pessimistic pair of
# BCNs and a slower actor ({doc}`method <../book/method>`), on the Gymnasium `-v5` tasks;
# on INP and REA also Algorithm 1 read literally (the base BCN, one ridge fit per
# minibatch). 5 seeds, 100,000 steps, evaluated every 500 steps without action noise.
# Each line is the seed mean of the moving average over 10 evaluations; the band is half
# a standard deviation across seeds, as in the
# paper. The same runs feed [Table I](table1_max_reward.ipynb) and
# [Table II](table2_training_time.ipynb).
#
# A DDPG baseline far below what public implementations reach at 100k steps would be a
# bug, not a result, so the last table puts our final returns next to those figures
# (Tianshou benchmark, the TD3 paper, Spinning Up).

# %% tags=["parameters", "remove-cell"]
tasks = None  # paper abbreviations to show, e.g. ["INP", "REA"]; None: all seven
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/fig3_ddpg
run_missing = False  # True: train the missing runs first with the runner (CPU hours)
allow_partial = True  # True: show what is stored and list missing runs; False: raise if any is missing
overrides = {}  # config overrides for every run, e.g. {"hidden": "32,32"} for quick checks
workers = 2  # parallel training processes when run_missing is True
window = 10  # moving-average window in evaluations (paper: 10)

# %% tags=["hide-input"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
from IPython.display import HTML
from myst_nb import glue

from bcda import interactive, nbparams, plots, tables
from bcda.envs import TASKS

p = nbparams.params("fig3", "fig3_ddpg", tasks=tasks, seeds=seeds, steps=steps,
                    data_dir=data_dir, out_dir=out_dir, run_missing=run_missing,
                    allow_partial=allow_partial, overrides=overrides, workers=workers)
sel = nbparams.load(p, window=window)

# %% [markdown]
# ## Learning curves

# %% tags=["hide-input"]
titles = plots.lettered(p.spec.tasks, lambda t: f"{t} ({TASKS[t]})")  # the seeds figure too
fig = plots.versus_curves(sel.curves, p.tasks, p.spec, "DDPG", 3, ncols=2,
                          paper_lines=True)
plots.save_figure(fig, p.out, "fig3_curves")
plt.show()

# %% [markdown]
# **Every seed, interactive.** Hover a line for its seed, step and return; click a
# variant in the legend to hide it. A dotted line is a run that diverged.

# %% tags=["nbval-check-output", "hide-input"]
HTML(interactive.seed_curves(sel.curves, p.tasks, titles, div_id="fig3-seeds"))

# %% [markdown]
# ## Final returns against public DDPG
#
# The final smoothed return is the seed mean of the last point of the moving-averaged
# curve, that is, of the last 10 evaluations. The public figures are for DDPG at about
# 100k steps, mostly on Gym v1-v3.

# %% tags=["nbval-check-output", "hide-input"]
table = tables.final_table(sel.curves, p.tasks, [v.label for v in p.spec.variants], "DDPG")
plots.save_table(table, p.out, "fig3_final_returns")
tables.reader_view(table)

# %% tags=["nbval-check-output", "hide-input"]
numbers = tables.final_numbers(table, "fig3", p.spec.tasks, ["DDPG", "BCDA-DDPG"], "DDPG",
                              len(sel.expected) - len(sel.missing), len(sel.expected),
                              tags=("ddpg", "bcda"))
for name, value in numbers.items():  # quoted by this page and the scorecard
    glue(name, value, display=False)

# %% [markdown]
# ## Does BCDA-DDPG end within DDPG's seed spread?
#
# Per task at the last evaluation: the lowest and highest of DDPG's per-seed final
# returns, and BCDA-DDPG's seed-mean final return. *Yes* where that mean is at or above
# DDPG's lowest seed and no BCDA-DDPG run diverged; *so far* until both have every
# seed.
# *Untrained actor* is the mean return of both arms' evaluations before their first
# update. Where it is above BCDA-DDPG's final, the answer says so: a yes there
# is hollow.

# %% tags=["nbval-check-output", "hide-input"]
spread = tables.spread_table(sel.curves, p.tasks, "BCDA-DDPG", "DDPG", p.seeds,
                             sel.learning_starts)
plots.save_table(spread, p.out, "fig3_spread")
glue("fig3_spread", spread, display=False)  # the status page's headline table
for name, value in tables.spread_answered(spread, "DDPG", TASKS).items():  # and its sentence
    glue(f"fig3_spread_{name}", value, display=False)
spread

# %% [markdown]
# ## Runs still missing
#
# The runs of this page not yet stored, per cell, and the command that computes them.

# %% tags=["hide-input"]
print(nbparams.missing_report(sel))
