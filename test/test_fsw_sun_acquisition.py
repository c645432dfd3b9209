"""The magnetic Sun acquisition of ``examples/fsw_ccsds_bdot.py --sun`` over the CCSDS/UDP
bus in lockstep, from a detumbled 3U cubesat (``examples/cubesat_3u_magnetics.yaml`` with
the initial rate of that file scaled to 0.3 deg/s): the flight software hands over to the
Sun acquisition at once (gyro 0x0892 below 0.5 deg/s), reads the six coarse sun sensors
(0x08D0) and the magnetometer in the off window and sends dipoles (fc 4).

Through the node this test covers the first 1800 s (a lockstep second costs ~8 ms of
wall time: the whole acquisition, ~3.8 orbits with the eclipse after it, would take
minutes): the law spins the body up to its 2 deg/s about +X with the other rates kept
below it, and ``--in-process`` (no node) gives the same run bit for bit. The whole
acquisition (+X within 10 deg of the Sun, through the next eclipse) goes over the same
bus in-process in test_fsw_in_process.py. The rates come from the truth packets, none is
given.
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


@pytest.fixture(scope="module")
def node_run(fsw):
    example, link, harness = fsw
    ctl = example.BdotFsw(link, sun=True)
    example.run_lockstep(ctl, example.stepper(harness, example.PERIOD_NS), round(DURATION_S))
    return example, ctl


def test_sun_acquisition_over_ccsds_spins_up_about_plus_x_in_lockstep(node_run):
    _, ctl = node_run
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


def test_the_in_process_lockstep_gives_the_node_s_run_bit_for_bit(node_run):
    """``--in-process`` (the Simulator and its CCSDS port in this process, no node; the
    full-length runs of test_fsw_in_process.py) against the node: the same truth packets,
    modes and commands, bit for bit, over the same 1800 s."""
    example, ctl = node_run
    with example.lockstep_node([str(PARAMS.relative_to(REPO))], "", [
            f"initial_angular_velocity:={INITIAL_OMEGA}"], in_process=True) as (link, sim):
        own = example.BdotFsw(link, sun=True)
        example.run_lockstep(own, example.stepper(sim, example.PERIOD_NS), round(DURATION_S))
    assert len(own.rates) == len(ctl.rates) == round(DURATION_S) + 1
    for (t_a, w_a), (t_b, w_b) in zip(own.rates, ctl.rates, strict=True):
        assert t_a == t_b and w_a.tolist() == w_b.tolist()
    assert [q.tolist() for q in own.attitudes] == [q.tolist() for q in ctl.attitudes]
    assert own.modes == ctl.modes and own.samples_used == ctl.samples_used
    assert own.housekeeping == ctl.housekeeping
