"""The benchmark scripts that start no node run and their built-in cross-checks hold (no
timing asserted); the ones with nodes are test_bench_smoke.py (the other xdist worker)."""

import os
import subprocess
import sys

from reference import REPO

BENCH_ENV = dict(os.environ)


def test_core_step_benchmark_runs_and_its_numpy_baseline_agrees_with_the_core():
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / "core_step.py"), "--quick"],
        check=False, capture_output=True, text=True, timeout=300, env=BENCH_ENV,
    )
    # the script exits 1 if the numpy baseline and the core disagree beyond 1e-12
    assert res.returncode == 0, res.stdout + res.stderr
    assert "RESULT core rk4" in res.stdout
    assert "check: numpy step and batch match the core" in res.stdout


def test_propagate_benchmark_runs_and_prints_its_table():
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / "propagate_run.py"), "--quick"],
        check=False, capture_output=True, text=True, timeout=300, env=BENCH_ENV,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    for row in ("end to end [steps/s]", "core Propagator.step", "peak RSS", "target"):
        assert row in res.stdout, res.stdout


def test_campaign_benchmark_runs_and_its_rows_agree():
    # a tiny campaign (4 runs x 2 s) on a LocalCluster of 2 workers and in-process: the
    # script exits 1 if their rows differ; no speed-up is asserted
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / "campaign.py"), "--runs", "4", "--duration",
         "2", "--repeats", "1"],
        check=False, capture_output=True, text=True, timeout=300, env=BENCH_ENV,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    for row in ("LocalCluster, 2 workers", "--workers 0 (baseline)", "speed-up",
                "identical bit for bit", "compiled kernel"):
        assert row in res.stdout, res.stdout
