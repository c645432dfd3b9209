"""The benchmark scripts run and their built-in cross-checks hold (no timing asserted)."""

import subprocess
import sys

from reference import REPO


def test_core_step_benchmark_runs_and_its_numpy_baseline_agrees_with_the_core():
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / "core_step.py"), "--quick"],
        check=False, capture_output=True, text=True, timeout=300,
    )
    # the script exits 1 if the numpy baseline and the core disagree beyond 1e-12
    assert res.returncode == 0, res.stdout + res.stderr
    assert "RESULT core rk4" in res.stdout
    assert "check: numpy step and batch match the core" in res.stdout
