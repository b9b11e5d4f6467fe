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
# # Can the broad critic represent Q? Four constructions
#
# **Why this page comes first.** A critic that cannot represent the value of a task
# cannot train an actor on it, whatever the training rule. Every broad-critic run stored
# before issue 36 used the `v1` construction. Its nodes had no effective bias and its
# readout no intercept, so its $Q$ was nearly an odd function of the standardised input
# ({doc}`method <../book/method>`). This page tests the `v1` critic, the fixed `v2` critic
# (the default), `v3`, `v2` on BLS's linear feature nodes and max-scaled enhancement
# nodes, and `v4`, whose nodes read the state alone and whose action enters to second
# order, on the functions a $Q$ must be able to take.
#
# **The tests** (`bcda.capability`, run in `make test` by `tests/test_capability.py`). On
# each task, 12,000 steps of the random policy give real $(s, a)$ samples. One BCN is
# fitted by ridge regression on the first 10,000 and scored on the last 2,000 (later
# episodes) against four targets:
#
# * a constant $Q = 100$, scored by the RMSE relative to 100;
# * the control cost $-|a|^2$, even in the action;
# * the task's one-step reward $r(s, a)$;
# * a concave bowl $-|(a - c(s))/h|^2$ around a state-dependent centre $c(s)$, with $h$
#   half the width of the action box.
#
# Each is scored by the held-out error over the target's variance (NMSE). Where the
# target has an action gradient, the mean cosine of $\partial Q/\partial a$ with it is
# scored too: the direction the actor climbs. The bounds come from an MLP regressor on
# the same data: a 256-256 ReLU network trained by Adam for 3,000 minibatches. The NMSE
# bound is three times the MLP's, at least 0.05; a constant's is 1 % of it. The cosine
# bound is the MLP's less 0.1, at most 0.9. The scores are stored in
# `data/diagnostics/capability.json` by `python scripts/capability_scores.py`.

# %% tags=["parameters", "remove-cell"]
data_dir = None  # results directory with a diagnostics/ folder; None: bcda.results.DATA
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/critic_capability

# %% tags=["remove-cell"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
from IPython.display import Markdown
from myst_nb import glue

from bcda import nbparams, plots
from bcda.capability import reference_rows
from bcda.studies import capability_table

data = nbparams.data_path(data_dir)
out = nbparams.out_path(out_dir, "critic_capability")
table = capability_table(reference_rows(data / "diagnostics" / "capability.json"))

# %% [markdown]
# ## The tests, task by task

# %% tags=["hide-input"]
fig = plots.capability_figure(table)
plots.save_figure(fig, out, "capability")
plt.show()

# %% tags=["nbval-check-output", "hide-input"]
n = len(table)
passed = {reg: int(table[f"{reg} passes"].sum()) for reg in ("v1", "v2", "v3", "v4", "mlp")}
for reg, k in passed.items():
    glue(f"cap_{reg}_passes", k, display=False)
glue("cap_tests", n, display=False)
v1_left = table.index[table["v1 passes"].astype(bool)]
v2_gaps = table.index[~table["v2 passes"].astype(bool)]
v3_gaps = table.index[~table["v3 passes"].astype(bool)]
v4_gaps = table.index[~table["v4 passes"].astype(bool)]


def cells(index):
    return ", ".join(f"{t} {g.replace('_', ' ')}" for t, g in index) or "none"


Markdown(
    f"**The fixed critic (v2) passes {passed['v2']} of the {n} tests; v1 passes "
    f"{passed['v1']}, and the MLP reference {passed['mlp']}.** v1 fails the constant on "
    f"every task and passes only {cells(v1_left)}: the two pendulums, with one action "
    "dimension, where its odd $Q$ is enough. v2 misses "
    f"{cells(v2_gaps)}: a bowl around a state-dependent centre, and HalfCheetah's reward, "
    "need interactions of state and action that 500 random enhancement nodes resolve less "
    f"well than the MLP. v3 passes {passed['v3']}, missing {cells(v3_gaps)}, by less; it is "
    "not the default because its linear windows repeat one another's span (see the method "
    f"page). v4 passes {passed['v4']}, missing {cells(v4_gaps)} at the paper's λ (see "
    "below). Bars below $10^{-6}$ are drawn at $10^{-6}$.")


# %% [markdown]
# ## The numbers
#
# `NMSE` is held-out error over the target's variance (for the constant, the RMSE over
# 100); `cosine`, in the second table, is the mean cosine of $\partial Q/\partial a$ with
# the target's action gradient. The CSV holds both.

# %% tags=["nbval-check-output", "hide-input"]
regs = ("v1", "v2", "v3", "v4", "mlp")
plots.save_table(table[["NMSE bound", *(f"{r} NMSE" for r in regs), "cosine bound",
                        *(f"{r} cosine" for r in regs)]], out, "capability")
nmse = table[["NMSE bound", *(f"{r} NMSE" for r in regs)]]
for task, target in (("HCH", "reward"), ("PUS", "bowl"), ("HCH", "bowl"), ("INP", "reward"),
                     ("HUM", "bowl")):  # the method page's v2-against-v3 numbers
    for key, col in (("bound", "NMSE bound"), ("v2", "v2 NMSE"), ("v3", "v3 NMSE")):
        glue(f"cap_{key}_{task}_{target}", float(nmse.loc[(task, target), col]), display=False)
nmse.map(lambda v: f"{v:.3g}" if v == v else "—")

# %% tags=["nbval-check-output", "hide-input"]
cosine = table[["cosine bound", *(f"{r} cosine" for r in regs)]].dropna(subset=["cosine bound"])
cosine.map(lambda v: f"{v:.3g}" if v == v else "—")

# %% [markdown]
# **Can a cheap change close the gaps?** The same tests on five tasks (the four gaps' and
# two without one) for variants of one `v2` BCN (`scripts/capability_variants.py`): other
# input and enhancement scales, more nodes, and RVFL's direct links from the inputs (and
# the squared actions) to the output. `passes` counts all 20 tests; each other column is a
# test the plain `v2` critic fails.

# %% tags=["nbval-check-output", "hide-input"]
from bcda.studies import capability_variants_table

variants = capability_variants_table()
plots.save_table(variants, out, "capability_variants")
variants

# %% [markdown]
# Several close Humanoid's bowl; none closes HalfCheetah's reward or bowl, or Pusher's
# bowl. Twice the nodes come nearest, at about four times the cost of a fit (its Gram
# matrix grows with $L^2$). So `v2` stays as it is, and its gaps stay on the record as
# strict expected failures of `make test`.

# %% [markdown]
# ## The training rule on the fixed critic
#
# Issue 36's rules study (spec `bcda/specs/studies/rules_v2.toml`, run with
# `python -m bcda reproduce --only rules_v2 --steps 50000 --seeds 3`): MLP-DDPG against
# BCDA-DDPG on the `v2` critic with one BCN of the default rule (the algorithm's actor
# learning rate), the pessimistic pair with the slower actor (the `v1` default), one BCN
# with that slower actor (added after seed 1, to tell the pair from the actor's learning
# rate), and Algorithm 1 as written (`paper-literal`). `step to 90% of MLP final` is the first
# evaluation at which the seed-mean curve reaches 90 % of MLP-DDPG's final return. A row
# with fewer than 3 seeds is not complete yet: no rule is chosen on it.

# %% tags=["nbval-check-output", "hide-input"]
from bcda.studies import rules_by_task, rules_table

rules = rules_table(data, spec="rules_v2")
plots.save_table(rules, out, "rules_v2_table")
glue("rules_v2_by_task", rules_by_task(rules), display=False)  # the method page's table
rules[["seeds", "diverged", "diverged at", "max average return", "final return",
       "step to 90% of MLP final", "ms/step"]]

# %% tags=["hide-input"]
# The learning test's seed 1 on the AMD EPYC (`data/bench/learning_tests.jsonl`, written by
# `tests/measure_learning.py`): its best evaluation within 30,000 steps, one BCN and the pair.
from bcda.studies import learning_best

glue("learn_epyc_one_bcn", learning_best("AMD EPYC", ("bcn.ensemble=1", "bcn.actor_lr=none")),
     display=False)
glue("learn_epyc_pair", learning_best("AMD EPYC"), display=False)  # the method page's

# %% [markdown]
# The curves of the rules that do not diverge, without the λ variants: each line the seed
# mean of the moving average over 10 evaluations, the band half a standard deviation across
# seeds. The literal rule, left out, ends below every one of them (the table above).

# %% tags=["hide-input"]
from bcda.results import SpecResults

study = SpecResults("rules_v2", data, 50_000, 3)
rules_lines = [v.label for v in study.spec.variants
               if "lam" not in v.label and "literal" not in v.label]
fig = plots.learning_curves(study.curves(), study.spec.tasks, lines=rules_lines, ncols=3,
                            suptitle="rules_v2: BCDA-DDPG's rules on the fixed critic")
plots.save_figure(fig, out, "rules_v2_curves")
plt.show()

# %% [markdown]
# ## The ridge λ under noisy targets
#
# TD targets are noisy. Fitted to the bowl $-|a - c(s)|^2$ plus Gaussian noise, one `v2`
# BCN's action gradient is scored against the clean bowl's on held-out random-policy samples
# of each task (`scripts/noisy_target_probe.py`, `data/diagnostics/noisy_targets.csv`). At
# the paper's $\lambda = 2^{-30}$ the fit follows the noise, and its gradient with it; a
# λ in the hundreds brings the gradient back to or near its clean-target cosine on every task
# but Humanoid, and costs little on the clean target.

# %% tags=["hide-input"]
from bcda.studies import noisy_targets

noisy = noisy_targets(data / "diagnostics" / "noisy_targets.csv")
rea = noisy[(noisy.task == "REA") & (noisy.target == "bowl") & (noisy.noise_sd == 3)]
for key, lam in (("paper_lam", 2.0**-30), ("lam_256", 256.0)):  # the method page's example
    glue(f"noisy_REA_cos_{key}", float(rea.loc[rea.lam == lam, "cosine"].iloc[0]), display=False)
fig = plots.noisy_target_figure(noisy)
plots.save_figure(fig, out, "noisy_targets",
                  alt="Cosine of the broad critic's action gradient with the truth against "
                      "the ridge lambda, per task, for a clean bowl target and noise of 1 and "
                      "3 standard deviations")
plt.show()

# %% [markdown]
# **Does a larger λ learn where the default does not?** The probe study
# `bcda/specs/studies/lam_v2.toml` (`python -m bcda reproduce --only lam_v2 --steps 50000
# --seeds 1`) trains the pair and one BCN at λ = 512 on InvertedDoublePendulum, which the
# default pair does not learn (its run is Fig. 3's, at 100k steps), and on InvertedPendulum
# as a check. One seed: indicative, not a verdict.

# %% tags=["nbval-check-output", "hide-input"]
lam = rules_table(data, seeds=1, spec="lam_v2")
plots.save_table(lam, out, "lam_v2_table")
lam[["seeds", "max average return", "final return", "step to 90% of MLP final", "ms/step"]]

# %% [markdown]
# **Do the action windows keep one BCN from InvertedDoublePendulum?** They are ten windows
# of tanh nodes of the action alone: on a one-action task, 100 nodes of one scalar. On
# InvertedDoublePendulum's policy-evaluation study (`python -m bcda diagnose --task DIN`,
# `data/diagnostics/din_policy_evaluation.json`) they make `v2`'s node matrix numerically
# singular on a good policy's buffer. The probe study `bcda/specs/studies/aw_v2.toml`
# (`python -m bcda reproduce --only aw_v2 --steps 50000 --seeds 1`) trains one BCN without
# them; its controls, with them, are `rules_v2`'s run on InvertedPendulum and `lam_v2`'s on
# InvertedDoublePendulum. One seed: indicative, not a verdict.
#
# First the condition number of each critic's node matrix on that buffer (`v2` unless named).

# %% tags=["nbval-check-output", "hide-input"]
from bcda.studies import last_reports, read_diagnostic

cond = last_reports(read_diagnostic("din_policy_evaluation.json"))["cond_A"]
glue("din_cond_default", float(cond["bcn:default"]), display=False)  # the method page's
glue("din_cond_no_aw", float(cond["bcn:no action windows"]), display=False)
cond.dropna().map("{:.1e}".format).to_frame("condition number of A")

# %% tags=["nbval-check-output", "hide-input"]
aw = rules_table(data, seeds=1, spec="aw_v2")
plots.save_table(aw, out, "aw_v2_table")
aw[["seeds", "max average return", "final return", "ms/step"]]

# %% [markdown]
# **Nor the scale of an input constant on the warm-up?** The critic standardises each input
# on the warm-up buffer, flooring a standard deviation at $10^{-6}$. InvertedDoublePendulum's
# last input, the cart's constraint force, is 0 there and about ±10 once the cart meets the
# end of its rail: it then enters the random layers $10^{7}$ times its scale and saturates
# every mixed window (a capability test). `bcda/specs/studies/inputs_v2.toml` keeps such
# an input at its raw scale (`bcn.constant_inputs="unit"`); the control is `lam_v2`'s one
# BCN. Ant's 24 such inputs (the external forces on its upper legs) stay exactly 0 in a
# learning run's buffer too, so there the two scalings compute the same.

# %% tags=["nbval-check-output", "hide-input"]
inputs = rules_table(data, seeds=1, spec="inputs_v2")
plots.save_table(inputs, out, "inputs_v2_table")
for task in aw.index.unique("task"):  # the method and status pages' numbers: probe, control
    glue(f"aw_{task}_final", float(aw.loc[task, "final return"].iloc[0]), display=False)
    control = lam.loc[(task, "BCDA-DDPG (one BCN)"), "final return"]
    glue(f"aw_{task}_control", float(control), display=False)
glue("inputs_DIN_final", float(inputs.loc["DIN", "final return"].iloc[0]), display=False)
inputs[["seeds", "max average return", "final return", "ms/step"]]

# %% [markdown]
# **Where the actor moves.** The capability tests fit on uniform random actions; a learning
# critic fits on its actor's actions plus exploration noise, and the actor's next step
# reads $\partial Q / \partial a$ at actions a little off them. Fitted on a smooth policy's
# noisy actions (calibrated on the uniform warm-up, as in a run), the cosine of each
# critic's action gradient with the bowl's true gradient on held-out states, at the same
# policy's actions and at another policy's (`scripts/policy_action_probe.py`,
# `data/diagnostics/policy_actions.csv`). "Noisy": targets with noise of one standard
# deviation; on the one-action tasks no critic recovers the gradient from them, the MLP
# included. The capability test asks the clean fit at another policy's actions: `v2`
# passes on all four tasks, `v1` on none.

# %% tags=["nbval-check-output", "hide-input"]
from bcda.studies import policy_action_range, policy_actions

pa = policy_actions(data / "diagnostics" / "policy_actions.csv")
plots.save_table(pa, out, "policy_actions")
for name, value in policy_action_range(data / "diagnostics" / "policy_actions.csv").items():
    glue(name, value, display=False)  # the method page's
pa

# %% [markdown]
# **Under a state value: the gap that is left.** Once a policy learns, $Q$ varies far more
# with the state than with the action. Here the target is the bowl plus a fixed smooth
# function of the state, scaled to a multiple of the bowl's standard deviation
# (`scripts/value_fit_probe.py`, `data/diagnostics/value_fit.csv`). The MLP keeps its
# action gradient; `v2`'s bends as the value grows, because the part of the value its random
# nodes cannot fit is left to nodes that also move with $a$. A block of nodes fed by the
# state alone (`bcn.state_windows`, with enhancement nodes of its own) closes most of the gap
# on the one-action tasks, not on Reacher or HalfCheetah. `v4` closes it on all four: its
# nodes read the state alone and the action enters only through a second-order block, so
# the part of the value its nodes miss cannot bend $\partial Q/\partial a$.

# %% tags=["hide-input"]
from bcda.studies import online_probe, policy_replay, td_fit_over_mlp, value_fit

bowl = value_fit(data / "diagnostics" / "value_fit.csv")
fig = plots.value_bowl_figure(bowl)
plots.save_figure(fig, out, "value_bowl",
                  alt="Cosine of each regressor's action gradient with the bowl's against the "
                      "ratio of a state value's spread to the bowl's, per task")
plt.show()

# %% [markdown]
# **Held out by episode, on a replay.** Here the target is the observed discounted return of
# InvertedDoublePendulum replays (seed 0), and whole episodes are held out
# (`scripts/policy_replay_probe.py`, `data/diagnostics/policy_replay.csv`). One replay is
# MLP-DDPG's first 20,000 steps, where its policy learns; the other is BCDA-DDPG's own
# 15,000. Each regressor is fitted on the learned phase's other episodes, alone or with the
# warm-up, as a run's buffer holds them. The broad critics take their scales from the
# warm-up, as in a run, unless the row says otherwise. The cells are the held-out NMSE.

# %% tags=["nbval-check-output", "hide-input"]
replay = policy_replay(data / "diagnostics" / "policy_replay.csv")
plots.save_table(replay, out, "policy_replay")
learner, own = dict.fromkeys(replay.columns.get_level_values(0))  # the two replays
learned, buffer = dict.fromkeys(replay.columns.get_level_values(1))  # the two fits
for key, reg in {"MLP": "MLP", "MLP_long": "MLP, 20,000 steps", "v2": "v2, λ = 2^-30",
                 "v4": "v4", "v2_fit": "v2, scales from the fitted data",
                 "v4_fit": "v4, scales from the fitted data"}.items():
    glue(f"replay_{key}_nmse", float(replay.loc[reg, (own, learned)]), display=False)
    glue(f"buffer_{key}_nmse", float(replay.loc[reg, (own, buffer)]), display=False)
    glue(f"learner_{key}_nmse", float(replay.loc[reg, (learner, buffer)]), display=False)
replay

# %% [markdown]
# **Fitted as a run fits, the broad critic generalises within the bound; fitted on its
# policy's steps alone, it does not.** With the warm-up in the fit, `v2`'s held-out error on
# its own replay is {glue:text}`buffer_v2_nmse:.2f`, against the MLP's
# {glue:text}`buffer_MLP_nmse:.2f`: about twice, inside the capability tests' three times
# (`v4`: {glue:text}`buffer_v4_nmse:.2f`). On MLP-DDPG's replay the two are level
# ({glue:text}`learner_v2_nmse:.2f` and {glue:text}`learner_MLP_nmse:.2f`).
#
# BCDA-DDPG's own states spread over a third to a half of the warm-up's range in most
# inputs. Fitted on them alone, `v2` reaches {glue:text}`replay_v2_nmse:.2f` against the
# MLP's {glue:text}`replay_MLP_nmse:.2f`, and `v4` {glue:text}`replay_v4_nmse:.2f`, worse
# than the mean; with their scales from those data, {glue:text}`replay_v2_fit_nmse:.2f` and
# {glue:text}`replay_v4_fit_nmse:.2f`. The capability test of this fit
# (`test_the_critic_generalises_across_episodes_of_its_own_replay`) fails where a critic
# with warm-up scales fits the learned phase alone (strict xfails), and passes on the run's
# buffer. So this test does not
# tell the critic that learns InvertedDoublePendulum from the one that does not either: in a
# run the warm-up holds the fit in place, and the error that is left, about twice the MLP's,
# is what the online probe below finds for the TD targets.

# %% [markdown]
# **Does the gradient keep its direction?** A ridge re-solve can turn $\partial Q/\partial a$
# around between two evaluations even where each fit is good, and no static fit sees it.
# Every 500 steps of a seed-0 InvertedDoublePendulum run, the gradient the actor climbs is
# taken at 256 warm-up states and the actor's actions there
# (`scripts/gradient_drift_probe.py`, `data/diagnostics/gradient_drift.csv`). The sign
# agreement is with the previous check (1: a steady direction, 0: chance); the action move
# is the mean change of the actor's actions over the action's half-width.

# %% tags=["nbval-check-output", "hide-input"]
from bcda.studies import gradient_drift

drift = gradient_drift(data / "diagnostics" / "gradient_drift.csv")
plots.save_table(drift, out, "gradient_drift")
for arm, steps in drift.index:
    glue(f"drift_{'mlp' if arm.startswith('MLP') else 'bcn'}_{steps}",
         float(drift.loc[(arm, steps), "gradient sign agreement"]), display=False)
drift

# %% [markdown]
# **Early on the broad critic's gradient flips; where the MLP learns, both flip alike.** In
# the first 5,000 steps after the warm-up the pair's sign agreement is
# {glue:text}`drift_bcn_5k-10k:.2f` against the MLP's {glue:text}`drift_mlp_5k-10k:.2f`,
# while its actor moves as far. From 10,000 to 15,000 steps, where MLP-DDPG's policy
# climbs, both are at {glue:text}`drift_mlp_10k-15k:.2f`. So a gradient that turns between
# evaluations does not separate them either.

# %% [markdown]
# During the run itself (`scripts/online_probe.py`, seed 0, the stored run's returns), the
# pair's $Q$ tracks its policy's Monte-Carlo return, but it fits its TD targets worse than
# the MLP ({glue:text}`online_din_pair_ratio:.1f` times its error at 10,000 steps), an error
# that grows as the MLP's falls, and the state block does not change that
# ({glue:text}`online_din_state_ratio:.1f` times). On Reacher the pair also fits worse and its $Q$
# drifts far below its policy's return, while one BCN's drifts above it. This is where the
# InvertedDoublePendulum failure now points: the critic's fit of its own targets.

# %% tags=["nbval-check-output", "hide-input"]
online = online_probe(data / "diagnostics" / "online_probe.csv")
plots.save_table(online, out, "online_probe")
over_mlp = td_fit_over_mlp(online, "DIN", 10_000)
for key, critic in (("pair", "BCDA-DDPG (v2 pair)"),
                    ("state", "BCDA-DDPG (v2 pair + state block)")):
    glue(f"online_din_{key}_ratio", float(over_mlp[critic]), display=False)
online

# %% [markdown]
# **Lag or capacity?** Every 2,500 steps the probe also fits the run's current TD targets
# on its last 25,600 transitions afresh, by one ridge solve, and scores each fit on 2,048 of
# them held out (`bcda.studies.td_fit_capacity`). The run's critic fits its targets about
# as well as a fresh solve on its own nodes does (the median ratio "lag" is
# {glue:text}`cap_td_lag_max:.2f` at most), so its memory of older targets costs little.
# Held out, the same nodes' error is
# {glue:text}`cap_td_gap_min:.1f`-{glue:text}`cap_td_gap_max:.1f` times the MLP
# regressor's on the same targets, in BCDA's runs and in MLP-DDPG's, whose policy learns.
# The best other broad solve (the nodes recalibrated on recent data, or 3,000 enhancement
# nodes with λ = 1) brings that to
# {glue:text}`cap_td_best_min:.1f`-{glue:text}`cap_td_best_max:.1f` times. So the
# default critic's nodes, not its training rule, limit how well it fits this $Q$. Whether
# more of them (a wider Gram matrix, refactorised at every step) or better-placed ones make
# BCDA learn is the next test.

# %% tags=["hide-input"]
from bcda.studies import td_fit_capacity, td_fit_summary

td_fit = td_fit_capacity(data / "diagnostics" / "online_probe.csv")
fig = plots.td_fit_figure(td_fit)
plots.save_figure(fig, out, "td_fit",
                  alt="NMSE of each run's TD targets for the run's critic and fresh solves "
                      "against the environment step, per task and run")
plt.show()

# %% tags=["nbval-check-output", "hide-input"]
td_summary = td_fit_summary(td_fit)
glue("cap_td_lag_max", float(td_summary["online / fresh solve (lag)"].max()), display=False)
glue("cap_td_gap_min", float(td_summary["same nodes / MLP, held out"].min()), display=False)
glue("cap_td_gap_max", float(td_summary["same nodes / MLP, held out"].max()), display=False)
glue("cap_td_best_min", float(td_summary["best broad / MLP, held out"].min()),
     display=False)
glue("cap_td_best_max", float(td_summary["best broad / MLP, held out"].max()),
     display=False)
plots.save_table(td_fit, out, "td_fit")
td_summary

# %% [markdown]
# **More nodes, or a larger λ?** The solve that closed most of the gap on Reacher changed
# two things at once: 3,000 enhancement nodes and λ = 1. Probed again with each change
# alone (each held-out NMSE over the MLP regressor's, medians from 10,000 steps; runs probed
# before these two solves were added are left out):

# %% tags=["nbval-check-output", "hide-input"]
from bcda.studies import nodes_or_lam

nodes_lam = nodes_or_lam(td_fit)
plots.save_table(nodes_lam, out, "nodes_or_lam")
nodes_lam

# %% [markdown]
# On Reacher the node count does most of it, in BCDA's run and in MLP-DDPG's: 3,000
# enhancement nodes at the run's λ close much of the gap, λ = 1 on the run's 500 nodes
# hardly any, and λ = 1 on 3,000 nodes the most; more nodes want a larger ridge. But a
# closer fit of the targets is not yet a critic that learns, as the next probes show.

# %% [markdown]
# **Does a closer fit make BCDA learn?** Two end-to-end probes, seed 0, 30,000 steps,
# against Fig. 3's runs cut there. One re-places the pair's nodes every 5,000 steps
# (`bcn.recalibrate_every`, `bcda/specs/studies/recal_v2.toml`): the input and enhancement
# scales are measured again on 25,600 transitions of the buffer, and the output weights
# refitted to the $Q$ they had there. The other, the split probe
# (`scripts/split_probe.py`, `data/diagnostics/split_probe.csv`), fits an MLP critic beside
# the pair to the same targets. In one arm the actor ascends the pair while the MLP's target
# network gives the targets; in the other, the reverse; the control takes both from the MLP,
# under BCDA-DDPG's slower actor. Its "gradient agreement" is the mean cosine of the two
# critics' action gradients at the policy's actions, every 2,500 steps (for one action,
# 2 P(same sign) − 1).

# %% tags=["hide-input"]
from bcda.studies import PROBE_ARMS, PROBE_HIGHLIGHT, probe_curves, probe_summary

probes = {task: probe_curves(task, data) for task in ("DIN", "REA")}
fig = plots.probe_curves_figure(probes, [PROBE_ARMS[k] for k in PROBE_HIGHLIGHT])
plots.save_figure(fig, out, "probe_curves",
                  alt="Evaluation return against the step for MLP-DDPG, the default pair, "
                      "the pair with recalibrated nodes, the pair on the v4 critic, one BCN with "
                      "1,500 enhancement nodes and the arms of the split probe, on "
                      "InvertedDoublePendulum and Reacher")
plt.show()

# %% tags=["nbval-check-output", "hide-input"]
probe_table = probe_summary(probes)
plots.save_table(probe_table, out, "probe_summary")
arm_key = {label: key.replace("-", "_") for key, label in PROBE_ARMS.items()}
for (task, arm), row in probe_table.iterrows():  # the method and status pages' numbers
    glue(f"probe_{task}_{arm_key[arm]}", float(row["final return"]), display=False)
v2_split = [PROBE_ARMS[k] for k in ("bcn-actor", "mlp-actor", "mlp-mlp")]
glue("probe_agreement_max", float(probe_table.loc["DIN"].loc[v2_split, "gradient agreement"]
                                  .max()), display=False)
glue("probe_agreement_v4", float(probe_table.loc[("DIN", PROBE_ARMS["v4-bcn-actor"]),
                                                 "gradient agreement"]), display=False)
probe_table

# %% [markdown]
# **Neither probe makes the pair learn** (the mean of the last 10 evaluations to 30,000
# steps). Re-placed nodes end InvertedDoublePendulum at {glue:text}`probe_DIN_recal:.0f`
# (the default pair {glue:text}`probe_DIN_BCDA_DDPG:.0f`, MLP-DDPG
# {glue:text}`probe_DIN_DDPG:.0f`) and Reacher at {glue:text}`probe_REA_recal:.1f`
# ({glue:text}`probe_REA_BCDA_DDPG:.1f` and {glue:text}`probe_REA_DDPG:.1f`). The split
# probe's control learns InvertedDoublePendulum ({glue:text}`probe_DIN_mlp_mlp:.0f`), so
# neither the harness nor the slower actor is what fails. Both other arms fail: the actor
# that ascends the pair ends at {glue:text}`probe_DIN_bcn_actor:.0f` on the MLP's targets,
# and the actor that ascends the MLP ends at {glue:text}`probe_DIN_mlp_actor:.0f` on the
# pair's. So on InvertedDoublePendulum the pair fails at both of a critic's jobs: its values
# are poor targets to bootstrap on, and its action gradient is no direction to climb even
# on good targets. Fitted to the same targets as the MLP, its gradient agrees with the
# MLP's by a mean cosine of at most {glue:text}`probe_agreement_max:.2f`.
#
# **Nor do more nodes.** The solve that closed most of Reacher's gap had 3,000 enhancement
# nodes at λ = 1, too costly for a run. One BCN with 1,500 nodes at λ = 1
# (`bcda/specs/studies/nodes_v2.toml`) ends InvertedDoublePendulum at
# {glue:text}`probe_DIN_nodes1500:.0f`, level with the default pair.

# %% [markdown]
# The same study on `v3` (`bcda/specs/studies/rules_v3.toml`, without the λ variants: at
# the default λ `v3`'s action gradient already survives noisy targets). Its first runs
# came after `v2`'s; a row with fewer than 3 seeds is not complete.

# %% tags=["nbval-check-output", "hide-input"]
rules_v3 = rules_table(data, spec="rules_v3")
plots.save_table(rules_v3, out, "rules_v3_table")
rules_v3[["seeds", "diverged", "diverged at", "max average return", "final return",
          "step to 90% of MLP final", "ms/step"]]

# %% tags=["hide-input"]
# Why `v3` is not the default: its weights and rounding after 100 accumulated fits, and the
# conditioning of its span without repeats (`scripts/v3_conditioning.py`).
from bcda.studies import conditioning_facts

for name, value in conditioning_facts(read_diagnostic("v3_conditioning.json")).items():
    glue(name, value, display=False)  # the method page's
for name, table in (("v3", rules_v3), ("v2", rules)):  # and its Reacher finals, one BCN
    glue(f"{name}_REA_one_final", float(table.loc[("REA", "BCDA-DDPG (one BCN)"), "final return"]),
         display=False)
glue("v2_REA_pair_final", float(rules.loc[("REA", "BCDA-DDPG (pair, actor lr 1e-4)"), "final return"]),
     display=False)


# %% [markdown]
# ## A critic whose action gradient is fitted directly: `v4`
#
# **The construction.** `bcn.features="v4"` keeps `v2`'s nodes (ten windows, 500
# enhancement nodes, random biases, the intercept) but feeds them the state alone. The
# action enters through one block built on `bcn.action_terms` = 50 random nodes $z_s$ of the
# state: the columns $[z_s \mid a \otimes [1, z_s] \mid a_i a_j]$. With the output weights
# this is $Q = v(s) + g(s)^\top a + a^\top M a$, a second-order expansion in the action
# around each state, like NAF's quadratic advantage (Gu et al., 2016) but fitted by ridge
# regression. $\partial Q/\partial a = g(s) + 2 M a$ comes from that block alone.
#
# **What it can represent.** It passes {glue:text}`cap_v4_passes` of the
# {glue:text}`cap_tests` capability tests; the miss is InvertedPendulum's reward at the
# paper's λ. Under a state value its action gradient holds on all four tasks of the
# value-bowl figure above, above the MLP's.
#
# **It still does not learn InvertedDoublePendulum** (the probe figure and table above,
# seed 0, 30,000 steps). The pair on `v4` ends at {glue:text}`probe_DIN_v4:.0f` (at λ = 1,
# {glue:text}`probe_DIN_v4_lam1:.0f`), against the `v2` pair's
# {glue:text}`probe_DIN_BCDA_DDPG:.0f`. On Reacher it ends at
# {glue:text}`probe_REA_v4:.1f` ({glue:text}`probe_REA_v4_lam1:.1f`), a little above
# `v2`'s {glue:text}`probe_REA_BCDA_DDPG:.1f` and below MLP-DDPG's
# {glue:text}`probe_REA_DDPG:.1f`. In the split probe an actor that ascends the `v4` pair
# on the MLP's targets ends at {glue:text}`probe_DIN_v4_bcn_actor:.0f`, and the two critics'
# gradients agree by a mean cosine of {glue:text}`probe_agreement_v4:.2f`: chance, as with
# `v2`.
#
# **Why the tests did not see it.** They fit on uniform random actions, which are
# independent of the state. Near a policy the action is mostly a function of the state,
# $a \approx \pi(s)$ plus noise of 0.1 half-widths. The probe below fits the bowl under a
# state value on such actions (`scripts/near_policy_value_probe.py`,
# `data/diagnostics/near_policy_value.csv`). It also tries `v4` with its action measured
# from the policy's (`bcn.action_centre="target_policy"`, $a - \pi_t(s)$ in the block),
# which leaves the block only the exploration around the policy. The cells are the cosine of
# $\partial Q/\partial a$ with the bowl's gradient; `ratio` is the value's spread over the
# bowl's.

# %% tags=["nbval-check-output", "hide-input"]
from bcda.studies import near_policy_value

near = near_policy_value(data / "diagnostics" / "near_policy_value.csv")
plots.save_table(near, out, "near_policy_value")
near

# %% [markdown]
# **Near a policy every regressor loses the gradient as the value grows, the MLP as fast
# as any.** `v4` keeps the most on InvertedDoublePendulum, and measured from the policy's
# action it keeps the most on Reacher and HalfCheetah. End to end, that centred pair ends
# InvertedDoublePendulum at {glue:text}`probe_DIN_v4_centred:.0f` and Reacher at
# {glue:text}`probe_REA_v4_centred:.1f`. So a fit on stored samples cannot tell the MLP
# critic, which learns InvertedDoublePendulum, from the broad one, which does not. What
# fails there is not what a fit of $Q$ can represent, but how the critic's fit generalises
# inside the training loop. Fitted to the observed return of InvertedDoublePendulum's own
# replay as a run fits it and held out by episode (the table further up), `v4`'s error is
# {glue:text}`buffer_v4_nmse:.2f`, against `v2`'s {glue:text}`buffer_v2_nmse:.2f` and the
# MLP's {glue:text}`buffer_MLP_nmse:.2f`: within the bound, and no separation either.
