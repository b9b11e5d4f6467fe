"""The book's own Sphinx extension: serve the plotly.js of the installed ``plotly`` package
from ``_static``, on the pages that hold an interactive figure (``bcda.interactive``), so
those figures load offline."""

import shutil
from pathlib import Path

import plotly


def _copy_plotly(app, exc):
    if exc is None and app.builder.format == "html":
        src = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
        shutil.copy(src, Path(app.outdir) / "_static" / "plotly.min.js")


def _plotly_where_needed(app, pagename, templatename, context, doctree):
    if "plotly-graph-div" in context.get("body", ""):
        app.add_js_file("plotly.min.js")  # called here, it is added to this page only


def setup(app):
    app.connect("html-page-context", _plotly_where_needed)
    app.connect("build-finished", _copy_plotly)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
