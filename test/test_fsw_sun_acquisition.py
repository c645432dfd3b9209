"""The magnetic Sun acquisition of ``examples/fsw_ccsds_bdot.py --sun`` over the CCSDS/UDP
bus in lockstep, from a detumbled 3U cubesat (``examples/cubesat_3u_magnetics.yaml`` with
the initial rate of that file scaled to 0.3 deg/s): the flight software hands over to the
Sun acquisition at once (gyro 0x0892 below 0.5 deg/s), reads the six coarse sun sensors
(0x08D0) and the magnetometer in the off window and sends dipoles (fc 4).

Over the bus this test covers the first 1800 s (a lockstep second costs ~8 ms of wall
time: the whole acquisition, ~2 orbits, would take minutes): the law spins the body up
to its 2 deg/s about +X with the other rates kept below it. The acquisition itself (+X
within 10 deg of the Sun, through eclipses) is asserted in-process, on the same laws,
by test_magnetic_laws.py. The rates come from the truth packets, none is given.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from fsw_helpers import MASTER, fsw_node, load_example
from ros_helpers import init_rclpy

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "examples" / "cubesat_3u_magnetics.yaml"
EXAMPLE = REPO / "examples" / "fsw_ccsds_bdot.py"
NS = "/fsw_sun_t"
DURATION_S = 1800.0
_W = yaml.safe_load(PARAMS.read_text())["/**"]["ros__parameters"]["initial_angular_velocity"]
INITIAL_OMEGA = [float(v) * math.radians(0.3) / float(np.linalg.norm(_W)) for v in _W]


@pytest.fixture(scope="module")
def fsw(tmp_path_factory):
    init_rclpy()
    example = load_example(EXAMPLE)
    with fsw_node(example, tmp_path_factory.mktemp("fsw_sun"), [PARAMS], NS,
                  {**MASTER, "initial_angular_velocity": INITIAL_OMEGA}) as (link, harness):
        yield example, link, harness


def test_sun_acquisition_over_ccsds_spins_up_about_plus_x_in_lockstep(fsw):
    example, link, harness = fsw
    ctl = example.BdotFsw(link, sun=True)
    example.run_lockstep(ctl, example.stepper(harness, example.PERIOD_NS), round(DURATION_S))
    rates = ctl.rates
    assert math.degrees(np.linalg.norm(rates[0][1])) == pytest.approx(0.3, rel=1e-3)
    assert ctl.modes[:2] == ["detumble", "detumble"] and ctl.modes[5] == "sun"
    assert all(m == "sun" for m in ctl.modes[5:])
    w = np.degrees(np.array([r[1] for r in rates]))
    last = w[-300:]  # the last 300 s
    print(f"last 300 s: omega_x {last[:, 0].min():.2f} .. {last[:, 0].max():.2f} deg/s, "
          f"transverse up to {np.abs(last[:, 1:]).max():.2f} deg/s")
    assert np.all(np.abs(last[:, 0] - 2.0) < 0.3)  # the law's spin rate, 2 deg/s
    assert np.all(np.hypot(last[:, 1], last[:, 2]) < 1.0)
    assert np.all(np.isfinite(w))
    _, err, _, datagrams, *bad = ctl.housekeeping
    assert err == 0 and bad == [0] * 5
    assert ctl.commands - 2 <= datagrams <= ctl.commands
