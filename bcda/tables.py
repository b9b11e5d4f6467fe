"""The figure pages' tables, drawn from :mod:`bcda.results` frames.

* :func:`cell_stats`, :func:`time_stats`: one statistic per (task, variant) cell, with the
  statistics of :mod:`bcda.results` and the number of runs behind each value.
* :func:`side_by_side`: ours next to the paper's numbers (:mod:`bcda.paper`), plus the
  difference.
* One function per table a page shows (:func:`final_table`, :func:`table1`, :func:`table2`,
  :func:`table3`, ...): the page loads its runs, calls it, and shows the frame.
* :func:`reader_view`: a table as a page shows it; the full one is the page's CSV.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd

from . import show
from . import stats as S
from .paper import PAPER_TABLE1, PAPER_TABLE2, PAPER_TABLE3, PUBLIC_100K
from .results import (distinct, max_average_reward, peak_step, seed_matrix,
                      seed_variance, timed_runs, untrained_return)


# ------------------------------------------------------------------ per-cell statistics
def final_smoothed(m: np.ndarray) -> float:
    """Seed mean of the last point of the smoothed curve (the last 10 evaluations)."""
    return float(m[:, -1].mean())


def cell_stats(curves: pd.DataFrame, stat: Callable[[np.ndarray], float], *,
               column: str = "return", intervals: bool = True, min_seeds: int = 1) -> pd.DataFrame:
    """``stat`` of each (task, variant) seeds x steps matrix of ``ok`` runs, with its 95 %
    interval (:data:`INTERVALS`) from two seeds on.

    Columns: task, variant, value, ci_lo, ci_hi, ok (runs behind the value), not_ok. A cell
    with fewer than ``min_seeds`` ok runs (2 for a variance) gets NaN.
    """
    if intervals and stat not in INTERVALS:
        raise ValueError(f"no interval is defined for {getattr(stat, '__name__', stat)}; "
                         f"pass intervals=False or add it to tables.INTERVALS")
    rows = []
    if len(curves):
        for (task, variant), sub in curves.groupby(["task", "variant"], sort=False):
            ok = sub[sub["status"] == "ok"]
            n_ok, n_bad = ok["seed"].nunique(), sub.loc[sub["status"] != "ok", "seed"].nunique()
            value = lo = hi = np.nan
            if n_ok >= max(min_seeds, 1):
                _, m = seed_matrix(ok, column)
                value = stat(m)
                if n_ok >= 2 and intervals:
                    lo, hi = INTERVALS[stat](m)
            rows.append({"task": task, "variant": variant, "value": value, "ci_lo": lo,
                         "ci_hi": hi, "ok": n_ok, "not_ok": n_bad})
    return pd.DataFrame(rows, columns=["task", "variant", "value", "ci_lo", "ci_hi", "ok", "not_ok"])


INTERVALS = {
    max_average_reward: S.peak_interval,
    final_smoothed: lambda m: S.mean_interval(m[:, -1]),
    seed_variance: lambda m: S.variance_interval(seed_variance(m), len(m)),
}
"""Each table statistic's 95 % interval over seeds (:mod:`bcda.stats`, calibrated in
``tests/test_stats.py``)."""


def ci_text(stats: pd.DataFrame, index: Sequence[str], digits: int = 1) -> list[str]:
    """``[lo, hi]`` of each entry of ``index`` in ``stats`` (:func:`cell_stats` indexed by
    variant), "" where it has no interval (a missing cell, or under two seeds)."""
    return [f"[{stats.loc[v, 'ci_lo']:.{digits}f}, {stats.loc[v, 'ci_hi']:.{digits}f}]"
            if v in stats.index and np.isfinite(stats.loc[v, "ci_lo"]) else "" for v in index]


def wide(stats: pd.DataFrame, column: str, rows: Sequence[str], cols: Sequence[str],
         rows_by: str = "task", cols_by: str = "variant") -> pd.DataFrame:
    """One column of :func:`cell_stats` / :func:`time_stats` as a rows x cols table (NaN if absent)."""
    w = (stats.pivot(index=rows_by, columns=cols_by, values=column) if len(stats)
         else pd.DataFrame())
    out = w.reindex(index=list(rows), columns=list(cols)).astype(float)
    out.index.name, out.columns.name = rows_by, None
    return out


TIMING_DEFAULTS = {"allocator": "default", "bcn_path": "-", "cpu": "-", "commit": "-"}
"""What a run frame without a timing column holds: runs stored before the malloc setting was
recorded ran glibc's default; their rounding path, CPU model and commit are not known."""


def _timing_columns(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with every column of :data:`TIMING_DEFAULTS`, filled where it is absent."""
    return runs.assign(**{c: v for c, v in TIMING_DEFAULTS.items() if c not in runs})


def time_stats(runs: pd.DataFrame, column: str = "cpu_s",
               retimes: pd.DataFrame | None = None) -> pd.DataFrame:
    """Mean and standard deviation over ``ok`` runs of a timing column, per (task, variant).

    ``runs`` is :meth:`bcda.results.SpecResults.runs`; the mean is Table II's statistic.
    Diverged runs stop early, so their time is left out (and counted in ``not_ok``).
    ``allocator`` lists the malloc settings the ok runs were timed under
    (:func:`bcda.utils.keep_freed_memory`): a broad-critic cell timed under "default"
    carries the page-fault system time the other setting removes (``bench --allocator``).
    ``bcn_path`` lists the broad critic's rounding paths (:func:`bcda.results.bcn_path`:
    "reference" or "fused", the faster).
    Times are compared on one CPU model per task (:func:`bcda.results.timed_runs`): ``cpu``
    names it, ``ok`` counts the runs timed on it, and ``other_cpu`` the ok runs left out
    because they ran on another CPU (their returns still count in the curves).
    ``retimes`` (:meth:`bcda.results.SpecResults.retimes`) time stored runs again on
    another CPU model; ``retimed`` counts those among the ``ok`` timed runs.
    """

    cols = ["task", "variant", "mean", "sd", "ok", "not_ok", "other_cpu", "retimed", "cpu",
            "allocator", "bcn_path"]
    if not len(runs):
        return pd.DataFrame(columns=cols)
    g = runs.groupby(["task", "variant"], sort=False)
    runs = _timing_columns(runs)
    n_ok = (runs["status"] == "ok").groupby([runs["task"], runs["variant"]], sort=False).sum()
    n_ok = n_ok.reindex(g.size().index).astype(int)
    timed = timed_runs(runs, retimes)
    timed = timed.assign(retime=timed["retime"].fillna(False).astype(bool)
                         if "retime" in timed else False)
    ok_runs = timed.groupby(["task", "variant"], sort=False)
    ok = ok_runs[column]
    out = pd.DataFrame({"mean": ok.mean(), "sd": ok.std(ddof=1), "ok": ok.size(),
                        "retimed": ok_runs["retime"].sum(),
                        "cpu": ok_runs["cpu"].agg(distinct),
                        "allocator": ok_runs["allocator"].agg(distinct),
                        "bcn_path": ok_runs["bcn_path"].agg(distinct)})
    out = out.reindex(g.size().index)
    out["ok"] = out["ok"].fillna(0).astype(int)
    out["retimed"] = out["retimed"].fillna(0).astype(int)
    out["not_ok"] = g.size() - n_ok
    out["other_cpu"] = n_ok - out["ok"]
    return out.reset_index()[cols]


def run_counts(stats: pd.DataFrame, times: pd.DataFrame, variants: Sequence[str],
               path: bool = False) -> pd.DataFrame:
    """The run counts a table shows next to its values, one row per variant: ``ok`` and
    ``not_ok``, the seeds behind the returns (from :func:`cell_stats`), and ``timed`` and
    ``timing CPU``, the ok runs behind the training time and their CPU model (from
    :func:`time_stats`, which compares on one CPU model only); with ``path``, also the
    broad critic's rounding path of the timed runs. Both frames are indexed by variant."""
    s, t = stats.reindex(list(variants)), times.reindex(list(variants))
    out = pd.DataFrame(index=pd.Index(list(variants), name="variant"))
    out["ok"] = s["ok"].fillna(0).astype(int)
    out["not_ok"] = s["not_ok"].fillna(0).astype(int)
    out["timed"] = t["ok"].fillna(0).astype(int)
    out["timing CPU"] = t["cpu"].fillna("")
    if path:
        out["path"] = t["bcn_path"].fillna("")
    return out


# ------------------------------------------------------------------ tables
def side_by_side(ours: pd.DataFrame, paper: pd.DataFrame, columns: Sequence[str] | None = None,
                 decimals: int | None = 2, ratio: Sequence[str] = ()) -> pd.DataFrame:
    """For each column: ours, the paper's and ``ours - paper``, side by side; for the
    columns in ``ratio`` (times measured on other hardware), ``ours / paper`` instead.

    Rows are the paper's index (rows we lack are NaN, extra rows of ours are kept).
    """
    columns = list(columns if columns is not None else paper.columns)
    index = list(paper.index) + [i for i in ours.index if i not in paper.index]
    ours, paper = ours.reindex(index), paper.reindex(index)
    out = pd.DataFrame(index=pd.Index(index, name=paper.index.name or ours.index.name))
    for c in columns:
        a = pd.to_numeric(ours[c], errors="coerce") if c in ours else pd.Series(np.nan, index)
        b = pd.to_numeric(paper[c], errors="coerce") if c in paper else pd.Series(np.nan, index)
        out[f"{c} (ours)"], out[f"{c} (paper)"] = a, b
        if c in ratio:
            out[f"{c} (ours / paper)"] = a / b
        else:
            out[f"{c} (ours - paper)"] = a - b
    return out.round(decimals) if decimals is not None else out


def final_table(curves: pd.DataFrame, tasks: Sequence[str], variants: Sequence[str],
                algo: str, variance: bool = False) -> pd.DataFrame:
    """Per task: each variant's final smoothed return (:func:`final_smoothed`), the public
    ``algo`` return at about 100k steps (``PUBLIC_100K``), with ``variance`` each variant's
    seed variance over the second half (Table III's statistic), and the ok / not ok runs
    behind each value (Figs. 3-5)."""
    final = cell_stats(curves, final_smoothed, column="smoothed", intervals=False)
    table = pd.DataFrame(index=pd.Index(list(tasks), name="task"))
    for v in variants:
        table[f"{v} final (ours)"] = wide(final, "value", tasks, variants)[v].round(2)
    table[f"{algo} at ~100k (public)"] = PUBLIC_100K.loc[list(tasks), algo]
    if variance:
        var = cell_stats(curves, seed_variance, intervals=False, min_seeds=2)
        for v in variants:
            table[f"{v} seed variance (ours)"] = wide(var, "value", tasks, variants)[v].round(1)
    for v in variants:
        for c in ("ok", "not_ok"):
            table[f"{v} {c}"] = wide(final, c, tasks, variants)[v].fillna(0).astype(int)
    return table


SO_FAR, HOLLOW = " (so far)", ", below the untrained actor"  # spread_table's answer suffixes


def spread_table(curves: pd.DataFrame, tasks: Sequence[str], broad: str, base: str,
                 seeds: int, learning_starts: int) -> pd.DataFrame:
    """Per task: does ``broad`` end within ``base``'s seed spread? The spread is the range of
    ``base``'s per-seed final smoothed returns (ok runs); ``broad`` ends within it when its
    seed-mean final return is at or above the lowest of them ("above" when over the highest)
    and none of its runs diverged; "(so far)" while either has fewer than ``seeds`` seeds,
    "not measured" while either has none. The untrained actor's return
    (:func:`bcda.results.untrained_return`, both arms' runs): where it is above ``broad``'s
    final, a "yes" is hollow, and the answer says so."""
    rows = []
    for t in tasks:
        untrained = untrained_return(
            curves[(curves["task"] == t) & curves["variant"].isin([broad, base])], learning_starts)
        n, finals = {}, {}
        for v in (broad, base):
            runs = curves[(curves["task"] == t) & (curves["variant"] == v)]
            ok = runs[runs["status"] == "ok"]
            n[v] = runs["seed"].nunique()
            finals[v] = seed_matrix(ok, "smoothed")[1][:, -1] if len(ok) else np.array([])
        b, bad = finals[base], n[broad] - len(finals[broad])
        mean = finals[broad].mean() if len(finals[broad]) else np.nan
        if not len(b) or not n[broad]:
            answer = "not measured"
        else:
            answer = ("no" if bad or mean < b.min() else "above" if mean > b.max() else "yes"
                      ) + (SO_FAR if min(n.values()) < seeds else "")
            if not answer.startswith("no") and mean < untrained:
                answer += HOLLOW
        rows.append({"task": t, f"{base} seeds, lowest": b.min() if len(b) else np.nan,
                     f"{base} seeds, highest": b.max() if len(b) else np.nan,
                     f"{broad} final": mean,
                     f"{broad} runs": f"{n[broad]} of {seeds}" + (f", {bad} diverged" if bad else ""),
                     "untrained actor": untrained, "within the spread": answer})
    return pd.DataFrame(rows).set_index("task").round(2)


def spread_answered(spread: pd.DataFrame, base: str, names: dict[str, str] | None = None
                    ) -> dict[str, int | str]:
    """What a page says of :func:`spread_table`'s finished rows (every seed of both arms
    in): how many of the ``tasks`` they are (``complete``), their names in prose (``names``
    maps an abbreviation to a Gymnasium id, e.g. :data:`bcda.envs.TASKS`), and how many end
    below ``base``'s lowest seed, within its spread or above it, in prose that names only
    the answers given (``complete_answers``). A yes or an above below the untrained actor
    is counted apart and said to be so: it is not learning."""
    answer = spread["within the spread"]
    done = answer[~answer.str.contains(SO_FAR, regex=False) & (answer != "not measured")]
    named = [(names or {}).get(t, t).split("-v")[0] for t in done.index]
    phrases = {"no": f"below {base}'s lowest seed", "yes": "within the spread",
               "above": "above the spread", "yes" + HOLLOW: "within the spread but below"
               " the untrained actor", "above" + HOLLOW: "above the spread but below the"
               " untrained actor"}
    unknown = set(done) - set(phrases)
    if unknown:
        raise ValueError(f"spread_answered: answers it cannot read: {sorted(unknown)}")
    given = [(phrase, int((done == a).sum())) for a, phrase in phrases.items()]
    given = [(phrase, k) for phrase, k in given if k]
    if not given:
        prose = "none yet"
    elif len(given) == 1:
        (phrase, k), = given
        prose = {1: f"{phrase} on it", 2: f"{phrase} on both"}.get(k, f"{phrase} on all {k}")
    else:
        prose = show.listing([f"{phrase} on {k}" for phrase, k in given]) + " of them"
    return {"tasks": len(spread), "complete": len(done),
            "complete_names": show.listing(named) or "none", "complete_answers": prose}


def final_numbers(table: pd.DataFrame, spec: str, tasks: Sequence[str],
                  variants: Sequence[str], algo: str, stored: int, expected: int,
                  tags: Sequence[str] = ("mlp", "bcda")) -> dict[str, float | int | str]:
    """The numbers a figure page quotes from :func:`final_table`, by their glue names:
    ``{spec}_final_{tag}_{task}``, ``_var_`` (where the table has seed variances), ``_ok_``
    (the seeds behind the final return), ``{spec}_public_{task}``, and the runs stored and
    expected (``{spec}_runs_stored``, ``{spec}_runs_expected``)."""
    out: dict[str, float | int | str] = {}
    for t in tasks:
        row = table.loc[t] if t in table.index else None
        for v, tag in zip(variants, tags):
            out[f"{spec}_final_{tag}_{t}"] = float(row[f"{v} final (ours)"]) if row is not None else np.nan
            if f"{v} seed variance (ours)" in table:
                out[f"{spec}_var_{tag}_{t}"] = (float(row[f"{v} seed variance (ours)"])
                                                if row is not None else np.nan)
            out[f"{spec}_ok_{tag}_{t}"] = int(row[f"{v} ok"]) if row is not None else 0
        out[f"{spec}_public_{t}"] = str(PUBLIC_100K.loc[t, algo])
    out[f"{spec}_runs_stored"], out[f"{spec}_runs_expected"] = stored, expected
    return out


def with_interval(value: pd.DataFrame, lo: pd.DataFrame, hi: pd.DataFrame) -> pd.DataFrame:
    """Each cell as "value [lo, hi]" (:func:`bcda.show.number`), the interval left out where
    it is missing."""
    return pd.DataFrame({c: [show.interval({"ours": v, "ci_lo": a, "ci_hi": b})
                             for v, a, b in zip(value[c], lo[c], hi[c])]
                         for c in value.columns}, index=value.index)


COUNTS = ("ok", "not_ok", "timed", "timing CPU", "path", "retimed", "other cpu", "malloc",
          "bcn path")
"""Run-count and provenance columns: in the CSV a table page offers, not in the table shown."""


def reader_view(table: pd.DataFrame) -> pd.DataFrame:
    """The table as a page shows it: each "X" beside an "X 95% CI" column becomes one
    "X [95 % CI]" column, and the run-count and provenance columns (:data:`COUNTS`, alone or
    after a variant's name) go, except ``not_ok`` where a run is not ok. The full table is
    the page's CSV download."""
    out = table.copy()
    for c in list(out.columns):
        ci = next((k for k in (f"{c} 95% CI", c.replace(" (ours)", " 95% CI (ours)"))
                   if k != c and k in out), None)
        if ci is not None:
            values = [show.number(v) if isinstance(v, (int, float, np.number)) else str(v)
                      for v in out[c]]
            out[c] = [v if v == "—" or not i else f"{v} {i}" for v, i in zip(values, out[ci])]
            out = out.drop(columns=ci).rename(columns={c: f"{c} [95 % CI]"})
    for c in list(out.columns):
        if c == "not_ok" or c.endswith(" not_ok"):
            if pd.to_numeric(out[c], errors="coerce").fillna(0).gt(0).any():
                continue
        if c in COUNTS or any(c.endswith(f" {k}") for k in COUNTS):
            out = out.drop(columns=c)
    return out


# ------------------------------------------------------------------ the figure pages' tables
def peak_steps(curves: pd.DataFrame, tasks: Sequence[str], variants: Sequence[str]) -> pd.DataFrame:
    """Tasks x variants: the evaluation step at which the seed-mean curve of ``ok`` runs
    reaches its maximum (:func:`bcda.results.peak_step`), NaN where no run is ok."""
    peak = pd.DataFrame(np.nan, index=pd.Index(list(tasks), name="task"), columns=list(variants))
    if len(curves):
        ok = curves[(curves["status"] == "ok") & curves["variant"].isin(variants)]
        for (t, v), sub in ok.groupby(["task", "variant"]):
            if t in peak.index:
                peak.loc[t, v] = peak_step(sub)
    return peak


def table1(curves: pd.DataFrame, tasks: Sequence[str], variants: Sequence[str],
           learning_starts: int, intervals: bool = True
           ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Table I: the maximum average reward (:func:`bcda.results.max_average_reward`) of each
    task and variant, ours beside the paper's, with its 95 % interval (:data:`INTERVALS`)
    and the step of its peak ("(untrained)" at or before ``learning_starts``, the untrained
    actor's).

    Returns ``(full, compact, sign, ours, peak)``: every column (the CSV), the page's
    ours-and-paper view, the sign table (BCDA-DDPG minus DDPG, and whether our two
    intervals overlap), and the values and peak steps by task x variant.
    """
    stats = cell_stats(curves, max_average_reward, intervals=intervals)
    ours, lo, hi, ok, not_ok = (wide(stats, c, tasks, variants)
                                for c in ("value", "ci_lo", "ci_hi", "ok", "not_ok"))
    peak = peak_steps(curves, tasks, variants)
    paper = PAPER_TABLE1.loc[list(tasks)]
    full = side_by_side(ours, paper, variants)
    for v in variants:
        full[f"{v} 95% CI (ours)"] = [f"[{a:.2f}, {b:.2f}]" if np.isfinite(a) else ""
                                      for a, b in zip(lo[v], hi[v])]
        full[f"{v} peak step (ours)"] = [
            "" if not np.isfinite(s) else f"{s:,.0f}" + (" (untrained)" if s <= learning_starts else "")
            for s in peak[v]]
        full[f"{v} ok"] = ok[v].fillna(0).astype(int)
        full[f"{v} not_ok"] = not_ok[v].fillna(0).astype(int)
    shown = with_interval(ours, lo, hi)
    compact = pd.DataFrame(index=full.index)
    for v in variants:
        if f"{v} (paper)" in full and full[f"{v} (paper)"].notna().any():
            compact[f"{v}: paper"] = full[f"{v} (paper)"]
        compact[f"{v}: ours [95 % CI]"] = shown[v]
    compact["BCDA-DDPG: peak step"] = full["BCDA-DDPG peak step (ours)"]
    sign = pd.DataFrame(index=pd.Index(list(tasks), name="task"))
    sign["BCDA - DDPG (paper)"] = paper["BCDA-DDPG"] - paper["DDPG"]
    sign["BCDA - DDPG (ours)"] = (ours["BCDA-DDPG"] - ours["DDPG"]).round(2)
    pair = ["DDPG", "BCDA-DDPG"]  # the claim's two methods, whatever else is shown
    sign["95% CIs overlap (ours)"] = [
        "" if not np.isfinite(np.r_[lo.loc[t, pair], hi.loc[t, pair]]).all() else
        ("yes" if lo.loc[t, pair].max() <= hi.loc[t, pair].min() else "no") for t in tasks]
    return full, compact, sign, ours, peak


def table2(runs: pd.DataFrame, retimes: pd.DataFrame, tasks: Sequence[str],
           variants: Sequence[str], column: str = "cpu_s"
           ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Table II: the mean training time per run of each task and variant (:func:`time_stats`,
    on one CPU model per task) beside the paper's, and the improvement
    ``100 (1 - t_BCDA / t_DDPG)`` %, the paper's column.

    Returns ``(full, compact, ours)``: every column with the run counts and the settings
    behind each mean (allocator, rounding path, retimed and other-CPU runs, the CSV), the
    page's ours-and-paper view with the CPU model, and the means by task x variant.
    """
    t = time_stats(runs, column, retimes)
    ours, sd, ok, not_ok = (wide(t, c, tasks, variants) for c in ("mean", "sd", "ok", "not_ok"))
    ours["improvement %"] = 100 * (1 - ours["BCDA-DDPG"] / ours["DDPG"])
    full = side_by_side(ours, PAPER_TABLE2.loc[list(tasks)],
                        ["DDPG", "BCDA-DDPG", "improvement %"], ratio=["DDPG", "BCDA-DDPG"])
    full = full.rename(columns=lambda c: c.replace("DDPG (", "DDPG s ("))
    for v in variants:
        full[f"{v} s sd (ours)"] = sd[v].round(2)
        full[f"{v} ok"] = ok[v].fillna(0).astype(int)
        full[f"{v} not_ok"] = not_ok[v].fillna(0).astype(int)
        cell = t[t["variant"] == v].set_index("task")
        full[f"{v} malloc"] = cell["allocator"].reindex(full.index).fillna("")
        if (cell["bcn_path"].dropna() != "-").any():  # the broad critics' rounding paths
            full[f"{v} bcn path"] = cell["bcn_path"].reindex(full.index).fillna("")
        if cell["retimed"].gt(0).any():  # ok runs timed again on the timing CPU
            full[f"{v} retimed"] = cell["retimed"].reindex(full.index).fillna(0).astype(int)
        if cell["other_cpu"].gt(0).any():  # ok runs timed on another CPU: out of the mean
            full[f"{v} other cpu"] = cell["other_cpu"].reindex(full.index).fillna(0).astype(int)
    full["timed on"] = (t.groupby("task", sort=False)["cpu"]
                        .agg(lambda c: ", ".join(sorted({x for x in c if isinstance(x, str) and x})))
                        .reindex(full.index).fillna(""))
    compact = full[[c for c in full if c.endswith(("(ours)", "(paper)")) and " sd " not in c]]
    compact = compact.assign(**{"timed on": full["timed on"]})
    return full, compact, ours


def update_spread(runs: pd.DataFrame, retimes: pd.DataFrame | None = None) -> pd.DataFrame:
    """Per task and variant, the slowest timed run's update phases (critic and actor) over
    the fastest's, among runs of one CPU model, allocator, rounding path and commit
    (:func:`bcda.results.timed_runs`). Those phases do the same work in every seed, so the
    ratio is how much machines of one CPU model differ. Cells with one run are left out."""
    t = timed_runs(runs, retimes)
    cols = ["task", "variant", "runs", "slowest / fastest"]
    if not len(t) or "critic_cpu_s" not in t:
        return pd.DataFrame(columns=cols).set_index(["task", "variant"])
    t = _timing_columns(t).assign(update=t["critic_cpu_s"] + t["actor_cpu_s"].fillna(0.0))
    same = ["allocator", "bcn_path", "commit"]  # the same code, timed the same way
    g = t.groupby(["task", "variant", *same], sort=False)["update"]
    out = pd.DataFrame({"runs": g.size(), "slowest / fastest": g.max() / g.min()})
    out = out[out["runs"] >= 2].droplevel(same)
    out = out.sort_values("slowest / fastest", ascending=False, kind="stable")
    return out[~out.index.duplicated()].round(2)  # a cell's widest group


def retime_table(runs: pd.DataFrame, retimes: pd.DataFrame, column: str = "cpu_s") -> pd.DataFrame:
    """One row per stored run trained again on another CPU model for its time
    (``reproduce --retime``): where it was stored and retimed, both times, their ratio and
    whether the curve came out the same. Empty when no run was retimed."""
    cols = ["task", "variant", "seed", "stored on", "stored s", "retimed on", "retimed s",
            "same curve", "status", "retimed / stored"]
    if not len(retimes):
        return pd.DataFrame(columns=cols)
    stored = runs.set_index("file")
    out = pd.DataFrame({
        "task": retimes["task"], "variant": retimes["variant"], "seed": retimes["seed"],
        "stored on": retimes["stored_file"].map(stored["cpu"]),
        "stored s": retimes["stored_file"].map(stored[column]).round(0),
        "retimed on": retimes["cpu"], "retimed s": retimes[column].round(0),
        "same curve": retimes["same_curve"], "status": retimes["status"]})
    out["retimed / stored"] = (out["retimed s"] / out["stored s"]).round(2)
    return out[cols]


def phase_table(runs: pd.DataFrame, retimes: pd.DataFrame) -> pd.DataFrame:
    """(task, variant) x phase: the mean thread CPU seconds per run of each timed phase
    (``env``, ``critic``, ``actor``, ``target``, ``eval``) over the ok runs of the timing
    CPU (:func:`time_stats`). Empty when no run is stored."""
    phases = [c for c in runs.columns if c.endswith("_cpu_s") and c != "cpu_s"] if len(runs) else []
    if not phases:
        return pd.DataFrame()
    rows = [time_stats(runs, ph, retimes).assign(phase=ph.removesuffix("_cpu_s")) for ph in phases]
    return (pd.concat(rows).pivot_table(index=["task", "variant"], columns="phase",
                                        values="mean", sort=False).round(1))


def table3(curves: pd.DataFrame, runs: pd.DataFrame, variants: Sequence[str],
           intervals: bool = True, base: str = "lam=2**-30"
           ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Table III: per λ, the mean training time, the seed variance over the second half
    (:func:`bcda.results.seed_variance`, with its chi-square interval) and its change
    relative to ``base`` in %, ours beside the paper's, with the paper's stated % and the
    runs behind each value.

    Returns ``(full, compact, ours)``: every column (the CSV), the page's view (ours and the
    paper's time, variance and change, the interval in the variance's cell) and our values
    unrounded."""
    var = cell_stats(curves, seed_variance, intervals=intervals, min_seeds=2).set_index("variant")
    cpu = time_stats(runs).set_index("variant")
    ours = pd.DataFrame(index=pd.Index(list(variants), name="variant"))
    ours["training time (s)"] = cpu["mean"]
    ours["variance"] = var["value"]
    ours["%"] = np.nan
    if base in ours.index:
        ours["%"] = 100 * (ours["variance"] / ours.loc[base, "variance"] - 1)
        ours.loc[base, "%"] = np.nan
    else:
        print(f"{base} is not selected: no % column of ours")
    paper = PAPER_TABLE3.loc[[v for v in PAPER_TABLE3.index if v in variants]]
    table = side_by_side(ours, paper, ["training time (s)", "variance", "%"],
                         ratio=["training time (s)"])
    table["stated % (paper)"] = paper["stated %"]
    table["variance 95% CI (ours)"] = ci_text(var, table.index)
    full = table.join(run_counts(var, cpu, table.index))
    ci = var.reindex(table.index)
    compact = pd.DataFrame(index=table.index)
    compact["seeds"] = full["ok"]
    compact["time (s): ours"] = table["training time (s) (ours)"].map(show.number)
    compact["time (s): paper"] = table["training time (s) (paper)"].map(show.number)
    compact["variance: ours [95 % CI]"] = [
        show.interval({"ours": v, "ci_lo": a, "ci_hi": b})
        for v, a, b in zip(table["variance (ours)"], ci["ci_lo"], ci["ci_hi"])]
    compact["variance: paper"] = table["variance (paper)"].map(show.number)
    compact["change %: ours"] = table["% (ours)"].map(show.percent)
    compact["change %: paper"] = table["% (paper)"].map(show.percent)
    compact["change %: paper's text"] = table["stated % (paper)"].map(show.percent)
    if full["not_ok"].gt(0).any():
        compact["diverged"] = full["not_ok"]
    return full, compact, ours


def variants_table(curves: pd.DataFrame, runs: pd.DataFrame, variants: Sequence[str],
                   intervals: bool = True, ratio: tuple[str, str, str] | None = None,
                   path: bool = False) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per variant of one task (Figs. 7 and 8): the maximum average reward, the final
    smoothed return and the seed variance over the second half, with 95 % intervals, the
    mean training time and the runs behind each. With ``ratio = (numerator, denominator,
    name)`` a last row ``name`` divides the one variant's values by the other's; with
    ``path`` the counts name the broad critic's rounding path.

    Returns ``(table, values)``: the table (rounded, the CSV) and the unrounded values by
    variant (columns ``max``, ``final``, ``var``, ``cpu_s``)."""
    stats = {
        "max average reward": cell_stats(curves, max_average_reward, intervals=intervals),
        "final smoothed return": cell_stats(curves, final_smoothed, column="smoothed",
                                            intervals=intervals),
        "seed variance, 2nd half": cell_stats(curves, seed_variance, intervals=intervals, min_seeds=2),
    }
    stats = {k: s.set_index("variant") for k, s in stats.items()}
    cpu = time_stats(runs).set_index("variant")
    index = pd.Index(list(variants), name="variant")
    table = pd.DataFrame(index=index)
    for name, s in stats.items():
        table[name] = s["value"].round(2)
        table[f"{name} 95% CI"] = ci_text(s, variants, digits=2)
    table["training time (s)"] = cpu["mean"].round(1)
    table = table.join(run_counts(stats["final smoothed return"], cpu, variants, path=path))
    if ratio is not None:
        top, bottom, name = ratio
        table = table.astype(object)
        table.loc[name] = [
            table.loc[top, c] / table.loc[bottom, c] if not c.endswith(" 95% CI") and c not in COUNTS
            else "" for c in table.columns]
    values = pd.DataFrame({"max": stats["max average reward"]["value"],
                           "final": stats["final smoothed return"]["value"],
                           "var": stats["seed variance, 2nd half"]["value"],
                           "cpu_s": cpu["mean"]}).reindex(index)
    return table, values


def maximum_steps(curves: pd.DataFrame, variants: Sequence[str], learning_starts: int,
                  il_step: int) -> pd.DataFrame:
    """Per variant: the maximum average reward, the evaluation step where the seed-mean
    curve reaches it, the maximum up to ``learning_starts`` (the untrained actor's) and the
    maximum after ``il_step`` (once incremental learning has added its nodes)."""
    when = pd.DataFrame(index=pd.Index(list(variants), name="variant"),
                        columns=["max average reward", "at step", f"max up to step {learning_starts}",
                                 f"max after step {il_step}"], dtype=float)
    for v in variants:
        ok = curves[(curves["variant"] == v) & (curves["status"] == "ok")] if len(curves) else curves
        if len(ok):
            s, m = seed_matrix(ok)
            mean = m.mean(0)
            when.loc[v] = [max_average_reward(m), peak_step(ok), mean[s <= learning_starts].max(),
                           mean[s > il_step].max()]
    return when.round(2).astype({"at step": "Int64"})


def first_at_least(curves: pd.DataFrame, variant: str, target: float) -> pd.Series:
    """Per seed of ``variant``'s ok runs that reach ``target``: the first evaluation step at
    or above it."""
    ok = curves[(curves["variant"] == variant) & (curves["status"] == "ok")] if len(curves) else curves
    return ok[ok["return"] >= target].groupby("seed")["step"].min() if len(ok) else pd.Series(dtype=float)


def construction_table(curves: dict[str, pd.DataFrame],
                       constructions: Sequence[str] = ("v1", "v2")) -> pd.DataFrame:
    """Per figure, task and broad-critic variant of :func:`bcda.results.construction_curves`
    (``curves`` by spec): the final smoothed return (:func:`final_smoothed`) on each of
    ``constructions``, the MLP baseline's on the task where the figure has one, and the ok
    runs behind each value ("5 / 0": v1's and the fixed critic's)."""
    rows = []
    for spec, c in curves.items():
        final = cell_stats(c, final_smoothed, column="smoothed", intervals=False)
        final = final.merge(c[["variant", "critic", "label"]].drop_duplicates(), on="variant")
        base = final[final["critic"] == "mlp"].set_index("task")["value"]
        bcn = final[final["critic"] != "mlp"]
        for (task, label), cell in bcn.groupby(["task", "label"], sort=False):
            by = cell.set_index("critic")
            row = {"figure": spec, "task": task, "variant": label}
            row.update({k: by["value"].get(k, np.nan) for k in constructions})
            row["MLP baseline"] = base.get(task, np.nan)
            row["ok runs"] = " / ".join(str(int(by["ok"].get(k, 0))) for k in constructions)
            rows.append(row)
    return pd.DataFrame(rows).set_index(["figure", "task", "variant"]).round(2)


def construction_sentence(table: pd.DataFrame, variants: dict[str, str],
                          construction: str = "v2") -> str:
    """Markdown: where each broad-critic variant (``variants``: figure -> label) of
    :func:`construction_table` ends on ``construction``, task by task, with the MLP
    baseline in brackets; only the cells stored so far are named."""
    parts = []
    for figure, variant in variants.items():
        rows = [(task, row) for (fig, task, v), row in table.iterrows()
                if (fig, v) == (figure, variant) and row[construction] == row[construction]]
        cells = [f"**{show.number(row[construction])}** on {task} "
                 f"({show.number(row['MLP baseline'])})" for task, row in rows]
        if cells:
            parts.append(f"{variant} ends at {show.listing(cells)}")
    return "; ".join(parts) + "." if parts else "no run is stored yet."


def construction_numbers(table: pd.DataFrame, figure: str, variant: str,
                         constructions: Sequence[str] = ("v1", "v2")) -> dict[str, float]:
    """The numbers a page quotes from :func:`construction_table` for one variant of a
    figure, by glue name: ``abl_{figure}_{task}_{construction}`` and ``abl_{figure}_{task}_mlp``
    (NaN where a cell is not stored)."""
    out: dict[str, float] = {}
    for (fig, task, v), row in table.iterrows():
        if (fig, v) == (figure, variant):
            out.update({f"abl_{figure}_{task}_{k}": float(row[k]) for k in constructions})
            out[f"abl_{figure}_{task}_mlp"] = float(row["MLP baseline"])
    return out
