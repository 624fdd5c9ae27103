"""The package's import graph, read with ``ast`` over every import (function-local ones and those
under ``TYPE_CHECKING`` included): no circle, the program store above the numerics, no module
reaching for another's private names or into JAX's private modules."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent / "wobblejax"
#: The numerics that run whole programs; the program store (``_programs``) plugs in from above
#: through ``_program_hook`` and none of them may import it.
NUMERICS = ("_simulate", "_metrics", "_batch", "_sensitivity", "_fit", "_fit_shoe", "_fit_stances", "_sweep")
#: Those that hand whole programs of concrete arrays to an installed store.
STORED = ("_simulate", "_metrics", "_sensitivity", "_fit", "_sweep")


def _modules() -> dict[str, Path]:
    found = {}
    for path in ROOT.rglob("*.py"):
        parts = ("wobblejax",) + path.relative_to(ROOT).with_suffix("").parts
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


MODULES = _modules()


def _imports(module: str) -> list[tuple[str, list[str]]]:
    """(imported module, names) of every ``from``/``import`` statement of ``module`` on the package."""
    path = MODULES[module]
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = ".".join(package[: len(package) - node.level + 1]) if node.level else ""
            target = ".".join(p for p in (base, node.module or "") if p)
            if not target.startswith("wobblejax"):
                continue
            names = [a.name for a in node.names]
            submodules = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
            out.append((target, [n for n in names if f"{target}.{n}" not in MODULES]))
            out += [(sub, []) for sub in submodules]
        elif isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names if a.name.startswith("wobblejax")]
    return out


def _graph() -> dict[str, set[str]]:
    return {m: {t for t, _ in _imports(m) if t in MODULES and t != m} for m in MODULES}


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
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

    for v in graph:
        if v not in index:
            visit(v)
    return found


def _reach(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for w in graph[todo.pop()] - seen:
            seen.add(w)
            todo.append(w)
    return seen


def test_the_circle_finder_finds_a_circle():
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_circles():
    assert _circles(_graph()) == []


@pytest.mark.parametrize("module", NUMERICS)
def test_the_numerics_import_nothing_of_the_program_store(module):
    assert "wobblejax._programs" not in _reach(_graph(), f"wobblejax.{module}")


@pytest.mark.parametrize("module", STORED)
def test_the_numerics_that_run_whole_programs_take_the_hook(module):
    assert "wobblejax._program_hook" in _graph()[f"wobblejax.{module}"]


def test_no_module_imports_another_modules_private_names():
    private = [(m, target, name) for m in MODULES for target, names in _imports(m) if target != m
               for name in names if name.startswith("_") and not name.startswith("__")]  # fmt: skip
    assert private == []


def test_no_private_jax_module():
    users = [str(p.relative_to(ROOT)) for p in MODULES.values() if "jax._src" in p.read_text()]
    assert users == []
