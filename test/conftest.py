"""Suite-wide set-up: DDS stays on loopback, this run gets its own ROS domain, and no test
but a declared cross-check reads ``../shared``.

Both variables are set here, before any test module imports rclpy, and are inherited by
every node the tests start as a subprocess.

The suite needs nothing outside the package (a colcon workspace or a fresh clone has no
``../shared``). While a test runs (set-up, call, tear-down), an audit hook watches what it
opens, lists or hands to a subprocess; a path under ``../shared`` (or ``SDF_SHARED_DIR``)
fails the test unless it carries ``@pytest.mark.shared_cross_check`` (those skip without
``../shared``, and fail in CI, see ``test_shared_validation.py``). Checking that the
directory exists (a ``stat``) is not reading it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# One domain per run (0..101 are the valid ids with the default port mapping); CI can pin it.
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
# pytest-xdist (scripts/run_tests.sh runs two workers): a domain per worker, next to the
# run's, so that nothing of one worker ever meets the other's
# (once: a pytest started by a test, as colcon test is, inherits both variables)
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
if (_worker.startswith("gw") and _worker[2:].isdigit()
        and os.environ.get("SDF_TEST_WORKER_DOMAIN") != _worker):
    _base = int(os.environ["ROS_DOMAIN_ID"])
    os.environ["ROS_DOMAIN_ID"] = str(10 + (_base - 10 + 1 + int(_worker[2:])) % 92)
    os.environ["SDF_TEST_WORKER_DOMAIN"] = _worker

sys.path.insert(0, str(Path(__file__).resolve().parent))

from reference import SHARED  # noqa: E402 (after the path and the domain are set)

CROSS_CHECK = "shared_cross_check"
# Audit events whose first argument is a file or directory to read (or enter).
PATH_EVENTS = frozenset({"open", "os.listdir", "os.scandir", "glob.glob", "glob.glob/2",
                         "shutil.copytree", "shutil.copyfile", "os.chdir"})


class SharedAccessError(AssertionError):
    """A test that is not a declared cross-check reached into ``../shared``."""


class _SharedGuard:
    """Records and refuses reads under ``../shared`` while ``armed``."""

    def __init__(self, shared: Path) -> None:
        repo = os.path.realpath(Path(__file__).resolve().parents[1])
        # a shared dir at or around the checkout (SDF_SHARED_DIR="" is the cwd) guards nothing
        self.prefixes = tuple(d for d in {os.path.abspath(shared), os.path.realpath(shared)}
                              if not (repo == d or repo.startswith(d + os.sep)))
        self.armed = False
        self.seen: list[str] = []

    def _under_shared(self, path: object, embedded: bool = False) -> bool:
        """``path`` names something under a prefix (``embedded``: or contains one, as in
        ``--scenario=/…/shared/x.json``). Makes no system call, so raises no audit event."""
        if not isinstance(path, str | bytes | os.PathLike):  # e.g. a file descriptor
            return False
        text = os.fsdecode(path)
        p = os.path.abspath(text)
        return any(p == d or p.startswith(d + os.sep) or (embedded and d in text)
                   for d in self.prefixes)

    def hook(self, event: str, args: tuple) -> None:
        if not self.armed:
            return
        if event in PATH_EVENTS:
            hits = [args[0]] if self._under_shared(args[0]) else []
        elif event == "subprocess.Popen":  # (executable, args, cwd, env)
            argv = args[1]
            argv = [argv] if isinstance(argv, str | bytes | os.PathLike) else list(argv or ())
            hits = [a for a in [args[0], args[2], *argv] if self._under_shared(a, embedded=True)]
        else:
            return
        if hits:
            what = f"{event} {os.fsdecode(hits[0])!r}"
            self.seen.append(what)
            raise SharedAccessError(
                f"{what}: this test reads ../shared but is not marked @pytest.mark."
                f"{CROSS_CHECK}; the suite must pass without ../shared (compute the "
                "reference, see test/reference.py, or make it a skipped-without-it cross-check)")


GUARD = _SharedGuard(SHARED)
sys.addaudithook(GUARD.hook)  # for the life of the process; armed only while a test runs


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", f"{CROSS_CHECK}: may read ../shared (skipped without it, a failure in CI)")


def _guarded(item: pytest.Item):
    """Arm the guard around one phase of ``item`` unless it is a cross-check; a read the
    test swallowed (``except Exception``) still fails it."""
    if item.get_closest_marker(CROSS_CHECK) is not None:
        return (yield)
    GUARD.seen = []
    GUARD.armed = True
    try:
        result = yield
    finally:
        GUARD.armed = False
    if GUARD.seen:
        raise SharedAccessError(f"{item.nodeid} read ../shared: {GUARD.seen[0]} (not marked "
                                f"@pytest.mark.{CROSS_CHECK})")
    return result


# Test files that start no ROS node, no DDS participant and no subprocess that does. Under
# pytest-xdist (scripts/run_tests.sh: -n 2 --dist loadgroup) they share one worker; every
# other test runs in the other worker, one after another as in a single process, so no two
# node tests ever run at once (their timing and their graph stay as without xdist).
CPU_ONLY_FILES = frozenset({
    "test_batch.py", "test_bus_ccsds.py", "test_clocked.py", "test_config.py", "test_gyrostat.py",
    "test_fault_params.py", "test_inertia.py", "test_magnetic_torque.py",
    "test_models_gravity_gradient.py",
    "test_models_imu.py",
    "test_kernel.py",
    "test_models_star_tracker.py", "test_plot.py", "test_plot_devices.py",
    "test_propagate.py", "test_propagate_devices.py", "test_propagate_inputs.py",
    "test_propagation.py", "test_properties_core.py", "test_quaternion.py",
    "test_reindex.py", "test_scenario_cli.py", "test_schedule.py", "test_schedule_faults.py",
    "test_sim_config.py",
    "test_sim_devices.py", "test_sim_sensors.py", "test_simulator.py", "test_stamps.py",
    "test_tf2_msgs.py", "test_wrench.py",
    "test_montecarlo.py", "test_plot_campaign.py",  # issue 14
    "test_montecarlo_faults.py",  # issue 23
    "test_bus_uart.py", "test_bus_uart_private.py",  # ptys and plain Python subprocesses, no node
    "test_bus_ccsds_magnetics.py", "test_bus_uart_magnetics.py",  # issue 22, no node
    "test_bus_ccsds_faults.py", "test_bus_uart_faults.py",  # issue 23: bus faults, no node
    "test_docs.py",  # Sphinx; each console script's --help stops before rclpy.init
    "test_config_bounds.py", "test_config_fuzz.py", "test_montecarlo_bounds.py",  # issue 19
    "test_output_guard.py", "test_yaml_safe.py", "test_import_structure.py", "test_input_files.py",
    "test_setup_scripts.py", "test_readme_examples.py", "test_compiled.py",
    "test_publication_runs.py",
    "test_docs_commands.py",  # the docs' command blocks: propagate, plot, scenario, export
    "test_env_epoch.py", "test_env_earth.py", "test_env_magnetic.py", "test_env_sun.py",
    "test_env_tle.py", "test_env_knots.py",  # issue 22: environment/, ROS-free
    "test_models_magnetometer.py", "test_models_sun_sensor.py",  # issue 22
    "test_models_magnetorquers.py", "test_config_magnetics.py",
    "test_magnetic_laws.py",  # issue 22: the examples' laws in-process, no node
    "test_plot_magnetics.py",  # issue 22: plot's magnetics figures from a propagate bag
    "test_magnetics_sharing.py",  # issue 22: the device layer's shared evaluations
    "test_sim_magnetics.py",  # issue 22: the Simulator with the new devices, no node
    "test_fsw_in_process.py", "test_bus_lockstep.py",  # issue 22: in-process lockstep
    "test_faults.py",  # issue 23: the fault table and the Simulator's faults, no node
    "test_bench_smoke_offline.py",  # the benchmarks that start no node
    "test_bench_basilisk.py",  # bench/basilisk.py's own side: propagate and a Simulator child
    "test_fsw_fdir.py",  # issue 23: the FDIR example in in-process lockstep, no node
})


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        group = "cpu" if item.path.name in CPU_ONLY_FILES else "dds"
        item.add_marker(pytest.mark.xdist_group(group))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item: pytest.Item):
    return (yield from _guarded(item))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item):
    return (yield from _guarded(item))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None):
    return (yield from _guarded(item))


def pytest_sessionfinish(session, exitstatus):
    """Shut rclpy down before the interpreter tears its modules down: an orderly context
    shutdown instead of native destructors running in whatever order finalization picks."""
    rclpy = sys.modules.get("rclpy")
    if rclpy is not None and rclpy.ok():
        rclpy.shutdown()
