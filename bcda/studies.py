"""Our own studies beyond the paper's figures (specs in ``bcda/specs/studies/``).

:func:`rules_table` compares the broad critic's training rules: the
``default`` and ``paper-literal`` rules against MLP-DDPG (spec ``rules``: INP, REA, HCH,
50k steps, 3 seeds); ``spec="rules_v2"`` reruns it on the v2 critic.
:func:`capability_table` shows the capability tests' scores (``bcda.capability``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .results import DATA, SpecResults, seed_matrix

MLP_LABEL = "DDPG (MLP)"


def rules_table(data: Path = DATA, steps: int = 50_000, seeds: int = 3,
                frac: float = 0.9, overrides: dict | None = None,
                spec: str = "rules") -> pd.DataFrame:
    """Per task and variant: ok seeds, diverged runs (and where), max average return, final return, the first step at
    which the seed-mean curve reaches ``frac`` of MLP-DDPG's final return, and CPU cost.

    * max average return: max over evaluations of the seed-mean curve (Table I's statistic);
    * final return: seed mean of the last 10 evaluations (MLP's is the 90 % reference);
    * step to 90 %: first evaluation step where the seed-mean curve >= frac * MLP final
      (empty if never; for a negative-reward task such as REA, >= means "at least as
      good": frac * final is then above final, so the threshold is final / frac);
    * ms/step: thread CPU per environment step, all phases; critic and actor ms per update.
    """
    res = SpecResults(spec, data, steps, seeds, overrides=overrides)
    curves, runs = res.curves(), res.runs()
    variants = [v.label for v in res.spec.variants]
    rows = []
    for task in res.spec.tasks:
        mlp_final = np.nan
        for variant in variants:
            row: dict = {"task": task, "variant": variant, "seeds": 0, "diverged": 0}
            r_all = runs[(runs["task"] == task) & (runs["variant"] == variant)] if len(runs) else runs
            c_all = curves[(curves["task"] == task) & (curves["variant"] == variant)] \
                if len(curves) else curves
            if len(c_all):
                per = c_all.groupby("seed").agg(best=("return", "max"), status=("status", "first"))
                row["max return per run"] = ", ".join(
                    f"s{s}: {b:.0f}" + ("" if st == "ok" else " (diverged)")
                    for s, (b, st) in per.iterrows())
            if len(r_all):
                bad = r_all[r_all["status"] != "ok"]
                row["diverged"] = len(bad)
                row["diverged at"] = ", ".join(f"s{s}: {int(t):,}" for s, t in
                                               zip(bad["seed"], bad["diverged_step"].fillna(-1)))
            sub = c_all[c_all["status"] == "ok"] if len(c_all) else c_all
            if len(sub):
                row["seeds"] = int(sub["seed"].nunique())
                st, m = seed_matrix(sub)
                mean = m.mean(0)
                row["max average return"] = float(mean.max())
                row["final return"] = final = float(m[:, -10:].mean())
                if variant == MLP_LABEL:
                    mlp_final = final
                if np.isfinite(mlp_final):
                    thr = frac * mlp_final if mlp_final >= 0 else mlp_final / frac
                    hit = np.nonzero(mean >= thr)[0]
                    row[f"step to {frac:.0%} of MLP final"] = int(st[hit[0]]) if len(hit) else None
            r = r_all[r_all["status"] == "ok"] if len(r_all) else r_all
            if len(r):
                row["ms/step"] = float((1000 * r["cpu_s"] / r["steps_done"]).mean())
                for phase in ("critic", "actor"):
                    row[f"{phase} ms/update"] = float(
                        (1000 * r[f"{phase}_cpu_s"] / r[f"{phase}_calls"]).mean())
            rows.append(row)
    cols = ["seeds", "diverged", "diverged at", "max return per run", "max average return",
            "final return", f"step to {frac:.0%} of MLP final", "ms/step", "critic ms/update",
            "actor ms/update"]
    return pd.DataFrame(rows).set_index(["task", "variant"]).reindex(columns=cols)


def capability_table(rows: list[dict] | None = None) -> pd.DataFrame:
    """Per task and target: the held-out NMSE (a constant: relative RMSE) and action-gradient
    cosine of the v1 and v2 broad critics and the MLP reference, with the test's bounds and
    whether each critic passes (``bcda.capability``; scores from ``scripts/capability_scores.py``)."""
    from .capability import bounds, passes, reference_rows

    rows = rows or reference_rows()
    by = {(r["task"], r["target"], r["regressor"]): r for r in rows}
    out = []
    for task, target in dict.fromkeys((r["task"], r["target"]) for r in rows):
        limit = bounds(task, target, rows)
        row = {"task": task, "target": target, "NMSE bound": limit["nmse"],
               "cosine bound": limit.get("cosine", np.nan)}
        for reg in ("v1", "v2", "mlp"):
            r = by.get((task, target, reg))
            if r is None:
                continue
            row[f"{reg} NMSE"] = r["nmse"]
            row[f"{reg} cosine"] = r.get("cosine", np.nan)
            row[f"{reg} passes"] = passes(r, limit)
        out.append(row)
    return pd.DataFrame(out).set_index(["task", "target"])


def lambda_strength_table(task: str = "INP", path: Path | None = None) -> pd.DataFrame:
    """How strongly each lambda acts on a BCN's ridge fit (``scripts/lambda_strength.py``,
    :func:`bcda.capability.lambda_strength`), per construction, on one task: lambda over the
    Gram matrix's smallest eigenvalue, and the change of W from lambda = 2**-30's."""
    path = path or DATA / "diagnostics" / "lambda_strength.csv"
    d = pd.read_csv(path)
    d = d[d["task"] == task].copy()
    d["lambda"] = [f"2**{int(round(np.log2(v)))}" if v < 1 else f"{v:g}" for v in d["lam"]]
    return d.set_index(["features", "lambda"])[["smallest / largest eigenvalue",
                                                "lam / largest eigenvalue",
                                                "relative change of W"]]
