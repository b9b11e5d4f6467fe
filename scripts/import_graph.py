"""The package's internal import graph: each module's imports of other bcda modules (at
module level or inside functions), its level (1 + the deepest level it imports; a module
importing nothing of bcda is level 1), import loops and imports inside functions.

Run: python scripts/import_graph.py  (tests/test_layout.py checks the same graph)
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "bcda"


def graph(pkg: Path = PKG) -> tuple[dict[str, set[str]], dict[str, list[str]]]:
    """(module -> bcda modules it imports, module -> imports made inside functions)."""
    names = {p.stem for p in pkg.glob("*.py")}
    edges: dict[str, set[str]] = {}
    inner: dict[str, list[str]] = {}
    for p in sorted(pkg.glob("*.py")):
        tree = ast.parse(p.read_text())
        top = {id(n) for n in tree.body}
        out = edges.setdefault(p.stem, set())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                targets = [node.module] if node.module else [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("bcda"):
                targets = [(node.module.split(".") + [""])[1] or a.name for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name.split(".")[1] for a in node.names
                           if a.name.startswith("bcda.")]
            else:
                targets = []
            if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in top:
                what = node.module if isinstance(node, ast.ImportFrom) else node.names[0].name
                inner.setdefault(p.stem, []).append(f"{'.' * getattr(node, 'level', 0)}{what}")
            out.update(t.split(".")[0] for t in targets if t and t.split(".")[0] in names)
        out.discard(p.stem)
    return edges, inner


def loops(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, n = {}, {}, [], set(), [], [0]

    def visit(v: str) -> None:
        index[v] = low[v] = n[0]
        n[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def levels(edges: dict[str, set[str]]) -> dict[str, int]:
    """1 + the deepest level imported (a loop is cut where it closes)."""
    memo: dict[str, int] = {}

    def level(v: str, seen: frozenset) -> int:
        if v in memo:
            return memo[v]
        below = [level(w, seen | {v}) for w in edges.get(v, ()) if w not in seen | {v}]
        memo[v] = 1 + max(below, default=0)
        return memo[v]

    return {v: level(v, frozenset()) for v in sorted(edges)}


if __name__ == "__main__":
    edges, inner = graph()
    lv = levels(edges)
    lines = [f"{lv[m]:>2}  {m:<14} {len((PKG / f'{m}.py').read_text().splitlines()):>4} lines  "
             f"imports {', '.join(sorted(edges[m])) or '-'}" for m in sorted(lv, key=lambda m: (lv[m], m))]
    print("\n".join(lines))
    print(f"levels: {max(lv.values())}; loops: {loops(edges) or 'none'}; "
          f"imports inside functions: {sum(map(len, inner.values()))}"
          + "".join(f"\n  {m}: {', '.join(v)}" for m, v in sorted(inner.items())))
    sys.exit(1 if loops(edges) else 0)
