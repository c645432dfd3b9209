"""The B-dot flight software without ROS (``examples/fsw_ccsds_bdot.py``) against the node
with ``examples/cubesat_3u_magnetics.yaml`` over the CCSDS/UDP bus, in lockstep: the
harness steps the paused master one second (ten 10 Hz physics steps) at a time; after each
step the flight software takes every packet of it (magnetometer 0x08C0 at 10 Hz, truth
0x0891 at 1 Hz) and its MAGNETORQUER_DIPOLE telecommand (fc 4) is on the node's socket
before the next step; ``command_timeout`` = 0.8 s makes the duty cycle.

From 10 deg/s about a random axis the true body rate (truth packets) must come below
0.5 deg/s on every axis within ``DETUMBLE_ORBITS`` and stay there to the end. Measured
with this configuration: from 5710 s = 1.01 orbits (in-process, on the physics core and
the device models, 1.02 orbits: examples/magnetic_closed_loop.py). The rates follow from
the physics, none is given to the test: it fails on a node without magnetorquers (the
rate stays at 10 deg/s) or with the sign of the law turned (it spins up).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fsw_helpers import MASTER, fsw_node, load_example, run_without_ros
from ros_helpers import init_rclpy

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "examples" / "cubesat_3u_magnetics.yaml"
EXAMPLE = REPO / "examples" / "fsw_ccsds_bdot.py"
NS = "/fsw_bdot_t"
# the B-dot reads no gyro and no sun sensor: at 1 Hz they cost the bus less time
FAST = {**MASTER, "imus": {"gyro": {"rate": 1.0}},
        "sun_sensors": {n: {"rate": 1.0} for n in
                        ("css_px", "css_mx", "css_py", "css_my", "css_pz", "css_mz")}}
PERIOD_S = 5676.978  # 500 km circular orbit
DURATION_S = 6400.0
DETUMBLE_ORBITS = 1.1


def test_the_bdot_flight_software_imports_no_ros():
    r = run_without_ros(EXAMPLE)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.fixture(scope="module")
def fsw(tmp_path_factory):
    init_rclpy()
    example = load_example(EXAMPLE)
    with fsw_node(example, tmp_path_factory.mktemp("fsw_bdot"), [PARAMS], NS,
                  FAST) as (link, harness):
        yield example, link, harness


def test_bdot_over_ccsds_detumbles_from_10_deg_s_within_1_1_orbits_in_lockstep(fsw):
    example, link, harness = fsw
    assert harness.config.physics_rate == 10.0
    ctl = example.BdotFsw(link)
    chunk = example.PERIOD_NS // harness.step_ns
    assert chunk == 10

    example.run_lockstep(ctl, example.stepper(harness, example.PERIOD_NS), round(DURATION_S))
    rates = ctl.rates
    assert rates[-1][0] - rates[0][0] > DURATION_S - 1.0
    w0 = np.linalg.norm(rates[0][1])
    assert math.degrees(w0) == pytest.approx(10.0, rel=1e-3)  # it started at 10 deg/s
    t_det = example.detumble_time(rates, math.radians(0.5))
    final = np.degrees(np.abs(rates[-1][1]))
    print(f"below 0.5 deg/s per axis from {t_det:.0f} s = {t_det / PERIOD_S:.2f} orbits; "
          f"final {final} deg/s; {ctl.commands} commands, {ctl.samples_used} samples")
    assert t_det < DETUMBLE_ORBITS * PERIOD_S, t_det
    assert np.all(final < 0.5)
    assert all(np.all(np.isfinite(w)) for _, w in rates)
    # one off-window magnetometer sample per second used, one command per truth packet,
    # every one taken by the node without error
    assert ctl.samples_used >= round(DURATION_S) - 1
    assert ctl.commands == len(rates)
    _, err, _, datagrams, *bad = ctl.housekeeping
    assert err == 0 and bad == [0] * 5
    assert ctl.commands - 2 <= datagrams <= ctl.commands


FREE_S = 150.0  # simulation time of the free-running run
FACTOR = 20.0  # real_time_factor: 7.5 s of wall time


@pytest.fixture(scope="module")
def free_run(tmp_path_factory):
    """The same flight software free-running (``run_free``: it answers telemetry as it
    comes) against a playing master node at 20x real time, started paused and played
    once the link is up, so that no packet of the start is missed."""
    init_rclpy()
    example = load_example(EXAMPLE)
    with fsw_node(example, tmp_path_factory.mktemp("fsw_bdot_free"), [PARAMS], f"{NS}_free",
                  {**FAST, "real_time_factor": FACTOR}) as (link, harness):
        ctl = example.BdotFsw(link)
        harness.play()
        example.run_free(ctl, FREE_S)
        harness.play(False)
    return example, ctl


def test_bdot_free_running_damps_the_rate_as_in_lockstep(free_run):
    """Free-running, the commands reach the node some milliseconds (at 20x: some tenths
    of a simulated second at most) after the packet that caused them, so the run is not the
    lockstep one; the rate must still fall at the lockstep rate to within 25 %, the
    off-window sample be taken every second, and the node take every command."""
    example, ctl = free_run
    with example.lockstep_node([str(PARAMS.relative_to(REPO))], "", [
            f"{k}:=1.0" for k in ("imus.gyro.rate", *(f"sun_sensors.{n}.rate" for n in (
                "css_px", "css_mx", "css_py", "css_my", "css_pz", "css_mz")))],
            in_process=True) as (link, sim):
        lock = example.BdotFsw(link)
        example.run_lockstep(lock, example.stepper(sim, example.PERIOD_NS), round(FREE_S))

    def fall(rates):  # [deg/s] from the first truth packet to FREE_S - 1 s later
        w = {round(t): np.linalg.norm(x) for t, x in rates}
        t0 = round(rates[0][0])
        return math.degrees(w[t0] - w[t0 + round(FREE_S) - 1])

    free, locked = fall(ctl.rates), fall(lock.rates)
    print(f"|omega| fell by {free:.3f} deg/s free-running, {locked:.3f} deg/s in lockstep "
          f"over {FREE_S:.0f} s; {ctl.commands} commands, {ctl.samples_used} samples")
    assert math.degrees(np.linalg.norm(ctl.rates[0][1])) == pytest.approx(10.0, rel=1e-2)
    assert locked > 0.2  # the lockstep run detumbles measurably in this time
    assert free == pytest.approx(locked, rel=0.25)
    assert ctl.samples_used >= FREE_S - 2 and ctl.commands >= FREE_S
    _, err, _, datagrams, *bad = ctl.housekeeping
    assert err == 0 and bad == [0] * 5
    assert datagrams >= ctl.commands - 3  # all taken but those in flight at the last packet
