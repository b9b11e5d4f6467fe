"""The gate of the broad critic (issue 36): on real random-policy (s, a) samples of each
task, the default BCN fits the functions a Q must be, on held-out samples, within bounds
the MLP reference meets (``bcda.capability.bounds``; scores in
``data/diagnostics/capability.json``, written by ``scripts/capability_scores.py``).

The default is the v2 construction; the cells where it misses its bound are strict xfails,
listed with their reason in :data:`V2_GAPS`: what the critic still cannot do. The same test
runs on v3 (linear feature nodes, max scaling: the closer fit, not the default), whose misses
are in :data:`V3_GAPS`, on v4 (the nodes on the state alone, the action to second order),
whose misses are in :data:`V4_GAPS`, and on v1 wherever v1's stored score misses the bound by a clear
margin (strict xfail: were v1 to pass, the test could not tell the two apart).
:func:`test_v1_fails_every_target_somewhere` checks that those cells cover every target.
"""

import dataclasses
import functools

import numpy as np
import pandas as pd
import pytest
import torch

from bcda.bcn import BCN
from bcda.capability import (HELD_OUT, STATE_BLOCK, TARGETS, TRAIN, V1, V2, V3, V4,
                             bcn_regressor, bounds, calibrated_bcn, even_fraction,
                             near_policy, passes, random_policy_sample, reference_rows, score,
                             value_bowl_score)
from bcda.envs import TASKS
from bcda.results import DATA

ROWS = reference_rows()
V3_GAPS = {  # what v3 cannot do as well as the bound asks (measured)
    ("INP", "reward"): "InvertedPendulum's reward, 1 until the pole falls: NMSE 1.1x its bound",
    ("HUM", "bowl"): "Humanoid's bowl: NMSE 1.3x its bound (its gradient cosine passes)",
}
V2_GAPS = {  # what the default critic cannot do as well as the bound asks: v3 fits all but HUM
    ("PUS", "bowl"): "the bowl around a state-dependent centre: NMSE twice its bound",
    ("HCH", "bowl"): "the bowl around a state-dependent centre: NMSE 1.8x its bound",
    ("HCH", "reward"): "HalfCheetah's one-step reward: NMSE 1.7x its bound",
    ("HUM", "bowl"): "Humanoid's bowl: gradient cosine 0.80 against 0.82",
}


V4_GAPS = {  # v4 (state nodes, the action to second order) passes every other cell
    ("INP", "reward"): "InvertedPendulum's reward at the paper's lambda: NMSE 0.44 (λ = 1: 0.16)",
}


def _stored(task: str, name: str, reg: str) -> dict:
    return next(r for r in ROWS if (r["task"], r["regressor"], r["target"]) == (task, reg, name))


def _clear_miss(task: str, name: str) -> bool:
    """v1's stored score misses the bound by a margin rounding cannot close."""
    got, limit = _stored(task, name, "v1"), bounds(task, name, ROWS)
    return got["nmse"] > 1.2 * limit["nmse"] or got.get("cosine", 1.0) < limit.get("cosine", -1.0) - 0.05


@functools.cache
def _sample(task: str):
    return random_policy_sample(task, TRAIN + HELD_OUT).split(TRAIN)


def _cases():
    for task in TASKS:
        for name in TARGETS:
            for label, cfg, gaps in (("v2", V2, V2_GAPS), ("v3", V3, V3_GAPS),
                                     ("v4", V4, V4_GAPS)):
                gap = gaps.get((task, name))
                marks = (pytest.mark.xfail(strict=True, reason=gap),) if gap else ()
                yield pytest.param(task, name, cfg, id=f"{task}-{name}-{label}", marks=marks)
            if _clear_miss(task, name):
                yield pytest.param(task, name, V1, id=f"{task}-{name}-v1", marks=(
                    pytest.mark.xfail(strict=True, reason="v1 cannot represent it"),))


@pytest.mark.parametrize("task,name,cfg", list(_cases()))
def test_default_bcn_fits_what_a_q_function_must_be(task, name, cfg):
    train, test = _sample(task)
    got = score(bcn_regressor(cfg), train, test, name)
    limit = bounds(task, name, ROWS)
    assert passes(got, limit), f"{task} {name}: {got} against {limit}"


def test_v1_fails_every_target_somewhere_and_the_constant_everywhere():
    missed = {name: [t for t in TASKS if _clear_miss(t, name)] for name in TARGETS}
    assert missed["constant"] == list(TASKS), missed
    assert all(len(missed[name]) >= 4 for name in TARGETS), missed


def test_the_stored_scores_are_those_the_code_gives_now():
    """The bounds and the book's figure rest on stored scores: v2's and v3's on one task are
    recomputed here."""
    train, test = _sample("REA")
    for label, cfg in (("v3", V3), ("v2", V2)):
        for name in TARGETS:
            got = score(bcn_regressor(cfg), train, test, name)
            want = _stored("REA", name, label)
            assert got["nmse"] == pytest.approx(want["nmse"], rel=1e-3, abs=1e-6), (label, name)


@pytest.mark.parametrize("task", ["INP", "REA", "HCH"])
def test_the_nodes_have_a_nontrivial_even_part(task):
    """v1's nodes are nearly odd in the standardised input (under 1 % of their energy even);
    v2's and v3's biases make a large share even, which a constant or -|a|^2 needs."""
    train, _ = _sample(task)
    x = train.x[:2000]
    shares = {}
    for label, cfg in (("v1", V1), ("v2", V2), ("v3", V3)):
        net = BCN(x.shape[1], cfg, torch.Generator().manual_seed(0), act_dim=train.act.shape[1])
        net.features.calibrate(x)
        shares[label] = even_fraction(net, x)
    assert shares["v1"] < 0.02 and shares["v2"] > 0.2 and shares["v3"] > 0.2, shares


NOISY_V2 = {"INP": "v2: the bowl's gradient at cosine 0.86", "REA": "v2: cosine 0.88"}


@pytest.mark.parametrize("task,label", [
    pytest.param(t, label, id=f"{t}-{label}", marks=(
        (pytest.mark.xfail(strict=True, reason=NOISY_V2[t]),) if label == "v2" and t in NOISY_V2
        else ()))
    for t in ("INP", "REA", "HCH") for label in ("v3", "v2")])
def test_the_action_gradient_survives_noisy_targets(task, label):
    """TD targets are noisy. Fitted to the bowl plus noise of one standard deviation, the
    default BCN's dQ/da must still point along the true gradient (cosine >= 0.9) on
    held-out samples, at the default lambda. v2, the default, follows the noise on the
    one-action tasks (strict xfails; its lambda grid: ``scripts/noisy_target_probe.py``);
    v3's nodes do not."""
    train, test = _sample(task)
    got = score(bcn_regressor({"v3": V3, "v2": V2}[label]), train, test, "bowl", noise=1.0)
    assert got["cosine"] >= 0.9, got


@pytest.mark.parametrize("task", ["REA", "HCH"])
def test_v3s_linear_windows_repeat_one_anothers_span_and_v2s_do_not(task):
    """Why v3, the closer fit, is not the default: a linear window is a linear map of the
    input, so v3's 200 feature nodes span at most the input's d + 1 directions (the action
    windows the action's), and its Gram matrix is singular but for the float32 nodes'
    rounding; the ridge then fixes W along those directions by rounding at lambda = 2**-30.
    v2's tanh windows span several times as many."""
    train, _ = _sample(task)
    x = train.x[:4000]
    ranks = {}
    for label, cfg in (("v2", V2), ("v3", V3)):
        net = BCN(x.shape[1], cfg, torch.Generator().manual_seed(0), act_dim=train.act.shape[1])
        net.features.calibrate(x)
        with torch.no_grad():
            A = net.features(x).double()
        z = A[:, 1:1 + (cfg.windows + cfg.action_windows) * cfg.feature_nodes]  # after the intercept
        ranks[label] = int(torch.linalg.matrix_rank(z, rtol=1e-5))  # nodes are float32
    d = x.shape[1]
    assert ranks["v3"] <= d + train.act.shape[1] + 2 and ranks["v2"] > 3 * ranks["v3"], ranks


def test_conditioning_facts_give_each_critics_weights_and_relative_rounding_and_the_cond_range():
    from bcda.studies import conditioning_facts

    probe = {"rounding": {"v2": {"w_norm": 9.0, "max_abs_q": 4.0, "moved_two": 4e-6, "moved_fused": 0},
                          "v3": {"w_norm": 6e4, "max_abs_q": 5.0, "moved_two": 0.01, "moved_fused": 0.05}},
             "deduplicated": [{"task": "INP", "cond_AtA": 1e12}, {"task": "REA", "cond_AtA": 3e18},
                              {"task": "HCH", "cond_AtA": 2e11}]}
    got = conditioning_facts(probe)
    assert (got["cond_v2_w_norm"], got["cond_v3_w_norm"]) == (9.0, 6e4)
    assert got["cond_v2_moved"] == pytest.approx(1e-6) and got["cond_v3_moved"] == pytest.approx(0.01)
    assert (got["cond_dedup_min"], got["cond_dedup_max"]) == (2e11, 3e18)


def test_the_stored_conditioning_probe_is_what_the_code_gives_now():
    """The method page's reason v3 is not the default rests on
    ``data/diagnostics/v3_conditioning.json`` (``scripts/v3_conditioning.py``). v2's weights
    are recomputed here to 0.1 % (its float32 nodes round differently on another CPU); v3's
    rounding differs between CPUs far more, so only what the page says of it is checked:
    weights over 1,000 times v2's, and rounding moving its Q over 1,000 times as far."""
    import sys

    from bcda.studies import conditioning_facts, read_diagnostic
    sys.path.insert(0, str(DATA.parent / "scripts"))
    from v3_conditioning import rounding

    stored = read_diagnostic("v3_conditioning.json")
    assert rounding(V2)["w_norm"] == pytest.approx(stored["rounding"]["v2"]["w_norm"], rel=1e-3)
    now = rounding(V3)
    assert now["w_norm"] > 1000 * stored["rounding"]["v2"]["w_norm"]
    facts = conditioning_facts(stored)
    assert facts["cond_v3_moved"] > 1000 * facts["cond_v2_moved"]
    assert facts["cond_v3_w_norm"] > 1000 * facts["cond_v2_w_norm"]


def test_the_stored_noisy_target_probe_is_what_the_code_gives_now():
    """The capability page's lambda figure rests on ``data/diagnostics/noisy_targets.csv``:
    two of its REA cells are recomputed here, at the default lambda and at 256 (to 1 %: the
    fit at 2**-30 is ill-conditioned, and its rounding differs between CPUs)."""

    from bcda.studies import noisy_targets
    probe = noisy_targets().set_index(["task", "target", "noise_sd", "lam"])
    train, test = _sample("REA")
    for lam in (2**-30, 256.0):
        got = score(bcn_regressor(dataclasses.replace(V2, lam=lam)), train, test, "bowl", noise=3.0)
        want = probe.loc[("REA", "bowl", 3.0, lam)]
        assert got["cosine"] == pytest.approx(want["cosine"], abs=0.01), lam
        assert got["nmse"] == pytest.approx(want["nmse"], rel=0.01), lam


@functools.cache
def _near_policy(task: str):
    """The policy-action probe's data (scripts/policy_action_probe.py): the uniform warm-up
    that calibrates, a smooth policy's noisy actions fitted, held-out states scored."""
    warm, rest = random_policy_sample(task, 12_000).split(2_000)
    train, test = rest.split(8_000)
    return warm, near_policy(train, warm, seed=1), {
        "same policy": near_policy(test, warm, seed=2),
        "another policy": near_policy(test, warm, seed=2, policy=6)}


@pytest.mark.parametrize("task,label", [
    pytest.param(t, label, id=f"{t}-{label}", marks=(
        (pytest.mark.xfail(strict=True, reason="v1 cannot represent it"),) if label == "v1"
        else ())) for t in ("INP", "DIN", "REA", "HCH") for label in ("v2", "v1")])
def test_the_action_gradient_holds_where_the_actor_moves(task, label):
    """Fitted on a policy's actions plus DDPG's exploration noise (calibrated on the uniform
    warm-up, as in a run), the default BCN's dQ/da on another policy's actions, where an
    actor's update takes it, points along the bowl's true gradient: a cosine at least the
    stored MLP's less 0.1 (data/diagnostics/policy_actions.csv). v1's is 0.42 or less."""
    probe = pd.read_csv(DATA / "diagnostics" / "policy_actions.csv")
    mlp = probe[(probe.task == task) & (probe.regressor == "MLP") & (probe.noise_sd == 0)
                & (probe.scored_on == "another policy")]["cosine"].item()
    warm, train, tests = _near_policy(task)
    got = score(bcn_regressor({"v1": V1, "v2": V2}[label], warm=warm), train,
                tests["another policy"], "bowl")
    assert got["cosine"] >= min(0.9, mlp - 0.1), (got, mlp)


def test_policy_action_range_reads_the_default_bcn_and_the_mlp_at_another_policys_clean_actions(
        tmp_path):
    from bcda.studies import policy_action_range

    rows = [("INP", "v2", V2.lam, 0.0, "another policy", 0.8), ("REA", "v2", V2.lam, 0.0,
            "another policy", 0.9), ("REA", "v2", 512.0, 0.0, "another policy", 0.1),
            ("REA", "v2", V2.lam, 1.0, "another policy", 0.2),
            ("REA", "v2", V2.lam, 0.0, "same policy", 0.3),
            ("INP", "MLP", np.nan, 0.0, "another policy", 0.95),
            ("REA", "MLP", np.nan, 0.0, "another policy", 0.97)]
    path = tmp_path / "pa.csv"
    pd.DataFrame(rows, columns=["task", "regressor", "lam", "noise_sd", "scored_on", "cosine"]
                 ).to_csv(path, index=False)
    assert policy_action_range(path) == {"pa_v2_min": 0.8, "pa_v2_max": 0.9,
                                         "pa_mlp_min": 0.95, "pa_mlp_max": 0.97}
    pd.DataFrame(rows[-2:], columns=["task", "regressor", "lam", "noise_sd", "scored_on",
                                     "cosine"]).to_csv(path, index=False)
    with pytest.raises(LookupError, match="no v2 rows"):
        policy_action_range(path)


def test_the_policy_action_probe_is_what_the_code_gives_now():
    probe = pd.read_csv(DATA / "diagnostics" / "policy_actions.csv")
    warm, train, tests = _near_policy("REA")
    for where, sample in tests.items():
        got = score(bcn_regressor(V2, warm=warm), train, sample, "bowl")
        row = probe[(probe.task == "REA") & (probe.regressor == "v2") & (probe.noise_sd == 0)
                    & (probe.lam == V2.lam) & (probe.scored_on == where)]
        assert got["cosine"] == pytest.approx(row["cosine"].item(), abs=2e-3), where


@pytest.mark.parametrize("mode", [
    pytest.param("clamp", marks=pytest.mark.xfail(strict=True, reason="the floored scale "
                 "saturates every mixed window at the rail")), "unit"])
def test_the_critic_still_sees_the_state_where_a_warm_up_constant_input_moves(mode):
    """InvertedDoublePendulum's last input, the cart's constraint force, is 0 on the whole
    random-policy warm-up and about +-10 once the cart meets the end of its rail. Calibrated
    on the warm-up, the BCN must still tell rail states apart by the poles' angles: its
    mixed feature windows (which read every input) differ between two such states. With
    the scale floored at 1e-6 the force enters 1e7 times too large and saturates them."""
    warm, _ = _sample("DIN")
    assert float(warm.obs[:, -1].abs().max()) == 0.0  # the premise: constant on the warm-up
    cfg = dataclasses.replace(V2, constant_inputs=mode)
    net = calibrated_bcn(cfg, warm)
    x = warm.x[:2].clone()
    x[:, 8] = -10.0  # both states at the rail
    x[1, 1] += 0.05  # the second pole a little further over
    mixed = [i for i, w in enumerate(net.features.windows) if w.weight[:-1].abs().min() > 0]
    with torch.no_grad():
        zs = net.features._windows(x)
    z = torch.cat([zs[i] for i in mixed], 1)
    assert float((z[0] - z[1]).abs().max()) > 1e-3


VALUE_GAPS = {  # under a state value 10x the bowl's spread (data/diagnostics/value_fit.csv)
    ("INP", "v2"): "cosine 0.77 against the MLP's 0.92",
    ("DIN", "v2"): "cosine 0.78 against the MLP's 0.93",
    ("REA", "v2"): "cosine 0.31 against the MLP's 0.84",
    ("HCH", "v2"): "cosine 0.44 against the MLP's 0.82",
    ("REA", "state block"): "cosine 0.47 against the MLP's 0.84",
    ("HCH", "state block"): "cosine 0.59 against the MLP's 0.82",
}


@pytest.mark.parametrize("task,label", [
    pytest.param(t, label, id=f"{t}-{label}", marks=(
        (pytest.mark.xfail(strict=True, reason=VALUE_GAPS[t, label]),)
        if (t, label) in VALUE_GAPS else ()))
    for t in ("INP", "DIN", "REA", "HCH") for label in ("v2", "state block", "v4")])
def test_the_action_gradient_survives_a_state_value(task, label):
    """Under a state value 10 times the bowl's standard deviation (Q once a policy learns),
    the BCN's dQ/da keeps the bowl's direction: a cosine at least the stored MLP's less 0.1.
    The default v2 fails on every task (strict xfails); a block fed by the state alone
    (``bcn.state_windows``) passes on the one-action tasks only; v4, whose nodes read the
    state alone and whose action enters to second order, passes on all four."""
    probe = pd.read_csv(DATA / "diagnostics" / "value_fit.csv")
    mlp = probe[(probe.probe == "value_bowl") & (probe.task == task) & (probe.ratio == 10)
                & (probe.regressor == "MLP")]["cosine"].item()
    train, test = _sample(task)
    cfg = {"v2": V2, "state block": STATE_BLOCK, "v4": V4}[label]
    got = value_bowl_score(bcn_regressor(cfg), train, test, 10)
    assert got["cosine"] >= min(0.9, mlp - 0.1), (got, mlp)


def test_td_fit_summary_reads_lag_and_capacity_and_gives_an_mlp_run_no_lag(tmp_path):
    """The online probe's split: known NMSEs give the ratios, from 10,000 steps only, and
    an MLP run (whose critic has no nodes) no lag."""
    from bcda.studies import td_fit_capacity, td_fit_summary
    rows = []
    for critic, online in (("BCDA-DDPG (v2 pair)", 0.06), ("DDPG (MLP)", 0.01)):
        for step in (7_500, 10_000):  # the median of two would show 7,500 steps
            early = step < 10_000
            rows.append({"task": "DIN", "critic": critic, "step": step, "return": 0.0,
                         "fit_nmse": 9.0 if early else online, "fresh_nmse_in": 0.05,
                         "fresh_nmse": 0.08, "recal_nmse": 0.06, "wide_nmse": 0.04,
                         "wide_recal_nmse": 0.05, "mlp_nmse": 0.02})
    rows.append({"task": "DIN", "critic": "old", "step": 10_000, "fit_nmse": 0.1})  # no split
    path = tmp_path / "online_probe.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    table = td_fit_capacity(path)
    assert "old" not in table.index.get_level_values("critic")
    summary = td_fit_summary(table)
    bcda_row = summary.loc[("DIN", "BCDA-DDPG (v2 pair)")]
    mlp_row = summary.loc[("DIN", "DDPG (MLP)")]
    assert bcda_row["online / fresh solve (lag)"] == 1.2  # 0.06 / 0.05; 7,500 steps left out
    assert np.isnan(mlp_row["online / fresh solve (lag)"])
    assert bcda_row["same nodes / MLP, held out"] == 4.0
    assert mlp_row["best broad / MLP, held out"] == 2.0


def test_nodes_or_lam_reads_each_solve_over_the_mlp_where_all_four_were_measured(tmp_path):
    from bcda.studies import nodes_or_lam, td_fit_capacity
    rows = [{"task": "REA", "critic": "DDPG (MLP)", "step": s, "fresh_nmse": 0.08,
             "lam1_nmse": 0.06, "wide_lam_nmse": 0.1, "wide_nmse": 0.04, "mlp_nmse": 0.02}
            for s in (10_000, 12_500)]
    rows.append({"task": "DIN", "critic": "DDPG (MLP)", "step": 10_000, "fresh_nmse": 0.08,
                 "wide_nmse": 0.04, "mlp_nmse": 0.02})  # probed before lam1 and wide_lam
    path = tmp_path / "online_probe.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    split = nodes_or_lam(td_fit_capacity(path))
    assert list(split.index) == [("REA", "DDPG (MLP)")]
    assert split.iloc[0].tolist() == [4.0, 3.0, 5.0, 2.0]


def test_probe_summary_orders_the_arms_and_averages_the_last_evaluations():
    from bcda.studies import PROBE_ARMS, probe_summary
    arms = list(PROBE_ARMS.values())
    curves = pd.DataFrame({"arm": [arms[3]] * 3 + [arms[0]] * 3, "step": [1, 2, 3] * 2,
                           "return": [1.0, 5.0, 3.0, 10.0, 20.0, 30.0],
                           "grad_cosine": [np.nan, 0.2, 0.4] + [np.nan] * 3})
    table = probe_summary({"DIN": curves}, last=2).loc["DIN"]
    assert list(table.index) == [arms[0], arms[3]]
    assert table.loc[arms[3], "final return"] == 4.0 and table.loc[arms[3], "best return"] == 5.0
    assert table.loc[arms[3], "gradient agreement"] == 0.3
    assert np.isnan(table.loc[arms[0], "gradient agreement"])


@pytest.mark.parametrize("with_column", [True, False])
def test_probe_curves_name_the_split_arms_by_mode_and_construction(tmp_path, with_column):
    """The split probe's rows name their arm by mode and the broad critic's construction;
    rows written before the construction column are the v2 critic's."""
    from bcda.studies import PROBE_ARMS, probe_curves
    (tmp_path / "diagnostics").mkdir()
    rows = pd.DataFrame({"task": ["DIN", "DIN", "REA"], "mode": ["bcn-actor"] * 3,
                         "construction": ["v2", "v4", "v4"], "step": [500] * 3,
                         "return": [1.0, 2.0, 3.0], "grad_cosine": [0.1, 0.9, 0.5]})
    if not with_column:
        rows = rows[rows["construction"] == "v2"].drop(columns="construction")
    rows.to_csv(tmp_path / "diagnostics" / "split_probe.csv", index=False)
    got = probe_curves("DIN", tmp_path)
    want = {PROBE_ARMS["bcn-actor"]: 1.0}
    if with_column:
        want[PROBE_ARMS["v4-bcn-actor"]] = 2.0
    assert dict(zip(got["arm"], got["return"])) == want


def test_measuring_the_action_from_the_policy_keeps_reachers_gradient_near_a_policy():
    """On near-policy actions (a = pi(s) plus DDPG's noise) under a state value ten times the
    bowl's spread, v4 with its action terms measured from the policy's action keeps the
    bowl's gradient (cosine above 0.6) where plain v4 does not (below 0.55): the terms then
    vary with the exploration alone. Also checks the stored probe's rows of the BCNs."""
    from bcda.capability import V4_CENTRED, near_policy, policy_action
    warm, later = _sample("REA")
    train, test = near_policy(warm, warm, seed=0), near_policy(later, warm, seed=1)
    got = {"v4": value_bowl_score(bcn_regressor(V4, warm=warm), train, test, 10),
           "v4, action from the policy's": value_bowl_score(
               bcn_regressor(V4_CENTRED, warm=warm, centre=policy_action(warm)), train, test, 10)}
    assert got["v4, action from the policy's"]["cosine"] > 0.6 > 0.55 > got["v4"]["cosine"], got
    stored = pd.read_csv(DATA / "diagnostics" / "near_policy_value.csv")
    for name, scores in got.items():
        row = stored[(stored.task == "REA") & (stored.ratio == 10) & (stored.regressor == name)]
        assert row["cosine"].item() == pytest.approx(scores["cosine"], abs=1e-3), name


LEARNED, BUFFER = "learned phase", "warm-up and learned phase"
REPLAY_GAPS = {  # held out by episode on BCDA-DDPG's own replay (data/diagnostics/policy_replay.csv)
    ("v2", LEARNED, True): "the learned phase alone, warm-up scales: NMSE 0.79 against the MLP's 0.10",
    ("v4", LEARNED, True): "the learned phase alone, warm-up scales: NMSE 1.71, worse than the mean",
    ("v4", LEARNED, False): "the learned phase alone, its own scales: NMSE 0.38, 3.7x the MLP's",
}
REPLAY_ROWS = {(label, warm): name for label, warm, name in (
    ("v2", True, "v2, λ = 2^-30"), ("v4", True, "v4"),
    ("v2", False, "v2, scales from the fitted data"), ("v4", False, "v4, scales from the fitted data"))}


def _stored_replay_fits() -> pd.DataFrame:
    stored = pd.read_csv(DATA / "diagnostics" / "policy_replay.csv")
    return stored[stored.replay == "BCDA-DDPG, 15k steps"].set_index(["fitted", "regressor"])


@functools.cache
def _replay_fit(label: str, fitted: str, warm: bool) -> float:
    """The held-out-episode NMSE of one BCN on BCDA-DDPG's own DIN replay."""
    from bcda.capability import episode_split, joined, replay
    warm_s, learned, test = episode_split(replay(DATA / "diagnostics" / "din_bcn_replay.npz"))
    fit_s = learned if fitted == LEARNED else joined(warm_s, learned)
    predict = bcn_regressor({"v2": V2, "v4": V4}[label], warm=warm_s if warm else None)(
        fit_s, fit_s.rew)
    with torch.no_grad():
        return float(((predict(test.x) - test.rew) ** 2).mean() / test.rew.var())


@pytest.mark.parametrize("label,fitted,warm", [
    pytest.param(label, fitted, warm, id=f"{label}-{fitted}-{'warm-up' if warm else 'own'}-scales",
                 marks=((pytest.mark.xfail(strict=True, reason=REPLAY_GAPS[label, fitted, warm]),)
                        if (label, fitted, warm) in REPLAY_GAPS else ()))
    for label in ("v2", "v4") for fitted in (BUFFER, LEARNED) for warm in (True, False)])
def test_the_critic_generalises_across_episodes_of_its_own_replay(label, fitted, warm):
    """On BCDA-DDPG's own InvertedDoublePendulum replay (seed 0, 15k steps), the observed
    return-to-go is predicted on 20 % of the learned phase's episodes, held out whole, within
    three times the error of the stored MLP regressor fitted the same way. Fitted as a run's
    buffer is (the warm-up and the other episodes), both constructions pass. Fitted on the
    learned phase alone, whose states spread over a third to a half of the warm-up's range in
    most inputs, they fail with warm-up scales (strict xfails), and v2 passes with its own."""
    mlp = _stored_replay_fits().loc[(fitted, "MLP"), "nmse"]
    got = _replay_fit(label, fitted, warm)
    assert got <= max(0.05, 3 * mlp), (got, mlp)


def test_the_stored_replay_probe_is_what_the_code_gives_now():
    stored = _stored_replay_fits()
    for (label, warm), name in REPLAY_ROWS.items():
        for fitted in (BUFFER, LEARNED):
            assert _replay_fit(label, fitted, warm) == pytest.approx(
                stored.loc[(fitted, name), "nmse"], rel=1e-3), (fitted, name)


def test_policy_replay_table_has_a_column_per_replay_and_fit_in_the_probes_order(tmp_path):
    from bcda.studies import policy_replay
    path = tmp_path / "policy_replay.csv"
    pd.DataFrame({"replay": ["B", "B", "B", "A"], "fitted": ["x", "x", "y", "x"],
                  "regressor": ["v2", "MLP", "v2", "v2"],
                  "nmse": [0.5, 0.1, 0.4, 0.3]}).to_csv(path, index=False)
    got = policy_replay(path)
    assert list(got.columns) == [("B", "x"), ("B", "y"), ("A", "x")]
    assert list(got.index) == ["v2", "MLP"] and got.loc["MLP", ("B", "x")] == 0.1


def test_gradient_drift_table_averages_each_phase_after_the_warm_up(tmp_path):
    from bcda.studies import gradient_drift
    path = tmp_path / "gradient_drift.csv"
    pd.DataFrame({"arm": ["a"] * 4, "step": [500, 1500, 2500, 3000],
                  "return": [1.0, 2.0, 4.0, 6.0], "sign_agreement": [1.0, 0.2, 0.4, 0.6],
                  "action_move": [0.0, 0.1, 0.2, 0.3]}).to_csv(path, index=False)
    got = gradient_drift(path, edges=(1000, 2000, 3000))
    assert list(got.index) == [("a", "1k-2k"), ("a", "2k-3k")]
    assert got.loc[("a", "2k-3k"), "return"] == 5.0
    assert got.loc[("a", "1k-2k"), "gradient sign agreement"] == 0.2


def test_td_fit_over_mlp_divides_each_critics_error_by_the_mlps_at_one_task_and_step(tmp_path):
    from bcda.studies import online_probe, td_fit_over_mlp
    rows = [{"task": t, "critic": c, "step": s, "return": 0.0, "fit_nmse": e, "q_over_mc": 1.0}
            for t, c, s, e in (("DIN", "DDPG (MLP)", 10_000, 0.02), ("DIN", "pair", 10_000, 0.09),
                               ("DIN", "pair", 20_000, 0.5), ("REA", "DDPG (MLP)", 10_000, 1.0))]
    path = tmp_path / "online_probe.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    online = online_probe(path)
    ratio = td_fit_over_mlp(online, "DIN", 10_000)
    assert ratio["pair"] == pytest.approx(4.5) and ratio["DDPG (MLP)"] == 1.0
    with pytest.raises(KeyError, match="no 'DDPG \\(MLP\\)' row on DIN at step 20000"):
        td_fit_over_mlp(online, "DIN", 20_000)


def test_learning_best_reads_the_latest_line_of_the_critic_and_overrides_asked(tmp_path):
    import json

    from bcda.studies import learning_best

    def line(best, **kw):
        return json.dumps({"algo": "ddpg", "critic": "bcn", "seed": 1, "cpu": "AMD EPYC 7B13",
                           "best": best, **kw})
    path = tmp_path / "learning.jsonl"
    path.write_text("\n".join([
        line(100.0),  # an older line: no construction recorded
        line(200.0, features="v2", overrides=[]),
        line(300.0, features="v2", overrides=["bcn.ensemble=1"]),
        line(400.0, features="v1", overrides=[]),
        line(250.0, features="v2", overrides=[]),  # re-measured: the latest counts
        line(999.0, features="v2", overrides=[], seed=0)]) + "\n")
    assert learning_best("AMD EPYC", path=path) == 250.0
    assert learning_best("AMD EPYC", ("bcn.ensemble=1",), path=path) == 300.0
    assert learning_best("AMD EPYC", features="v1", path=path) == 400.0
    with pytest.raises(LookupError, match="measure_learning.py ddpg bcn 1 1 bcn.actor_lr=none"):
        learning_best("AMD EPYC", ("bcn.actor_lr=none",), path=path)
    with pytest.raises(LookupError):
        learning_best("Intel", path=path)
