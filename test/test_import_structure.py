"""The package's import structure, read from its source (``ast``; nothing is imported):
imports go downward only, with no circles (issue 20).

- no import circle (a strongly connected component of more than one module; a package's
  ``__init__`` counts as a module, as Python runs it);
- ``core/`` imports only ``core/``, ``models/`` only ``core/`` and ``models/``; outside the
  package both take only the standard library, numpy and numba; ``environment/`` (issue
  22) only ``core/``, ``models/`` and itself, and outside the package the standard
  library, numpy and the libraries made for it (erfa, sgp4, ppigrf);
- the command-line tools (``tools/``) are leaves: no module outside ``tools/`` but
  ``entry.py`` (the dispatcher) imports one;
- ``core/``, ``models/``, ``environment/``, ``simulator.py`` and ``config.py`` reach no
  ROS, not even through what they import: neither ``ros/`` nor ``rclpy`` (nor a ROS
  message package).

Every import counts, wherever it stands: at module level, inside a function, under
``if TYPE_CHECKING:``.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sdf_rotation_ros"
NAME = PACKAGE.name

# Circles tolerated for now: none (the last, core.kernel <-> core.kernel_numba, went with
# the one compiled formulation, core/formulas.py).
KNOWN_CIRCLES: set[frozenset[str]] = set()
PHYSICS_OUTSIDE = {"numpy", "numba"}  # what core/ and models/ may import beyond the stdlib
ENVIRONMENT_OUTSIDE = {"numpy", "erfa", "sgp4", "ppigrf"}  # and environment/
ROS_PREFIXES = ("rclpy", "rcl_interfaces", "rosidl", "rosgraph_msgs", "builtin_interfaces",
                "simulation_interfaces", "tf2")


def _module(path: Path, root: Path = PACKAGE) -> str:
    """Dotted name of ``path`` inside the package ``root``, without the package's own name
    (``core.kernel``; a package's ``__init__`` is the package: ``buses``; the top: "")."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _sources() -> dict[str, Path]:
    return {_module(p): p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts}


def _imports(path: Path, modules: set[str], root: Path = PACKAGE
             ) -> tuple[set[str], set[str]]:
    """What the file imports: the package's modules (without the package name) and the
    top-level names of everything outside it."""
    me = _module(path, root)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    inside: set[str] = set()
    outside: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = [NAME, *package.split(".")] if package else [NAME]
                base = base[: len(base) - (node.level - 1)]
                assert base, f"{path}: relative import beyond the package"
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for n in names:
            if n != NAME and not n.startswith(NAME + "."):
                outside.add(n.partition(".")[0])
                continue
            rel = n[len(NAME) + 1:]
            while rel not in modules:  # the longest module the name names ("" the top)
                rel = rel.rpartition(".")[0]
            if rel != me:
                inside.add(rel)
    outside.discard("__future__")
    return inside, outside


@pytest.fixture(scope="module")
def graph() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    files = _sources()
    modules = set(files)
    inside, outside = {}, {}
    for m, p in files.items():
        inside[m], outside[m] = _imports(p, modules)
    return inside, outside


def _circles(edges: dict[str, set[str]]) -> list[frozenset[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[frozenset[str]] = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges[w]))))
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
                    out.append(frozenset(comp))
    return out


def _under(module: str, *tops: str) -> bool:
    return any(module == t or module.startswith(t + ".") for t in tops)


def test_the_walker_sees_imports_of_every_form(tmp_path):
    # the reader itself, on the forms the package uses: relative (levels 1-3), absolute,
    # inside functions and under TYPE_CHECKING, a package __init__
    modules = {"", "core", "core.a", "core.b", "ros", "ros.modes", "ros.modes.m", "tools.t"}
    src = {
        "core/a.py": "from . import b\nimport numpy as np\n",
        "ros/modes/m.py": ("from typing import TYPE_CHECKING\nfrom ...core.a import x\n"
                           "if TYPE_CHECKING:\n    from .. import modes\n"
                           "def f():\n    from sdf_rotation_ros.tools.t import main\n"
                           "    import rclpy.node\n"),
        "ros/modes/__init__.py": "from .m import y\nfrom ..modes import m\n",
    }
    root = tmp_path / NAME
    for rel, text in src.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    # `from . import b` runs the package first: core.a imports core (as Python does)
    assert _imports(root / "core/a.py", modules, root) == ({"core", "core.b"}, {"numpy"})
    assert _imports(root / "ros/modes/m.py", modules, root) == (
        {"core.a", "ros", "ros.modes", "tools.t"}, {"typing", "rclpy"})
    assert _imports(root / "ros/modes/__init__.py", modules, root) == ({"ros.modes.m"}, set())
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}) == [
        frozenset("abc")]


def test_no_import_circles(graph):
    inside, _ = graph
    circles = _circles(inside)
    unknown = [" <-> ".join(sorted(c)) for c in circles if c not in KNOWN_CIRCLES]
    assert not unknown, "import circles:\n" + "\n".join(unknown)


def test_the_allowed_circles_are_still_there(graph):
    # an entry of KNOWN_CIRCLES that is gone must leave the list, so that it hides nothing
    gone = KNOWN_CIRCLES - set(_circles(graph[0]))
    assert not gone, f"remove from KNOWN_CIRCLES: {sorted(map(sorted, gone))}"


def test_core_and_models_import_nothing_above_them(graph):
    inside, outside = graph
    stdlib = set(sys.stdlib_module_names)
    bad = []
    for m in sorted(inside):
        if not _under(m, "core", "models", "environment"):
            continue
        allowed = (("core",) if _under(m, "core") else ("core", "models") if _under(m, "models")
                   else ("core", "models", "environment"))
        extra = ENVIRONMENT_OUTSIDE if _under(m, "environment") else PHYSICS_OUTSIDE
        bad += [f"{m} -> {NAME}.{d}" for d in sorted(inside[m]) if not _under(d, *allowed)]
        bad += [f"{m} -> {d}" for d in sorted(outside[m]) if d not in stdlib and d not in extra]
    assert not bad, "upward or outside imports:\n" + "\n".join(bad)


def test_only_entry_imports_the_command_line_tools(graph):
    inside, _ = graph
    bad = [f"{m} -> {d}" for m, deps in sorted(inside.items()) for d in sorted(deps)
           if _under(d, "tools") and not (m == "entry" or _under(m, "tools"))]
    assert not bad, "a command-line tool imported from below:\n" + "\n".join(bad)


def test_the_physics_simulator_and_config_reach_no_ros(graph):
    inside, outside = graph
    bad = []
    for start in sorted(m for m in inside if _under(m, "core", "models", "environment",
                                                     "simulator", "config")):
        seen, todo, via = {start}, [start], {start: start}
        while todo:
            m = todo.pop()
            ros = sorted(d for d in outside[m] if d.startswith(ROS_PREFIXES)
                         or d.endswith("_msgs"))
            if _under(m, "ros") or ros:
                path = [m]
                while path[-1] != start:
                    path.append(via[path[-1]])
                bad.append(f"{start}: " + " <- ".join(path) + (f" -> {ros}" if ros else ""))
                continue
            for d in inside[m]:
                # importing a.b.c runs a/__init__ and a/b/__init__ first
                for e in [d, *(d.rsplit(".", k)[0] for k in range(1, d.count(".") + 1))]:
                    if e not in seen:
                        seen.add(e)
                        via[e] = m
                        todo.append(e)
    assert not bad, "ROS reached:\n" + "\n".join(bad)
