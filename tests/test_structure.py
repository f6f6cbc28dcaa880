"""The layout's rules, checked on the sources: no import cycles in hyforce_mj, argparse and
CLI flag names only in hyforce_mj/cli, MUJOCO_GL set only by the command, a light top-level
import.

The import graph is built with ``ast`` from every module's source, counting every import
statement wherever it is (module level, inside functions, under ``TYPE_CHECKING``): a
function-level import that closes a loop is a cycle too. A node is a module (a package's
``__init__`` is the package); ``import a.b.c`` and ``from a.b import c`` (c a module) are edges
to ``a.b.c``, ``from a.b import name`` an edge to ``a.b``, and importing ``a.b.c`` also runs
the ``__init__`` of every package on the way (``a.b``), an edge too, except the importer's own
ancestor packages (already started) and the top package ``hyforce_mj``, which always runs
first (it is the way in, not a member of a loop).
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hyforce_mj"
TOP = "hyforce_mj"


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PKG.rglob("*.py")):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _targets(name: str, node: ast.AST) -> list[str]:
    """The hyforce_mj modules an import statement in module ``name`` runs."""
    found: list[str] = []
    if isinstance(node, ast.Import):
        found = [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            base = name.split(".") if _is_package(name) else name.split(".")[:-1]
            base = base[:len(base) - (node.level - 1)]
            mod = ".".join(base + ([node.module] if node.module else []))
        else:
            mod = node.module or ""
        found = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod for a in node.names]
    ancestors = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
    out = []
    for t in found:
        if not t.startswith(TOP):
            continue
        parts = t.split(".")
        out += [".".join(parts[:i]) for i in range(2, len(parts) + 1)]  # the packages on the way
    # (an ancestor package of the importer has started its __init__ already: not an edge)
    return [t for t in out if t in MODULES and t != name and t not in ancestors]


def import_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(), str(path))
        graph[name] = {t for node in ast.walk(tree) for t in _targets(name, node)}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle (as a path that returns to its start) if there is any."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state and (c := visit(m)) is not None:
                return c
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (c := visit(n)) is not None:
            return c
    return None


def test_no_import_cycles() -> None:
    graph = import_graph()
    assert graph["hyforce_mj.arm.calibration"] >= {"hyforce_mj.arm.plant"}  # the graph sees
    assert "hyforce_mj.scenario.arm" in graph["hyforce_mj.scenario.model"]  # function-level
    cycle = find_cycle(graph)
    assert cycle is None, " -> ".join(cycle or [])


@pytest.mark.slow
def test_cycle_finder_finds_cycles() -> None:
    """The check can fail: the two cycles this layout broke are found when put back."""
    graph = import_graph()
    graph["hyforce_mj.arm.contact"].add("hyforce_mj.arm.plant")
    assert find_cycle(graph) is not None
    graph = import_graph()
    graph["hyforce_mj.studies.sweep"].add("hyforce_mj.studies.montecarlo")
    graph["hyforce_mj.studies.montecarlo"].add("hyforce_mj.studies.sweep")
    assert find_cycle(graph) is not None


#: the folders by role, lowest first: a module may import its own folder, the top-level base
#: modules (errors, units, version, versions) and folders below its own, never one above
FOLDERS = ("core", "scenario", "sim", "reduced", "arm", "drake", "loop", "io", "viz", "studies",
           "cli")
BASE = {f"{TOP}.errors", f"{TOP}.units", f"{TOP}.version", f"{TOP}.versions"}


def _folder(name: str) -> int | None:
    """The rank of a module's folder (None: the package face or a base module)."""
    parts = name.split(".")
    if len(parts) < 3 and name not in MODULES or name == TOP:
        return None
    if len(parts) >= 2 and parts[1] in FOLDERS:
        return FOLDERS.index(parts[1])
    return None


def upward_imports(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """(importer, imported) pairs where a folder imports a folder above it, or a base module
    imports anything of the package but another base module."""
    bad = []
    for a, targets in graph.items():
        ra = _folder(a)
        for b in targets:
            rb = _folder(b)
            if a in BASE and b not in BASE and b != TOP:
                bad.append((a, b))
            elif ra is not None and rb is not None and rb > ra:
                bad.append((a, b))
    return sorted(bad)


def test_every_module_lives_in_a_folder_by_role() -> None:
    """Only the face (__init__) and the base modules stand at the top of the package."""
    top = {n for n in MODULES if n.count(".") == 1}
    stray = {n for n in top if n not in BASE and n.split(".")[1] not in FOLDERS}
    assert stray == set()


def test_no_folder_imports_a_folder_above_it() -> None:
    """core < scenario < sim < reduced < arm < drake < loop < io < viz < studies < cli (e.g. results
    never import plotting; the method never imports a study)."""
    assert upward_imports(import_graph()) == []


@pytest.mark.slow
def test_the_upward_check_can_fail() -> None:
    graph = import_graph()
    graph["hyforce_mj.io.results"].add("hyforce_mj.viz.plots")  # results importing plotting
    graph["hyforce_mj.errors"].add("hyforce_mj.core.design")
    assert upward_imports(graph) == [("hyforce_mj.errors", "hyforce_mj.core.design"),
                                     ("hyforce_mj.io.results", "hyforce_mj.viz.plots")]


def _outside_cli() -> list[tuple[str, ast.Module]]:
    return [(n, ast.parse(p.read_text(), str(p))) for n, p in MODULES.items()
            if not n.startswith(f"{TOP}.cli")]


def test_argparse_and_cli_only_in_the_cli_package() -> None:
    bad = []
    for name, tree in _outside_cli():
        for node in ast.walk(tree):
            mods = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                    [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            bad += [(name, m) for m in mods if m == "argparse" or m.endswith("cli")
                    or m.startswith(f"{TOP}.cli")]
        bad += [(name, "relative cli") for node in ast.walk(tree)
                if isinstance(node, ast.ImportFrom) and node.level and
                any(a.name == "cli" for a in node.names)]
    assert bad == []


_ERRORS = {"InputError", "ScenarioError", "DesignError"}
_FLAG = re.compile(r"(^|[\s(`'])--[a-z]")


def test_domain_errors_name_fields_not_flags() -> None:
    """Outside the CLI an input error names the domain field (``sweep.tol``), never a flag."""
    bad = []
    for name, tree in _outside_cli():
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id in _ERRORS):
                for arg in node.args:
                    texts = [c.value for c in ast.walk(arg)
                             if isinstance(c, ast.Constant) and isinstance(c.value, str)]
                    bad += [(name, node.lineno, t) for t in texts if _FLAG.search(t)]
    assert bad == []


def test_mujoco_gl_set_only_by_the_command() -> None:
    """No module but the CLI names MUJOCO_GL in code (docstrings may explain it)."""
    bad = []
    for name, tree in _outside_cli():
        docs = {id(n.value) for n in ast.walk(tree)
                if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)}
        bad += [name for n in ast.walk(tree) if isinstance(n, ast.Constant)
                and n.value == "MUJOCO_GL" and id(n) not in docs]
    assert bad == []
    cli = (PKG / "cli" / "__init__.py").read_text()
    assert 'os.environ.setdefault("MUJOCO_GL", "egl")' in cli


def test_import_is_light_and_does_not_touch_the_environment() -> None:
    code = ("import os, sys; os.environ.pop('MUJOCO_GL', None); import hyforce_mj as hy; "
            "heavy = [m for m in ('mujoco', 'pinocchio', 'matplotlib', 'scipy') if m in sys.modules]; "
            "print(heavy, os.environ.get('MUJOCO_GL')); hy.Calibration; "
            "print('pinocchio' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == ["[] None", "True"]


@pytest.mark.parametrize("name", sorted(__import__("hyforce_mj").__all__))
def test_public_names_resolve_and_are_documented(name: str) -> None:
    import hyforce_mj as hy

    obj = getattr(hy, name)
    if name not in ("__version__", "COLUMNS"):
        assert (obj.__doc__ or "").strip(), name


def test_py_typed_is_shipped() -> None:
    import tomllib

    assert (PKG / "py.typed").is_file()
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in cfg["tool"]["setuptools"]["package-data"]["hyforce_mj"]


def test_no_submodule_is_shadowed_by_a_function() -> None:
    """``import hyforce_mj.X.Y as m`` gives the module for every module of the package (the
    attribute path from the package to it reaches the module itself, never a function of the
    same name: the flat layout had ``hyforce_mj.sweep`` be the function sweep)."""
    import importlib
    import types

    light = [n for n in MODULES if not n.startswith((f"{TOP}.arm", f"{TOP}.drake.",
                                                      f"{TOP}.cli.__main__"))
             and not n.endswith("__main__")]
    for name in light:
        importlib.import_module(name)
        obj: object = importlib.import_module(TOP)
        for part in name.split(".")[1:]:
            obj = getattr(obj, part)
        assert isinstance(obj, types.ModuleType), name
