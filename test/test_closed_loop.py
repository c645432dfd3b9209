"""The example closed loop (``examples/attitude_controller.py``) against the node with
``config/microsat.yaml``: master mode, paused, stepped in lockstep with the controller
(each step request only after the controller has every IMU and star-tracker sample of
the chunk and the node has taken its wheel command), so the run is deterministic.

The controller slews the microsatellite 30° about body z from its initial attitude and
holds it; the true attitude (``pose``) must come within ``BOUND_DEG`` of the target by
``SETTLE_S`` and stay there to the end. Physics at 200 Hz, IMU 100 Hz, tracker 10 Hz,
control 10 Hz to keep the run short (the README's plot is the 1 kHz / 200 Hz / 20 Hz run
of the example itself)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest
import yaml

from sdf_rotation_ros.ros.harness import Harness

from ros_helpers import init_rclpy, start_sim

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
NS = "/loop_t"
FAST = {"clock_mode": "master", "start_paused": True, "command_timing": "stamp",
        "physics_rate": 200.0, "publish_rate": 10.0, "imus": {"imu": {"rate": 100.0}}}
DURATION_S = 130.0  # 30 s held after SETTLE_S
# Measured (this configuration, deterministic): below 0.1 deg from 78 s, below 0.05 deg
# from 81 s, at most 0.017 deg after 100 s. What is left is noise: the gyro's angle random
# walk through the rate term gives about ARW * sqrt(zeta / omega_n) = 4.4e-5 * sqrt(0.9 /
# 0.12) = 1.2e-4 rad = 0.007 deg (1 sigma), plus the star tracker's 12 arcsec (0.0033 deg)
# about its boresight (body z). 0.05 deg is three times the largest error after settling;
# 100 s leaves 19 s over the measured settling time.
BOUND_DEG = 0.05
SETTLE_S = 100.0


def _example():
    spec = importlib.util.spec_from_file_location(
        "attitude_controller", REPO / "examples" / "attitude_controller.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    init_rclpy()
    tmp = tmp_path_factory.mktemp("closed_loop")
    fast = tmp / "fast.yaml"  # after microsat.yaml: these win
    fast.write_text(yaml.safe_dump({"/**": {"ros__parameters": FAST}}))
    proc = start_sim(tmp, None, extra=["--params-file", str(MICROSAT),
                                       "--params-file", str(fast), "-r", f"__ns:={NS}"])
    try:
        harness = Harness(f"{NS}/attitude_sim")
    except BaseException:
        proc.stop()
        raise
    try:
        yield harness
    finally:
        harness.close()
        assert proc.stop() == 0, proc.output()
        assert "Traceback" not in proc.output()


def test_slew_30_deg_settles_and_holds(sim):
    example = _example()
    from rclpy.parameter import Parameter

    controller = example.AttitudeController(
        namespace=NS, parameter_overrides=[Parameter("control_rate", value=10.0)])
    try:
        assert sim.config.physics_rate == 200.0
        chunk = controller.control_period_ns // sim.step_ns
        assert chunk == 20
        errors = example.run_stepped(controller, sim, DURATION_S, chunk)
    finally:
        controller.destroy_node()
    t0 = errors[0][0]
    assert errors[-1][0] - t0 > DURATION_S - 1.0
    settle = example.settling(errors, BOUND_DEG) - t0
    tail = [e for t, e in errors if t - t0 >= SETTLE_S]
    print(f"below {BOUND_DEG} deg from {settle:.1f} s; after {SETTLE_S:g} s at most "
          f"{max(tail):.4f} deg")
    assert max(e for t, e in errors if t - t0 < 5.0) > 29.0  # it started 30 deg away
    assert settle < SETTLE_S, settle
    assert max(tail) < BOUND_DEG
    assert all(math.isfinite(e) for _, e in errors)
