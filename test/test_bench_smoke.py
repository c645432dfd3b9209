"""The benchmark scripts run and their built-in cross-checks hold (no timing asserted)."""

import os
import subprocess
import sys

from reference import REPO

# The benchmarks pick a ROS domain of their own from their pid when run by hand; here they
# take this test process's (conftest's, one per xdist worker), so that they never meet
# the nodes of the tests in the other worker.
BENCH_ENV = {**os.environ, "NODE_TIMING_DOMAIN": os.environ["ROS_DOMAIN_ID"]}


def test_flood_benchmark_runs_and_prints_its_tables():
    # bench/flood.py --quick without the bare-timer phase: ~16 s here under load (the bare
    # phase would add ~10 s; its timer is node_timing's). No time is asserted.
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / "flood.py"), "--quick", "--no-bare"],
        check=False, capture_output=True, text=True, timeout=300, env=BENCH_ENV,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    out = res.stdout
    for row in ("node quiet", "node flood", "pause", "reset", "get_param", "set_param",
                "node RSS over the flood window", "targets:", "control-plane p99"):
        assert row in out, out
    assert "FAILED" not in out and "KILLED" not in out, out
    # a WARN from the node (a catch-up burst after a stall of the shared machine) is its
    # documented behaviour, not a failure of the benchmark; an ERROR or a traceback is
    notes = [ln for ln in out.splitlines() if ln.strip().startswith("note (")]
    assert not [n for n in notes if "[ERROR]" in n or "Traceback" in n], out


def test_devices_benchmark_runs_and_prints_its_table():
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / "devices.py"), "--quick", "--node"],
        check=False, capture_output=True, text=True, timeout=300, env=BENCH_ENV,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    for row in ("devices (microsat.yaml)", "no devices (attitude_sim.yaml)",
                "devices / no devices", "target", "node CPU [s per simulated s]",
                "node CPU devices / no devices"):
        assert row in res.stdout, res.stdout


def test_sim_control_benchmark_runs_all_four_parts():
    # a smoke run (about 15-40 s here): it must complete and print its tables; no figure is
    # asserted
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / "sim_control.py"), "--quick"],
        check=False, capture_output=True, text=True, timeout=300, env=BENCH_ENV,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    out = res.stdout
    for heading in ("1. real_time_factor 0", "2. round trips", "3. where the time goes",
                    "4. the shipped client"):
        assert heading in out, out
    for condition in ("none", "state", "clock", "clock+state"):
        assert any(line.split()[:2] == [condition, "1"] for line in out.splitlines()), out
    assert "RESULT rtf with a pose/twist subscriber" in out and "RESULT step" in out, out
    assert "RESULT harness.step(10)" in out and "RESULT rtf as a harness subscribes" in out, out


def test_magnetics_benchmark_runs_and_prints_every_row():
    # bench/magnetics.py --quick: 500 Simulator steps and 1 s of node stepping per case,
    # one round; it must complete and print a row per spacecraft and case in both parts
    # (issue 22's cost against no devices). No time is asserted.
    res = subprocess.run(
        [sys.executable, str(REPO / "bench" / "magnetics.py"), "--quick"],
        check=False, capture_output=True, text=True, timeout=300, env=BENCH_ENV,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    out = res.stdout
    assert "1. Simulator alone" in out and "2. node (master, factor 0" in out, out
    rows = [ln.split("|")[1:-1] for ln in out.splitlines() if ln.startswith("| ")]
    cells = {(r[0].strip(), r[1].strip()): r for r in rows if len(r) == 5}
    for craft in ("microsat", "cubesat_3u"):
        for case in ("no devices", "without issue 22", "full", "full, dipole held"):
            assert (craft, case) in cells, out
        # each spacecraft's baseline row has ratio 1 in both tables
        base = [r for r in rows if r[0].strip() == craft and r[1].strip() == "no devices"]
        assert len(base) == 2 and all(r[-1].strip() == "1.00" for r in base), out
    node_rows = out.split("2. node")[1]
    assert node_rows.count("| microsat |") == 3 and node_rows.count("| cubesat_3u |") == 3, out
