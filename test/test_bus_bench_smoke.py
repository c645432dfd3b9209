"""The CCSDS bus benchmarks run and print their tables (no timing asserted): each starts
its nodes in this test process's ROS domain, as ``test_bench_smoke.py``'s do."""

import os
import subprocess
import sys

from reference import REPO

BENCH_ENV = {**os.environ, "NODE_TIMING_DOMAIN": os.environ["ROS_DOMAIN_ID"]}


def _run(*args: str) -> str:
    res = subprocess.run([sys.executable, *args], check=False, capture_output=True,
                         text=True, timeout=300, env=BENCH_ENV)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "KILLED" not in res.stdout and "Traceback" not in res.stdout, res.stdout
    return res.stdout


def test_bus_latency_benchmark_runs_and_prints_its_table():
    out = _run(str(REPO / "bench" / "bus_latency.py"), "--quick", "--samples", "10")
    for row in ("node  physics 1000 Hz", "node  physics 100 Hz", "bare  Python loop"):
        assert row in out, out


def test_bus_flood_benchmark_runs_and_prints_its_table():
    out = _run(str(REPO / "bench" / "bus_flood.py"), "--quick", "--duration", "1")
    for row in ("quiet", "garbage max", "valid max", "RSS over the run", "garbage:", "valid:"):
        assert row in out, out
