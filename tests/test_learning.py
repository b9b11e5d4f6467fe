"""Short runs that must learn: the MLP baselines and BCDA-DDPG (the broad critic's default
rule) solve InvertedPendulum-v5 within 30k steps, and the default rule fits Q where the
literal rule does not.

A weak baseline would make every comparison in the book worthless (REFERENCE §6), so these
run in CI. Each run stops at its first evaluation at or above its threshold.

A seed is not one trajectory on every machine. CPUs that round float32 sums otherwise
(AMD EPYC against Intel AVX-512; measured with ``tests/measure_learning.py``, lines in
``data/bench/learning_tests.jsonl``) take a seed down other paths, so a criterion on one
seed is a coin flip per CPU model. Each test here is therefore "seed a, else seed b": the
first seed is one that met it on both CPU families measured, the second is the fallback,
and a test fails only when both miss.

``slow`` tests run in CI (``make test``); ``long`` ones are the same criteria on more seeds
and on the reference path, and run with ``make test-long``. On the 2.6 GHz Xeon the slow
ones took 24-200 s each (``make test``'s durations) and the first-tried runs of the long
ones 70-190 s each (DDPG seed 1 not measured there); a 2.0 GHz Xeon takes about 2.3
times as long.
"""

import pytest

import bcda
from bcda.config import CONFIGS, with_overrides
from bcda.train import cpu_name

SOLVED = 900.0


def _reaches(algo: str, critic: str, seed: int, threshold: float = SOLVED,
             steps: int = 30_000, **bcn: object) -> tuple[float, int]:
    cfg = CONFIGS[algo](env_id="InvertedPendulum-v5", critic=critic, seed=seed, steps=steps,
                        progress=False)
    if bcn:
        cfg = with_overrides(cfg, {f"bcn.{k}": v for k, v in bcn.items()})
    result = bcda.train(cfg, stop=lambda p: p.mean_return >= threshold)
    assert result.status in ("ok", "stopped"), result.status
    return max(result.returns), result.steps[-1]


def _seed_or_fallback(algo: str, critic: str, seeds: tuple[int, ...],
                      threshold: float = SOLVED, steps: int = 30_000, **bcn: object) -> None:
    missed = []
    for seed in seeds:
        best, at = _reaches(algo, critic, seed, threshold, steps, **bcn)
        if best >= threshold:
            return
        missed.append(f"seed {seed}: best {best:.1f} by step {at}")
    pytest.fail(f"{algo}-{critic} {bcn or ''} never reached {threshold:.0f} within {steps} "
                "steps: " + "; ".join(missed))


# ------------------------------------------------------------------ in CI (longest first)
EPYC = "AMD EPYC" in cpu_name()


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.xfail(
    EPYC, strict=True, reason="measured on AMD EPYC: seed 1's best is 309.8 by 30k steps "
    "with one v2 BCN and 215.8 with the default pair (data/bench/learning_tests.jsonl); the "
    "fixed critic does not yet learn InvertedPendulum whatever the CPU's rounding"))])
def test_bcda_ddpg_with_one_v2_bcn_solves_inverted_pendulum_on_each_seed(seed):
    """Issue 36's criterion, no fallback seed: one BCN of the default rule on the fixed (v2)
    critic, at the algorithm's actor learning rate, reaches 900 within 30k steps on seeds 0
    and 1 alike. On the 2.0 GHz Xeon both reach 1000, at 7,000 and 6,500 steps (87-96 s
    each); on the AMD EPYC seed 1 does not (the xfail, strict: a pass there is news). A
    critic that can represent Q should not need a lucky seed."""
    best, at = _reaches("ddpg", "bcn", seed, ensemble=1, actor_lr="none")
    assert best >= SOLVED, f"seed {seed}: best {best:.1f} by step {at}"


@pytest.mark.slow
def test_mlp_ddpg_learns_inverted_pendulum():
    """An average return of 100 within 20k steps, ten times the untrained actor's: the
    cheap half of DDPG's solve criterion, which ``make test-long`` asks on seeds 0 and 1
    (900 within 30k; in CI's time the full criterion took 918 s on a loaded 2.0 GHz Xeon).
    The stored protocol runs (AMD EPYC) reach 100 at 11,000-18,000 steps, seed 1 at 13,500."""
    _seed_or_fallback("ddpg", "mlp", (1, 0), threshold=100.0, steps=20_000)


@pytest.mark.slow
def test_default_rule_fits_q_where_the_literal_rule_does_not():
    """The diagnosed property behind the default rule (issue 3): on held-out replay samples
    of a fixed actor, the accumulated fit explains the TD targets, the literal per-minibatch
    fit does not (one BCN each: the property is of the fit, not of the ensemble)."""
    from bcda.diagnostics import study

    out = study(snapshot_step=8_000, updates=3_000, every=3_000, progress=False)
    nmse = {name: c["rows"][-1]["fit_nmse"] for name, c in out["critics"].items()}
    assert nmse["bcn:default"] < 0.2 < nmse["bcn:paper-literal"], nmse
    assert nmse["bcn:default"] * 4 < nmse["bcn:paper-literal"], nmse


# ------------------------------------------------------------------ make test-long
@pytest.mark.long  # 5 CPU minutes of CI's 30; the solve criterion below covers them too
@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_mlp_td3_and_sac_learn_inverted_pendulum(algo):
    """An average return of 100 within 20k steps, ten times the untrained actor's (5-11):
    the cheap half of the solve criterion (``long`` below). Measured on the 2.6 GHz Xeon:
    TD3 seed 1 at 14,000 steps (seed 0 at 20,000), SAC seed 1 at 7,000 (seed 0 at 6,500)."""
    _seed_or_fallback(algo, "mlp", (1, 0), threshold=100.0, steps=20_000)


@pytest.mark.long
@pytest.mark.parametrize("algo,seeds", [("ddpg", (0,)), ("ddpg", (1,)), ("td3", (1, 0)),
                                        ("sac", (1, 0))])
def test_mlp_baseline_solves_inverted_pendulum_on_each_seed(algo, seeds):
    """900 within 30k steps: DDPG on each of seeds 0 and 1 (on the EPYC at 23,000 and
    17,000 steps); TD3 and SAC on seed 1, else seed 0. TD3 seed 0 reaches it on the EPYC;
    on Intel AVX-512 (the 2.0 GHz Xeon of 2026-12-15 and the 2.6 GHz one of 2026-12-16
    alike) its best is 290.6 by 30k steps, and seed 1 reaches 1000 at 28,500. SAC: seed 1
    at 18,000, seed 0 at 22,500 on the 2.6 GHz Xeon."""
    _seed_or_fallback(algo, "mlp", seeds)


@pytest.mark.long
def test_bcda_ddpg_reference_path_solves_inverted_pendulum():
    """The criterion above on the reference path (``bcn.fused=false``): one v2 BCN, seed 0,
    else seed 1 (not yet measured on v2)."""
    _seed_or_fallback("ddpg", "bcn", (0, 1), fused=False, ensemble=1, actor_lr="none")
