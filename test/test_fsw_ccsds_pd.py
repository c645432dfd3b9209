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

import importlib.util
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from sdf_rotation_ros.ros.harness import Harness

from ros_helpers import init_rclpy, start_sim

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
EXAMPLE = REPO / "examples" / "fsw_ccsds_pd.py"
NS = "/fsw_ccsds_t"
FAST = {"clock_mode": "master", "start_paused": True, "physics_rate": 200.0,
        "publish_rate": 10.0, "imus": {"imu": {"rate": 100.0}},
        "ccsds_udp": {"enabled": True, "listen_port": 0}}
DURATION_S = 120.0
BOUND_DEG = 0.05
SETTLE_S = 100.0  # 19 s over the settling time measured over ROS (test_closed_loop.py)


def _example():
    spec = importlib.util.spec_from_file_location("fsw_ccsds_pd", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_flight_software_imports_no_ros():
    code = ("import runpy, sys; runpy.run_path(sys.argv[1], run_name='fsw'); "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'sdf_rotation_ros', 'rosidl_runtime_py')); print(bad); "
            "sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code, str(EXAMPLE)], capture_output=True,
                       text=True, timeout=60, check=False)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.fixture(scope="module")
def fsw(tmp_path_factory):
    init_rclpy()
    example = _example()
    link = example.CcsdsLink(("127.0.0.1", 0), ("127.0.0.1", 0))
    tmp = tmp_path_factory.mktemp("fsw_ccsds")
    fast = tmp / "fast.yaml"  # after microsat.yaml: these win
    params = {**FAST, "ccsds_udp": {**FAST["ccsds_udp"], "telemetry_port": link.port}}
    fast.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    proc = start_sim(tmp, None, extra=["--params-file", str(MICROSAT),
                                       "--params-file", str(fast), "-r", f"__ns:={NS}"])
    try:
        harness = Harness(f"{NS}/attitude_sim", states=False)
        m = re.search(r"telecommands on 127\.0\.0\.1:(\d+)", proc.output())
        assert m, proc.output()
        link.command_address = ("127.0.0.1", int(m.group(1)))
    except BaseException:
        proc.stop()
        link.close()
        raise
    try:
        yield example, link, harness
    finally:
        harness.close()
        link.close()
        assert proc.stop() == 0, proc.output()
        assert "Traceback" not in proc.output()


def test_pd_over_ccsds_slews_30_deg_and_holds_in_lockstep(fsw):
    example, link, harness = fsw
    assert harness.config.physics_rate == 200.0
    ctl = example.PdController(link, control_rate_hz=10.0)
    chunk = ctl.period_ns // harness.step_ns
    assert chunk == 20

    def step() -> int:
        harness.step(chunk)
        return harness.time_ns

    example.run_lockstep(ctl, step, round(DURATION_S * 1e9 / ctl.period_ns))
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
