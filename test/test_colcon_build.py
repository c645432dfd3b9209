"""The package as a ROS 2 user gets it: ``colcon build``, then ``ros2 run`` from the install.

The build copies the package sources into a fresh workspace and runs the venv's colcon with
only the venv's ROS as underlay (``AMENT_PREFIX_PATH`` = the venv prefix). The node is then
started from the install tree the way ``source install/setup.bash && ros2 run
sdf_rotation_ros attitude_sim --ros-args --params-file <installed yaml>`` starts it; there
is no ``ros2`` CLI here, so ament_index is asked for the package prefix as ``ros2 run`` does.
``colcon test`` runs a selection of the suite in that workspace, which has no ``../shared``
beside the package (conftest.py's guard keeps every other test off ``../shared`` anyway).
Where ``launch``/``launch_ros`` are importable (a ROS 2 install) the installed launch file
starts the node too.

Two fast checks need no build: package.xml declares every ROS (and rosdep) package the code
imports, and ``sdf_rotation_ros.core`` (and ``models``, which builds on it) imports no ROS
package at all.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters

from reference import CASES
from ros_helpers import Probe, SimProcess, init_rclpy

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "sdf_rotation_ros"
# A source checkout of the package, as a user clones it into a workspace: every top-level
# entry but these (the set-up's, colcon's and the docs build's outputs, git's own).
NOT_SOURCES = (".git", ".venv", "build", "install", "log", "sdf_figures", ".pytest_cache",
               ".ruff_cache")
COLCON = Path(sys.executable).with_name("colcon")
SITE_PACKAGES = Path("lib", f"python{sys.version_info.major}.{sys.version_info.minor}",
                     "site-packages")
BUILD_TIMEOUT = 300.0

# rosdep keys of the non-ROS Python modules the code may import.
ROSDEP_KEYS = {"yaml": "python3-yaml", "numpy": "python3-numpy",
               "rosbags": "python3-rosbags-pip", "mcap": "mcap-ros2-support",
               "tqdm": "python3-tqdm", "matplotlib": "python3-matplotlib",
               "regex": "python3-regex", "dask": "python3-dask",
               "distributed": "python3-distributed", "numba": "python3-numba"}
# Imported, but with no rosdep key: a ROS user installs them with pip (README, "With a ROS 2
# Jazzy install"); each must be in requirements.txt, or setup.py's extras when optional.
PIP_ONLY = {"spacepackets": "requirements.txt", "pyarrow": "requirements.txt",
            "erfa": "requirements.txt", "sgp4": "requirements.txt", "ppigrf": "requirements.txt"}
# ROS packages by name, also for ones this venv lacks (tf2_ros, launch_ros, ...).
ROS_NAME = re.compile(r"^(rclpy|rcl_.*|rmw.*|rosidl.*|ament_.*|launch.*|tf2.*|.*_msgs|.*_srvs"
                      r"|.*_interfaces)$")
VENV_ROS_PACKAGES = frozenset(
    p.name for p in (Path(sys.prefix) / "share/ament_index/resource_index/packages").iterdir()
)


def is_ros_package(module: str) -> bool:
    return module in VENV_ROS_PACKAGES or bool(ROS_NAME.match(module))


def underlay_env() -> dict[str, str]:
    """A shell with the venv's ROS as the only underlay: no other workspace sourced."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH")}
    env["AMENT_PREFIX_PATH"] = sys.prefix
    # conftest.py set these for this process; every rclpy process started here inherits them.
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"]
    return env


def sourced_env(install: Path) -> dict[str, str]:
    """The environment after ``source install/setup.bash`` on top of underlay_env()."""
    bash = shutil.which("bash")
    assert bash, "bash is needed to source install/setup.bash"
    res = subprocess.run([bash, "-c", 'source "$1/setup.bash" && env -0', "bash", str(install)],
                         env=underlay_env(), capture_output=True, check=False, timeout=60)
    assert res.returncode == 0, res.stderr.decode(errors="replace")
    return dict(item.partition("=")[::2] for item in res.stdout.decode().split("\0") if item)


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    """``colcon build`` of a copy of the package sources; returns the install directory."""
    assert COLCON.is_file(), f"no {COLCON}: pip install -r requirements-dev.txt"
    root = tmp_path_factory.mktemp("colcon")
    ws = root / "ws"
    src = ws / "src" / PACKAGE
    src.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "_build")
    for entry in REPO.iterdir():
        if entry.name in NOT_SOURCES:
            continue
        if entry.is_dir():
            shutil.copytree(entry, src / entry.name, ignore=ignore, symlinks=True)
        else:
            shutil.copy2(entry, src / entry.name)
    env = underlay_env()
    env["COLCON_HOME"] = str(root / "colcon_home")  # no user defaults (e.g. symlink-install)
    res = subprocess.run(
        [str(COLCON), "build", "--base-paths", "src", "--event-handlers", "console_direct-"],
        cwd=ws, env=env, capture_output=True, text=True, check=False, timeout=BUILD_TIMEOUT,
    )
    logs = "".join(p.read_text(errors="replace") for p in
                   sorted((ws / "log").glob(f"latest_build/{PACKAGE}/std*.log")))
    assert res.returncode == 0, f"colcon build failed:\n{res.stdout}\n{res.stderr}\n{logs}"
    return ws / "install"


def test_install_tree_has_what_ros2_run_needs(install, monkeypatch):
    prefix = install / PACKAGE
    exe = prefix / "lib" / PACKAGE / "attitude_sim"
    assert exe.is_file(), f"no {exe}: setup.cfg must set install_scripts=$base/lib/{PACKAGE}"
    assert os.access(exe, os.X_OK)
    marker = prefix / "share/ament_index/resource_index/packages" / PACKAGE
    assert marker.is_file()
    share = prefix / "share" / PACKAGE
    assert (share / "package.xml").read_bytes() == (REPO / "package.xml").read_bytes()
    assert ((share / "config/attitude_sim.yaml").read_bytes()
            == (REPO / "config/attitude_sim.yaml").read_bytes())
    launch_file = "launch/attitude_sim.launch.py"
    assert (share / launch_file).read_bytes() == (REPO / launch_file).read_bytes()
    assert (prefix / SITE_PACKAGES / PACKAGE / "core" / "propagator.py").is_file()

    # What ros2 run does: the package prefix from the ament index on AMENT_PREFIX_PATH,
    # then the executable files in <prefix>/lib/<package>.
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join([str(prefix), sys.prefix]))
    assert Path(get_package_prefix(PACKAGE)) == prefix
    assert Path(get_package_share_directory(PACKAGE)) == share
    lib = Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE
    executables = {p.name for p in lib.iterdir() if p.is_file() and os.access(p, os.X_OK)}
    assert "attitude_sim" in executables

    # The launcher (bin/attitude_sim) blocks SIGINT/SIGTERM before anything runs and starts
    # this venv's Python, written in at build time; it finds the package through sys.path
    # (no path to the source tree baked in), so PYTHONPATH decides which copy it imports.
    text = exe.read_text()
    assert text.startswith("#!/usr/bin/env -S --block-signal=INT,TERM ")
    python = re.search(r"^py='([^']*)'", text, re.MULTILINE)
    assert python and Path(python[1]).parent == Path(sys.executable).parent, python
    body = text.replace(python[0], "")
    assert str(REPO) not in body and "sys.path" not in body
    assert "from sdf_rotation_ros.entry import attitude_sim" in body


def test_node_runs_from_the_install_tree(install, tmp_path):
    prefix = install / PACKAGE
    installed_pkg = prefix / SITE_PACKAGES / PACKAGE
    env = sourced_env(install)
    # setup.bash puts the install first; the venv (editable install of the repo) comes later.
    assert Path(env["PYTHONPATH"].split(os.pathsep)[0]) == prefix / SITE_PACKAGES
    assert env["AMENT_PREFIX_PATH"].split(os.pathsep) == [str(prefix), sys.prefix]
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == os.environ["ROS_DOMAIN_ID"]
    # Proof of which copy the node imports: colcon installs no bytecode, so after the run
    # the installed modules have a __pycache__ only if the node imported them.
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env.pop("PYTHONPYCACHEPREFIX", None)
    for cache in installed_pkg.rglob("__pycache__"):
        shutil.rmtree(cache)

    exe = Path(env["AMENT_PREFIX_PATH"].split(os.pathsep)[0]) / "lib" / PACKAGE / "attitude_sim"
    params = prefix / "share" / PACKAGE / "config" / "attitude_sim.yaml"
    frames = yaml.safe_load(params.read_text())["/**"]["ros__parameters"]

    init_rclpy()
    probe = Probe("colcon_build_probe")
    try:
        sim = SimProcess(["--ros-args", "--params-file", str(params)],
                         tmp_path / "attitude_sim.log", executable=exe, env=env)
        try:
            probe.wait_for_state(sim, count=5, timeout=30.0)
        finally:
            code = sim.stop()
    finally:
        probe.destroy_node()
    out = sim.output()
    assert code == 0, f"attitude_sim exited {code} on SIGINT:\n{out}"
    assert "Traceback" not in out, out
    assert probe.poses[-1].header.frame_id == frames["inertial_frame_id"]
    assert probe.twists[-1].header.frame_id == frames["body_frame_id"]
    for module in ("__init__", "ros/attitude_sim", "config", "core/propagator", "core/clocked"):
        parent, _, name = f"./{module}".rpartition("/")
        assert list((installed_pkg / parent / "__pycache__").glob(f"{name}.*.pyc")), (
            f"the node did not import {module}.py from {installed_pkg}")



# `colcon test` in the workspace above (no ../shared beside src/sdf_rotation_ros): tests that
# need a reference must run and pass there, the cross-checks against ../shared must skip.
# A selection, not the whole suite (which would double the CI time and its exposure to
# loaded-machine flakes): that no other test reads ../shared is enforced in every run, here
# and in the repository, by the audit guard in conftest.py (test_shared_guard.py).
CLOSED_FORM_CASES = ("s_sanity_spin_z", "a_pure_spin", "b_torque_spinup", "d_axisym_nutation")
COLCON_TEST_PASSED = (
    {f"test_rk4_matches_high_precision_reference[{n}]" for n in CASES}
    | {f"test_reference_matches_the_closed_form_solution[{n}]" for n in CLOSED_FORM_CASES}
    | {"test_csv_has_the_reference_rows_and_format",
       "test_declares_exactly_the_documented_arguments_and_defaults",
       # the guard that keeps every other test off ../shared works in the workspace too
       "test_reading_shared_fails_every_test_but_the_cross_checks"}
)
COLCON_TEST_SKIPPED = {f"test_computed_reference_agrees_with_the_shared_one[{n}]" for n in CASES}


def junit_outcomes(path: Path) -> dict[str, tuple[str, str]]:
    """Test name -> (passed | skipped | failed | error, message) from a JUnit XML file."""
    outcomes: dict[str, tuple[str, str]] = {}
    for case in ET.parse(path).getroot().iter("testcase"):
        kind, message = "passed", ""
        for child in case:
            if child.tag in ("skipped", "failure", "error"):
                kind = {"failure": "failed"}.get(child.tag, child.tag)
                message = child.get("message", "")
        assert case.get("name") not in outcomes, f"two tests named {case.get('name')}"
        outcomes[case.get("name")] = (kind, message)
    return outcomes


def test_colcon_test_passes_in_a_workspace_without_shared(install):
    ws = install.parent
    assert not (ws / "src" / "shared").exists() and (ws / "src" / PACKAGE / "test").is_dir()
    env = underlay_env()
    env["COLCON_HOME"] = str(ws.parent / "colcon_home")
    env.pop("CI", None)  # a user's workspace, not CI (where a missing ../shared fails)
    env.pop("SDF_SHARED_DIR", None)  # nor pointed at a shared/ elsewhere
    selection = " or ".join(sorted({n.partition("[")[0]
                                    for n in COLCON_TEST_PASSED | COLCON_TEST_SKIPPED}))
    res = subprocess.run(
        [str(COLCON), "test", "--base-paths", "src", "--packages-select", PACKAGE,
         "--event-handlers", "console_direct-", "--return-code-on-test-failure",
         "--pytest-args", "-k", selection],
        cwd=ws, env=env, capture_output=True, text=True, check=False, timeout=BUILD_TIMEOUT,
    )
    junit = ws / "build" / PACKAGE / "pytest.xml"
    assert res.returncode == 0, (f"colcon test failed:\n{res.stdout}\n{res.stderr}\n"
                                 f"{junit.read_text() if junit.is_file() else ''}")
    outcomes = junit_outcomes(junit)
    assert {n for n, (kind, _) in outcomes.items() if kind == "passed"} == COLCON_TEST_PASSED
    skipped = {n: msg for n, (kind, msg) in outcomes.items() if kind == "skipped"}
    assert set(skipped) == COLCON_TEST_SKIPPED
    assert all("../shared is missing" in msg for msg in skipped.values()), skipped
    assert set(outcomes) == COLCON_TEST_PASSED | COLCON_TEST_SKIPPED  # nothing failed


# What `ros2 launch FILE ARGS...` does, through the launch API (there is no ros2 CLI here).
LAUNCH_CODE = """
import sys
import launch
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import AnyLaunchDescriptionSource
path, args = sys.argv[1], sys.argv[2:]
service = launch.LaunchService(argv=args, noninteractive=True)
service.include_launch_description(launch.LaunchDescription([IncludeLaunchDescription(
    AnyLaunchDescriptionSource(path), launch_arguments=[a.split(":=", 1) for a in args])]))
sys.exit(service.run())
"""


def launch_importable() -> bool:
    # not just `import launch`: the repository's launch/ folder is a namespace package
    try:
        return all(importlib.util.find_spec(m) is not None
                   for m in ("launch.actions", "launch_ros.actions"))
    except ImportError:
        return False


@pytest.mark.skipif(not launch_importable(),
                    reason="launch/launch_ros not importable (not on PyPI; a ROS 2 install has "
                           "them): the launch file is not run")
def test_launch_file_starts_the_node_from_the_install_tree(install, tmp_path):
    from sdf_rotation_ros import config

    if "clock_mode" not in config.SPECS:
        pytest.skip("the node does not declare clock_mode yet (issue 7, clock modes)")
    env = sourced_env(install)
    # launch and launch_ros come from the underlay, as after sourcing /opt/ros/jazzy
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (env.get("PYTHONPATH"), os.environ.get("PYTHONPATH")) if p)
    env["ROS_LOG_DIR"] = str(tmp_path / "ros_log")
    launch_file = install / PACKAGE / "share" / PACKAGE / "launch" / "attitude_sim.launch.py"
    params = tmp_path / "params.yaml"  # for any node name and namespace
    params.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"publish_rate": 50.0}}}))
    args = ["namespace:=launched", "name:=sim_a", f"params_file:={params}",
            "real_time_factor:=2.5", "use_sim_time:=false"]
    names = ["clock_mode", "real_time_factor", "use_sim_time", "publish_rate"]
    init_rclpy()
    probe = Probe("colcon_launch_probe", sim_namespace="/launched")
    try:
        sim = SimProcess(["-c", LAUNCH_CODE, str(launch_file), *args], tmp_path / "launch.log",
                         executable=sys.executable, env=env)
        try:
            probe.wait_for_state(sim, count=5, timeout=30.0)
            reply = probe.call(GetParameters, "/launched/sim_a/get_parameters",
                               GetParameters.Request(names=names))
        finally:
            code = sim.stop()
    finally:
        probe.destroy_node()
    out = sim.output()
    assert code == 0, f"launch exited {code} on SIGINT:\n{out}"
    assert "Traceback" not in out, out
    got = dict(zip(names, reply.values, strict=True))
    assert got["clock_mode"].type == ParameterType.PARAMETER_STRING
    assert got["clock_mode"].string_value == "realtime"
    assert got["real_time_factor"].type == ParameterType.PARAMETER_DOUBLE
    assert got["real_time_factor"].double_value == 2.5
    assert got["use_sim_time"].type == ParameterType.PARAMETER_BOOL
    assert got["use_sim_time"].bool_value is False
    assert got["publish_rate"].double_value == 50.0  # from params_file

# --- fast checks, no build ---------------------------------------------------------------

def imported_modules(path: Path) -> tuple[set[str], list[str]]:
    """Top-level names of the absolute imports in ``path`` (also those inside functions),
    and the relative imports that reach above the file's own package."""
    names: set[str] = set()
    upward: list[str] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name.partition(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                names.add(node.module.partition(".")[0])
            elif node.level > 1:
                upward.append(f"line {node.lineno}: from {'.' * node.level}{node.module or ''}")
    return names, upward


def test_package_xml_declares_every_ros_import():
    root = ET.parse(REPO / "package.xml").getroot()
    declared = {e.text.strip() for e in root if e.tag in ("exec_depend", "depend")}
    needed: dict[str, set[str]] = {}
    for path in sorted((REPO / PACKAGE).rglob("*.py")):
        for module in imported_modules(path)[0]:
            if module in sys.stdlib_module_names or module == PACKAGE:
                continue
            if is_ros_package(module):
                key = module
            elif module in PIP_ONLY:
                assert module in (REPO / PIP_ONLY[module]).read_text(), (
                    f"{path.relative_to(REPO)} imports {module}, which has no rosdep key: "
                    f"name it in {PIP_ONLY[module]}")
                continue
            else:
                key = ROSDEP_KEYS.get(module)
                assert key, (f"{path.relative_to(REPO)} imports {module}: add its rosdep key "
                             "to ROSDEP_KEYS here and an <exec_depend> to package.xml")
            needed.setdefault(key, set()).add(str(path.relative_to(REPO)))
    missing = {key: sorted(files) for key, files in needed.items() if key not in declared}
    assert not missing, f"package.xml lacks <exec_depend> for {missing}"
    assert {"rclpy", "geometry_msgs", "python3-numpy"} <= needed.keys()  # the scan works


@pytest.mark.parametrize("sub", ["core", "models"])
def test_core_and_models_import_no_ros(sub):
    core = REPO / PACKAGE / sub
    for path in sorted(core.rglob("*.py")):
        names, upward = imported_modules(path)
        ros = sorted(n for n in names if is_ros_package(n))
        assert not ros, f"{path.relative_to(REPO)} imports ROS packages {ros}"
        # core stands alone; models build on core only
        beyond = [u for u in upward if sub == "core" or not re.search(r"from \.\.core(\.|$)", u)]
        assert not beyond, f"{path.relative_to(REPO)} imports from outside {sub}: {beyond}"
        assert PACKAGE not in names, f"{path.relative_to(REPO)}: use relative imports in {sub}"
    # And at run time: the subpackage with its package __init__ loads no ROS module.
    code = ("import importlib, pkgutil, sys\n"
            f"import {PACKAGE}.{sub} as core\n"
            "for m in pkgutil.walk_packages(core.__path__, core.__name__ + '.'):\n"
            "    importlib.import_module(m.name)\n"
            "print(core.__file__)\n"
            "print(*sorted({m.partition('.')[0] for m in sys.modules}))\n")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    res = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True,
                         text=True, check=False, timeout=60)
    assert res.returncode == 0, res.stderr
    where, loaded = res.stdout.splitlines()
    assert Path(where).is_relative_to(core)
    ros = sorted(m for m in loaded.split() if is_ros_package(m))
    assert not ros, f"importing {PACKAGE}.core loads {ros}"
