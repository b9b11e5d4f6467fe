"""Our own studies beyond the paper's figures (specs in ``bcda/specs/studies/``).

:func:`rules_table` compares the broad critic's training rules: the
``default`` and ``paper-literal`` rules against MLP-DDPG (spec ``rules``: INP, REA, HCH,
50k steps, 3 seeds); ``spec="rules_v2"`` reruns it on the v2 critic.
:func:`capability_table` shows the capability tests' scores (``bcda.capability``). The
readers of ``data/diagnostics/`` (the diagnostics page) give each stored probe as a frame.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from . import show
from .capability import bounds, passes, reference_rows
from .config import BCNConfig
from .envs import TASKS
from .results import DATA, SpecResults, seed_matrix

MLP_LABEL = "DDPG (MLP)"


def rules_table(data: Path = DATA, steps: int = 50_000, seeds: int = 3,
                frac: float = 0.9, overrides: dict | None = None,
                spec: str = "rules") -> pd.DataFrame:
    """Per task and the variants its spec plans there: ok seeds, diverged runs (and where),
    max average return, final return, the first step at which the seed-mean curve reaches
    ``frac`` of MLP-DDPG's final return, and CPU cost.

    * max average return: max over evaluations of the seed-mean curve (Table I's statistic);
    * final return: seed mean of the last 10 evaluations (MLP's is the 90 % reference);
    * step to 90 %: first evaluation step where the seed-mean curve >= frac * MLP final
      (empty if never; for a negative-reward task such as REA, >= means "at least as
      good": frac * final is then above final, so the threshold is final / frac);
    * ms/step: thread CPU per environment step, all phases; critic and actor ms per update.
    """
    res = SpecResults(spec, data, steps, seeds, overrides=overrides)
    curves, runs = res.curves(), res.runs()
    rows = []
    for task in res.spec.tasks:
        mlp_final = np.nan
        for variant in [v.label for v in res.spec.variants if not v.tasks or task in v.tasks]:
            row: dict = {"task": task, "variant": variant, "seeds": 0, "diverged": 0}
            r_all = runs[(runs["task"] == task) & (runs["variant"] == variant)] if len(runs) else runs
            c_all = curves[(curves["task"] == task) & (curves["variant"] == variant)] \
                if len(curves) else curves
            if len(c_all):
                per = c_all.groupby("seed").agg(best=("return", "max"), status=("status", "first"))
                row["max return per run"] = ", ".join(
                    f"s{s}: {b:.0f}" + ("" if st == "ok" else " (diverged)")
                    for s, (b, st) in per.iterrows())
                row["best run"] = float(per["best"].max())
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
    cols = ["seeds", "diverged", "diverged at", "max return per run", "best run",
            "max average return", "final return", f"step to {frac:.0%} of MLP final",
            "ms/step", "critic ms/update", "actor ms/update"]
    return pd.DataFrame(rows).set_index(["task", "variant"]).reindex(columns=cols)


def capability_table(rows: list[dict] | None = None) -> pd.DataFrame:
    """Per task and target: the held-out NMSE (a constant: relative RMSE) and action-gradient
    cosine of the v1 to v4 broad critics and the MLP reference, with the test's bounds and
    whether each critic passes (``bcda.capability``; scores from ``scripts/capability_scores.py``)."""

    rows = rows or reference_rows()
    by = {(r["task"], r["target"], r["regressor"]): r for r in rows}
    out = []
    for task, target in dict.fromkeys((r["task"], r["target"]) for r in rows):
        limit = bounds(task, target, rows)
        row = {"task": task, "target": target, "NMSE bound": limit["nmse"],
               "cosine bound": limit.get("cosine", np.nan)}
        for reg in ("v1", "v2", "v3", "v4", "mlp"):
            r = by.get((task, target, reg))
            if r is None:
                continue
            row[f"{reg} NMSE"] = r["nmse"]
            row[f"{reg} cosine"] = r.get("cosine", np.nan)
            row[f"{reg} passes"] = passes(r, limit)
        out.append(row)
    return pd.DataFrame(out).set_index(["task", "target"])


def capability_variants_table(path: Path | None = None) -> pd.DataFrame:
    """Cheap changes to the v2 critic against its capability gaps
    (``scripts/capability_variants.py``): per variant, its nodes L, the tests it passes of
    those run, and its held-out NMSE (for a gap missed on the gradient, cosine) on each test
    the plain v2 critic fails, the bound in the column's name."""
    d = pd.read_csv(path or DATA / "diagnostics" / "capability_variants.csv")
    base = d[d["variant"] == "v2"]
    gaps = base[~base["passes"].astype(bool)]
    g = d.groupby("variant", sort=False)
    out = pd.DataFrame({"nodes": g["nodes"].first(),
                        "passes": g["passes"].sum().astype(int).astype(str) + " of "
                        + g["passes"].size().astype(str)})
    for _, g in gaps.iterrows():
        limit = bounds(g["task"], g["target"])
        cos = bool(g["nmse"] <= limit["nmse"])  # missed on the cosine
        head = (f"{g['task']} {g['target']} cosine (≥ {limit['cosine']:.3g})" if cos else
                f"{g['task']} {g['target']} NMSE (≤ {limit['nmse']:.3g})")
        cell = d[(d["task"] == g["task"]) & (d["target"] == g["target"])].set_index("variant")
        out[head] = cell["cosine" if cos else "nmse"]
    return out.round(3)


def lambda_strength_table(task: str = "INP", path: Path | None = None) -> pd.DataFrame:
    """How strongly each lambda acts on a BCN's ridge fit (``scripts/lambda_strength.py``,
    :func:`bcda.capability.lambda_strength`), per construction, on one task: the Gram
    matrix's conditioning, lambda over its largest eigenvalue, whether the run's Cholesky
    solve factorises, and the change of W from lambda = 2**-30's."""
    path = path or DATA / "diagnostics" / "lambda_strength.csv"
    d = pd.read_csv(path)
    d = d[d["task"] == task].copy()
    d["lambda"] = [f"2**{int(round(np.log2(v)))}" if v < 1 else f"{v:g}" for v in d["lam"]]
    return d.set_index(["features", "lambda"])[["smallest / largest eigenvalue",
                                                "lam / largest eigenvalue",
                                                "Cholesky factorises", "relative change of W"]]


def noisy_targets(path: Path | None = None) -> pd.DataFrame:
    """The noisy-target probe (``scripts/noisy_target_probe.py``): per task, target, noise
    level (in the target's standard deviations) and lambda, one v2 BCN's held-out NMSE
    against the clean target and the cosine of its dQ/da with the true gradient."""
    return pd.read_csv(path or DATA / "diagnostics" / "noisy_targets.csv")


def policy_actions(path: Path | None = None) -> pd.DataFrame:
    """The policy-action probe (``scripts/policy_action_probe.py``), as a table: per task and
    regressor, the cosine of dQ/da with the bowl's true gradient on held-out states, at the
    fitted policy's actions and at another policy's, for clean and noisy (1 standard
    deviation) targets."""
    raw = pd.read_csv(path or DATA / "diagnostics" / "policy_actions.csv")
    lam = raw["lam"].map(lambda v: "" if pd.isna(v) else f", λ = 2^{np.log2(v):.0f}")
    several = raw.groupby("regressor")["lam"].transform("nunique") > 1  # λ tells them apart
    raw["critic"] = raw["regressor"] + lam.where(several, "")
    raw["column"] = raw["scored_on"] + np.where(raw["noise_sd"] > 0, ", noisy", ", clean")
    table = raw.pivot_table(index=["task", "critic"], columns="column", values="cosine",
                            sort=False)
    table = table[["same policy, clean", "another policy, clean", "same policy, noisy",
                   "another policy, noisy"]].round(2)
    table.columns.name = None
    return table


def policy_action_range(path: Path | None = None) -> dict[str, float]:
    """The method page's range of the policy-action probe: the cosine of dQ/da with the
    bowl's true gradient at another policy's actions, clean targets, over the tasks, for
    the default BCN (``v2`` at the default λ) and the MLP (``pa_<critic>_min``/``_max``)."""
    raw = pd.read_csv(path or DATA / "diagnostics" / "policy_actions.csv")
    clean = raw[(raw["noise_sd"] == 0) & (raw["scored_on"] == "another policy")]
    default = (clean["regressor"] == "v2") & np.isclose(clean["lam"], BCNConfig().lam)
    out = {}
    for name, rows in (("v2", clean[default]), ("mlp", clean[clean["regressor"] == "MLP"])):
        if rows.empty:
            raise LookupError(f"policy_action_range: no {name} rows in the probe")
        out[f"pa_{name}_min"], out[f"pa_{name}_max"] = (float(rows["cosine"].min()),
                                                        float(rows["cosine"].max()))
    return out


def value_fit(path: Path | None = None) -> pd.DataFrame:
    """The value-fit probe (``scripts/value_fit_probe.py``): the bowl under a state value,
    one row per task, regressor and ratio of the value's standard deviation to the bowl's
    (held-out NMSE and the cosine of dQ/da with the bowl's gradient)."""
    raw = pd.read_csv(path or DATA / "diagnostics" / "value_fit.csv")
    bowl = raw[raw["probe"] == "value_bowl"].astype({"ratio": int})
    return bowl.reset_index(drop=True)


def near_policy_value(path: Path | None = None) -> pd.DataFrame:
    """The near-policy value-bowl probe (``scripts/near_policy_value_probe.py``): per task
    and ratio of the state value's spread to the bowl's, each regressor's cosine of dQ/da
    with the bowl's gradient, on the actions a learning actor takes."""
    raw = pd.read_csv(path or DATA / "diagnostics" / "near_policy_value.csv")
    table = raw.pivot_table(index=["task", "ratio"], columns="regressor", values="cosine",
                            sort=False)
    table = table[list(dict.fromkeys(raw["regressor"]))].round(2)
    table.columns.name = None
    return table


def policy_replay(path: Path | None = None) -> pd.DataFrame:
    """The replay probe (``scripts/policy_replay_probe.py``): per regressor, the NMSE of the
    observed return-to-go on held-out episodes, per InvertedDoublePendulum replay and per
    data fitted (the learned phase alone, or with the warm-up as in a run's buffer)."""
    raw = pd.read_csv(path or DATA / "diagnostics" / "policy_replay.csv")
    table = raw.pivot_table(index="regressor", columns=["replay", "fitted"], values="nmse",
                            sort=False)
    table = table[list(dict.fromkeys(zip(raw["replay"], raw["fitted"])))].round(2)
    table.columns.names = [None, "fitted"]
    return table


def gradient_drift(path: Path | None = None, edges: tuple[int, ...] = (5_000, 10_000, 15_000,
                                                                    20_000)) -> pd.DataFrame:
    """The gradient-drift probe (``scripts/gradient_drift_probe.py``) per arm and phase of
    the run (the checks after each of ``edges``' first step up to the next): the mean
    return, the sign agreement of the actor's dQ/da with the previous check's, and how far
    the actor's actions moved. The checks before the first edge (the warm-up) are left out."""
    raw = pd.read_csv(path or DATA / "diagnostics" / "gradient_drift.csv")
    raw = raw[(raw["step"] > edges[0]) & (raw["step"] <= edges[-1])]
    phase = pd.cut(raw["step"], list(edges), labels=[f"{a // 1000}k-{b // 1000}k" for a, b in
                                                     zip(edges, edges[1:])])
    table = raw.groupby(["arm", phase], sort=False, observed=True)[
        ["return", "sign_agreement", "action_move"]].mean()
    table.index.names = ["arm", "steps"]
    return table.rename(columns={"sign_agreement": "gradient sign agreement",
                                 "action_move": "action move"}).round(
        {"return": 0, "gradient sign agreement": 2, "action move": 3})


def online_probe(path: Path | None = None, steps: tuple[int, ...] = (10_000, 20_000, 30_000)
                 ) -> pd.DataFrame:
    """The online probe (``scripts/online_probe.py``) at ``steps``: per task and critic,
    the return, the TD fit's NMSE on recent replay and Q over its policy's Monte-Carlo
    return."""
    raw = pd.read_csv(path or DATA / "diagnostics" / "online_probe.csv")
    raw = raw[raw["step"].isin(steps)]
    table = raw.pivot_table(index=["task", "critic", "step"],
                            values=["return", "fit_nmse", "q_over_mc"], sort=False)
    return table[["return", "fit_nmse", "q_over_mc"]].rename(columns={
        "fit_nmse": "TD fit NMSE", "q_over_mc": "Q / Monte-Carlo return"}).round(
        {"return": 1, "TD fit NMSE": 3, "Q / Monte-Carlo return": 2})


def td_fit_over_mlp(online: pd.DataFrame, task: str, step: int,
                    base: str = "DDPG (MLP)") -> pd.Series:
    """Per critic of :func:`online_probe`'s table, its TD fit's NMSE over ``base``'s on
    ``task`` at ``step``: how many times the MLP's error each critic makes on its own
    targets."""
    fit = online["TD fit NMSE"].xs((task, step), level=("task", "step"))
    if base not in fit.index:
        raise KeyError(f"no {base!r} row on {task} at step {step}: have {list(fit.index)}")
    return fit / fit[base]


TD_FIT_SOLVES = {"fit_nmse": "the run's critic (in-sample)",
                 "fresh_nmse_in": "one fresh solve, same nodes (in-sample)",
                 "fresh_nmse": "same nodes, held out",
                 "recal_nmse": "nodes recalibrated on recent data, held out",
                 "lam1_nmse": "same nodes, λ = 1, held out",
                 "wide_nmse": "3,000 enhancement nodes, λ = 1, held out",
                 "wide_lam_nmse": "3,000 enhancement nodes, the run's λ, held out",
                 "wide_recal_nmse": "3,000 nodes, λ = 1, recalibrated, held out",
                 "mlp_nmse": "MLP regressor, held out"}
"""The online probe's solves of a run's current TD targets (:func:`td_fit_capacity`)."""


def td_fit_capacity(path: Path | None = None) -> pd.DataFrame:
    """The online probe's split of the TD fit's error (``scripts/online_probe.py``): per
    task, run and step, the NMSE on 2,048 recent transitions of the run's current TD
    targets, of the run's critic and of fresh solves on the last 25,600 (the same broad
    nodes, the nodes recalibrated, more nodes, the reference MLP regressor). In an MLP run
    the broad solves use a fresh default pair calibrated on the warm-up. Rows from before
    the split was measured are left out."""
    raw = pd.read_csv(path or DATA / "diagnostics" / "online_probe.csv")
    raw = raw.dropna(subset=["fresh_nmse"]) if "fresh_nmse" in raw else raw.iloc[:0]
    order = {t: i for i, t in enumerate(TASKS)}  # the paper's task order
    raw = raw.sort_values(["task", "critic", "step"], key=lambda c: c.map(order).fillna(
        len(order)) if c.name == "task" else c)
    table = raw.set_index(["task", "critic", "step"]).reindex(columns=list(TD_FIT_SOLVES))
    return table.rename(columns=TD_FIT_SOLVES)


def td_fit_summary(table: pd.DataFrame, first: int = 10_000) -> pd.DataFrame:
    """:func:`td_fit_capacity` in three ratios per task and run, medians over the probe
    steps from ``first``: the run's critic over a fresh solve on its nodes, both in-sample
    (the accumulated fit's lag: 1 costs nothing; none for the MLP run, ``MLP_LABEL``);
    the same nodes held out over the MLP regressor (the capacity gap); the best broad solve
    held out over the MLP regressor."""
    t = table[table.index.get_level_values("step") >= first]
    broad = [TD_FIT_SOLVES[k] for k in ("fresh_nmse", "recal_nmse", "lam1_nmse", "wide_nmse",
                                         "wide_lam_nmse", "wide_recal_nmse")]
    mlp_run = t.index.get_level_values("critic") == MLP_LABEL
    lag = t[TD_FIT_SOLVES["fit_nmse"]] / t[TD_FIT_SOLVES["fresh_nmse_in"]]
    ratios = pd.DataFrame({
        "online / fresh solve (lag)": lag.where(~mlp_run),  # an MLP run's critic has no nodes
        "same nodes / MLP, held out": t[TD_FIT_SOLVES["fresh_nmse"]] / t[TD_FIT_SOLVES["mlp_nmse"]],
        "best broad / MLP, held out": t[broad].min(axis=1) / t[TD_FIT_SOLVES["mlp_nmse"]]})
    return ratios.groupby(level=["task", "critic"], sort=False).median().round(2)


PROBE_ARMS = {"DDPG": "MLP-DDPG (Fig. 3)",
              "BCDA-DDPG": "BCDA-DDPG, default pair (Fig. 3)",
              "recal": "pair, nodes recalibrated every 5,000 steps",
              "bcn-actor": "actor ascends the pair, targets from an MLP",
              "mlp-actor": "actor ascends an MLP, targets from the pair",
              "mlp-mlp": "MLP for both, BCDA's slower actor (control)",
              "v4": "pair on v4: state nodes, the action to second order",
              "v4-lam1": "pair on v4, λ = 1",
              "v4-centred": "pair on v4, the action from the target policy's",
              "v4-bcn-actor": "actor ascends the v4 pair, targets from an MLP",
              "nodes1500": "one BCN, 1,500 enhancement nodes, λ = 1"}
"""The arms of :func:`probe_curves`: what each run changes, in the order drawn."""
PROBE_HIGHLIGHT = ("DDPG", "BCDA-DDPG", "mlp-mlp", "mlp-actor")
"""The probe figure's coloured arms: the two references, and the split probe's arms whose
actor ascends an MLP; every other arm ascends a broad critic and stays near the pair."""

PROBE_STUDIES = {
    "recal_v2": {"BCDA-DDPG (pair, recalibrated every 5k)": "recal"},
    "quadratic_v4": {"BCDA-DDPG (v4 pair)": "v4", "BCDA-DDPG (v4 pair, lam = 1)": "v4-lam1"},
    "centred_v4": {"BCDA-DDPG (v4 pair, centred on the target policy)": "v4-centred"},
    "nodes_v2": {"BCDA-DDPG (one BCN, 1,500 enhancement nodes, lam 1)": "nodes1500"}}
"""The end-to-end probe studies of :func:`probe_curves`: each variant's arm."""


def probe_curves(task: str, data: Path = DATA, steps: int = 30_000) -> pd.DataFrame:
    """Seed 0's evaluation return against the step, up to ``steps``, for the probes of why
    BCDA-DDPG fails ``task``: Fig. 3's MLP-DDPG and default pair (their 100k-step runs, cut
    at ``steps``), the probe studies' runs (:data:`PROBE_STUDIES`) and the split probe's
    arms (``scripts/split_probe.py``, ``data/diagnostics/split_probe.csv``, keyed by mode
    and construction), each where stored. Columns: arm (:data:`PROBE_ARMS`' labels), step,
    return, grad_cosine (the split probe's agreement of the pair's and the MLP's action
    gradients)."""
    frames = []
    fig3 = SpecResults("fig3", data, 100_000, 1, tasks=[task]).curves()
    for variant in ("DDPG", "BCDA-DDPG"):
        f = fig3[(fig3["variant"] == variant) & (fig3["step"] <= steps)]
        frames.append(f.assign(arm=PROBE_ARMS[variant])[["arm", "step", "return"]])
    for study, arms in PROBE_STUDIES.items():
        c = SpecResults(study, data, steps, 1, tasks=[task]).curves()
        frames.append(c.assign(arm=c["variant"].map(arms).map(PROBE_ARMS))[
            ["arm", "step", "return"]])
    path = data / "diagnostics" / "split_probe.csv"
    if path.exists():
        split = pd.read_csv(path)
        split = split[(split["task"] == task) & (split["step"] <= steps)]
        built = split.get("construction", pd.Series("v2", index=split.index))  # v2 before
        key = split["mode"].where(built == "v2", built + "-" + split["mode"])
        frames.append(split.assign(arm=key.map(PROBE_ARMS))[
            ["arm", "step", "return", "grad_cosine"]])
    out = pd.concat([f for f in frames if len(f)], ignore_index=True)
    return out.reindex(columns=["arm", "step", "return", "grad_cosine"])


def probe_summary(curves: dict[str, pd.DataFrame], last: int = 10) -> pd.DataFrame:
    """:func:`probe_curves` (per task) per task and arm: the mean of its last ``last``
    evaluations, its best evaluation, and the split probe's mean gradient agreement."""
    tables = {}
    for task, c in curves.items():
        g = c.groupby("arm", sort=False)
        t = pd.DataFrame({"final return": g["return"].apply(lambda r: r.tail(last).mean()),
                          "best return": g["return"].max(),
                          "gradient agreement": g["grad_cosine"].mean()})
        tables[task] = t.loc[[a for a in PROBE_ARMS.values() if a in t.index]]
    return pd.concat(tables, names=["task", "arm"]).round(
        {"final return": 1, "best return": 1, "gradient agreement": 2})


NODES_OR_LAM = {"fresh_nmse": "500 enh. nodes, run's λ", "lam1_nmse": "500 enh. nodes, λ = 1",
                "wide_lam_nmse": "3,000 enh. nodes, run's λ", "wide_nmse": "3,000 enh. nodes, λ = 1"}
"""The four broad solves of :func:`nodes_or_lam`: enhancement nodes by λ."""


def nodes_or_lam(table: pd.DataFrame, first: int = 10_000) -> pd.DataFrame:
    """Which of node count and λ closes the capacity gap: per task and run where the probe
    measured all four (:data:`NODES_OR_LAM`), each held-out NMSE over the MLP regressor's,
    medians over the probe steps from ``first``."""
    t = table[table.index.get_level_values("step") >= first]
    cols = [TD_FIT_SOLVES[k] for k in NODES_OR_LAM]
    t = t.dropna(subset=cols)
    ratios = t[cols].div(t[TD_FIT_SOLVES["mlp_nmse"]], axis=0)
    ratios.columns = list(NODES_OR_LAM.values())
    return ratios.groupby(level=["task", "critic"], sort=False).median().round(2)


LEARNING_TESTS = DATA / "bench" / "learning_tests.jsonl"


def learning_best(cpu: str, overrides: tuple[str, ...] = (), features: str = "v2",
                  path: Path = LEARNING_TESTS) -> float:
    """The best evaluation of BCDA-DDPG's seed-1 learning test (InvertedPendulum, 30,000
    steps; ``tests/measure_learning.py``) on a CPU whose model name starts with ``cpu``, for
    a broad critic of ``features`` trained with ``overrides``: the latest line that records
    both. Raises, naming the command that measures it, where no line does."""
    lines = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    match = [d for d in lines if d["algo"] == "ddpg" and d["critic"] == "bcn" and d["seed"] == 1
             and d["cpu"].startswith(cpu) and d.get("features") == features
             and tuple(d.get("overrides", ())) == tuple(overrides)]
    if not match:
        raise LookupError(f"{path} has no seed-1 BCDA-DDPG line on {cpu!r} for {features} with "
                          f"{list(overrides)}: python tests/measure_learning.py ddpg bcn 1 1 "
                          + " ".join(overrides))
    return float(match[-1]["best"])


# ------------------------------------------------------------------ the diagnostics page
DIAGNOSTICS = DATA / "diagnostics"
MAKERS = {"inp_policy_evaluation.json": "python -m bcda diagnose (about an hour of CPU; "
                                        "`python -m bcda diagnose --help`)",
          "din_policy_evaluation.json": "python -m bcda diagnose --task DIN --v1 --variant "
                                        "'no action windows:bcn.action_windows=0' --variant "
                                        "'one action window:bcn.action_windows=1' --variant "
                                        "'lam 1:bcn.lam=1' (about 40 CPU minutes)",
          "inp_rule_trials.json": "the exploratory rule trials (stored with the repository)",
          "inp_q_scale.json": "scripts/q_scale_trials.py (run, then collect)",
          "inp_pe_probe.json": "a policy-evaluation probe (stored with the repository)",
          "rea_actions.json": "scripts/rea_actions.py (about 11 CPU minutes)",
          "v3_conditioning.json": "scripts/v3_conditioning.py (about 2 CPU minutes)"}
"""What writes each stored diagnostics file, for the error when one is missing."""
REPORT_COLS = ["fit_nmse", "q_over_mc", "q_mc_corr", "grad_cos_ref", "grad_cos_ref_pi",
               "grad_fd_rel", "w_norm", "cond_A", "update_ms"]


def read_diagnostic(name: str, directory: Path = DIAGNOSTICS, missing_ok: bool = False):
    """A stored diagnostics file (JSON); a missing one raises, naming what writes it (or,
    with ``missing_ok``, gives None)."""
    path = Path(directory) / name
    if not path.is_file():
        if missing_ok:
            return None
        raise FileNotFoundError(f"{path} does not exist: it is written by {MAKERS[name]}")
    return json.loads(path.read_text())


def conditioning_facts(probe: dict) -> dict[str, float]:
    """The method page's numbers from ``scripts/v3_conditioning.py``: per critic (v2, v3)
    the output-weight norm after 100 accumulated fits and how far rounding (two threads, or
    the fused path) moves Q at most, as a share of its largest value; and the range of
    cond(AᵀA) of v3's span without its repeated linear columns on the tasks probed."""
    out = {}
    for label, r in probe["rounding"].items():
        out[f"cond_{label}_w_norm"] = r["w_norm"]
        out[f"cond_{label}_moved"] = max(r["moved_two"], r["moved_fused"]) / r["max_abs_q"]
    conds = [row["cond_AtA"] for row in probe["deduplicated"]]
    return out | {"cond_dedup_min": min(conds), "cond_dedup_max": max(conds)}


def last_reports(pe: dict) -> pd.DataFrame:
    """The last report of each critic of the policy-evaluation study, and the jointly
    trained MLP critic's (``reference (joint MLP)``), one row each."""
    rows = {name: {"update": c["rows"][-1]["update"], **c["rows"][-1], "update_ms": c["update_ms"]}
            for name, c in pe["critics"].items()}
    rows["reference (joint MLP)"] = {"update": np.nan, **pe["reference"]}
    last = pd.DataFrame.from_dict(rows, orient="index").reindex(columns=["update"] + REPORT_COLS)
    last.index.name = "critic"
    return last


def critic_shapes(pe: dict) -> list[str]:
    """One line per broad critic of the study: its fit, nodes and lambda."""
    lines = []
    for name, c in pe["critics"].items():
        cfg = c["config"]
        if cfg:
            n = cfg["windows"] * cfg["feature_nodes"] + cfg["enhancement_nodes"]
            lines.append(
                f"{name}: fit={cfg['fit']}, {cfg['windows']} x {cfg['feature_nodes']} feature "
                f"+ {cfg['enhancement_nodes']} enhancement = {n} nodes, lam = {cfg['lam']:.3g}"
                + (f", forget {cfg['forget']} (about {256 / (1 - cfg['forget']):,.0f} "
                   "effective samples at batch 256)" if cfg["fit"] == "accumulate" else ""))
    return lines


def rule_trials_table(trials: dict) -> pd.DataFrame:
    """The exploratory rule trials, one row per run."""
    t = pd.DataFrame(trials["trials"])
    table = pd.DataFrame({
        "variant": t["variant"], "seed": t["seed"], "steps (budget)": t["steps"],
        "max return": t["max"], "first step >= 900": t["first900"].astype("Int64"),
        "critic ms/update": t["critic_ms"].round(1), "actor ms/update": t["actor_ms"].round(1),
        "code version": t["code"]})
    table.index.name = "trial"
    return table


def trial_costs(trials: dict) -> tuple[float, float]:
    """The exploratory trials' mean critic ms per update of the one-BCN ``default`` rule, and
    its ratio to the ``paper-literal`` rule's."""
    t = pd.DataFrame(trials["trials"])
    default = t.loc[t["variant"] == "default", "critic_ms"].mean()
    return float(default), float(default / t.loc[t["variant"] == "paper-literal", "critic_ms"].mean())


def probe_table(probe: dict) -> pd.DataFrame:
    """The action-scale probe (``inp_pe_probe.json``), one row per critic: the fit's NMSE,
    the action-gradient cosines to the reference critic, Q over the Monte Carlo return, the
    output-weight norm and ms per update."""
    return pd.DataFrame(probe["rows"]).set_index("name")[
        ["fit_nmse", "grad_cos_ref", "grad_cos_ref_pi", "q_over_mc", "w_norm", "ms"]]


def rules_by_task(rules: pd.DataFrame) -> pd.DataFrame:
    """:func:`rules_table` as one row per rule and one column per task: the final return and,
    in brackets, the best seed-mean return, with the count of ok seeds where it is below the
    study's and of diverged runs; missing where the rule was not run on the task."""
    full = rules["seeds"].max()

    def text(r: pd.Series) -> str | None:
        if not r["seeds"]:
            return None
        n, bad = int(r["seeds"]), int(r["diverged"])
        return (f"{r['final return']:,.1f} (best {r['max average return']:,.1f})"
                + (f", {n} seed{'s' * (n != 1)}" if n < full else "")
                + (f", {bad} diverged" if bad else ""))

    cells = rules.apply(text, axis=1).unstack("task")
    variants = list(dict.fromkeys(rules.index.get_level_values("variant")))
    out = cells.reindex(index=variants, columns=list(rules.index.unique("task")))
    return out.dropna(how="all").rename_axis(index="rule", columns=None)


def rules_facts(rules: pd.DataFrame, mlp: str = MLP_LABEL, default: str = "BCDA-DDPG (default)",
                one: str = "BCDA-DDPG (one BCN, actor lr 3e-4)",
                literal: str = "BCDA-DDPG (paper-literal)") -> dict[str, float]:
    """The numbers the method page reads from :func:`rules_table` (spec ``rules``, ``v1``):
    on Reacher the broad rules' best seed-mean return and their range of final returns
    against MLP-DDPG's best; on HalfCheetah the default's and MLP-DDPG's best seed-mean
    return and the literal rule's best single run; on InvertedPendulum each rule's critic
    CPU per update over MLP-DDPG's."""
    broad = [v for v in (default, one, literal) if v in rules.index.unique("variant")]
    rea, hch, inp = (rules.loc[t] for t in ("REA", "HCH", "INP"))
    cost = inp["critic ms/update"] / inp.loc[mlp, "critic ms/update"]
    return {"rules_REA_best_broad": float(rea.loc[broad, "max average return"].max()),
            "rules_REA_best_mlp": float(rea.loc[mlp, "max average return"]),
            "rules_REA_final_high": float(rea.loc[broad, "final return"].max()),
            "rules_REA_final_low": float(rea.loc[broad, "final return"].min()),
            "rules_HCH_best_default": float(hch.loc[default, "max average return"]),
            "rules_HCH_best_mlp": float(hch.loc[mlp, "max average return"]),
            "rules_HCH_literal_best_run": float(hch.loc[literal, "best run"]),
            "rules_cost_one_bcn": float(cost[one]), "rules_cost_pair": float(cost[default]),
            "rules_cost_literal": float(cost[literal])}


def first_reaching(data: Path, seeds: list[int], within: int, target: float,
                   spec: str = "rules", variant: str = "BCDA-DDPG (default)",
                   task: str = "INP") -> dict[int, tuple[bool, str]]:
    """Per seed, whether the stored 50k run of ``variant`` reaches ``target`` within
    ``within`` steps (its first evaluation at or above it), and a line saying so."""
    curves = SpecResults(spec, data, 50_000, 3).curves()
    if len(curves):
        curves = curves[(curves["task"] == task) & (curves["variant"] == variant)]
    out = {}
    for seed in seeds:
        c = curves[(curves["seed"] == seed) & (curves["step"] <= within)] if len(curves) else curves
        if not len(c) or c["step"].max() < within:
            out[seed] = (False, f"seed {seed}: its clean run is not stored yet")
            continue
        hit = c[c["return"] >= target]
        if len(hit):
            out[seed] = (True, f"seed {seed} reached {target} at {int(hit['step'].iloc[0]):,} steps")
        else:
            best = c.loc[c["return"].idxmax()]
            out[seed] = (False, f"seed {seed} did **not** reach {target} within {within:,} "
                                f"steps (best {best['return']:.0f} at {int(best['step']):,})")
    return out


Q_SCALE_GROUPS = {"one BCN": r"one BCN(,| s)", "pair": r"pair s",
                  "pair, actor lr 1e-4": r"pair, actor lr 1e-4", "MLP": r"MLP critic"}
"""The critic of each Q-scale trial, from its label."""


def q_scale_table(qs: dict, within: int) -> pd.DataFrame:
    """Per Q-scale trial: its returns, the mean Q at the last probe within ``within`` steps
    and at its peak, and its ``group`` (:data:`Q_SCALE_GROUPS`)."""
    rows = []
    for r in qs["trials"]:
        p = pd.DataFrame(r["probes"])
        last = p[p["step"] <= within].iloc[-1]
        rows.append({"trial": r["label"], "max return": r["max"],
                     "first step >= 900": r["first900"],
                     "evaluations >= 900": f"{sum(x >= 900 for x in r['returns'])} of "
                                           f"{len(r['returns'])}",
                     f"Q mean at {int(last['step']):,}": last["q_mean"],
                     "peak Q mean": p["q_mean"].max(), "W norm": last.get("w_norm", np.nan),
                     "fit NMSE": last["fit_nmse"],
                     "critic ms/update": r.get("critic_ms", np.nan),
                     "actor ms/update": r.get("actor_ms", np.nan)})
    table = pd.DataFrame(rows).set_index("trial")
    table["first step >= 900"] = table["first step >= 900"].astype("Int64")
    return table


def q_scale_group(table: pd.DataFrame, group: str) -> np.ndarray:
    """Which rows of :func:`q_scale_table` are trials of ``group``."""
    return table.index.str.match(Q_SCALE_GROUPS[group])


def q_scale_facts(table: pd.DataFrame, bound: float = 100.0) -> dict[str, float | int | str]:
    """The method page's numbers from :func:`q_scale_table`: one BCN's (seed 0) peak mean Q,
    and its W norm and fit error at the table's step; the MLP critic's peak; and, for the
    pair and today's default (the pair with the slower actor), the seeds that reached 900
    of those tried, their peak Q's range, the seeds above ``bound`` (the true Q's, 1/(1-γ)),
    the steps they reached 900 at and their evaluations at or above it."""
    peak, one = table["peak Q mean"], table.loc["one BCN s0"]
    out: dict[str, float | int | str] = {
        "qs_one_peak": float(peak["one BCN s0"]), "qs_one_wnorm": float(one["W norm"]),
        "qs_one_nmse": float(one["fit NMSE"]), "qs_mlp_peak": float(peak["MLP critic s0"])}
    for key, group in (("pair", "pair"), ("dflt", "pair, actor lr 1e-4")):
        rows = table[q_scale_group(table, group)]
        held = rows["evaluations >= 900"].str.split(" of ")
        out |= {f"qs_{key}_n": len(rows),
                f"qs_{key}_reached": int(rows["first step >= 900"].notna().sum()),
                f"qs_{key}_peak_min": float(rows["peak Q mean"].min()),
                f"qs_{key}_peak_max": float(rows["peak Q mean"].max()),
                f"qs_{key}_above": int((rows["peak Q mean"] > bound).sum()),
                f"qs_{key}_first": show.listing(
                    [f"{int(x):,}" for x in rows["first step >= 900"].dropna()]),
                f"qs_{key}_held": show.listing(list(held.str[0])) + " of "
                + show.listing(list(dict.fromkeys(held.str[1])))}
    return out


def rea_actions(acts: dict) -> pd.DataFrame:
    """The Reacher action probe: per evaluation step, each critic's (column level 0: mlp,
    bcn) return, mean control cost and share of saturated action components."""
    return pd.concat({c: pd.DataFrame(rows).set_index("step") for c, rows in acts["runs"].items()},
                     axis=1)
