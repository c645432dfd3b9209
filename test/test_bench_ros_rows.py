"""bench/ros_rows.py --quick runs and prints issue 20's three ROS rows (no time asserted)."""

import os
import subprocess
import sys

from reference import REPO

# this test process's ROS domain (conftest's, one per xdist worker), as test_bench_smoke's
BENCH_ENV = {**os.environ, "NODE_TIMING_DOMAIN": os.environ["ROS_DOMAIN_ID"]}


def test_ros_rows_benchmark_runs_and_prints_its_three_rows():
    # about 30-45 s here (six node start-ups, two example runs and their profiles); the
    # figures of a smoke run mean nothing, so only the shape of the report is checked
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / "ros_rows.py"), "--quick"],
        check=False, capture_output=True, text=True, timeout=300, env=BENCH_ENV,
    )
    out = res.stdout
    assert res.returncode == 0, out + res.stderr
    assert "FAILED" not in out and "KILLED" not in out, out
    rows = [ln for ln in out.split("issue 20's ROS rows")[1].splitlines() if ln.startswith("|")]
    assert len(rows) == 5, out  # the header, its rule and one row per part
    for row, verdicts in ((rows[2], ("n/a (not 200 s)",)), (rows[3], ("met", "MISSED")),
                          (rows[4], ("met", "MISSED"))):
        assert row.split("|")[-2].strip() in verdicts, out
    assert rows[2].startswith("| CCSDS lockstep example"), out
    assert rows[3].startswith("| master mode, factor 0, microsat"), out
    assert rows[4].startswith("| node CPU in realtime, microsat"), out
    # both profiles, each with its parts and a top list
    assert "profile: where the in-process example's time goes" in out, out
    assert "profile: where the node's time goes at factor 0" in out, out
    assert out.count("top entries by tottime:") == 2, out
    assert "flight software (examples/)" in out and "Simulator step" in out, out
    assert "rclpy publish() C call" in out, out
    # the bare publishers were given the node's own topics: /imu the fastest (every tick of
    # the 200 Hz one, twice a tick of the one at the node's 100 Hz)
    assert any(ln.split()[:1] == ["/imu"] and ln.split()[-2:] == ["/1", "×2"]
               for ln in out.splitlines()), out
    assert "note:" not in out, out  # every child stopped on SIGINT with exit code 0
