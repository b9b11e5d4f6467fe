"""Interactive learning curves for the book: every seed's smoothed curve, which a reader
can hover (seed, step, return) and toggle by variant, beside the static figure.

The HTML expects plotly.js on the page; the book serves the copy that ships with the
``plotly`` package (``book/_ext/bcda_book.py``), so the page works offline.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")


def seed_curves(curves: pd.DataFrame, panels: Sequence[str], titles: Mapping[str, str],
                ncols: int = 2, div_id: str = "curves") -> str:
    """One panel per task of ``panels`` with one line per (variant, seed) of ``curves``
    (:meth:`bcda.results.SpecResults.curves`); a run that did not end ok is dotted. The
    returned HTML fragment has a fixed element id, so re-executing a notebook gives the
    same output."""
    drawn = [k for k in panels if (curves["task"] == k).any()]
    if not drawn:
        return "<p>No stored run to draw.</p>"
    nrows = -(-len(drawn) // ncols)
    fig = make_subplots(rows=nrows, cols=ncols, subplot_titles=[titles.get(k, k) for k in drawn],
                        horizontal_spacing=0.08, vertical_spacing=0.32 / nrows)
    variants = list(dict.fromkeys(curves["variant"]))
    color = {v: PALETTE[i % len(PALETTE)] for i, v in enumerate(variants)}
    shown = set()
    for i, task in enumerate(drawn):
        row, col = divmod(i, ncols)
        for (variant, seed), run in curves[curves["task"] == task].groupby(["variant", "seed"],
                                                                           sort=False):
            status = run["status"].iloc[0]
            fig.add_trace(go.Scatter(
                x=run["step"], y=run["smoothed"].round(2), mode="lines", name=variant,
                legendgroup=variant, showlegend=variant not in shown,
                line={"color": color[variant], "width": 1.2,
                      "dash": "solid" if status == "ok" else "dot"},
                hovertemplate=(f"{variant}, seed {seed} ({status})<br>step %{{x:,}}<br>"
                               "return %{y:,.1f}<extra></extra>")),
                row=row + 1, col=col + 1)
            shown.add(variant)
    fig.update_xaxes(title_text="environment steps", tickformat="~s")
    fig.update_yaxes(title_text="average return (smoothed)")
    fig.update_layout(height=300 * nrows + 100, margin={"l": 60, "r": 20, "t": 90, "b": 40},
                      legend={"orientation": "h", "yanchor": "bottom", "y": 1.0 + 0.16 / nrows,
                              "x": 0},
                      template="plotly_white", hovermode="closest")
    return fig.to_html(full_html=False, include_plotlyjs=False, div_id=div_id,
                       config={"displaylogo": False, "responsive": True})
