"""No import circles inside ``planner/`` or ``app/``: the modules' imports (read with ``ast``, including those
inside functions; not those under ``if TYPE_CHECKING:``, which never run) form a directed acyclic graph."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Import circles still to untangle, each a sorted list of modules (none: any circle fails the test).
KNOWN: list[list[str]] = []


def module_names(package: str) -> dict[str, Path]:
    """Dotted module name → file, for every module of ``package`` (a package is named by its ``__init__``)."""
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The modules of ``modules`` that ``name`` imports at run time (not under ``if TYPE_CHECKING:``).
    ``from pkg import sub`` depends on ``pkg.sub`` only (importing a package's submodule runs the package's
    ``__init__`` anyway, that is no circle)."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    deps: set[str] = set()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for block in list(ast.walk(tree)):  # imports for type checkers only never run: no circle at import time
        if isinstance(block, ast.If) and ast.unparse(block.test) in {"TYPE_CHECKING", "typing.TYPE_CHECKING"}:
            block.body = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            deps.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            source = ".".join([*base, *([node.module] if node.module else [])])
            subs = {f"{source}.{a.name}" for a in node.names} & modules.keys()
            deps.update(subs)
            if len(subs) < len(node.names):
                deps.add(source)
    return (deps & modules.keys()) - {name}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


@pytest.mark.parametrize("package", ["planner", "app"])
def test_no_import_cycles(package):
    modules = module_names(package)
    graph = {name: imports_of(name, path, modules) for name, path in modules.items()}
    assert [c for c in cycles(graph) if c not in KNOWN] == []


def test_the_cycle_finder_finds_a_circle_and_ignores_a_package_importing_its_submodules():
    assert cycles({"p": {"p.a"}, "p.a": {"p.b"}, "p.b": {"p.a"}}) == [["p.a", "p.b"]]
    assert cycles({"p": {"p.a", "p.b"}, "p.a": {"p.b"}, "p.b": set()}) == []
