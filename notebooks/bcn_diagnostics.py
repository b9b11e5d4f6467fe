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
# # Diagnostics: why the literal broad critic fails, and the default rule
#
# ```{warning}
# Every study on this page ran on the first broad critic, `bcn.features="v1"`. Its nodes
# had no effective bias and its readout no intercept, so its $Q$ was nearly odd in its
# input and could not fit a constant. The {doc}`capability page <critic_capability>` shows
# v1 against the fixed critic (`v2`, the default now) on the functions a $Q$ must fit,
# and the rules study on `v2`. The overestimation, the pair and the slower actor below were
# treatments of v1's symptoms.
# ```
#
# **The question.** Algorithm 1 of the paper fits the broad critic (BCN) by ridge
# regression on each sampled minibatch. Read literally (`bcn.rule=paper-literal`, see
# [the training rule](../book/method.md)), each fit sees only that minibatch of 256
# samples. This page measures what that does to the critic, and what the `default` rule
# (ridge on all minibatches so far, exponentially forgotten) changes.
#
# **The default critic of BCDA-DDPG** is a *pair* of such BCNs whose $Q$ is the minimum of
# the two, for the targets and the actor alike, trained against an actor with learning rate
# $10^{-4}$ (`bcn.ensemble=2`, `bcn.ensemble_q=min`, `bcn.actor_lr=1e-4`). The last two
# sections show why: a single BCN overestimates $Q$ end to end, and the pair with the slower
# actor keeps $Q$ in scale and reaches the learning criterion. The fixed-actor study fits one
# BCN per rule: it measures the fit, which is the same for each member of the pair.
#
# **What we compute.** Two stored studies, both on InvertedPendulum-v5 (INP):
#
# 1. *Policy evaluation* (`python -m bcda diagnose`, `bcda.diagnostics.study`). MLP-DDPG
#    is trained to a snapshot; its actor and replay buffer are then frozen. Fresh critics
#    (an MLP, a literal BCN, a default BCN) are fitted to $Q^\pi$ of that fixed actor on
#    that fixed buffer, with no actor updates, and scored every few thousand updates by
#    `bcda.diagnostics.report`. This separates "can the critic fit $Q$?" from "does
#    the actor-critic loop learn?".
# 2. *Rule trials*: short end-to-end BCDA-DDPG runs of several training rules, one seed
#    each, stopped early once a target was met.

# %% tags=["parameters", "remove-cell"]
data_dir = None  # results directory with a diagnostics/ folder; None: bcda.results.DATA
out_dir = None  # PNG, SVG and CSV go here; None: <repo>/_build/artefacts/bcn_diagnostics
within_steps = 30_000  # step budget of the learning criterion for the rule trials
criterion_seeds = [0, 1]  # seeds that must all reach the target with the default rule

# %% tags=["hide-input"]
import warnings

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm without ipywidgets

import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import Markdown, display
from myst_nb import glue

from bcda import nbparams, plots, studies

data = nbparams.data_path(data_dir) / "diagnostics"
out = nbparams.out_path(out_dir, "bcn_diagnostics")
within_steps = nbparams.integer("within_steps", within_steps)
target = 900  # fixed: the trials file stores the first step with a return >= 900
criterion_seeds = [nbparams.integer("criterion_seeds", s, 0) for s in criterion_seeds]
pe = studies.read_diagnostic("inp_policy_evaluation.json", data)
trials = studies.read_diagnostic("inp_rule_trials.json", data)
prov = pe.get("provenance", {})
print(f"policy evaluation: {pe['env_id']}, MLP-DDPG snapshot after {pe['snapshot_step']:,} steps "
      f"(evaluation return {pe['snapshot_return']:.1f}, seed {pe['seed']}), "
      f"{pe['updates']:,} updates per critic; mean Monte-Carlo return-to-go "
      f"{pe['mc_mean_return']:.2f}")
print(f"written by code version {prov.get('code_version')}, commit "
      f"{str(prov.get('git_commit'))[:7]}{' (dirty)' if prov.get('git_dirty') else ''}")

# %% [markdown]
# ## What each diagnostic measures
#
# All scores except the Monte-Carlo ones use 2,048 transitions drawn at random from the
# whole replay buffer: samples the critic was not just fitted on.
#
# * **`fit_nmse`, held-out fit error.** Mean squared error of $Q(s, a)$ against its TD
#   targets $r + \gamma (1 - d)\, Q'(s', \pi(s'))$ (each critic's own target network),
#   divided by the variance of the targets. 0 is a perfect fit; 1 is no better than a
#   constant. The literal rule solves a ridge problem on one minibatch of $N = 256$
#   samples with $L = 510$ nodes (1 window of 10 feature nodes, 500 enhancement nodes)
#   and $\lambda = 2^{-30}$. With more unknowns than equations and almost no penalty,
#   the solution nearly interpolates the 256 samples. It is then arbitrary in between,
#   so the held-out error stays high however long it trains.
# * **`w_norm`, output-weight norm, and `cond_A`.** $\lVert W \rVert$ of the BCN's ridge
#   weights, and the condition number of its node matrix $A$ on the held-out samples.
#   Near-interpolation with a tiny $\lambda$ needs huge, cancelling weights. $Q$ and its
#   action-gradient, which drives the actor, are sums of node outputs times those weights,
#   so large weights amplify every node's error. The accumulated (`default`) rule updates
#   $G \leftarrow f G + A^\top A$ and $b \leftarrow f b + A^\top y$ each fit. With
#   $f = 0.99$ it solves the ridge problem on about $256 / (1 - f) = 25{,}600$
#   forgotten samples instead of 256: far more equations than its 600 nodes. The data
#   then regularise the fit, not $\lambda$.
# * **`q_over_mc`, `q_mc_corr`: scale against Monte-Carlo returns.** $Q(s_t, a_t)$ on 5
#   noise-free episodes of the frozen actor, against their discounted returns-to-go
#   $G_t$. The ratio of means checks the level, and the correlation checks the ranking of
#   states. $G_t$ is cut where the episode ends, including the 1,000-step truncation,
#   while $Q^\pi$ bootstraps past it. So even a correct critic reads somewhat low near the
#   end of long episodes. Compare the critics with one another and with the jointly
#   trained MLP critic (the `reference` row), not with exactly 1.
# * **`grad_fd_rel`: is the autograd gradient the model's gradient?** The relative
#   difference between $\partial Q / \partial a$ from autograd and from central finite
#   differences ($\epsilon = 10^{-3}$) at $(s, \pi(s))$. The study runs the BCNs with
#   float64 nodes, so this measures the model, not rounding. Near 0 means the actor
#   receives the true gradient of the fitted $Q$, so a poor actor signal comes from the
#   fit, not from the plumbing.
# * **`grad_cos_ref`: does the actor signal point the same way as the MLP critic's?** The
#   mean per-sample cosine between the critic's $\partial Q / \partial a$ and that of the
#   jointly trained MLP critic, at the replay buffer's actions. INP has a 1-D action, so
#   each cosine is $\pm 1$: the value is $2p - 1$, where $p$ is the fraction of samples
#   where the two gradients have the same sign. About 0 means the sign is random with
#   respect to the MLP critic's. The reference is an estimate too, so this measures
#   agreement, not correctness. `grad_cos_ref_pi` is the same at the policy's own actions
#   $\pi(s)$, where the jointly trained actor sits near the reference critic's maximum:
#   there the reference's gradient is small and its sign noisy, so even a second MLP
#   critic agrees only at chance level.

# %% [markdown]
# ## The critics at the end of policy evaluation
#
# The last report of each critic. `update_ms` is thread CPU milliseconds per critic
# update, with the reports' own time left out. The `reference` row is the MLP critic
# trained jointly with the actor up to the snapshot. It has no `grad_cos_ref`, because
# it is the reference.

# %% tags=["nbval-check-output", "hide-input"]
last = studies.last_reports(pe)
print("\n".join(studies.critic_shapes(pe)))
plots.save_table(last, out, "diagnostics_last")
last.style.set_uuid("diag-last").format({c: "{:.3g}" for c in studies.REPORT_COLS}
                                       | {"update": "{:,.0f}"}, na_rep="")

# %% tags=["nbval-check-output", "hide-input"]
LITERAL, DEFAULT, MLP = "bcn:paper-literal", "bcn:default", "mlp"


def value(name, col):
    return float(last.loc[name, col]) if name in last.index else float("nan")


glue("diag_nmse_literal", value(LITERAL, "fit_nmse"), display=False)
glue("diag_nmse_default", value(DEFAULT, "fit_nmse"), display=False)
glue("diag_nmse_mlp", value(MLP, "fit_nmse"), display=False)
glue("diag_wnorm_literal", value(LITERAL, "w_norm"), display=False)
glue("diag_wnorm_default", value(DEFAULT, "w_norm"), display=False)
cost_ratio = value(DEFAULT, "update_ms") / value(MLP, "update_ms")
glue("diag_cost_default_over_mlp", cost_ratio, display=False)
Markdown(
    f"After {pe['updates']:,} updates the held-out fit error is "
    f"{value(LITERAL, 'fit_nmse'):.3g} for the literal BCN, {value(DEFAULT, 'fit_nmse'):.3g} "
    f"for the default BCN and {value(MLP, 'fit_nmse'):.3g} for the MLP critic. The "
    f"output-weight norm is {value(LITERAL, 'w_norm'):.3g} (literal) against "
    f"{value(DEFAULT, 'w_norm'):.3g} (default). A default-BCN update costs "
    f"{cost_ratio:.1f}x an MLP critic update.")


# %% [markdown]
# ## The diagnostics over the updates
#
# Held-out fit error (log scale), the level of $Q$ against Monte-Carlo returns, and the
# BCNs' output-weight norm (log scale). Dashed grey lines are the jointly trained MLP
# critic (`reference`).

# %% tags=["hide-input"]
fig = plots.policy_evaluation_figure(pe)
plots.save_figure(fig, out, "diagnostics_policy_evaluation")
plt.show()

# %% tags=["nbval-check-output", "hide-input"]
display(Markdown(
    f"**Fit is not the actor's signal.** At the replay buffer's actions, the sign of "
    f"$\\partial Q/\\partial a$ agrees with the jointly trained MLP critic's with cosine "
    f"{value(MLP, 'grad_cos_ref'):.2f} for a fresh MLP critic, "
    f"{value(LITERAL, 'grad_cos_ref'):.2f} for the literal BCN and "
    f"{value(DEFAULT, 'grad_cos_ref'):.2f} for the default BCN (0 is chance). The default "
    "rule fits $Q$ far better than the literal one, yet its action gradient carries no "
    "more sign information: the random features capture how $Q$ depends on the state much "
    "better than how it depends on the action. A rule that makes BCDA-DDPG learn reliably "
    "has to target the action dependence of $Q$."))

# %% [markdown]
# ## Which property of the literal rule stops it
#
# The rows named `bcn:literal, ...` (when the study was run with `--ablation`) are the
# literal rule with one property changed at a time: a minibatch of 2,048 instead of 256
# (more equations than its 510 nodes), the per-node standard-deviation scaling of the
# enhancement nodes, $\lambda = 1$ instead of $2^{-30}$, and the accumulated fit. The
# text below is computed from the table.

# %% tags=["nbval-check-output", "hide-input"]
ablation = [n for n in pe["critics"] if n.startswith("bcn:literal, ")]
if not ablation:
    text = ("This study was run without `--ablation`; rerun `python -m bcda diagnose "
            "--ablation` for the one-change-at-a-time rows.")
else:
    base = value(LITERAL, "fit_nmse")
    ranked = sorted(ablation, key=lambda n: value(n, "fit_nmse"))
    text = (f"Held-out fit error of the literal rule: {base:.3g}. One change at a time: "
            + "; ".join(f"{n[4:]} {value(n, 'fit_nmse'):.3g} (W norm {value(n, 'w_norm'):.3g})"
                        for n in ranked)
            + f". The largest single improvement comes from **{ranked[0][13:]}**.")
Markdown(text)

# %% [markdown]
# ## End-to-end rule trials
#
# Each row is one BCDA-DDPG run: its maximum evaluation return and the first step at
# which an evaluation reached 900 (empty: never). `critic ms` and `actor ms` are thread
# CPU milliseconds per update. The file's own description comes first.
#
# **One seed per rule: this is exploratory, not a result.** Rows marked "saturation probe"
# drew extra replay samples at each evaluation, so their trajectories differ from clean runs
# of the same seed. The text under the table checks the learning criterion of the
# broad-critic issue (with the `default` rule, seeds 0 and 1 both reach 900 within 30,000
# steps) on the clean runs of the rules study instead. In this file `default` is the rule
# with **one** BCN and the algorithm's actor learning rate (3e-4), the default before the
# pair of the last sections; the criterion below is checked on today's default.

# %% tags=["nbval-check-output", "hide-input"]
print(trials["what"])
table = studies.rule_trials_table(trials)
plots.save_table(table, out, "rule_trials")
table.style.set_uuid("rule-trials").format({"critic ms/update": "{:.1f}", "actor ms/update": "{:.1f}", "max return": "{:.0f}"},
                   na_rep="")

# %% tags=["nbval-check-output", "hide-input"]
default_ms, trial_ratio = studies.trial_costs(trials)
# the criterion, on the clean runs of the rules study (their first 30k steps are exactly what
# a 30k run gives): first evaluation >= target, per seed
reached = studies.first_reaching(nbparams.data_path(data_dir), criterion_seeds, within_steps,
                                 target)
reached_text = [line for _, line in reached.values()]
met = all(ok for ok, _ in reached.values())
Markdown(
    f"**The learning criterion** (the `default` rule reaches {target} on seeds "
    f"{', '.join(map(str, criterion_seeds))} within {within_steps:,} steps, checked on the clean "
    f"runs of the rules study below) is **{'met' if met else 'NOT met'}**: "
    + "; ".join(reached_text) + ".\n\n"
    f"**Cost.** A one-BCN `default`-rule critic update took {default_ms:.1f} ms "
    f"in these trials, {trial_ratio:.1f}x the literal rule's (the pair costs twice that: "
    "see the table of the next section). In the policy-evaluation study, "
    f"measured in one process on the same buffer, the `default` rule costs "
    f"{cost_ratio:.1f}x the MLP critic's update.")

# %% [markdown]
# ## The Q-value scale during training: one broad critic overestimates, a pessimistic pair does not
#
# The fixed-actor study above asks whether a rule can *fit* $Q$. End to end, the actor
# ascends the critic it is trained against, and the critic bootstraps from its own
# estimates at the actor's actions. This probe follows BCDA-DDPG on InvertedPendulum-v5
# (one BCN: seed 0, a candidate also on seed 1; the pair: seeds 0-3; today's default, the
# pair with actor learning rate $10^{-4}$: seeds 0-2) and records the diagnostics every 2,500 steps on
# held-out replay samples; the probe has its own random stream and leaves the run bitwise unchanged (the default row's
# returns are checked against the clean rules-study run when the file is written). The
# reward is 1 per step and $\gamma = 0.99$, so **no true $Q$ exceeds 100**.

# %% tags=["hide-input"]
qs = studies.read_diagnostic("inp_q_scale.json", data)
print(qs["what"])
fig = plots.q_scale_figure(qs)
plots.save_figure(fig, out, "q_scale")
plt.show()

# %% tags=["nbval-check-output", "hide-input"]
qtable = studies.q_scale_table(qs, within_steps)
plots.save_table(qtable, out, "q_scale")
facts = studies.q_scale_facts(qtable)  # this page's numbers and the method page's
for name, value in facts.items():
    glue(name, value, display=False)
qtable.round(3)

# %% tags=["nbval-check-output", "hide-input"]
first = qtable["first step >= 900"]
ms = qtable["critic ms/update"]
pair = studies.q_scale_group(qtable, "pair")
dflt_rows = studies.q_scale_group(qtable, "pair, actor lr 1e-4")
one_rows = studies.q_scale_group(qtable, "one BCN")


def at(rows) -> str:
    return ", ".join("never" if pd.isna(x) else f"{int(x):,}" for x in first[rows])


text = (
    f"With **one BCN** (the earlier default) the mean $Q$ passes the largest possible true "
    f"value (100) early and peaks at {facts['qs_one_peak']:.0f}, "
    f"{facts['qs_one_peak'] / 100:.0f}x too large, while "
    "the fit error stays small: the critic fits its own inflated targets well. This is the "
    "overestimation of bootstrapped, actor-maximised Q-learning, grown by a "
    f"linear-in-weights model whose output weights are large (W norm {facts['qs_one_wnorm']:.3g}). "
    f"The MLP critic's $Q$ stays below 100 (peak {facts['qs_mlp_peak']:.0f}). "
    "A larger ridge $\\lambda$, dropout 0.2 and one BCN per twin with the minimum target "
    "(`n_critics=2`, the actor on the first) each slow or stop the inflation, but none both "
    "keeps $Q$ in scale and learns on both seeds tried.")
if facts["qs_pair_n"]:
    text += (
        f"\n\nThe **pair** (two BCNs, $Q$ their minimum for the targets *and* the actor) "
        f"reached 900 on {facts['qs_pair_reached']} of {facts['qs_pair_n']} seeds tried, at "
        f"{at(pair)} steps, with $Q$ peaking at "
        f"{facts['qs_pair_peak_min']:.0f}-{facts['qs_pair_peak_max']:.0f} "
        f"(above the true bound on {facts['qs_pair_above']} seeds).")
if facts["qs_dflt_n"]:
    text += (
        f" With the slower actor (learning rate $10^{{-4}}$, **today's default**) $Q$ peaks at "
        f"{facts['qs_dflt_peak_max']:.0f} and {facts['qs_dflt_reached']} of "
        f"{facts['qs_dflt_n']} seeds reached 900, at {at(dflt_rows)} steps. Neither holds "
        "1000 for long (the column of evaluations at or above 900): the broad critic now "
        "finds a good policy on every seed tried, but keeps it less well than the MLP critic. "
        f"A pair costs two BCN fits: {ms[dflt_rows].mean():.1f} ms per critic update against "
        f"{ms[one_rows].mean():.1f} ms for one BCN in these runs.")
Markdown(text)

# %% [markdown]
# ## Input scaling of the action: a fixed-actor probe
#
# A shorter policy-evaluation run (6,000 updates, same snapshot) of the accumulated rule
# with the action input stretched 3x (`bcn.action_scale=3`), against the plain rule and an
# MLP critic. It targets the weakness found above: how $Q$ depends on the action.

# %% tags=["nbval-check-output", "hide-input"]
probe = studies.read_diagnostic("inp_pe_probe.json", data, missing_ok=True)
if probe is None:
    print("no probe file (data/diagnostics/inp_pe_probe.json)")
else:
    print(probe["what"])
    probe_table = studies.probe_table(probe)
    for name in ("default", "ascale3"):  # the method page's
        glue(f"pe_probe_cos_{name}", float(probe_table.loc[name, "grad_cos_ref"]), display=False)
probe_table if probe is not None else None

# %% [markdown]
# ## The rules at 50,000 steps, three seeds
#
# Issue 3's comparison (spec `bcda/specs/studies/rules.toml`, run with
# `python -m bcda reproduce --only rules --steps 50000 --seeds 3`): MLP-DDPG, BCDA-DDPG's
# default (the pair of BCNs with the slower actor), the earlier default (one BCN, actor
# learning rate 3e-4) and the `paper-literal` rule on INP, REA and HCH. Each cell is the
# rule's final return (the seed mean of its last 10 evaluations) and its best seed-mean
# return, with the seed count where it is below 3 and the diverged runs. The CSV adds each
# run's maximum, the first step at 90 % of MLP-DDPG's final return, and thread CPU per step
# and per update.

# %% tags=["nbval-check-output", "hide-input"]
rules = studies.rules_table(nbparams.data_path(data_dir))
plots.save_table(rules, out, "rules_table")
for name, value in studies.rules_facts(rules).items():  # the method page's numbers
    glue(name, value, display=False)
studies.rules_by_task(rules)

# %% [markdown]
# ## Reacher: the actor's actions grow under a broad critic
#
# On Reacher every broad-critic variant ends *below* the return of its untrained actor
# (the table above). Reacher's reward is the negative distance of the fingertip to the
# target minus the control cost $\sum_i a_i^2$ per step (50 steps an episode). This probe
# (`scripts/rea_actions.py`, seed 0, 16,000 steps) applies the deterministic actor to the
# last 5,000 replay states at every evaluation and records the mean control cost and the
# share of action components beyond 0.95.

# %% tags=["hide-input"]
acts = studies.read_diagnostic("rea_actions.json", data, missing_ok=True)
if acts is None:
    print(f"no probe file ({data / 'rea_actions.json'}): it is written by "
          f"{studies.MAKERS['rea_actions.json']}")
else:
    rea = studies.rea_actions(acts)
    fig = plots.rea_actions_figure(rea)
    plots.save_figure(fig, out, "rea_actions")
    plt.show()

# %% tags=["nbval-check-output", "hide-input"]
if acts is not None:
    last = rea.iloc[-1]
    ratio = float(last[("bcn", "mean_sq_action")] / last[("mlp", "mean_sq_action")])
    glue("rea_probe_steps", int(rea.index[-1]), display=False)  # the method page's numbers
    glue("rea_cost_ratio", ratio, display=False)
    text = (
        f"After {rea.index[-1]:,} steps the MLP critic's actor pays a control cost of "
        f"{last[('mlp', 'mean_sq_action')]:.3f} per step (return {last[('mlp', 'return')]:.1f}); "
        f"the pair's actor pays {last[('bcn', 'mean_sq_action')]:.3f}, "
        f"{ratio:.0f}x as much "
        f"(return {last[('bcn', 'return')]:.1f}), with "
        f"{last[('bcn', 'share_saturated')]:.0%} of its action components beyond 0.95. "
        f"About {50 * last[('bcn', 'mean_sq_action')]:.0f} of its episode's "
        f"{-last[('bcn', 'return')]:.0f} points of loss are control cost: the actor ascends a "
        "broad critic whose $Q$ does not penalise large actions the way the true return does, "
        "which is the action-dependence weakness the gradient cosine above points at.")
else:
    text = "The Reacher probe is not stored."
Markdown(text)
