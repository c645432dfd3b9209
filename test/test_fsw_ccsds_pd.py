"""The example flight software without ROS (``examples/fsw_ccsds_pd.py``) against the
node with ``config/microsat.yaml`` over the CCSDS/UDP bus, in lockstep: the harness steps
the paused master one control period at a time; after each step the controller takes
every telemetry packet of it (the node sent them before its step response) and its
WHEEL_TORQUE telecommand is on the node's socket before the next step, so the run is
deterministic.

The controller slews 30 deg about body z and holds; the true attitude (truth packets)
must come within ``BOUND_DEG`` of the target by ``SETTLE_S`` and stay there. Physics at
200 Hz, IMU 100 Hz, tracker 10 Hz, publications and control 10 Hz, as
``test_closed_loop.py`` (the same control law over ROS); measured with this
configuration: below 0.05 deg from about 81 s, as over ROS. The flight-software module
imports neither ROS nor this package."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fsw_helpers import MASTER, fsw_node, load_example, run_without_ros
from ros_helpers import init_rclpy

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
EXAMPLE = REPO / "examples" / "fsw_ccsds_pd.py"
NS = "/fsw_ccsds_t"
FAST = {**MASTER, "physics_rate": 200.0, "publish_rate": 10.0,
        "imus": {"imu": {"rate": 100.0}}}
DURATION_S = 120.0
BOUND_DEG = 0.05
SETTLE_S = 100.0  # 19 s over the settling time measured over ROS (test_closed_loop.py)


def test_the_flight_software_imports_no_ros():
    r = run_without_ros(EXAMPLE)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.fixture(scope="module")
def fsw(tmp_path_factory):
    init_rclpy()
    example = load_example(EXAMPLE)
    with fsw_node(example, tmp_path_factory.mktemp("fsw_ccsds"), [MICROSAT], NS,
                  FAST) as (link, harness):
        yield example, link, harness


def test_pd_over_ccsds_slews_30_deg_and_holds_in_lockstep(fsw):
    example, link, harness = fsw
    assert harness.config.physics_rate == 200.0
    ctl = example.PdController(link, control_rate_hz=10.0)
    chunk = ctl.period_ns // harness.step_ns
    assert chunk == 20

    example.run_lockstep(ctl, example.stepper(harness, ctl.period_ns),
                         round(DURATION_S * 1e9 / ctl.period_ns))
    errors = ctl.errors
    t0 = errors[0][0]
    assert errors[-1][0] - t0 > DURATION_S - 1.0
    settle = example.settling(errors, BOUND_DEG) - t0
    tail = [e for t, e in errors if t - t0 >= SETTLE_S]
    print(f"below {BOUND_DEG} deg from {settle:.1f} s; after {SETTLE_S:g} s at most "
          f"{max(tail):.4f} deg; {ctl.commands} commands")
    assert max(e for t, e in errors if t - t0 < 5.0) > 29.0  # it started 30 deg away
    assert settle < SETTLE_S, settle
    assert max(tail) < BOUND_DEG
    assert all(math.isfinite(e) for _, e in errors)
    # one command per control period, every one taken by the node: its housekeeping
    # counts as many datagrams and commands (uint8), no error. The last one read is of
    # 119 s (the 120 s one follows the last truth packet): up to 11 commands later.
    assert ctl.commands >= round(DURATION_S * 10) - 2
    cmd, err, _, datagrams, *bad = ctl.housekeeping
    assert err == 0 and bad == [0] * 5
    assert cmd == datagrams & 0xFF and ctl.commands - 11 <= datagrams <= ctl.commands
