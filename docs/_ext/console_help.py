"""Sphinx extension: each console script's ``--help``, run at build time.

``{sdf-console-scripts}`` writes one section per command the package installs: setup.py's
``console_scripts`` and its ``scripts`` launchers (``bin/attitude_sim``). Each command is
run as ``NAME --help`` in a subprocess of this interpreter, with DDS kept on the host
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``). A command that has no options of its own
(a ROS node: its command line is ROS arguments) reaches ``rclpy.init`` instead of printing
help; the child stops it there and the page says so. A command that fails fails the build.

``sdf_console_help_variants`` (conf.py) adds invocations with other arguments, e.g. the
campaign mode of ``plot``.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from docutils import nodes
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

PACKAGE = "sdf_rotation_ros"
NODE_MARK = "@@sdf-docs: reached rclpy.init@@"
HELP_TIMEOUT_S = 120.0

# The child: run the entry point as its console script would, with rclpy.init replaced by
# a stop (a BaseException, past the entry points' `except Exception`).
_CHILD = f"""
import importlib, os, sys
name, target, *args = sys.argv[1:]
class ReachedRos(BaseException):
    pass
try:
    import rclpy
except ImportError:
    rclpy = None
if rclpy is not None:
    def _init(*_a, **_k):
        raise ReachedRos()
    rclpy.init = _init
module, _, func = target.partition(":")
sys.argv = [name, *args]
try:
    code = getattr(importlib.import_module(module), func)()
except ReachedRos:
    print({NODE_MARK!r}, flush=True)
    os._exit(0)
sys.exit(code)
"""


def package_root() -> Path | None:
    """The source tree the package is imported from (the directory holding setup.py), or
    None for an installed package."""
    pkg = importlib.import_module(PACKAGE)
    root = Path(pkg.__file__).resolve().parent.parent
    return root if (root / "setup.py").is_file() else None


def _setup_kwargs(setup_py: Path) -> dict[str, Any]:
    """The keyword arguments setup.py passes to ``setup()``, by running it with
    ``setuptools.setup`` replaced (nothing is built)."""
    import setuptools

    captured: dict[str, Any] = {}
    real = setuptools.setup
    setuptools.setup = lambda **kw: captured.update(kw)
    cwd = os.getcwd()
    try:
        os.chdir(setup_py.parent)
        code = compile(setup_py.read_text(encoding="utf-8"), str(setup_py), "exec")
        exec(code, {"__name__": "__setup__", "__file__": str(setup_py)})
    finally:
        setuptools.setup = real
        os.chdir(cwd)
    return captured


def _launcher_target(path: Path) -> str:
    """``module:function`` a launcher script (``bin/attitude_sim``) calls."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.names:
            if node.module.startswith(PACKAGE):
                return f"{node.module}:{node.names[0].name}"
    raise RuntimeError(f"{path}: no `from {PACKAGE}... import ...` line")


def console_scripts() -> list[tuple[str, str]]:
    """(command, ``module:function``) of every command the package installs, by name."""
    root = package_root()
    found: dict[str, str] = {}
    if root is not None:
        kw = _setup_kwargs(root / "setup.py")
        for line in kw.get("entry_points", {}).get("console_scripts", []):
            name, _, target = (s.strip() for s in line.partition("="))
            found[name] = target
        for script in kw.get("scripts", []):
            found[Path(script).name] = _launcher_target(root / script)
    else:  # an installed package (rosdoc2 on an installed tree): its metadata
        from importlib.metadata import entry_points

        for ep in entry_points(group="console_scripts"):
            if ep.value.startswith(PACKAGE + "."):
                found[ep.name] = ep.value
    return sorted(found.items())


def run_help(name: str, target: str, args: list[str]) -> str | None:
    """What ``name ARGS`` prints (stdout), or None when it is a ROS node (it reached
    ``rclpy.init``); raises RuntimeError when it fails."""
    env = dict(os.environ, COLUMNS="88", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    root = package_root()
    if root is not None:
        env["PYTHONPATH"] = os.pathsep.join(
            [str(root), *filter(None, [os.environ.get("PYTHONPATH")])])
    proc = subprocess.run([sys.executable, "-c", _CHILD, name, target, *args], check=False,
                          env=env,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=HELP_TIMEOUT_S)
    if proc.returncode != 0:
        raise RuntimeError(f"`{name} {' '.join(args)}` exited with {proc.returncode}: "
                           f"{proc.stderr.strip()[-400:]}")
    if NODE_MARK in proc.stdout:
        return None
    return proc.stdout.rstrip() + "\n"


def summary(target: str) -> str:
    """The first paragraph of the entry function's docstring, its command name markup
    (````name````:) taken off."""
    module, _, func = target.partition(":")
    doc = inspect.getdoc(getattr(importlib.import_module(module), func)) or ""
    first = " ".join(doc.split("\n\n")[0].split())
    return re.sub(r"^``[^`]+``:\s*", "", first)


def inline(text: str) -> nodes.paragraph:
    """A paragraph of ``text`` whose ````code```` and ```code``` spans are literals (no
    typographic dashes in option names)."""
    para = nodes.paragraph()
    for i, part in enumerate(re.split(r"``?([^`]+)``?", text)):
        para += nodes.literal(text=part) if i % 2 else nodes.Text(part)
    return para


class ConsoleScriptsDirective(SphinxDirective):
    """``{sdf-console-scripts}``: a section per command with its ``--help``."""

    def run(self) -> list[nodes.Node]:
        self.env.sdf_generated_docs = getattr(self.env, "sdf_generated_docs", set())
        self.env.sdf_generated_docs.add(self.env.docname)
        variants: dict[str, list[list[str]]] = self.config.sdf_console_help_variants
        scripts = console_scripts()
        unknown = sorted(set(variants) - {n for n, _ in scripts})
        if unknown:
            raise self.error(f"sdf_console_help_variants names no command: {unknown}")
        jobs = [(name, target, args) for name, target in scripts
                for args in [["--help"], *variants.get(name, [])]]
        with ThreadPoolExecutor(max_workers=4) as pool:
            try:
                outputs = list(pool.map(lambda job: run_help(*job), jobs))
            except (RuntimeError, subprocess.TimeoutExpired) as exc:
                raise self.error(f"sdf-console-scripts: {exc}") from None
        helps: dict[str, list[tuple[list[str], str | None]]] = {}
        for (name, _target, args), out in zip(jobs, outputs, strict=True):
            helps.setdefault(name, []).append((args, out))
        return [self.section(name, target, helps[name]) for name, target in scripts]

    def section(self, name: str, target: str, outputs: list[tuple[list[str], str | None]]
                ) -> nodes.section:
        sid = "cli-" + nodes.make_id(name)
        section = nodes.section(ids=[sid], names=[nodes.fully_normalize_name(sid)])
        section += nodes.title("", "", nodes.literal(text=name))
        self.env.get_domain("std").note_hyperlink_target(sid, self.env.docname, sid, name)
        text = summary(target)
        section += inline(text[:1].upper() + text[1:])
        for args, out in outputs:
            if out is None:
                section += inline(
                    f"A ROS 2 node: it has no options of its own (`{name} --help` starts "
                    "it). Its command line is ROS arguments: `--ros-args`, then `-p "
                    "NAME:=VALUE`, `--params-file FILE`, `-r __ns:=/NAMESPACE`; its "
                    "parameters are in the parameter reference.")
                continue
            section += nodes.paragraph("", "", nodes.literal(text=f"{name} {' '.join(args)}"))
            block = nodes.literal_block(out, out, language="text")
            section += block
        return section


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_config_value("sdf_console_help_variants", {}, "env", dict)
    app.add_directive("sdf-console-scripts", ConsoleScriptsDirective)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
