"""``launch/attitude_sim.launch.py``: its arguments, defaults and the node it starts.

``launch`` and ``launch_ros`` are not on PyPI, so the first checks read the file's syntax
tree. Where they are importable (a ROS 2 install) the launch description is also built and
inspected; elsewhere that test is skipped. ``test_colcon_build.py`` checks the file is
installed and, with launch importable, starts the node through it.
"""

from __future__ import annotations

import ast
import importlib.util
from importlib.metadata import entry_points

import pytest

from sdf_rotation_ros import config

from reference import REPO

LAUNCH_FILE = REPO / "launch" / "attitude_sim.launch.py"
PACKAGE = "sdf_rotation_ros"
# The documented arguments and their defaults (params_file: the installed parameter file).
DEFAULTS = {
    "params_file": None,
    "namespace": "",
    "name": "attitude_sim",
    "clock_mode": "realtime",
    "real_time_factor": "1.0",
    "use_sim_time": "false",
}
CLOCK_MODES = ["realtime", "sim_time", "master"]
# Node parameters the launch file sets from its arguments, with the declared value type.
TYPED = {"clock_mode": "str", "real_time_factor": "float", "use_sim_time": "bool"}


def calls(tree: ast.AST, func: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and isinstance(n.func, ast.Name) and n.func.id == func]


def kwargs(call: ast.Call) -> dict[str, ast.expr]:
    return {k.arg: k.value for k in call.keywords}


def literal(node: ast.expr):
    return ast.literal_eval(node)


def launch_config_name(node: ast.expr) -> str:
    """'x' for the expression ``LaunchConfiguration('x')``; fails on anything else."""
    assert isinstance(node, ast.Call) and getattr(node.func, "id", None) == "LaunchConfiguration", (
        ast.unparse(node))
    return literal(node.args[0])


@pytest.fixture(scope="module")
def tree() -> ast.Module:
    return ast.parse(LAUNCH_FILE.read_text(encoding="utf-8"), str(LAUNCH_FILE))


def test_defines_generate_launch_description(tree):
    funcs = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
    gen = [f for f in funcs if f.name == "generate_launch_description"]
    assert len(gen) == 1, "the launch file must define generate_launch_description()"
    args = gen[0].args
    assert not (args.args or args.posonlyargs or args.kwonlyargs or args.vararg or args.kwarg)
    returns = [n for n in ast.walk(gen[0]) if isinstance(n, ast.Return)]
    assert returns and all(getattr(r.value.func, "id", None) == "LaunchDescription"
                           for r in returns)


def test_declares_exactly_the_documented_arguments_and_defaults(tree):
    declared = {}
    for call in calls(tree, "DeclareLaunchArgument"):
        name = literal(call.args[0])
        assert name not in declared, f"{name} declared twice"
        declared[name] = call
    assert list(declared) == list(DEFAULTS)
    for name, default in DEFAULTS.items():
        kw = kwargs(declared[name])
        assert "description" in kw, name
        if default is not None:
            assert literal(kw["default_value"]) == default, name
    assert literal(kwargs(declared["clock_mode"])["choices"]) == CLOCK_MODES


def test_params_file_defaults_to_the_installed_config(tree):
    call = calls(tree, "DeclareLaunchArgument")[0]
    default = kwargs(call)["default_value"]
    if isinstance(default, ast.Name):  # a local variable: its assignment
        (assign,) = [n for n in ast.walk(tree) if isinstance(n, ast.Assign)
                     and any(getattr(t, "id", None) == default.id for t in n.targets)]
        default = assign.value
    assert getattr(default.func, "id", None) == "PathJoinSubstitution"
    (parts,) = default.args
    first, *rest = parts.elts
    assert getattr(first.func, "id", None) == "FindPackageShare"
    assert literal(first.args[0]) == PACKAGE
    assert [literal(p) for p in rest] == ["config", "attitude_sim.yaml"]
    assert (REPO / "config" / "attitude_sim.yaml").is_file()  # installed: test_colcon_build


def test_starts_the_installed_executable_with_the_arguments(tree):
    (node,) = calls(tree, "Node")
    kw = kwargs(node)
    assert literal(kw["package"]) == PACKAGE
    assert literal(kw["executable"]) == "attitude_sim"
    # an executable the package installs (colcon puts it in lib/<package>, setup.cfg): the
    # launcher bin/attitude_sim (setup.py scripts=), which runs entry:attitude_sim
    launcher = REPO / "bin" / "attitude_sim"
    assert "bin/attitude_sim" in (REPO / "setup.py").read_text()
    assert f"from {PACKAGE}.entry import attitude_sim" in launcher.read_text()
    scripts = {e.name for e in entry_points(group="console_scripts")}
    assert "attitude_sim" not in scripts  # no console script of that name to shadow it
    assert launch_config_name(kw["namespace"]) == "namespace"
    assert launch_config_name(kw["name"]) == "name"
    assert literal(kw["output"]) == "screen"
    params_file, overrides = kw["parameters"].elts
    assert launch_config_name(params_file) == "params_file"  # first, so the overrides win
    assert isinstance(overrides, ast.Dict)
    typed = {}
    for key, value in zip(overrides.keys, overrides.values, strict=True):
        assert getattr(value.func, "id", None) == "ParameterValue", ast.unparse(value)
        assert launch_config_name(value.args[0]) == literal(key)
        typed[literal(key)] = kwargs(value)["value_type"].id
    assert typed == TYPED
    # every argument is used, and nothing undeclared is read
    used = {launch_config_name(c) for c in calls(tree, "LaunchConfiguration")}
    assert used == set(DEFAULTS)


def test_the_node_declares_the_parameters_the_launch_file_sets():
    missing = [p for p in ("clock_mode", "real_time_factor") if p not in config.SPECS]
    if missing:
        pytest.skip(f"the node does not declare {missing} yet (issue 7, clock modes)")
    assert config.SPECS["clock_mode"].default == DEFAULTS["clock_mode"]
    assert config.SPECS["real_time_factor"].default == float(DEFAULTS["real_time_factor"])
    assert list(config.CLOCK_MODES) == CLOCK_MODES


def load_launch_module():
    spec = importlib.util.spec_from_file_location("attitude_sim_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def launch_importable() -> bool:
    # The repository's own launch/ folder makes ``import launch`` succeed as an empty
    # namespace package when the real one is missing: ask for what the file imports.
    try:
        import launch.actions  # noqa: F401
        import launch_ros.actions  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.skipif(not launch_importable(),
                    reason="launch/launch_ros not importable (not on PyPI; a ROS 2 install has "
                           "them): generate_launch_description() not run")
def test_generate_launch_description_builds_the_node_action():
    from launch import LaunchContext, LaunchDescription  # noqa: I001 (see the launch file)
    from launch.actions import DeclareLaunchArgument
    from launch.utilities import normalize_to_list_of_substitutions, perform_substitutions
    from launch_ros.actions import Node
    from launch_ros.substitutions import FindPackageShare

    ld = load_launch_module().generate_launch_description()
    assert isinstance(ld, LaunchDescription)
    context = LaunchContext()
    args = [e for e in ld.entities if isinstance(e, DeclareLaunchArgument)]
    assert [a.name for a in args] == list(DEFAULTS)
    for arg in args:
        if DEFAULTS[arg.name] is not None:
            assert perform_substitutions(context, arg.default_value) == DEFAULTS[arg.name]
    (path_join,) = args[0].default_value
    share, *rest = path_join.substitutions
    assert isinstance(share, FindPackageShare)
    assert perform_substitutions(context, share.package) == PACKAGE
    assert [perform_substitutions(context, [p]) for p in rest] == ["config", "attitude_sim.yaml"]
    assert args[3].choices == CLOCK_MODES
    (node,) = [e for e in ld.entities if isinstance(e, Node)]
    assert perform_substitutions(
        context, normalize_to_list_of_substitutions(node.node_package)) == PACKAGE
    assert perform_substitutions(
        context, normalize_to_list_of_substitutions(node.node_executable)) == "attitude_sim"

