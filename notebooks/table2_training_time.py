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
# # Table II: training time
#
# ```{glue:any} score_box_time_ddpg
# :doc: scorecard.ipynb
# ```
#
# **What to look at:** the ratio column: below 1 would mean BCDA-DDPG trains faster than
# DDPG.
#
# **The paper's claim** (Section III-B, Table II). "BCDA-based algorithm demonstrates a
# significant reduction in training time compared to the original DDPG algorithm". The
# reduction ranges from 22 % (HUM) to 68 % (INP) of the average training time across
# five trials. The paper measured TensorFlow on an NVIDIA Tesla T4 GPU.
#
# **What we compute.** The runs of [Fig. 3](fig3_ddpg.ipynb). Training time is the mean
# over seeds of a run's thread CPU seconds (`cpu_s`), one thread per run, so two runs
# on one machine do not slow each other's clock. Wall seconds (`wall_s`) are stored
# too. Our seconds and the paper's come from different hardware and frameworks, so only
# the relative improvement compares. The improvement is $100\,(1 - t_\text{BCDA} /
# t_\text{DDPG})$ %, the paper's column. The second table splits the time into
# the phases the runner times: acting and stepping the environment (`env`), the critic
# fit (`critic`), the actor step (`actor`), the target update (`target`) and the
# evaluations (`eval`). The BCN changes only the critic phase and the actor's
# backward pass through the critic.
#
# **On a GPU: pending.** The paper timed a GPU; every time here is CPU thread time.
# `python -m bcda train --device cuda` trains on a GPU, and `scripts/gpu_bench.sh` times one
# update of every algorithm with either critic on every task's sizes, CUDA-synchronised,
# into `data/bench/gpu_steps.csv`. No GPU machine has been available to this project's runs
# so far, so the GPU ratios are not measured yet.

# %% tags=["parameters", "remove-cell"]
tasks = None  # paper abbreviations to show, e.g. ["INP", "REA"]; None: all seven
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/table2_training_time
run_missing = False  # True: train the missing runs first with the runner (CPU hours)
allow_partial = True  # True: show what is stored and list missing runs; False: raise if any is missing
overrides = {}  # config overrides for every run, e.g. {"hidden": "32,32"} for quick checks
workers = 2  # parallel training processes when run_missing is True
time_column = "cpu_s"  # "cpu_s" (thread CPU seconds) or "wall_s" (wall-clock seconds)

# %% tags=["hide-input"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
import numpy as np
from myst_nb import glue

from bcda import nbparams, plots, tables

p = nbparams.params("fig3", "table2_training_time", tasks=tasks, seeds=seeds, steps=steps,
                    data_dir=data_dir, out_dir=out_dir, run_missing=run_missing,
                    allow_partial=allow_partial, overrides=overrides, workers=workers)
time_column = nbparams.choice("time_column", time_column, ("cpu_s", "wall_s"))
sel = nbparams.load(p)

# %% [markdown]
# ## Ours against the paper
#
# Seconds per run. `ok` counts the runs behind each mean. A diverged run stops early, so
# its time is left out and counted in `not_ok`. `malloc` names the allocator setting the
# runs were timed under: since `bcda.utils.keep_freed_memory` (runs stored after
# 2026-12-13), glibc keeps freed memory for reuse. That removes the system time of a
# broad-critic step's page faults and leaves an MLP step about as cheap (the allocator A/B
# on the [performance page](performance.ipynb) gives the share). A ratio of a "keep freed"
# BCDA mean to a "default" DDPG mean therefore flatters BCDA by up to that share.
#
# `bcn path` names the broad critic's rounding path (`bcn.fused`): "fused" for runs stored
# since 2026-12-13, "reference" before. The two compute the same sums in another order,
# and a BCDA-DDPG update is 1.2-1.5 times faster on the fused path (its benchmark is on
# the [performance page](performance.ipynb)). A mean over both paths is the same
# experiment's time on two implementations, and shorter than a reference-path mean would be.
#
# `timed on` names the CPU model behind a task's means. A run's CPU time depends on the
# CPU: the runs of 2026-12-15 ran on a 2.0 GHz Xeon, about 2.3 times slower than the AMD
# EPYC of the earlier runs. So the means of a task compare runs of one CPU model only, the
# one that holds the most runs of both arms (`bcda.results.timed_runs`); `other cpu`
# counts the ok runs left out for that (their returns count in Fig. 3 and Table I).
# `retimed` counts the runs among them that were stored on another CPU model and trained
# again on the timing CPU for their time only (`python -m bcda reproduce --retime`); the
# table below lists each, with its stored time and whether its curve came out the same.

# %% tags=["nbval-check-output", "hide-input"]
variants = [v.label for v in p.spec.variants]
table2, compact, ours = tables.table2(sel.runs, sel.retimes, p.tasks, variants, time_column)
plots.save_table(table2, p.out, "table2")  # every column, allocator and path included
compact

# %% tags=["nbval-check-output", "hide-input"]
retimed = tables.retime_table(sel.runs, sel.retimes, time_column)
if len(retimed):  # stored runs of another CPU model, trained again for their time
    plots.save_table(retimed, p.out, "table2_retimes")
else:
    retimed = "no stored run has been retimed"
retimed

# %% [markdown]
# **One CPU model is not one speed.** A run's update phases (the critic fit and the actor
# step) do the same work in every seed, yet on one CPU model and one commit their times
# differ between runs: the machines we are lent vary. Per cell with two or more timed runs, the slowest
# run's update time over the fastest's (`bcda.tables.update_spread`):

# %% tags=["nbval-check-output", "hide-input"]
spread = tables.update_spread(sel.runs, sel.retimes)
plots.save_table(spread, p.out, "table2_update_spread")
glue("table2_update_spread", float(spread["slowest / fastest"].max()) if len(spread)
     else float("nan"), display=False)
spread

# %% [markdown]
# So two arms' means differ by the machines their runs were lent as well as by their
# critics, most where one arm ran in other sessions than the other. A ratio of the means
# closer to 1 than a factor of {glue:text}`table2_update_spread:.2f` could come from the
# machines alone.

# %% [markdown]
# ## Where the time goes
#
# Mean thread CPU seconds per phase, over the `ok` runs of each cell.

# %% tags=["hide-input"]
by_phase = tables.phase_table(sel.runs, sel.retimes)
if len(by_phase):
    plots.save_table(by_phase, p.out, "table2_phases")
    plots.save_figure(plots.phase_bars(by_phase), p.out, "table2_phases")
else:
    print("no stored run: no phase breakdown")
plt.show()

# %% tags=["nbval-check-output", "hide-input"]
for task in p.spec.tasks:
    for col, tag in (("DDPG", "ddpg_s"), ("BCDA-DDPG", "bcda_s"), ("improvement %", "improvement")):
        val = ours.loc[task, col] if task in ours.index else np.nan
        glue(f"table2_{tag}_{task}", float(val), display=False)
glue("table2_runs_stored", len(sel.expected) - len(sel.missing), display=False)
glue("table2_runs_expected", len(sel.expected), display=False)

# %% [markdown]
# ## Runs still missing
#
# The runs of this page not yet stored, per cell, and the command that computes them.

# %% tags=["hide-input"]
print(nbparams.missing_report(sel))
