"""The package's import graph: no cycles, and each layer imports only what it may.

Every ``import`` and ``from ... import`` of every module under ``sumo_lc/`` counts, wherever it
is (top level, inside a function, under ``if TYPE_CHECKING:``): a function-level import that
hides a cycle is still a cycle. Relative imports are resolved. ``from sumo_lc.pkg import name``
is an import of ``sumo_lc.pkg.name`` when that is a module, else of ``sumo_lc.pkg``; package
``__init__`` modules are modules like the others (``import sumo_lc`` is an import of
``sumo_lc/__init__.py``).
"""

from __future__ import annotations

import ast
import dataclasses
import itertools
import re
import subprocess
import sys
import textwrap
from collections.abc import Iterable, Iterator
from pathlib import Path

import pytest

import sumo_lc

PACKAGE_DIR = Path(sumo_lc.__file__).resolve().parent
ROOT = "sumo_lc"
SUMO_BINDINGS = ("libsumo", "traci", "sumolib", "sumo")
"""SUMO's Python bindings and the eclipse-sumo package (its binaries: sumo, netconvert)."""
SUMO_FACADE = "sumo_lc.cosim.sumo"
NETCONVERT = re.compile(r"(.*[/\\])?netconvert(\.exe)?")
"""A string that names the netconvert executable (a docstring mentioning it does not count)."""


@dataclasses.dataclass(frozen=True)
class Import:
    """One imported module, as written in one module.

    Attributes:
        module: the importing module (``sumo_lc.report.tables``).
        target: the imported module, resolved (``sumo_lc.kpi.outcomes``, ``scipy.optimize``).
        line: the line of the import statement in the importing module's file.
    """

    module: str
    target: str
    line: int

    def where(self) -> str:
        return f"{_path_of(self.module)}:{self.line}"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE_DIR.rglob("*.py"))}


MODULES = _modules()


def _path_of(module: str) -> str:
    return str(MODULES[module].relative_to(PACKAGE_DIR.parent))


def _is_package(module: str) -> bool:
    return MODULES[module].name == "__init__.py"


def _resolve_from(module: str, node: ast.ImportFrom) -> str:
    """The absolute module of ``from <node.module> import ...`` written in ``module``."""
    if not node.level:
        return node.module or ""
    package = module if _is_package(module) else module.rpartition(".")[0]
    parts = package.split(".")
    base = parts[: len(parts) - (node.level - 1)]
    if node.level - 1 > len(parts) - 1:
        raise AssertionError(f"{_path_of(module)}:{node.lineno}: relative import beyond sumo_lc")
    return ".".join([*base, node.module] if node.module else base)


def _imports_of(module: str) -> Iterator[Import]:
    return _imports_in(module, MODULES[module].read_text(encoding="utf-8"))


def _imports_in(module: str, source: str) -> Iterator[Import]:
    """Every import in ``source``, the text of ``module`` (nested ones included)."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(module, alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_from(module, node)
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                if base == ROOT or base.startswith(ROOT + "."):
                    yield Import(module, candidate if candidate in MODULES else base,
                                 node.lineno)
                else:  # outside sumo_lc the name may be a submodule: count both
                    yield Import(module, base, node.lineno)
                    if alias.name != "*":
                        yield Import(module, candidate, node.lineno)


IMPORTS = [imp for module in MODULES for imp in _imports_of(module)]


def _within(name: str, prefixes: Iterable[str]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _violations(importers: Iterable[str], forbidden: Iterable[str],
                allowed: Iterable[str] = (), imports: Iterable[Import] | None = None
                ) -> list[str]:
    """``file:line: module imports target`` for each forbidden import (one per statement)."""
    importers, forbidden, allowed = tuple(importers), tuple(forbidden), tuple(allowed)
    found: dict[tuple[str, int], Import] = {}
    for imp in IMPORTS if imports is None else imports:
        if (_within(imp.module, importers) and not _within(imp.module, allowed)
                and _within(imp.target, forbidden)):
            key = (imp.module, imp.line)  # the shortest name of a statement's imports
            if key not in found or len(imp.target) < len(found[key].target):
                found[key] = imp
    return [f"{imp.where()}: {imp.module} imports {imp.target}"
            for _, imp in sorted(found.items())]


def _fail_on(problems: list[str], rule: str) -> None:
    if problems:
        pytest.fail(f"{rule}:\n  " + "\n  ".join(problems), pytrace=False)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (or a self-import),
    each as one cycle through it (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1 or node in graph[node]:
                        components.append(_cycle_through(sorted(component), graph))
    return components


def _cycle_through(component: list[str], graph: dict[str, set[str]]) -> list[str]:
    """The shortest cycle inside ``component`` from its first module back to it."""
    members = set(component)
    start = component[0]
    parents: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for child in sorted(graph[node] & members):
                if child == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(parents[path[-1]])
                    return [*reversed(path), start]
                if child not in parents:
                    parents[child] = node
                    following.append(child)
        frontier = following
    raise AssertionError(f"no cycle through {component}")  # Tarjan said there is one


# --------------------------------------------------------------------------- the tests


WALKER_SAMPLE = """
import libsumo
from typing import TYPE_CHECKING
from sumo_lc.planning import ga, no_such_name
from scipy.optimize import minimize
from . import frames
from ..kpi.outcomes import RowStatus

if TYPE_CHECKING:
    from sumo_lc.config.scenario import Scenario


def late():
    import casadi
    from sumo_lc.cosim import run
"""


def test_the_walker_sees_every_kind_of_import() -> None:
    """Top level, in a function, under TYPE_CHECKING, relative, from a package."""
    found = {imp.target: imp.line for imp in _imports_in("sumo_lc.report.tables", WALKER_SAMPLE)}
    assert found["libsumo"] == 2
    assert found["sumo_lc.planning.ga"] == 4  # a module of the package
    assert found["sumo_lc.planning"] == 4  # a name that is not a module: the package
    assert found["scipy.optimize"] == 5
    assert found["sumo_lc.report.frames"] == 6
    assert found["sumo_lc.kpi.outcomes"] == 7
    assert found["sumo_lc.config.scenario"] == 10  # under TYPE_CHECKING
    assert found["casadi"] == 14  # inside a function
    assert found["sumo_lc.cosim.run"] == 15
    assert "sumo_lc.planning.no_such_name" not in found
    # and on the real tree
    assert ("sumo_lc.cosim.sumo.facade", "libsumo") in {(i.module, i.target) for i in IMPORTS}
    assert "sumo_lc" in MODULES and "sumo_lc.cosim.sumo" in MODULES  # __init__ modules
    assert len(MODULES) > 40


def test_resolving_relative_imports() -> None:
    node = ast.parse("from ..kpi import outcomes").body[0]
    assert isinstance(node, ast.ImportFrom)
    assert _resolve_from("sumo_lc.report.tables", node) == "sumo_lc.kpi"
    assert _resolve_from("sumo_lc.report", node) == "sumo_lc.kpi"
    node = ast.parse("from . import frames").body[0]
    assert isinstance(node, ast.ImportFrom)
    assert _resolve_from("sumo_lc.report.tables", node) == "sumo_lc.report"
    assert _resolve_from("sumo_lc.report", node) == "sumo_lc.report"


def test_finding_violations() -> None:
    imports = [*_imports_in("sumo_lc.report.tables", WALKER_SAMPLE),
               Import("sumo_lc.cosim.sumo.facade", "libsumo", 3)]
    assert _violations(("sumo_lc.report",), ("sumo_lc.cosim", "scipy.optimize"),
                       imports=imports) == [
        "sumo_lc/report/tables.py:5: sumo_lc.report.tables imports scipy.optimize",
        "sumo_lc/report/tables.py:15: sumo_lc.report.tables imports sumo_lc.cosim.run"]
    assert _violations((ROOT,), ("libsumo",), allowed=(SUMO_FACADE,), imports=imports) == [
        "sumo_lc/report/tables.py:2: sumo_lc.report.tables imports libsumo"]
    assert not _within("sumo_lc.cosim.sumox", (SUMO_FACADE,))


def test_finding_cycles() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a", "d"}, "e": set()}
    assert _cycles(graph) == [["a", "b", "c", "a"], ["d", "d"]]


def test_no_import_cycles() -> None:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    lines: dict[tuple[str, str], int] = {}
    for imp in IMPORTS:
        if imp.target in MODULES:
            graph[imp.module].add(imp.target)
            lines.setdefault((imp.module, imp.target), imp.line)
    problems = []
    for cycle in _cycles(graph):
        steps = [f"{a} ({_path_of(a)}:{lines[a, b]})" for a, b in itertools.pairwise(cycle)]
        problems.append(" -> ".join([*steps, cycle[-1]]))
    _fail_on(problems, "import cycles among sumo_lc modules")


def test_domain_code_does_not_touch_sumo() -> None:
    _fail_on(_violations(("sumo_lc.planning", "sumo_lc.vehicle", "sumo_lc.control",
                          "sumo_lc.kpi"), (SUMO_FACADE, *SUMO_BINDINGS)),
             "planning, vehicle, control and kpi must not import SUMO or its facade")


def test_config_kpi_and_report_do_not_import_casadi() -> None:
    _fail_on(_violations(("sumo_lc.config", "sumo_lc.kpi", "sumo_lc.report"), ("casadi",)),
             "config, kpi and report must not import casadi")


def test_report_receives_tables_only() -> None:
    _fail_on(_violations(("sumo_lc.report",), ("sumo_lc.sweep", "sumo_lc.config.scenario",
                                               "casadi", "scipy.optimize", "libsumo")),
             "report must not import sweep, the scenario, a solver or SUMO")


def test_only_the_facade_imports_sumo() -> None:
    _fail_on(_violations((ROOT,), SUMO_BINDINGS, allowed=(SUMO_FACADE,)),
             f"only {SUMO_FACADE}.* may import {', '.join(SUMO_BINDINGS)}")


def _netconvert_mentions(module: str) -> Iterator[int]:
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef
                                | ast.AsyncFunctionDef)
                  and node.body and isinstance(node.body[0], ast.Expr)
                  and isinstance(node.body[0].value, ast.Constant)}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                and id(node) not in docstrings and NETCONVERT.fullmatch(node.value)):
            yield node.lineno
        elif isinstance(node, ast.Name | ast.Attribute):
            name = node.id if isinstance(node, ast.Name) else node.attr
            if name.lower().startswith("netconvert"):
                yield node.lineno


def test_only_the_facade_runs_netconvert() -> None:
    problems = [f"{_path_of(m)}:{line}: {m} names netconvert" for m in MODULES
                if not _within(m, (SUMO_FACADE,)) for line in _netconvert_mentions(m)]
    _fail_on(sorted(problems), f"only {SUMO_FACADE}.* may run netconvert")
    assert list(_netconvert_mentions("sumo_lc.cosim.sumo.network"))  # the check sees it


HEAVY = ("casadi", "libsumo", "matplotlib", "scipy.signal")


def test_importing_sumo_lc_is_light() -> None:
    """``import sumo_lc`` loads no solver, SUMO, plotting or signal processing."""
    code = textwrap.dedent(f"""
        import sys
        import sumo_lc
        print(",".join(m for m in {HEAVY!r} if m in sys.modules))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, timeout=120)
    assert done.stdout.strip() == "", f"import sumo_lc loaded {done.stdout.strip()}"
