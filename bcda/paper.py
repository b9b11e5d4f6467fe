"""The paper's numbers (Tables I-III) and what public baselines reach at about 100k steps.

Quoted, never computed: the book's verdicts compare our measurements with these.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

# Table I: maximum average reward over 5 trials (caption says 10,000 steps, text 100,000).
PAPER_TABLE1 = pd.DataFrame(
    {"DDPG": [1000, 9359.95, -1.39, -31.27, 995.51, 3451.64, 928.105],
     "BCDA-DDPG": [1000, 9359.97, -1.36, -27.43, 995.51, 3504.00, 928.10]},
    index=pd.Index(["INP", "DIN", "REA", "PUS", "ANT", "HCH", "HUM"], name="task"))

# Table II: average training time across 5 trials, seconds (TensorFlow on a Tesla T4 GPU).
PAPER_TABLE2 = pd.DataFrame(
    {"DDPG": [1324.22, 1309.80, 613.77, 700.51, 2433.38, 1519.29, 885.37],
     "BCDA-DDPG": [429.12, 511.84, 256.98, 425.63, 1648.25, 985.32, 689.25],
     "improvement %": [67.59, 60.92, 58.13, 39.24, 32.27, 35.15, 22.08]},
    index=PAPER_TABLE1.index)

# Table III: BCDA-DDPG on INP. "stated %" is the paper's column (signed: a decrease is
# negative); "%" is recomputed from the paper's own variances (REFERENCE.md §2).
_t3 = pd.DataFrame(
    {"training time (s)": [485.52, 521.15, 435.25],
     "variance": [12419.54, 6721.61, 19571.70],
     "stated %": [np.nan, -18.12, 89.59]},
    index=pd.Index(["lam=2**-30", "lam=2**-20", "lam=2**-40"], name="variant"))
_t3["%"] = 100 * (_t3["variance"] / _t3.loc["lam=2**-30", "variance"] - 1)
_t3.loc["lam=2**-30", "%"] = np.nan
PAPER_TABLE3 = _t3

# What public implementations reach at about 100k steps (REFERENCE.md §6: Tianshou, the TD3
# paper's curves, Spinning Up; mostly Gym v1-v3), as context for the final returns.
PUBLIC_100K = pd.DataFrame(
    {"DDPG": ["900-1000", "8300 (some seeds fail)", "-4.6", "no public figure", "-290 to 50",
              "4300-6300", "70-110"],
     "TD3": ["1000", "7200-9300", "-4.6", "about -44", "580-1250", "5300-5800", "220-500"],
     "SAC": ["1000", "9350", "-4.2", "no public figure", "800-1000", "5700-6500", "560-630"]},
    index=PAPER_TABLE1.index)

# The paper's ratios, from its own Tables II and III.
PAPER_TIME_RATIO = (PAPER_TABLE2["BCDA-DDPG"] / PAPER_TABLE2["DDPG"]).to_dict()
PAPER_VAR_RATIO = (PAPER_TABLE3["variance"] / PAPER_TABLE3.loc["lam=2**-30", "variance"]).to_dict()


def public_range(text: str) -> tuple[float, float] | None:
    """A public figure of ``PUBLIC_100K`` as (low, high): "900-1000", "-290 to 50", "about
    -44" (low = high); None where it gives no number."""
    pair = re.search(r"(-?\d+(?:\.\d+)?)\s*(?:-|to)\s*(-?\d+(?:\.\d+)?)", text)
    if pair:
        return float(pair[1]), float(pair[2])
    one = re.search(r"-?\d+(?:\.\d+)?", text)
    return (float(one[0]),) * 2 if one else None


def public_bands(algo: str) -> dict[str, tuple[float, float]]:
    """Per task, the public ``algo`` return at about 100k steps as a (low, high) band."""
    bands = {t: public_range(str(v)) for t, v in PUBLIC_100K[algo].items()}
    return {t: b for t, b in bands.items() if b is not None}


def table1_lines() -> dict[str, dict[str, float]]:
    """Per task, the paper's Table I maximum average reward of each algorithm."""
    return {t: row.to_dict() for t, row in PAPER_TABLE1.iterrows()}
