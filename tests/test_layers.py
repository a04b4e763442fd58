"""The layout's import rules, checked statically over every module of the package (issue 24).

Every ``import`` / ``from ... import`` statement is read with ``ast``, function-level (lazy) ones
included, relative ones resolved. Two rules:

- nothing in ``tidyplan/model/``, ``tidyplan/search/`` or ``tidyplan/fleet/`` (the fleet's model
  and judge) imports ``tidyplan/planners/`` (not even under ``if TYPE_CHECKING:``): the problem
  and the shared machinery sit below the planners;
- the package's import graph has no cycle. Imports under ``if TYPE_CHECKING:`` never run, so they
  are not edges of this graph (they are how a module names a type of a layer above without
  importing it); a package's implicit import of its own ``__init__`` is not an edge either.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "tidyplan"

# Import circles tolerated on purpose: none (issue 24 removed the last ones).
KNOWN_ELSEWHERE: set = set()


def _modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        parts = list(p.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The package module a dotted name lives in (``a.b.C`` -> ``a.b``), None outside the package."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for stmt in node.body:
                skip.update(id(n) for n in ast.walk(stmt))
    return skip


def imports_of(module: str, *, type_checking: bool) -> list[tuple[str, int]]:
    """(imported package module, line) for every import statement of ``module``, lazy ones
    included; those under ``if TYPE_CHECKING:`` only with ``type_checking``."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(), str(path))
    skip = set() if type_checking else _type_checking_nodes(tree)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(r, node.lineno) for a in node.names if (r := _resolve(a.name))]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                full = f"{target}.{a.name}"
                r = full if full in MODULES else _resolve(target)
                if r:
                    out.append((r, node.lineno))
    return sorted({(r, line) for r, line in out if r != module})


def _sccs(graph: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.add(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(comp)
    return out


def _cycle_in(comp: set[str], edges: dict[str, list[tuple[str, int]]]) -> str:
    """One shortest cycle through ``comp``: ``a (tidyplan/a.py:12) -> b (tidyplan/b.py:3) -> a``,
    each module with the line of its import of the next."""
    start = min(comp)
    prev: dict[str, tuple[str, int]] = {}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for t, line in edges[v]:
            if t == start:
                hops = [(v, line)]
                while hops[-1][0] != start:
                    hops.append(prev[hops[-1][0]])
                hops.reverse()
                return " -> ".join(f"{m} ({MODULES[m].relative_to(PACKAGE.parent)}:{ln})" for m, ln in hops) + \
                    f" -> {start}"
            if t in comp and t not in prev and t != start:
                prev[t] = (v, line)
                queue.append(t)
    return ", ".join(sorted(comp))  # pragma: no cover - a component always holds a cycle


def test_model_and_search_never_import_planners():
    bad = [f"{m} (line {line}) imports {t}"
           for m in sorted(MODULES) if m.startswith(("tidyplan.model", "tidyplan.search", "tidyplan.fleet"))
           for t, line in imports_of(m, type_checking=True) if t.startswith("tidyplan.planners")]
    assert not bad, "layers that point up:\n" + "\n".join(bad)


def test_the_import_graph_has_no_cycle():
    edges = {m: imports_of(m, type_checking=False) for m in MODULES}
    graph = {m: {t for t, _ in e} for m, e in edges.items()}
    cycles = [c for c in _sccs(graph) if frozenset(c) not in KNOWN_ELSEWHERE]
    assert not cycles, "import cycles:\n" + "\n".join(_cycle_in(c, edges) for c in cycles)


def test_the_checker_sees_lazy_imports_and_cycles():
    """The checker itself: a function-level import is an edge, and a circle is found and printed."""
    assert "tidyplan.planners.policy" in {t for t, _ in imports_of("tidyplan.planners.base", type_checking=False)}
    graph = {"x": {"y"}, "y": {"x", "z"}, "z": set()}
    assert _sccs(graph) == [{"x", "y"}]
