"""The import graph of the product: no circles, and every import points down the layers.

Layers (docs/ARCHITECTURE.md): the numerical core ``rpsp`` imports nothing of ours above it; the services
``rpsp_services`` import the core only; the entry points ``rpsp_api``, ``rpsp_worker`` and ``rpsp_cli`` import
the services and the core (the CLI also launches the API, the worker and the explorer, so it may import them);
the explorer ``rpsp_explorer`` talks to the API over HTTP and imports only the core's geometry and constants.
Every import statement counts, the ones inside functions too (that is where circles like to hide).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = {"rpsp": ROOT / "backend", "rpsp_services": ROOT / "backend", "rpsp_api": ROOT / "backend",
           "rpsp_cli": ROOT / "backend", "rpsp_worker": ROOT / "worker", "rpsp_explorer": ROOT / "frontend"}

#: top-level package -> the top-level packages of ours it may import
ALLOWED = {
    "rpsp": set(),
    "rpsp_services": {"rpsp"},
    "rpsp_api": {"rpsp", "rpsp_services"},
    "rpsp_worker": {"rpsp", "rpsp_services"},
    "rpsp_cli": {"rpsp", "rpsp_services", "rpsp_api", "rpsp_worker", "rpsp_explorer"},  # it launches them
    "rpsp_explorer": {"rpsp"},
}
#: the only core modules the explorer may import: the model's constants and the pure geometry (the closed-form
#: inverse kinematics places the drawn joints); objectives, dynamics and optimisers are reached over HTTP
EXPLORER_CORE = {"rpsp", "rpsp.model", "rpsp.geometry", "rpsp.kinematics"}


def _modules() -> dict[str, Path]:
    mods = {}
    for top, base in SOURCES.items():
        for path in sorted((base / top).rglob("*.py")):
            rel = path.relative_to(base).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            mods[".".join(parts)] = path
    return mods


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Modules of ours that ``name`` imports (``from pkg import sub`` counts as ``pkg.sub`` when sub is a module)."""
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
            for t in targets:
                while t and t not in known:
                    t = t.rpartition(".")[0]
                if t:
                    out.add(t)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for alias in node.names:
                sub = f"{mod}.{alias.name}"
                if sub in known:
                    out.add(sub)
                elif mod in known:
                    out.add(mod)
    out.discard(name)
    return out


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(m, p, set(mods)) for m, p in mods.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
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
    return out


def test_the_graph_sees_every_package_and_function_level_imports(graph, tmp_path):
    assert {m.split(".")[0] for m in graph} == set(SOURCES)
    assert len(graph) > 40
    # imports inside functions, relative ones and `from pkg import submodule` are all seen
    mod = tmp_path / "runner.py"
    mod.write_text("import os\n\ndef f():\n    from rpsp.model import make_model\n    from . import jobs\n"
                   "    import rpsp.objectives.evaluate\n\nclass C:\n    def g(self):\n        from rpsp import pareto\n")
    known = {"rpsp", "rpsp.model", "rpsp.pareto", "rpsp.objectives", "rpsp.objectives.evaluate",
             "rpsp_services", "rpsp_services.jobs", "rpsp_services.runner"}
    assert _imports("rpsp_services.runner", mod, known) == {"rpsp.model", "rpsp_services.jobs",
                                                            "rpsp.objectives.evaluate", "rpsp.pareto"}


def test_no_import_circles(graph):
    # package __init__ re-exporting its submodules is not a circle unless a submodule imports the package back
    cycles = _cycles(graph)
    assert cycles == [], "import circles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_every_import_points_down_the_layers(graph):
    bad = []
    for src, dsts in graph.items():
        top = src.split(".")[0]
        for dst in dsts:
            dtop = dst.split(".")[0]
            if dtop != top and dtop not in ALLOWED[top]:
                bad.append(f"{src} -> {dst}")
            if top == "rpsp_explorer" and dtop == "rpsp" and dst not in EXPLORER_CORE:
                bad.append(f"{src} -> {dst} (the explorer uses the API over HTTP)")
    assert bad == [], "imports against the layers:\n" + "\n".join(sorted(bad))


def test_the_cycle_finder_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []
