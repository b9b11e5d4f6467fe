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
import pandas as pd
from myst_nb import glue

from bcda import nbparams, plots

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
t = plots.time_stats(sel.runs, time_column, sel.retimes)
ours, sd, ok, not_ok = (plots.wide(t, c, p.tasks, variants) for c in ("mean", "sd", "ok", "not_ok"))
ours["improvement %"] = 100 * (1 - ours["BCDA-DDPG"] / ours["DDPG"])
table2 = plots.side_by_side(ours, plots.PAPER_TABLE2.loc[list(p.tasks)],
                            ["DDPG", "BCDA-DDPG", "improvement %"], ratio=["DDPG", "BCDA-DDPG"])
table2 = table2.rename(columns=lambda c: c.replace("DDPG (", "DDPG s ("))
for v in variants:
    table2[f"{v} s sd (ours)"] = sd[v].round(2)
    table2[f"{v} ok"] = ok[v].fillna(0).astype(int)
    table2[f"{v} not_ok"] = not_ok[v].fillna(0).astype(int)
    timed = t[t["variant"] == v].set_index("task")["allocator"]
    table2[f"{v} malloc"] = timed.reindex(table2.index).fillna("")
    path = t[t["variant"] == v].set_index("task")["bcn_path"]
    if (path.dropna() != "-").any():  # the broad critics' rounding paths
        table2[f"{v} bcn path"] = path.reindex(table2.index).fillna("")
    retimed = t[t["variant"] == v].set_index("task")["retimed"]
    if retimed.gt(0).any():  # ok runs timed again on the timing CPU (reproduce --retime)
        table2[f"{v} retimed"] = retimed.reindex(table2.index).fillna(0).astype(int)
    other = t[t["variant"] == v].set_index("task")["other_cpu"]
    if other.gt(0).any():  # ok runs timed on another CPU model: left out of the mean
        table2[f"{v} other cpu"] = other.reindex(table2.index).fillna(0).astype(int)
table2["timed on"] = (t.groupby("task", sort=False)["cpu"]
                      .agg(lambda c: ", ".join(sorted({x for x in c if isinstance(x, str) and x})))
                      .reindex(table2.index).fillna(""))
plots.save_table(table2, p.out, "table2")  # every column, allocator and path included
compact = table2[[c for c in table2 if c.endswith(("(ours)", "(paper)")) and " sd " not in c]]
compact = compact.assign(**{"timed on": table2["timed on"]})
compact

# %% tags=["nbval-check-output", "hide-input"]
if len(sel.retimes):  # stored runs of another CPU model, trained again for their time
    stored = sel.runs.set_index("file")
    retimed = sel.retimes
    retimed = pd.DataFrame({
        "task": retimed["task"], "variant": retimed["variant"], "seed": retimed["seed"],
        "stored on": retimed["stored_file"].map(stored["cpu"]),
        "stored s": retimed["stored_file"].map(stored[time_column]).round(0),
        "retimed on": retimed["cpu"], "retimed s": retimed[time_column].round(0),
        "same curve": retimed["same_curve"], "status": retimed["status"]})
    retimed["retimed / stored"] = (retimed["retimed s"] / retimed["stored s"]).round(2)
    plots.save_table(retimed, p.out, "table2_retimes")
else:
    retimed = "no stored run has been retimed"
retimed

# %% [markdown]
# ## Where the time goes
#
# Mean thread CPU seconds per phase, over the `ok` runs of each cell.

# %% tags=["hide-input"]
phases = [c for c in sel.runs.columns if c.endswith("_cpu_s") and c != "cpu_s"] if len(sel.runs) else []
rows = []
for ph in phases:
    s = plots.time_stats(sel.runs, ph, sel.retimes)
    s["phase"] = ph.removesuffix("_cpu_s")
    rows.append(s)
if rows:
    by_phase = (pd.concat(rows).pivot_table(index=["task", "variant"], columns="phase",
                                            values="mean", sort=False).round(1))
    plots.save_table(by_phase, p.out, "table2_phases")
    ax = by_phase.plot.barh(stacked=True, figsize=(7, 0.35 * len(by_phase) + 1.2))
    ax.set_xlabel("thread CPU seconds per run (mean over ok seeds)")
    ax.invert_yaxis()
    fig = ax.figure
    fig.tight_layout()
    plots.save_figure(fig, p.out, "table2_phases")
else:
    by_phase = None
    print("no stored run: no phase breakdown")
plt.show()

# %% tags=["nbval-check-output", "hide-input"]
for task in p.spec.tasks:
    for col, tag in (("DDPG", "ddpg_s"), ("BCDA-DDPG", "bcda_s"), ("improvement %", "improvement")):
        val = ours.loc[task, col] if task in ours.index else np.nan
        glue(f"table2_{tag}_{task}", float(val), display=False)
glue("table2_runs_stored", len(sel.expected) - len(sel.missing), display=False)
glue("table2_runs_expected", len(sel.expected), display=False)
