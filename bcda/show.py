"""What a book page shows of a figure or a table: the figure at full width with its alt text,
click to enlarge (``book/_static/bcda.js``), and download links that carry their files with
them (data URIs), so that a built page, read offline, keeps every file it offers.

Outside a notebook kernel nothing is displayed; the caller prints where the files went.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

import numpy as np
import pandas as pd
from IPython import get_ipython
from IPython.display import HTML, display
from matplotlib.figure import Figure

REPO = Path(__file__).resolve().parent.parent
MIME = {".png": "image/png", ".svg": "image/svg+xml", ".csv": "text/csv"}


def number(x: float) -> str:
    """A number as the book prints it: "—" if missing, thousands separators from 100 up,
    else three significant figures."""
    if x is None or x != x:
        return "—"
    text = f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"
    return "0" if text == "-0" else text  # a small negative rounds to 0, printed unsigned


def listing(items: list[str]) -> str:
    """Items as prose lists them: "a", "a and b", "a, b and c"; "" for none."""
    return ", ".join(items[:-1]) + " and " + items[-1] if len(items) > 1 else "".join(items)


def percent(x: float) -> str:
    """A change in % to one decimal, "—" if missing."""
    return "—" if x is None or x != x else f"{x:.1f}"


def interval(row) -> str:
    """``ours [ci_lo, ci_hi]`` of a scorecard row, the interval left out where it has none."""
    if row["ci_lo"] != row["ci_lo"]:
        return number(row["ours"])
    return f"{number(row['ours'])} [{number(row['ci_lo'])}, {number(row['ci_hi'])}]"


def badge(verdict: str) -> str:
    """A verdict as a coloured badge (``book/_static/bcda.css``)."""
    return f'<span class="bcda-verdict {verdict.replace(" ", "-")}">{html.escape(verdict)}</span>'


def verdict_table_html(lines, base: str) -> str:
    """The landing page's table of claims (:func:`bcda.scorecard.headline`): each claim
    links to its page (``base``: the path from the page that shows the table to the
    notebooks' pages, e.g. ``../notebooks/``), and each verdict names its broad critic."""
    body = "".join(
        f"<tr><td><a href=\"{base}{r['page']}.html\">{html.escape(r['source'])}</a>: "
        f"{html.escape(r['paper says'])}</td><td>{badge(r['verdict'])}<br>"
        f"<small>critic <code>{html.escape(r['critic'])}</code></small></td>"
        f"<td class=\"number\">{html.escape(r['deciding number'])}<br>"
        f"<small>{html.escape(r['statistic'])}</small></td>"
        f"<td>{html.escape(r['rows'])}</td></tr>"
        for _, r in lines.iterrows())
    head = ("<tr><th>the paper claims</th><th>verdict</th>"
            "<th>deciding number [95 % interval]</th><th>rows</th></tr>")
    return f'<table class="bcda-verdicts table"><thead>{head}</thead><tbody>{body}</tbody></table>'


def cell(v) -> str:
    """A table cell as the book prints it: "—" if missing, yes/no for a truth value,
    :func:`number` for a number, the rest as text."""
    if v is None or (isinstance(v, float) and v != v) or v is pd.NA or v is pd.NaT:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return f"{int(v):,}"
    if isinstance(v, (float, np.floating)):
        return number(float(v))
    return str(v)


def frame_html(df: pd.DataFrame) -> str:
    """A data frame's HTML with every cell through :func:`cell`."""
    return df.map(cell).to_html(classes="dataframe", notebook=True)


def frame_text(df: pd.DataFrame) -> str:
    """A data frame's plain text with every cell through :func:`cell`: what a notebook
    stores beside the HTML, so both read the same numbers."""
    return df.map(cell).to_string()


def book_tables() -> None:
    """In a notebook, render every data frame through :func:`frame_html` and
    :func:`frame_text` (the book's tables: no NaN, one number format); elsewhere do
    nothing."""
    if in_notebook():
        formatters = get_ipython().display_formatter.formatters
        formatters["text/html"].for_type(pd.DataFrame, frame_html)
        formatters["text/plain"].for_type(pd.DataFrame,
                                          lambda df, p, cycle: p.text(frame_text(df)))


def claim_box_html(line) -> str:
    """The box a figure page opens with: the paper's claim, our verdict and the number that
    decides it (a line of :func:`bcda.scorecard.headline`)."""
    note = "; ".join(filter(None, (line["statistic"], line["rows"])))
    return (f'<div class="admonition bcda-claim"><p class="admonition-title">'
            f"{html.escape(line['source'])}: the claim and our verdict</p>"
            f"<p><b>The paper claims</b> {html.escape(line['paper says'])}.</p>"
            f"<p><b>Verdict</b> {badge(line['verdict'])} &nbsp; deciding number "
            f"[95 % interval]: {html.escape(line['deciding number'])} "
            f"<small>({html.escape(note)})</small></p>"
            f"<p><small>On the broad critic <code>{html.escape(line['critic'])}</code>"
            + (" (no effective biases or intercept: a verdict on that critic, not on the "
               "method)" if line["critic"] == "v1" else "") + ".</small></p></div>")


def in_notebook() -> bool:
    """True inside a Jupyter kernel, where HTML outputs render."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and "IPKernelApp" in shell.config


def data_uri(path: Path) -> str:
    """The file's bytes as a ``data:`` URI of its MIME type."""
    return f"data:{MIME[path.suffix]};base64,{base64.b64encode(path.read_bytes()).decode()}"


def downloads_html(paths: list[Path]) -> str:
    """One line of links, each downloading one file under its own name."""
    links = " · ".join(f'<a class="bcda-download" download="{p.name}" href="{data_uri(p)}">'
                       f"{p.suffix[1:].upper()}</a>" for p in paths)
    return f'<p class="bcda-downloads">Download: {links}</p>'


def alt_text(fig: Figure) -> str:
    """A description of a figure from its own texts: title, panels and axes."""
    title = fig._suptitle.get_text() if fig._suptitle is not None else ""
    axes = [ax for ax in fig.axes if ax.get_visible() and ax.has_data()]
    parts = [title or "Figure"]
    titles = [ax.get_title() for ax in axes if ax.get_title()]
    if titles:
        parts.append(f"{len(axes)} panels: " + "; ".join(titles))
    if axes:
        x, y = axes[0].get_xlabel(), axes[0].get_ylabel()
        if x or y:
            parts.append(f"x axis: {x or 'unlabelled'}; y axis: {y or 'unlabelled'}")
    return ". ".join(parts).replace("$", "")


def figure_html(png: Path, files: list[Path], alt: str) -> str:
    """The figure as the page shows it: full width, enlargeable, with its downloads."""
    return (f'<figure class="bcda-figure"><img class="bcda-zoom" src="{data_uri(png)}" '
            f'alt="{html.escape(alt)}" title="Click to enlarge">'
            f"<figcaption>{downloads_html(files)}</figcaption></figure>")


def display_figure(png: Path, files: list[Path], alt: str) -> None:
    display(HTML(figure_html(png, files, alt)))


def display_downloads(paths: list[Path]) -> None:
    display(HTML(downloads_html(paths)))


def shown(path: Path) -> str:
    """A path as printed in committed outputs: relative to the repository when inside it."""
    try:
        return str(Path(path).resolve().relative_to(REPO))
    except ValueError:
        return str(path)
