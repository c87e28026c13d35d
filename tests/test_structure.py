"""Structure of the code, measured on it: no import circles among the modules of ``kernels/``
(function-level imports included), and the documented example of the backends package runs.

``explorer/`` has none either: the study file's errors, typed readers and units live in
explorer.schema (study and montecarlo both build on it), the version in explorer.version, RunFailure
in explorer.errors and the Monte Carlo file's layout check in explorer.mcstore (with its writing and
readers; the subcommands, ``swg info`` among them, in explorer.commands, which only explorer.cli
imports).
"""
from __future__ import annotations

import ast
import doctest
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def import_graph(package: str) -> dict[str, set[str]]:
    """Module → the modules of ``package`` it imports (at module level or inside functions)."""
    mods = {}
    for path in (ROOT / package).rglob("*.py"):
        rel = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        is_pkg = rel.endswith(".__init__")
        mods[rel[:-9] if is_pkg else rel] = (path, is_pkg)
    graph = {m: set() for m in mods}
    for m, (path, is_pkg) in mods.items():
        base = m if is_pkg else m.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                graph[m] |= {a.name for a in node.names if a.name in mods}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = base.split(".")
                    target = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
                else:
                    target = node.module
                subs = {f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in mods}
                graph[m] |= subs
                if target in mods and len(subs) < len(node.names):     # a name of the module itself
                    graph[m].add(target)
    return graph


def import_cycles(package: str) -> list[list[str]]:
    """The strongly connected sets of more than one module (Tarjan)."""
    graph = import_graph(package)
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle(tmp_path, monkeypatch):
    """A two-module circle made on purpose is found (else the next test could not fail)."""
    pkg = tmp_path / "pk"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from . import b\n")
    (pkg / "b.py").write_text("def f():\n    from .a import g\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    assert import_cycles("pk") == [["pk.a", "pk.b"]]


def test_kernels_have_no_import_cycles():
    assert import_cycles("kernels") == []


def test_explorer_has_no_import_cycles():
    assert import_cycles("explorer") == []


def test_only_the_command_line_imports_the_subcommands():
    """explorer.commands (the subcommands) sit on top of explorer: a library module (the report, the
    runner, …) never imports one; the words a check result shares live in explorer.verdicts."""
    graph = import_graph("explorer")
    users = sorted(m for m, deps in graph.items() if not m.startswith("explorer.commands")
                   and any(d.startswith("explorer.commands") for d in deps))
    assert users == ["explorer.cli"]


def test_backends_package_example_runs():
    import kernels.backends as B
    result = doctest.testmod(B)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("module", ["kernels.backends.registry", "kernels.backends.base", "explorer.study",
                                    "explorer.results"])
def test_public_entry_point_examples_run(module):
    """The numpydoc examples of get_backend, a backend's evaluate, Study and results.open run as written."""
    import importlib
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
