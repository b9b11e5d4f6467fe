"""The package's layout: no import loop, no upward import, imports at the top of modules
(but the heavy optional ones), measured on the source by scripts/import_graph.py."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))

import import_graph  # noqa: E402

LAYERS = [
    {"config", "checkpoint", "paper", "stats", "show", "envs", "utils"},  # facts and helpers
    {"bcn", "critics", "td3", "sac", "train"},  # the core: one run
    {"runs", "costs", "runner", "ray_backend", "results", "replay", "bench", "diagnostics",
     "capability", "sb3bench", "scorecard", "studies"},  # experiments, their results
    {"plots", "tables", "interactive"},  # figures and tables
    {"nbparams"},  # notebooks' parameters and loading
    {"cli", "__main__", "__init__"},  # entry points
]
OPTIONAL = ("ray", "stable_baselines3", "IPython")  # heavy or optional: imported at use


def layer(module: str) -> int:
    [i] = [i for i, names in enumerate(LAYERS) if module in names]
    return i


def test_every_module_has_a_layer_and_imports_only_its_own_or_lower_ones():
    edges, _ = import_graph.graph()
    assert set(edges) == set().union(*LAYERS)  # a new module is given its layer here
    upward = [(a, b) for a, bs in edges.items() for b in bs if layer(b) > layer(a)]
    assert upward == []
    assert import_graph.loops(edges) == []
    assert max(import_graph.levels(edges).values()) <= 10


def test_imports_inside_functions_are_only_the_optional_heavy_ones():
    _, inner = import_graph.graph()
    lazy = [(m, name) for m, names in inner.items() for name in names
            if name.lstrip(".").split(".")[0] not in OPTIONAL and name != ".ray_backend"]
    assert lazy == []


def test_the_graph_sees_a_loop_and_an_import_inside_a_function(tmp_path):
    """The checks above can fail: a package where a imports b and b imports a."""
    (tmp_path / "a.py").write_text("from . import b\n")
    (tmp_path / "b.py").write_text("def f():\n    from .a import x\n")
    edges, inner = import_graph.graph(tmp_path)
    assert import_graph.loops(edges) == [["a", "b"]] and inner == {"b": [".a"]}
