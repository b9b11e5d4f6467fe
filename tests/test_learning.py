"""Short runs that must learn: the MLP baselines solve InvertedPendulum-v5 within 30k steps.

A weak baseline would make every comparison in the book worthless (REFERENCE §6), so these
run in CI. Each stops at its first evaluation at or above the threshold.
"""

import pytest

import bcda
from bcda.config import CONFIGS

THRESHOLD = 900.0


def _reaches(algo: str, critic: str, seed: int, steps: int = 30_000) -> tuple[float, int]:
    cfg = CONFIGS[algo](env_id="InvertedPendulum-v5", critic=critic, seed=seed, steps=steps,
                        progress=False)
    result = bcda.train(cfg, stop=lambda p: p.mean_return >= THRESHOLD)
    assert result.status in ("ok", "stopped"), result.status
    return max(result.returns), result.steps[-1]


@pytest.mark.slow
@pytest.mark.parametrize("algo,seed", [("ddpg", 0), ("ddpg", 1), ("td3", 0), ("sac", 0)])
def test_mlp_baseline_solves_inverted_pendulum(algo, seed):
    best, at = _reaches(algo, "mlp", seed)
    assert best >= THRESHOLD, f"{algo} seed {seed}: best {best:.1f} by step {at}"


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_bcda_ddpg_with_the_default_rule_solves_inverted_pendulum(seed):
    """Issue 3's criterion: the broad critic's default rule learns, on both seeds."""
    best, at = _reaches("ddpg", "bcn", seed)
    assert best >= THRESHOLD, f"BCDA-DDPG seed {seed}: best {best:.1f} by step {at}"
