"""The gate of the broad critic (issue 36): on real random-policy (s, a) samples of each
task, the default BCN fits the functions a Q must be, on held-out samples, within bounds
the MLP reference meets (``bcda.capability.bounds``; scores in
``data/diagnostics/capability.json``, written by ``scripts/capability_scores.py``).

The same test also runs on the v1 construction wherever v1's stored score misses the bound
by a clear margin, and is then expected to fail (strict xfail: were v1 to pass, the test
could not tell the two apart). :func:`test_v1_fails_every_target_somewhere` checks that
those cells cover every target. The v2 cells that miss their bound are strict xfails too,
listed with their reason in :data:`V2_GAPS`: what the fixed critic still cannot do.
"""

import functools

import pytest
import torch

from bcda.bcn import BCN
from bcda.capability import (HELD_OUT, TARGETS, TRAIN, V1, V2, bcn_regressor, bounds,
                             even_fraction, passes, random_policy_sample, reference_rows, score)
from bcda.envs import TASKS

ROWS = reference_rows()
V2_GAPS = {  # what the fixed critic still cannot do as well as the bound asks (measured)
    ("PUS", "bowl"): "the bowl around a state-dependent centre: NMSE twice its bound",
    ("HCH", "bowl"): "the bowl around a state-dependent centre: NMSE 1.8x its bound",
    ("HCH", "reward"): "HalfCheetah's one-step reward: NMSE 1.7x its bound",
    ("HUM", "bowl"): "Humanoid's bowl: gradient cosine 0.80 against 0.82",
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
            gap = V2_GAPS.get((task, name))
            marks = (pytest.mark.xfail(strict=True, reason=gap),) if gap else ()
            yield pytest.param(task, name, V2, id=f"{task}-{name}-v2", marks=marks)
            if _clear_miss(task, name):
                yield pytest.param(task, name, V1, id=f"{task}-{name}-v1", marks=(
                    pytest.mark.xfail(strict=True, reason="v1 cannot represent it"),))


@pytest.mark.parametrize("task,name,cfg", _cases())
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
    """The bounds rest on stored scores: v2's on one task are recomputed here."""
    train, test = _sample("REA")
    for name in TARGETS:
        got = score(bcn_regressor(V2), train, test, name)
        want = _stored("REA", name, "v2")
        assert got["nmse"] == pytest.approx(want["nmse"], rel=1e-3, abs=1e-6), name


@pytest.mark.parametrize("task", ["INP", "REA", "HCH"])
def test_the_nodes_have_a_nontrivial_even_part(task):
    """v1's nodes are nearly odd in the standardised input (under 1 % of their energy even);
    v2's biases make a large share even, which a constant or -|a|^2 needs."""
    train, _ = _sample(task)
    x = train.x[:2000]
    shares = {}
    for label, cfg in (("v1", V1), ("v2", V2)):
        net = BCN(x.shape[1], cfg, torch.Generator().manual_seed(0), act_dim=train.act.shape[1])
        net.features.calibrate(x)
        shares[label] = even_fraction(net, x)
    assert shares["v1"] < 0.02 and shares["v2"] > 0.2, shares


NOISY = {"INP": "the bowl's gradient at cosine 0.86 under lambda = 2**-30",
         "REA": "the bowl's gradient at cosine 0.88 under lambda = 2**-30"}


@pytest.mark.parametrize("task,lam", [
    pytest.param(t, lam, id=f"{t}-lam{lam:g}", marks=(
        (pytest.mark.xfail(strict=True, reason=NOISY[t]),) if t in NOISY and lam < 1 else ()))
    for t in ("INP", "REA", "HCH") for lam in (V2.lam, 256.0)])
def test_the_action_gradient_survives_noisy_targets(task, lam):
    """TD targets are noisy. Fitted to the bowl plus noise of one standard deviation, the
    default BCN's dQ/da must still point along the true gradient (cosine >= 0.9) on
    held-out samples. At the default lambda the fit follows the noise on the one-action
    tasks (strict xfails: what the rule must fix); lambda = 256 shows the bound is met by
    the same nodes (``scripts/noisy_target_probe.py`` has the grid)."""
    import dataclasses

    train, test = _sample(task)
    got = score(bcn_regressor(dataclasses.replace(V2, lam=lam)), train, test, "bowl", noise=1.0)
    assert got["cosine"] >= 0.9, got
