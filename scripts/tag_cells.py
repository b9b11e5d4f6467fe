"""Tag every code cell of the book's notebooks for the rendered pages: results before code.

A parameter cell, or a cell whose outputs are only stderr or nothing (imports, glue), gets
``remove-cell``; every other code cell gets ``hide-input`` (its code behind a toggle). Run
by ``make notebooks`` after execution; ``tests/test_notebooks.py`` checks the tags.
"""
import nbformat, glob
for f in sorted(glob.glob("notebooks/*.ipynb")):  # noqa: E501
    nb = nbformat.read(f, as_version=4)
    n = {"hide-input": 0, "remove-cell": 0}
    for c in nb.cells:
        if c.cell_type != "code":
            continue
        tags = [t for t in c.metadata.get("tags", []) if t not in ("hide-input", "remove-cell", "remove-input")]
        visible = [o for o in c.outputs if not (o.get("output_type") == "stream" and o.get("name") == "stderr")]
        tag = "remove-cell" if ("parameters" in tags or not visible) else "hide-input"
        n[tag] += 1
        c.metadata["tags"] = tags + [tag]
    nbformat.write(nb, f)
    print(f, n)
