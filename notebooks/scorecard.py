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
# # Scorecard: which of the paper's claims hold
#
# Every claim the paper makes about its results, with our measurement, a 95 % interval
# and a verdict. The numbers come from the stored runs in `data/` through
# `bcda.scorecard` (the statistics and the verdict rules are in its docstring); the only
# typed-in numbers are the paper's own, from its tables.
#
# **How to read a verdict.** Per row (a task or a setting): *yes* when the whole 95 %
# interval lies on the side the paper claims, *no* when it lies on the other side, *tie*
# when it straddles "no effect" (five seeds do not separate the arms), *partly* (Table II
# only) when BCDA is faster but not by the paper's factor, *hollow* when the statistic
# says yes for a reason that is not the paper's claim (a variance claim: the claimed arm's
# seed variance is lower but its final return is below the baseline's over the whole
# interval, so its seeds agree because they fail alike; Table I: the claimed arm's
# seed-mean curve peaks at or before its first update, so its maximum is its untrained
# actor's), *missing*
# while a run is not stored. A row with runs missing already shows `ours` (and its
# interval, from two seeds per arm) on the runs stored so far: a provisional value,
# without a verdict. Per claim:
# **holds** if every row is yes, **partly holds** if some are, **does not hold** if none
# is (a hollow row is not a yes), **not measured** while any row is missing.
#
# The intervals are percentile bootstraps over seeds, each arm resampled on its own.

# %% tags=["parameters"]
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # CSV files go here; None: <repo>/_build/artefacts/scorecard
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)
n_boot = 2000  # bootstrap resamples per interval

# %%
import re
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import pandas as pd
from myst_nb import glue

from bcda import nbparams, plots, scorecard

data = nbparams.data_path(data_dir)
out = nbparams.out_path(out_dir, "scorecard")
card = scorecard.scorecard(data, nbparams.steps_count(steps), nbparams.seeds_count(seeds),
                           nbparams.integer("n_boot", n_boot, 0))
verdicts = scorecard.summary(card)

# %% [markdown]
# ## One verdict per claim

# %% tags=["nbval-check-output"]
plots.save_table(verdicts.set_index("claim"), out, "scorecard_summary")
for _, r in verdicts.iterrows():
    glue(f"score_{r['claim'].replace('-', '_')}", r["verdict"], display=False)
counts = verdicts["verdict"].value_counts()
for word in ("holds", "partly holds", "does not hold", "not measured"):
    glue(f"score_n_{word.replace(' ', '_')}", int(counts.get(word, 0)), display=False)
pd.set_option("display.max_colwidth", 120)
verdicts.set_index("claim")

# %% [markdown]
# Of {glue:text}`score_n_holds` claims that hold, {glue:text}`score_n_partly_holds` partly
# hold, {glue:text}`score_n_does_not_hold` do not hold and {glue:text}`score_n_not_measured`
# are not measured yet (some of their runs are not in `data/`).
#
# ## Every row
#
# `paper` is the paper's own value of the statistic where its tables give one (Table II's
# time ratio, Table III's variance ratio). `runs` counts the stored runs of the two arms
# against the protocol's; `diverged` the diverged runs of the claimed arm and of the
# baseline, which are stored but left out of the statistics. Run times compare only on one
# CPU model: where a task's runs ran on two, Table II's row uses the CPU that holds runs of
# both arms (`bcda.results.timed_runs`), and `runs` adds how many of each arm it timed. A
# stored run trained again on that CPU for its time only (`reproduce --retime`) counts
# among them.

# %% tags=["nbval-check-output"]
plots.save_table(card, out, "scorecard")


def _num(x: float) -> str:
    return "n/a" if pd.isna(x) else f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


for _, r in card.iterrows():  # e.g. score_row_sac_HCH_final(_value), for the book's prose
    key = re.sub(r"\W+", "_", f"score_row_{r['claim']}_{r['setting']}").strip("_")
    glue(key, r["verdict"], display=False)
    glue(f"{key}_value", f"{_num(r['ours'])} [{_num(r['ci_lo'])}, {_num(r['ci_hi'])}]",
         display=False)
card.round(3)
