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
# # Performance: what a critic update costs
#
# The paper's main claim is efficiency (Table II: BCDA-DDPG trains in 0.32-0.78 of DDPG's
# time). This page shows where a training step's CPU time goes, measured with per-phase
# thread CPU time on this project's 2-core machine (`python -m bcda bench`, one thread,
# batch 256; the variants take turns update by update, so they share the machine's noise).
#
# **How cost grows.** One ridge fit of a batch-rule BCN (the literal rule's critic update,
# node outputs included) against the number of enhancement nodes at batch 256, and against
# the batch size at 500 enhancement nodes, in the primal form $(A^\top A + \lambda I)$ and
# the dual form $(A A^\top + \lambda I)$; the filled marker is the form the BCN picks
# ($L \le N$: primal). For comparison, one Adam step of an MLP critic against its width
# (two hidden layers). Rerun: `python -m bcda bench --task HCH --scaling
# data/bench/scaling_HCH.csv`.

# %% tags=["parameters"]
data_dir = None  # results directory with a bench/ folder; None: bcda.results.DATA
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/performance
scaling_file = "scaling_HCH.csv"  # the scaling curves in <data_dir>/bench/

# %%
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
import pandas as pd

from bcda import nbparams, plots

bench_dir = nbparams.data_path(data_dir) / "bench"
out = nbparams.out_path(out_dir, "performance")
path = bench_dir / scaling_file
if not path.is_file():
    raise FileNotFoundError(f"{path} does not exist: `python -m bcda bench --scaling {path}` "
                            "writes it")
scaling = pd.read_csv(path)
print(f"read {nbparams.shown(path)}: {len(scaling)} timings")

# %%
fig, axes = plt.subplots(1, 3, figsize=(13.2, 3.6))
for ax, kind, xlabel in zip(axes, ("bcn-nodes", "bcn-batch", "mlp-width"),
                            ("enhancement nodes (batch 256)", "batch size (500 enhancement nodes)",
                             "hidden width (batch 256)")):
    sub = scaling[scaling["kind"] == kind]
    for form, style in (("primal", "o-"), ("dual", "s--"), ("adam", "o-")):
        f = sub[sub["form"] == form].sort_values("x")
        if not len(f):
            continue
        line, = ax.plot(f["x"], f["ms"], style, mfc="none", label=form)
        chosen = f[f["auto"]]
        ax.plot(chosen["x"], chosen["ms"], style[0], color=line.get_color())
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("thread CPU ms per update")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
axes[0].set_title("(a) BCN ridge fit vs nodes", fontsize=10)
axes[1].set_title("(b) BCN ridge fit vs batch", fontsize=10)
axes[2].set_title("(c) MLP critic Adam step vs width", fontsize=10)
fig.tight_layout()
plots.save_figure(fig, out, "performance_scaling")
plt.show()

# %% [markdown]
# ## The timings
#
# Filled markers above are the rows with `auto` true.

# %% tags=["nbval-check-output"]
table = scaling.pivot_table(index=["kind", "x"], columns="form", values="ms").round(3)
plots.save_table(table, out, "performance_scaling")
table

# %% tags=["nbval-check-output"]
from IPython.display import Markdown

bcn = scaling[scaling["kind"] != "mlp-width"]
best = bcn.loc[bcn.groupby(["kind", "x"])["ms"].idxmin()]
agree = int(best["auto"].sum())
mlp256 = float(scaling.query("kind == 'mlp-width' and x == 256")["ms"].iloc[0])
lit = float(bcn.query("kind == 'bcn-nodes' and x == 500 and auto")["ms"].iloc[0])
Markdown(
    f"The BCN's automatic choice of form is the faster one in {agree} of {len(best)} settings "
    "(it can miss only near $L = N$, where the two cost about the same). At the paper's size "
    f"(500 enhancement nodes, batch 256) a literal ridge fit costs {lit:.2f} ms against "
    f"{mlp256:.2f} ms for a 256-256 MLP critic's Adam step. The `default` rule's update is "
    "not on this page's curves: it adds each batch's $L \\times L$ Gram matrix to its "
    "statistics (a cost that grows with $L^2 N$) and factorises the $L \\times L$ matrix "
    "every fourth fit ($L^3/3$), so its cost is that of the primal form at any batch size.")
