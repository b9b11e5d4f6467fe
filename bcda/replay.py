"""Replay the first steps of a stored run and compare its evaluations, bit for bit.

A reader's check that the committed results come from this code: the stored config is
trained again, unchanged, and stopped after its evaluation at ``steps``; every evaluation
return up to there must equal the stored one exactly. On the machine and package versions
of the run (its provenance) they do; on another CPU the float rounding may differ, and the
first evaluation that differs says from where.
``python -m bcda verify --replay 7000 --runs 'INP-ddpg-*-s0-*'``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .config import config_from_dict, with_overrides
from .results import read_run
from .train import train


@dataclass(frozen=True)
class Replay:
    """The outcome of replaying one stored run."""

    file: str
    compared: int
    """Evaluations compared (those at or before the replayed step)."""
    first_difference: int | None
    """Step of the first evaluation whose return differs; None if every one is equal."""
    max_abs_difference: float
    same_machine: bool
    """Whether this CPU is the one the run's provenance names (equality is expected there)."""

    @property
    def identical(self) -> bool:
        return self.compared > 0 and self.first_difference is None


def replay(path: Path, steps: int, overrides: list[str] | None = None) -> Replay:
    """Train the stored run at ``path`` again up to its evaluation at ``steps`` (or its end)
    and compare the evaluation returns with the stored ones. ``overrides`` change the
    stored config first (e.g. ``["bcn.fused=true"]``: how soon another rounding shows)."""
    stored = read_run(Path(path))
    config = with_overrides(config_from_dict(stored["config"]), overrides or [])
    if steps < config.eval_every:
        raise ValueError(f"replay: steps={steps} is before the first evaluation "
                         f"(eval_every={config.eval_every})")
    result = train(config, stop=lambda p: p.step >= steps)
    pairs = [(s, a, b) for s, a, b in zip(stored["steps"], stored["returns"], result.returns)
             if s <= steps]
    diffs = [(s, abs(a - b)) for s, a, b in pairs
             if not (a == b or (math.isnan(a) and math.isnan(b)))]
    return Replay(Path(path).name, len(pairs), diffs[0][0] if diffs else None,
                  max((d for _, d in diffs), default=0.0),
                  stored["provenance"]["machine"]["cpu"] == result.provenance["machine"]["cpu"])
