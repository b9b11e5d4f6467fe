"""Probe (issue 36): the bowl under a state value, on the actions a learning actor takes.

``value_fit_probe.py`` scores the bowl under a state value on uniform random actions,
independent of the state. Near a policy the action is mostly a function of the state
(``a = pi(s)`` plus noise of 0.1 half-widths, :func:`bcda.capability.near_policy`), so a
regressor can explain the state value through its action dependence. Here the same target
is fitted on such actions (the nodes calibrated on the uniform warm-up, as in a run) and
dQ/da scored against the bowl's gradient on later episodes, for v2, v4, v4 with the action
measured from the policy's (``bcn.action_centre``) and the MLP reference, at ratios of the
value's standard deviation to the bowl's up to 100.

Writes data/diagnostics/near_policy_value.csv.
    python scripts/near_policy_value_probe.py      (about 8 CPU minutes)
"""

from pathlib import Path

import pandas as pd
import torch

from bcda.capability import (HELD_OUT, TRAIN, V2, V4, V4_CENTRED, bcn_regressor,
                             mlp_regressor, near_policy, policy_action, random_policy_sample,
                             value_bowl_score)

OUT = Path(__file__).resolve().parent.parent / "data" / "diagnostics" / "near_policy_value.csv"
RATIOS = (0, 10, 30, 100)


def main():
    torch.set_num_threads(1)
    rows = []
    for task in ("DIN", "REA", "HCH"):
        warm, later = random_policy_sample(task, TRAIN + HELD_OUT).split(TRAIN)
        train, test = near_policy(warm, warm, seed=0), near_policy(later, warm, seed=1)
        regs = {"v2": bcn_regressor(V2, warm=warm), "v4": bcn_regressor(V4, warm=warm),
                "v4, action from the policy's": bcn_regressor(V4_CENTRED, warm=warm,
                                                              centre=policy_action(warm)),
                "MLP": mlp_regressor()}
        for ratio in RATIOS:
            for name, fit in regs.items():
                rows.append({"task": task, "regressor": name, "ratio": ratio,
                             **value_bowl_score(fit, train, test, ratio)})
                print(rows[-1], flush=True)
    pd.DataFrame(rows).to_csv(OUT, index=False)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
