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
# # Provenance
#
# Where every stored result came from. Each file in `data/runs/` records its full
# config, the code version and git commit it ran at, the package versions, the machine
# and its per-phase CPU time (`python -m bcda verify` checks every file's checksum). The
# loader (`bcda.results.SpecResults`) refuses to mix results of different code versions,
# or of different torch, Gymnasium or MuJoCo versions, within a figure.
#
# This page lists, per spec (one per figure of the paper): how many of the protocol's runs
# are stored, how many diverged, the CPU hours they took, and the distinct commits,
# versions and machines behind them; then what a stored run costs, per task and variant.

# %% tags=["parameters", "remove-cell"]
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # the CSV goes here; None: <repo>/_build/artefacts/provenance
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)

# %% tags=["nbval-check-output", "hide-input"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

from myst_nb import glue

from bcda import nbparams, plots
from bcda.results import provenance_table

table = provenance_table(nbparams.data_path(data_dir), nbparams.steps_count(steps),
                         nbparams.seeds_count(seeds))
plots.save_table(table, nbparams.out_path(out_dir, "provenance"), "provenance")
glue("prov_stored", int(table["stored"].sum()), display=False)
glue("prov_expected", int(table["expected"].sum()), display=False)
glue("prov_cpu_h", float(table["CPU h"].sum()), display=False)
table

# %% [markdown]
# In all, {glue:text}`prov_stored` result files of the {glue:text}`prov_expected` planned
# cells are stored, from {glue:text}`prov_cpu_h:.1f` CPU hours of training. A run shared by
# two specs (e.g. fig6's `lam=2**-30` is fig3's INP BCDA-DDPG, and an archived `_v1` spec
# holds its figure's MLP runs) is counted in both.

# %% [markdown]
# ## What a run costs
#
# The stored runs' thread CPU time, per task and variant (`bcda.results.cost_table`; a run
# two specs share is counted once, under the first). One thread per run; `ms_step` is the
# CPU time of a whole run, evaluations included, over its steps. `allocator` is the
# malloc setting the runs were timed under (see the
# {doc}`performance <performance>` page): "default" runs were stored before
# `bcda.utils.keep_freed_memory`.

# %% tags=["nbval-check-output", "hide-input"]
import re

from bcda.results import cost_table

costs = cost_table(nbparams.data_path(data_dir), nbparams.steps_count(steps),
                   nbparams.seeds_count(seeds)).round({"cpu_h": 2, "ms_step": 1})
plots.save_table(costs, nbparams.out_path(out_dir, "provenance"), "costs")
# e.g. prov_ms_HCH_fig4_BCDA_TD3 (the reproduce page): one value per task and variant, that
# of the CPU model with the most runs of it (a glue key must be unique)
most = costs.sort_values("runs", ascending=False, kind="stable").drop_duplicates(["task", "variant"])
for _, row in most.sort_index().iterrows():
    glue(f"prov_ms_{row['task']}_{re.sub(r'[^A-Za-z0-9]+', '_', row['variant']).strip('_')}",
         float(row["ms_step"]), display=False)
ddpg = costs[costs["variant"] == "fig3: DDPG"]
glue("prov_ddpg_h_min", float(ddpg["cpu_h"].min()) if len(ddpg) else float("nan"), display=False)
glue("prov_ddpg_h_max", float(ddpg["cpu_h"].max()) if len(ddpg) else float("nan"), display=False)
costs

# %% [markdown]
# ## How the CPU models compare
#
# A run's CPU time depends on the CPU model it ran on, so Table II compares times of one
# model only. Where two models have run the same config (seed aside; a retime,
# `reproduce --retime`, is the same run on another model), the median ratio of their
# times per step says how they compare (`bcda.costs.cpu_factors`): each row is the
# time per step of `CPU model` over that of `against`, measured on `configs compared`
# configs. The runner prices a run by these factors where this machine has not run its
# kind yet. A pair with no config in common has no row.

# %% tags=["nbval-check-output", "hide-input"]
from bcda import costs

cpus = costs.cpu_factor_table(nbparams.data_path(data_dir))
plots.save_table(cpus, nbparams.out_path(out_dir, "provenance"), "cpu_factors")
cpus
