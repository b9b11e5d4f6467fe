"""Figures of the book's notebooks, drawn from :mod:`bcda.results` frames, and the files they offer.

* :func:`learning_curves`: the paper's panels (Section III-B): per line, the seed mean of
  the moving-averaged curve with a band of half a standard deviation across seeds
  (:func:`bcda.results.band`). Runs that did not finish ``ok`` (diverged) are drawn one by
  one as dotted lines ending in a cross, counted in the legend and listed in text; the band
  is computed over the ``ok`` runs. A panel with no stored run is named in text, not drawn.
* One function per figure of the other pages (capability, diagnostics, performance).
* :func:`save_figure` (PNG and SVG) and :func:`save_table` (CSV) write files and, in a
  notebook, show them with download links (:mod:`bcda.show`).

The tables themselves are :mod:`bcda.tables`. Imported in a notebook, this module renders
every data frame as the book prints tables (:func:`bcda.show.book_tables`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from . import paper, show
from .config import BCNConfig
from .envs import TASKS
from .runs import Spec, Variant
from .show import shown
from .results import band
from .stats import performance_profile as profile


# ------------------------------------------------------------------ curves
def lettered(keys: Sequence[str], text: Callable[[str], str] = str) -> dict[str, str]:
    """Panel titles ``(a) ...``, ``(b) ...`` in the paper's order of ``keys``."""
    return {k: f"({chr(ord('a') + i)}) {text(k)}" for i, k in enumerate(keys)}


def _plain(title: str) -> str:
    """A panel title without its mathtext, for printed notes."""
    return (title.replace("$", "").replace("\\lambda", "λ").replace("{", "")
            .replace("}", ""))


def _colors(lines: Sequence[str]) -> dict[str, str]:
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return {k: cycle[i % len(cycle)] for i, k in enumerate(lines)}


def steps_k(x: float, _pos=None) -> str:
    """An axis tick in thousands of steps: 0, 25k, 100k."""
    return "0" if x == 0 else f"{x / 1000:g}k"


def learning_curves(curves: pd.DataFrame, panels: Sequence[str], *, panel_by: str = "task",
                    lines: Sequence[str] | None = None, titles: Mapping[str, str] | None = None,
                    ncols: int = 3, suptitle: str | None = None,
                    ylabel: str = "average return", sharey: bool | None = None,
                    paper: Mapping[str, Mapping[str, float]] | None = None,
                    public: Mapping[str, tuple[float, float]] | None = None,
                    public_label: str = "public, ~100k steps",
                    colors: Mapping[str, str] | None = None,
                    dashed: Sequence[str] = (),
                    planned: Mapping[str, Sequence[str]] | None = None) -> Figure | None:
    """One panel per ``panels`` value of ``panel_by``, one line per value of the other key.

    ``curves`` is :meth:`bcda.results.SpecResults.curves`. One legend for the figure, in an
    empty slot of the grid or below it. A panel notes its diverged runs (drawn dotted,
    ending in ×) and its lines with no stored run; the panels not drawn are printed. Panels
    share their y axis where they compare variants of one task (``sharey`` None).
    ``paper``: per panel, a value per line drawn dashed in the line's colour (the paper's
    Table I); ``public``: per panel, a grey band (public baselines); ``colors``: a colour
    per line (default: the colour cycle); ``dashed``: lines drawn dashed; ``planned``: per
    panel, the lines it is meant to have (default: every line), so that only those are
    noted as not stored yet. Panels of one task's variants are coloured as the variants
    are when overlaid. Returns ``None`` (and says so) when no panel has a stored run.
    """
    line_by = "variant" if panel_by == "task" else "task"
    titles = dict(titles or {})
    if lines is None:
        lines = list(dict.fromkeys(curves[line_by])) if len(curves) else []
    color = {**_colors(lines), **(colors or {})}
    # Panels of one task's variants take the colour each variant has when overlaid.
    panel_color = _colors(panels) if panel_by == "variant" and len(lines) == 1 else {}
    drawn = [k for k in panels if len(curves) and (curves[panel_by] == k).any()]
    if len(drawn) < len(panels):
        print("no stored runs, so not drawn: "
              + ", ".join(_plain(titles.get(k, k)) for k in panels if k not in drawn))
    if not drawn:
        print("no panel has a stored run: no figure")
        return None
    ncols = min(ncols, len(drawn))
    nrows = -(-len(drawn) // ncols)
    sharey = panel_by == "variant" if sharey is None else sharey
    one = len(drawn) == 1  # one panel is drawn wide, with a two-column legend
    size = (7.5, 4.8) if one else (4.4 * ncols, 3.1 * nrows + 0.8)
    fig, axes = plt.subplots(nrows, ncols, figsize=size, squeeze=False, sharey=sharey,
                             layout="constrained")
    spare = list(axes.flat[len(drawn):])
    for ax in spare:
        ax.set_axis_off()
    handles: dict[str, object] = {}
    for ax, k in zip(axes.flat, drawn):
        panel = curves[curves[panel_by] == k]
        notes = []
        for line in lines:
            sub = panel[panel[line_by] == line]
            if sub.empty:
                if planned is None or line in planned.get(k, ()):
                    notes.append(f"{line}: no run stored yet")
                continue
            handle, note = _draw_line(ax, sub, line, panel_color.get(k, color[line]),
                                      "--" if line in dashed else "-")
            if not panel_color:  # else the panel titles name the lines
                handles.setdefault(line, handle)
            notes += [note] if note else []
            if paper and line in paper.get(k, {}):
                h = ax.axhline(paper[k][line], color=panel_color.get(k, color[line]), lw=1.0,
                               ls="--", alpha=0.8)
                handles.setdefault("paper's Table I maximum (dashed)", h)
        if public and k in public:
            lo, hi = public[k]
            h = (ax.axhspan(lo, hi, color="grey", alpha=0.18, lw=0) if hi > lo else
                 ax.axhline(lo, color="grey", lw=2.0, alpha=0.5))
            handles.setdefault(public_label, h)
        if notes:
            ax.text(0.01, 0.01, "\n".join(notes), transform=ax.transAxes, fontsize=8,
                    va="bottom", color="0.3")
        ax.set_title(titles.get(k, k), fontsize=11)
        ax.set_xlabel("environment steps")
        ax.xaxis.set_major_formatter(steps_k)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    if handles and spare:  # the legend fills the first empty slot of the grid
        spare[0].legend(list(handles.values()), list(handles), loc="center", frameon=False,
                        fontsize=10)
    elif handles:
        fig.legend(list(handles.values()), list(handles), loc="outside lower center",
                   ncol=min(len(handles), 2 if one else 3), frameon=False,
                   fontsize=10)
    if suptitle:
        fig.suptitle(suptitle, fontsize=13)
    return fig


def _draw_line(ax, sub: pd.DataFrame, line: str, color: str, ls: str = "-"
               ) -> tuple[object, str]:
    """The band of the ok runs and each diverged run dotted, ending in a cross; returns a
    legend handle and the panel's note on the runs left out of the band ("" if none)."""
    ok = sub[sub["status"] == "ok"]
    bad = sub[sub["status"] != "ok"]
    n_ok = ok["seed"].nunique()
    counts = bad.groupby("status")["seed"].nunique()
    note = (f"{line}: {n_ok} in band" + "".join(f", {n} {s} (×)" for s, n in counts.items())
            if len(counts) else "")
    handle = None
    if n_ok:
        b = band(ok)
        (handle,) = ax.plot(b["step"], b["mean"], color=color, lw=1.6, ls=ls)
        ax.fill_between(b["step"], b["lo"], b["hi"], color=color, alpha=0.25, lw=0)
    for (seed, status), run in bad.groupby(["seed", "status"]):
        (h,) = ax.plot(run["step"], run["smoothed"], color=color, lw=0.9, ls=":")
        handle = handle or h
        ax.plot(run["step"].iloc[-1:], run["smoothed"].iloc[-1:], "x", color=color, ms=7)
    return handle, note


# ------------------------------------------------------------------ other pages' figures
def capability_figure(table: pd.DataFrame) -> Figure:
    """The capability tests (:func:`bcda.studies.capability_table`): per target, the held-out
    error of the v1 to v4 broad critics and the MLP reference on each task (log scale),
    one panel per target, with each task's bound as a black tick."""
    targets = list(dict.fromkeys(table.index.get_level_values("target")))
    tasks = list(dict.fromkeys(table.index.get_level_values("task")))
    regs = [("v1", "v1 (no biases)", "#d62728"), ("v2", "v2 (default: biases, tanh features)", "#1f77b4"),
            ("v3", "v3 (linear features)", "#ff7f0e"),
            ("v4", "v4 (state nodes, action to 2nd order)", "#2ca02c"),
            ("mlp", "MLP reference", "#7f7f7f")]
    regs = [r for r in regs if f"{r[0]} NMSE" in table]
    ncols = 2 if len(targets) > 1 else 1
    nrows = -(-len(targets) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(11, 3.4 * nrows), sharey=True, squeeze=False)
    x, width = np.arange(len(tasks)), 0.8 / len(regs)
    for ax, target in zip(axes.flat, targets):
        sub = table.xs(target, level="target").reindex(tasks)
        for j, (reg, label, color) in enumerate(regs):
            vals = sub[f"{reg} NMSE"].clip(lower=1e-6)
            ax.bar(x + (j - (len(regs) - 1) / 2) * width, vals, width, color=color, label=label)
        ax.scatter(x, sub["NMSE bound"], marker="_", s=400, color="black", zorder=3,
                   label="bound")
        ax.set_yscale("log")
        ax.set_xticks(x, tasks)
        ax.set_title({"constant": "constant Q = 100 (rel. RMSE)", "action_cost": r"$-|a|^2$",
                      "reward": "one-step reward r(s, a)",
                      "bowl": r"bowl $-|a - c(s)|^2$"}.get(target, target))
    for ax in axes[:, 0]:
        ax.set_ylabel("held-out NMSE (log)")
    for ax in list(axes.flat)[len(targets):]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, bbox_to_anchor=(0.5, -0.07),
               frameon=False)
    fig.tight_layout()
    return fig


def noisy_target_figure(probe: pd.DataFrame, target: str = "bowl") -> Figure:
    """The noisy-target probe (:func:`bcda.studies.noisy_targets`): per noise level, the
    cosine of one v2 BCN's dQ/da with the true gradient of ``target`` on held-out samples
    against the ridge lambda (log2 axis), a line per task. The dashed line at 0.9 is the
    capability test's bound under noise."""
    d = probe[probe["target"] == target]
    levels = sorted(d["noise_sd"].unique())
    tasks = [t for t in TASKS if t in set(d["task"])]
    fig, axes = plt.subplots(1, len(levels), figsize=(11, 3.6), sharey=True, squeeze=False)
    colors = dict(zip(tasks, plt.cm.tab10.colors))
    for ax, noise in zip(axes.flat, levels):
        for task in tasks:
            sub = d[(d["noise_sd"] == noise) & (d["task"] == task)].sort_values("lam")
            ax.plot(np.log2(sub["lam"]), sub["cosine"], "o-", ms=4, color=colors[task],
                    label=task)
        ax.axhline(0.9, color="black", ls="--", lw=0.8)
        ax.set_title("clean target" if noise == 0 else f"noise of {noise:g} sd")
        ax.set_xlabel(r"ridge $\lambda$ ($\log_2$; default $-30$)")
    axes.flat[0].set_ylabel(r"cosine of $\partial Q/\partial a$ with the truth")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(tasks), bbox_to_anchor=(0.5, -0.06),
               frameon=False)
    fig.tight_layout()
    return fig


def value_bowl_figure(bowl: pd.DataFrame) -> Figure:
    """The bowl under a state value (:func:`bcda.studies.value_fit`): per task, the cosine of
    each regressor's dQ/da with the bowl's gradient against the ratio of the value's
    standard deviation to the bowl's."""
    tasks = [t for t in TASKS if t in set(bowl["task"])]
    names = list(dict.fromkeys(bowl["regressor"]))
    cols = min(2, len(tasks))
    fig, axes = plt.subplots(-(-len(tasks) // cols), cols, figsize=(8, 6.4), sharex=True,
                             sharey=True, squeeze=False)
    colors = dict(zip(names, plt.cm.tab10.colors))
    for ax, task in zip(axes.flat, tasks):
        for name in names:
            sub = bowl[(bowl["task"] == task) & (bowl["regressor"] == name)].sort_values("ratio")
            ax.plot(sub["ratio"], sub["cosine"], "o-", ms=4, color=colors[name], label=name)
        ax.set_title(task)
        ax.set_xscale("symlog", linthresh=3)
        ax.set_xticks(sorted(bowl["ratio"].unique()))
        ax.set_xticklabels([f"{r:g}" for r in sorted(bowl["ratio"].unique())])
    for ax in axes[-1]:
        ax.set_xlabel("state value's sd / bowl's sd")
    for ax in axes[:, 0]:
        ax.set_ylabel(r"cosine of $\partial Q/\partial a$ with the bowl's")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, bbox_to_anchor=(0.5, -0.1),
               frameon=False)
    fig.tight_layout()
    return fig


def td_fit_figure(table: pd.DataFrame) -> Figure:
    """The TD fit's error split (:func:`bcda.studies.td_fit_capacity`): per task and run,
    each solve's NMSE of the run's current TD targets against the environment step."""
    panels = list(dict.fromkeys((t, c) for t, c, _ in table.index))  # the table's order
    cols = min(2, len(panels))
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(8, 3.2 * rows), sharex=True, squeeze=False)
    colors = dict(zip(table.columns, plt.cm.tab10.colors))
    for ax, (task, critic) in zip(axes.flat, panels):
        sub = table.loc[(task, critic)]
        for name in table.columns:
            ax.plot(sub.index / 1000, sub[name], "o-", ms=3, color=colors[name], label=name)
        ax.set_yscale("log")
        ax.set_title(f"{task}, run: {critic}", fontsize=10)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("environment step (thousands)")
    for ax in axes[:, 0]:
        ax.set_ylabel("NMSE of the TD targets")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, bbox_to_anchor=(0.5, -0.12),
               frameon=False)
    fig.tight_layout()
    return fig


def probe_curves_figure(curves: Mapping[str, pd.DataFrame], highlight: Sequence[str]
                        ) -> Figure:
    """:func:`bcda.studies.probe_curves` per task (a panel each): each probe arm's evaluation
    return against the step. The ``highlight`` arms take a colour each, across the panels;
    the others are drawn thin and grey under one legend entry, since they overlap (their
    numbers are in :func:`bcda.studies.probe_summary`'s table)."""
    arms = list(dict.fromkeys(a for t in curves.values() for a in t["arm"]))  # drawn order
    shown_arms = [a for a in highlight if a in arms]
    rest = [a for a in arms if a not in shown_arms]
    colors = dict(zip(shown_arms, plt.cm.tab10.colors))
    labels = shown_arms + ([f"the other {len(rest)} broad-critic arms (table below)"]
                           if rest else [])
    rows = -(-len(labels) // 2)  # legend rows, under the panels
    height = 3.8 + 0.3 * rows
    fig, axes = plt.subplots(1, len(curves), figsize=(5.2 * len(curves), height), squeeze=False)
    for ax, (task, table) in zip(axes[0], curves.items()):
        for arm, sub in table.groupby("arm", sort=False):
            if arm in colors:
                ax.plot(sub["step"] / 1000, sub["return"], lw=1.8, color=colors[arm], zorder=3)
            else:
                ax.plot(sub["step"] / 1000, sub["return"], lw=0.8, color="0.6", zorder=2)
        if (table["return"] > 0).all():  # a value spread over decades (InvertedDoublePendulum)
            ax.set_yscale("log")
        ax.set(xlabel="environment step (thousands)", title=f"{task}, seed 0")
    axes[0, 0].set_ylabel("evaluation return")
    handles = [plt.Line2D([], [], color=colors[a], lw=1.8) for a in shown_arms]
    handles += [plt.Line2D([], [], color="0.6", lw=0.8)] if rest else []
    fig.legend(handles, labels, loc="lower center", ncol=2, bbox_to_anchor=(0.5, 0),
               frameon=False)
    fig.tight_layout(rect=(0, 0.3 * rows / height + 0.02, 1, 1))
    return fig


def performance_profile(scores: Mapping[str, Sequence[np.ndarray]]) -> Figure:
    """The share of runs (all tasks) whose normalised score exceeds tau, per arm
    (:func:`bcda.stats.performance_profile`; scores :func:`bcda.scorecard.normalised`). An arm
    with no task stored is named in the legend with no line."""
    taus = np.linspace(-2.0, 2.0, 201)  # runs below -2 count as above no tau shown
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for name, x in scores.items():
        if not len(x):
            ax.plot([], [], label=f"{name} (no task stored)")
            continue
        ax.step(taus, profile(np.concatenate(list(x)), taus), where="post", label=name)
    ax.axvline(0, color="grey", lw=0.8, ls=":")
    ax.axvline(1, color="grey", lw=0.8, ls=":")
    ax.set(xlabel=r"normalised final return $\tau$ (0: untrained actor, $\pm$1: DDPG's mean)",
           ylabel=r"share of runs above $\tau$", ylim=(0, 1.02),
           xlim=(-2, 2), title="Fig. 3, all tasks: performance profile")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    fig.tight_layout()
    return fig


def _planned(spec: Spec, names: Callable[[Variant], Sequence[str]] = lambda v: [v.label]
             ) -> dict[str, list[str]]:
    """Per task of ``spec``, the lines its variants plan there (``names`` of each variant)."""
    return {t: [n for v in spec.variants if v.tasks is None or t in v.tasks for n in names(v)]
            for t in spec.tasks}


def versus_curves(curves: pd.DataFrame, tasks: Sequence[str], spec: Spec,
                  algo: str, figure: int, ncols: int = 2, paper_lines: bool = False) -> Figure:
    """The learning curves of a figure that sets ``algo`` against BCDA-``algo`` (Figs. 3-5):
    panels lettered in ``spec``'s (the paper's) order, public ``algo`` at about 100k steps as
    grey bands, with ``paper_lines`` the paper's Table I maxima dashed."""
    titles = lettered(spec.tasks, lambda t: f"{t} ({TASKS[t]})")
    return learning_curves(curves, tasks, titles=titles, ncols=ncols, planned=_planned(spec),
                           suptitle=f"Fig. {figure} reproduced: {algo} vs BCDA-{algo}",
                           paper=paper.table1_lines() if paper_lines else None,
                           public=paper.public_bands(algo),
                           public_label=f"public {algo}, ~100k steps")


def construction_figure(curves: pd.DataFrame, spec: Spec, algo: str,
                        figure: int, ncols: int = 4) -> Figure | None:
    """A versus figure (Figs. 3-5) on :func:`bcda.results.construction_curves`: ``algo``,
    and BCDA-``algo`` on the first broad critic (v1, dashed) and on the fixed one, same
    axes; a broad variant keeps its colour on both."""
    titles = lettered(spec.tasks, lambda t: f"{t} ({TASKS[t]})")
    tasks = [t for t in spec.tasks if len(curves) and (curves["task"] == t).any()]
    kinds = curves[["variant", "critic", "label"]].drop_duplicates() if len(curves) else curves
    hue = _colors(list(dict.fromkeys(kinds["label"])))
    colors = {v: hue[lab] for v, lab in zip(kinds["variant"], kinds["label"])}
    dashed = list(kinds.loc[kinds["critic"] == "v1", "variant"])
    both = _planned(spec, lambda v: [v.label] if v.critic == "mlp" else
                    [f"{v.label}, v1", f"{v.label}, {spec.bcn_features or BCNConfig().features}"])
    return learning_curves(curves, tasks, titles=titles, ncols=ncols, colors=colors,
                           dashed=dashed, planned=both,
                           suptitle=f"Fig. {figure}: {algo} and BCDA-{algo} on the v1 critic "
                                    "and on the fixed one")


def phase_bars(by_phase: pd.DataFrame) -> Figure:
    """Table II's time split by phase (:func:`bcda.tables.phase_table`): one stacked bar of
    mean thread CPU seconds per (task, variant), in the table's order from the top."""
    ax = by_phase.plot.barh(stacked=True, figsize=(8, 0.35 * len(by_phase) + 1.2))
    ax.set_xlabel("thread CPU seconds per run (mean over ok seeds)")
    ax.set_ylabel("")
    ax.set_yticklabels([" ".join(map(str, k)) for k in by_phase.index])
    ax.invert_yaxis()
    ax.legend(title="phase", loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    fig = ax.figure
    fig.tight_layout()
    return fig

# ------------------------------------------------------------------ output files
def save_figure(fig: Figure | None, outdir: str | Path, stem: str, alt: str | None = None
                ) -> list[Path]:
    """Write ``stem.png`` and ``stem.svg`` into ``outdir``. In a notebook, show the figure
    at full width with ``alt`` (else :func:`bcda.show.alt_text`) and its download links,
    and close it; elsewhere print where it went. ``None`` writes nothing."""
    if fig is None:
        print(f"{stem}: no figure to save")
        return []
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    fig.savefig(paths[0], dpi=150, bbox_inches="tight", metadata={"Software": None})
    fig.savefig(paths[1], bbox_inches="tight", metadata={"Date": None})
    if show.in_notebook():
        show.display_figure(paths[0], paths, alt or show.alt_text(fig))
        plt.close(fig)
    else:
        print(f"saved {shown(paths[0])} and {paths[1].name}")
    return paths


def save_table(df: pd.DataFrame, outdir: str | Path, stem: str) -> Path:
    """Write ``stem.csv`` into ``outdir``; in a notebook show its download link, elsewhere
    print where it went."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{stem}.csv"
    df.to_csv(path)
    if show.in_notebook():
        show.display_downloads([path])
    else:
        print(f"saved {shown(path)}")
    return path


show.book_tables()


# ------------------------------------------------------------------ the diagnostics page
def policy_evaluation_figure(pe: dict) -> Figure:
    """Held-out fit error, Q against Monte-Carlo returns and the BCNs' output-weight norm
    over the critic updates of the policy-evaluation study; the jointly trained MLP
    critic dashed grey."""
    fig, axes = plt.subplots(1, 3, figsize=(13.2, 3.6))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    panels = [("fit_nmse", "(a) held-out fit error (NMSE)", True),
              ("q_over_mc", "(b) mean Q / mean Monte-Carlo return", False),
              ("w_norm", "(c) output-weight norm $\\|W\\|$ (BCNs)", True)]
    for ax, (col, title, log) in zip(axes, panels):
        for i, (name, c) in enumerate(pe["critics"].items()):
            r = pd.DataFrame(c["rows"])
            if col in r:
                ax.plot(r["update"], r[col], "o-", color=colors[i % len(colors)], lw=1.4, ms=4,
                        label=name)
        if col in pe["reference"]:
            ax.axhline(pe["reference"][col], color="grey", ls="--", lw=1,
                       label="reference (joint MLP)")
        if col == "q_over_mc":
            ax.axhline(1.0, color="black", lw=0.6)
        if log:
            ax.set_yscale("log")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("critic updates")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(f"Policy evaluation of a fixed MLP-DDPG actor on {pe['env_id']}")
    fig.tight_layout()
    return fig


def q_scale_figure(qs: dict, learning_starts: int = 5000) -> Figure:
    """Mean Q on replay samples (log scale, the largest true Q of InvertedPendulum dashed)
    and the evaluation return of each Q-scale trial."""
    fig, (axq, axr) = plt.subplots(1, 2, figsize=(11, 3.6))
    for r in qs["trials"]:
        p = pd.DataFrame(r["probes"])
        p = p[p["step"] > learning_starts]  # no fit before learning starts
        line, = axq.plot(p["step"], p["q_mean"].clip(lower=0.1), "o-", ms=3, label=r["label"])
        rets = r["returns"]
        axr.plot([500 * (i + 1) for i in range(len(rets))], rets, color=line.get_color(), lw=1,
                 label=r["label"])
    axq.axhline(100, color="k", ls="--", lw=0.8)  # reward 1 per step, gamma 0.99
    axq.text(learning_starts + 200, 115, "largest true Q (100)", fontsize=8)
    axq.set_yscale("log")
    axq.set(xlabel="environment step", ylabel="mean Q(s, a) on replay samples")
    axq.set_title("(a) Q-value scale", fontsize=10)
    axr.set(xlabel="environment step", ylabel="evaluation return")
    axr.set_title("(b) return", fontsize=10)
    for ax in (axq, axr):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def rea_actions_figure(rea: pd.DataFrame) -> Figure:
    """The Reacher action probe (:func:`bcda.studies.rea_actions`): return and control cost
    of the MLP critic's actor and the pair's."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    for c, label in (("mlp", "DDPG (MLP critic)"), ("bcn", "BCDA-DDPG (default pair)")):
        axes[0].plot(rea.index, rea[(c, "return")], marker="o", label=label)
        axes[1].plot(rea.index, rea[(c, "mean_sq_action")], marker="o", label=label)
    axes[0].set(xlabel="step", ylabel="evaluation return", title="Reacher-v5, seed 0")
    axes[1].set(xlabel="step", ylabel=r"mean $\sum a_i^2$ on replay states",
                title="control cost per step")
    axes[0].legend()
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------ the performance page
def scaling_figure(scaling: pd.DataFrame) -> Figure:
    """Per-update CPU of the BCN's ridge fit (primal and dual forms) against its nodes and
    batch, and of the MLP critic's Adam step against its width (``bench --scaling``);
    filled markers: the form the BCN chooses."""
    fig, axes = plt.subplots(1, 3, figsize=(13.2, 3.6))
    for ax, kind, xlabel in zip(axes, ("bcn-nodes", "bcn-batch", "mlp-width"),
                                ("enhancement nodes (batch 256)",
                                 "batch size (500 enhancement nodes)", "hidden width (batch 256)")):
        sub = scaling[scaling["kind"] == kind]
        for form, style in (("primal", "o-"), ("dual", "s--"), ("adam", "o-")):
            f = sub[sub["form"] == form].sort_values("x")
            if not len(f):
                continue
            line, = ax.plot(f["x"], f["ms"], style, mfc="none", label=form)
            chosen = f[f["auto"]]
            ax.plot(chosen["x"], chosen["ms"], style[0], color=line.get_color())
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set(xlabel=xlabel, ylabel="thread CPU ms per update")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax, title in zip(axes, ("(a) BCN ridge fit vs nodes", "(b) BCN ridge fit vs batch",
                                "(c) MLP critic Adam step vs width")):
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


STEP_PHASES = [("env_ms", "env"), ("critic_ms", "critic"), ("actor_ms", "actor"),
               ("target_ms", "target")]


def step_phases_figure(steps: pd.DataFrame) -> Figure:
    """Per task, one stacked bar per DDPG variant: the thread CPU of a training step in each
    phase (``bench --steps``)."""
    order = list(dict.fromkeys(steps["task"]))
    variants = list(dict.fromkeys(steps["variant"]))
    fig, ax = plt.subplots(figsize=(11, 3.8))
    width = 0.8 / len(variants)
    colors = dict(zip([p for _, p in STEP_PHASES], ["0.55", "C0", "C1", "C2"]))
    for j, v in enumerate(variants):
        sub = steps[steps["variant"] == v].set_index("task").loc[order]
        x = [i + (j - (len(variants) - 1) / 2) * width for i in range(len(order))]
        bottom = np.zeros(len(order))
        for col, phase in STEP_PHASES:
            ax.bar(x, sub[col], width * 0.95, bottom=bottom, color=colors[phase],
                   label=phase if j == 0 else None, edgecolor="k", linewidth=0.3,
                   hatch=["", "//", "..", "xx"][j % 4])
            bottom = bottom + sub[col].to_numpy()
    ax.set_xticks(range(len(order)), order)
    ax.set_ylabel("thread CPU ms per training step")
    ax.set_title("bars left to right: " + ", ".join(variants), fontsize=9)
    ax.legend(fontsize=8, ncol=4)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def sb3_full_figure(full: pd.DataFrame, ours: pd.DataFrame, sb3: pd.DataFrame) -> Figure:
    """Our stored curves against SB3's at the protocol's length, one panel per row of
    :func:`bcda.sb3bench.full_length_table`: the seed mean and a band of one sd, at the
    steps both evaluate at."""
    every = int(sb3["step"].diff().where(lambda d: d > 0).min())
    fig, axes = plt.subplots(1, len(full), figsize=(5.2 * len(full), 3.4), squeeze=False)
    for ax, (_, row) in zip(axes[0], full.iterrows()):
        for name, c, color in (("ours", ours, "C0"), ("SB3", sb3, "C3")):
            c = c[(c["task"] == row["task"]) & (c["algo"] == row["algo"])
                  & (c["step"] % every == 0)]
            m = c.groupby("step")["return"].agg(["mean", "std"])
            ax.plot(m.index, m["mean"], color=color, label=f"{name} ({c['seed'].nunique()} seeds)")
            ax.fill_between(m.index, m["mean"] - m["std"].fillna(0) / 2,
                            m["mean"] + m["std"].fillna(0) / 2, color=color, alpha=0.2)
        ax.set_title(f"{row['algo'].upper()} on {row['task']}: every {every:,} steps")
        ax.set(xlabel="environment steps", ylabel="evaluation return")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
