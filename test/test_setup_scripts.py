"""The set-up scripts (scripts/setup_env.sh, scripts/build_interfaces.sh): a long step says
what it is at while it runs (scripts/progress.sh), a failing one shows its log, and the two
generated message packages carry only the typesupports a Python process over
rmw_fastrtps_cpp loads (interfaces/CMakeLists.txt).

Nothing here runs the set-up itself: it would rebuild a shared .venv. The progress tests run
``with_progress`` on a command that ends only once a progress line has been printed, so they
do not depend on how fast the machine is.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PROGRESS = REPO / "scripts" / "progress.sh"
PACKAGES = ("simulation_interfaces", "tf2_msgs")


def with_progress(tmp_path: Path, args: str, command: str) -> subprocess.CompletedProcess:
    """``with_progress ARGS`` on COMMAND (bash), its stderr in tmp_path/err, 1 s apart."""
    script = f". {PROGRESS}; with_progress {args} bash -c '{command}' 2> {tmp_path}/err"
    result = subprocess.run(["bash", "-c", script], check=False, cwd=tmp_path,
                            capture_output=True, text=True, timeout=120,
                            env={"PATH": "/usr/bin:/bin", "SETUP_PROGRESS_INTERVAL": "1"})
    result.stderr = (tmp_path / "err").read_text()
    return result


# Writes make-like lines, then waits for the first progress line on with_progress's stderr.
MAKE_LIKE = ('printf "[ 10%%] Generating C code\\n[ 25%%] Building C object a.o\\n'
             '[ 50%%] Building CXX object b.o\\n"; until grep -q of err; do sleep 0.2; done')


def test_a_long_step_reports_files_done_of_total_and_the_make_percentage(tmp_path):
    result = with_progress(tmp_path, 'compiling log 4 "] Building C"', MAKE_LIKE)
    assert result.returncode == 0
    first = result.stderr.splitlines()[0]
    assert first.startswith("      compiling: 2 of 4, 50% of the build (")
    # Half done after t s: about t s left.
    assert "left at this rate)" in first
    assert "Generating C code" in (tmp_path / "log").read_text()  # the output went to the log


def test_a_step_without_a_count_reports_the_time_so_far(tmp_path):
    result = with_progress(tmp_path, 'configuring log 0 ""',
                           "until grep -q configuring err; do sleep 0.2; done")
    assert result.returncode == 0
    line = result.stderr.splitlines()[0]
    assert line.startswith("      configuring (") and line.endswith(" in all)")


def test_a_failing_step_shows_its_log_and_returns_its_status(tmp_path):
    result = with_progress(tmp_path, 'installing log 0 ""', "echo the reason; exit 3")
    assert result.returncode == 3
    assert result.stderr.splitlines() == [
        "the reason", "failed: installing (exit 3); full log: log"]


def _installed_typesupports(pkg: str) -> set[str]:
    prefix = f"lib{pkg}__"
    return {p.name[len(prefix):-len(".so")] for p in (Path(sys.prefix) / "lib").iterdir()
            if p.name.startswith(prefix) and p.name.endswith(".so")}


@pytest.mark.parametrize("pkg", PACKAGES)
def test_the_generated_packages_hold_only_what_rclpy_over_fast_dds_loads(pkg):
    # rclpy's C typesupport dispatch, Fast DDS's CDR code, and the introspection that
    # rmw_fastrtps_cpp registers as the DDS type object; no C++ (test_simulation_interfaces.py
    # and test_tf2_msgs.py show that what is left carries services and /tf).
    assert _installed_typesupports(pkg) == {
        "rosidl_generator_c", "rosidl_generator_py", "rosidl_typesupport_c",
        "rosidl_typesupport_fastrtps_c", "rosidl_typesupport_introspection_c"}
    modules = {p.name.split(".")[0] for p in (Path(sys.prefix).glob(
        f"lib/python3.*/site-packages/{pkg}/{pkg}_s__*.so"))}
    assert f"{pkg}_s__rosidl_typesupport_c" in modules  # what rclpy imports
