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

# %% tags=["parameters", "remove-cell"]
data_dir = None  # results directory; None: bcda.results.DATA, the data folder of the repository
out_dir = None  # CSV files go here; None: <repo>/_build/artefacts/scorecard
seeds = 5  # seeds per cell (paper: 5)
steps = 100_000  # environment steps per run (paper: 100,000)
n_boot = 2000  # bootstrap resamples of the across-task aggregates

# %% tags=["remove-cell"]
import re
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

from IPython.display import HTML
from myst_nb import glue

from bcda import nbparams, plots, scorecard, show

data = nbparams.data_path(data_dir)
out = nbparams.out_path(out_dir, "scorecard")
steps, seeds = nbparams.steps_count(steps), nbparams.seeds_count(seeds)
n_boot = nbparams.integer("n_boot", n_boot, 100)
card = scorecard.scorecard(data, steps, seeds)
verdicts = scorecard.summary(card)

# %% [markdown]
# ## One verdict per claim

# %% tags=["nbval-check-output", "hide-input"]
plots.save_table(verdicts.set_index("claim"), out, "scorecard_summary")
lines = scorecard.headline(card, data, steps, seeds)
glue("landing_verdicts", HTML(show.verdict_table_html(lines, "../notebooks/")), display=False)
for _, line in lines.iterrows():  # the box each figure page opens with
    glue(f"score_box_{line['claim'].replace('-', '_')}", HTML(show.claim_box_html(line)),
         display=False)
caveats = "".join(f"<li>{c}.</li>" for c in scorecard.caveats(data, steps, seeds))
glue("landing_caveats", HTML(f'<ul class="bcda-caveats">{caveats}</ul>'), display=False)
for _, r in verdicts.iterrows():
    glue(f"score_{r['claim'].replace('-', '_')}", r["verdict"], display=False)
counts = verdicts["verdict"].value_counts()
for word in scorecard.RULES.index:
    glue(f"score_n_{word.replace(' ', '_')}", int(counts.get(word, 0)), display=False)
HTML(show.verdict_table_html(lines, ""))

# %% [markdown]
# Claims that hold: {glue:text}`score_n_holds`; partly hold:
# {glue:text}`score_n_partly_holds`; inconclusive: {glue:text}`score_n_inconclusive`;
# hollow: {glue:text}`score_n_hollow`; do not hold: {glue:text}`score_n_does_not_hold`;
# not measured yet: {glue:text}`score_n_not_measured`.
#
# ## The rules behind the words
#
# **How to read a verdict.** Per row (a task or a setting), the exact permutation test
# over seeds decides: *yes* when it rejects "no effect" at 5 % on the side the paper
# claims, *no* when it rejects it on the other side, *inconclusive* when it does not
# reject (five seeds do not separate the arms). *partly* (Table II only) is faster, but not
# by the paper's factor. *hollow* is a yes for a reason that is not the paper's claim: the
# claimed arm's final return is below the baseline's, or no better than its own untrained
# actor's (Table I also: its curve peaks at or before its first update). *missing* marks a
# run not stored yet; such a row already shows `ours` on the runs stored so far. The
# interval is Welch's, where the statistic is a mean over seeds. Both the test and the
# interval keep their nominal 5 % in simulation at 5 seeds per arm; the percentile
# bootstrap used before did not (`tests/test_stats.py`). The claim-level words and
# their rules are in the table below.
#
# **Which critic.** Every broad-critic verdict on this page rests on the fixed critic
# (`v2`, named under each verdict), and reads *not measured* until each of its
# runs is stored. The first critic (`v1`), which could not fit a constant (the
# {doc}`capability page <critic_capability>`), has its verdicts on the
# {doc}`ablation page <v1_ablation>` only.

# %% tags=["nbval-check-output", "hide-input"]
scorecard.RULES

# %% [markdown]
# ## All tasks at once
#
# The paper claims BCDA-DDPG is as good as DDPG "on every task". One number per question,
# over Fig. 3's seven tasks (Agarwal et al., 2021): each run's final return (mean of its
# last 10 evaluations) is normalised per task, 0 at the untrained actor's return (the
# evaluations before the first update, the same actor for both arms) and 1 at DDPG's mean
# final return; where DDPG's mean ends below the untrained actor's
# ({glue:text}`score_ref_falls`), it is -1, so a higher return always scores higher. The
# interquartile mean (IQM) of all runs, and the probability that a BCDA-DDPG run beats a
# DDPG run on the same task, each with a stratified bootstrap interval (each task's runs resampled on their own; `scipy.stats.bootstrap`). rliable
# 1.2.0 does not import beside pandas 3 (its `arch` dependency fails), so the same
# statistics come from scipy (`bcda.stats`).

# %% tags=["nbval-check-output", "hide-input"]
finals = scorecard.normalised_finals(data, steps, seeds)
glue("score_ref_falls", show.listing(scorecard.reference_falls(data, steps, seeds)) or "none",
     display=False)
agg = scorecard.aggregates(finals, n_boot)
plots.save_table(agg, out, "aggregates")
for key, r in zip(("ddpg", "bcda", "poi"), agg.itertuples()):
    glue(f"score_agg_{key}", f"{r.value:.2f} [{r.ci_lo:.2f}, {r.ci_hi:.2f}]", display=False)
agg.round(3)

# %% tags=["hide-input"]
fig = plots.performance_profile(finals)
paths = plots.save_figure(fig, out, "performance_profile")
glue("landing_figure", HTML(show.figure_html(paths[0], paths, show.alt_text(fig))),
     display=False)

# %% [markdown]
# ## Does Table I's verdict depend on how "maximum average reward" is read?
#
# The paper does not define its statistic. Three readings: the maximum of the seed-mean
# curve (the scorecard's), the mean of the per-seed maxima, and the maximum of the
# seed-mean curve smoothed over 10 evaluations. `flips` says whether the claim's verdict
# differs between them.

# %% tags=["nbval-check-output", "hide-input"]
sens = scorecard.definition_sensitivity(data, steps, seeds)
plots.save_table(sens, out, "table1_definitions")
glue("score_table1_flips", "flips" if sens["flips"].any() else "does not flip", display=False)
sens.pivot(index="task", columns="definition", values="verdict")

# %% [markdown]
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

# %% tags=["nbval-check-output", "hide-input"]
plots.save_table(card, out, "scorecard")


for _, r in card.iterrows():  # e.g. score_row_sac_HCH_final(_value), for the book's prose
    key = re.sub(r"\W+", "_", f"score_row_{r['claim']}_{r['setting']}").strip("_")
    glue(key, r["verdict"], display=False)
    glue(f"{key}_value", show.interval(r), display=False)
scorecard.shown_rows(card)
