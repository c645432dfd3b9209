"""The momentum-unloading flight software without ROS (``examples/fsw_ccsds_unloading.py``)
against the node with ``config/microsat.yaml`` + ``examples/microsat_unloading.yaml`` over
the CCSDS/UDP bus, in lockstep (1 s a step): held 45 deg pitched off LVLH by the wheel PD
(tracker 0x08A0, gyro 0x0892, wheels 0x08B0 in; WHEEL_TORQUE out) while the
cross-product law unloads through the magnetorquers (magnetometer 0x08C0 in,
MAGNETORQUER_DIPOLE out).

Over the bus this test covers the first 1200 s (two orbits with and without unloading
take ~7 minutes in lockstep; examples/magnetic_closed_loop.py and test_magnetic_laws.py
assert them in-process): the true pointing error (truth packets) stays below 0.05 deg
after the first minute, and the wheels hold less than 80 % of the momentum the gravity
gradient's secular pitch torque would have put on them without unloading (the closed
form ``3 n² (I_xx − I_zz) sin 45° cos 45° t``, 0.612 of it on rw_b and rw_d). It fails on
a node without magnetorquers (the wheels then follow the closed form) and on the law
turned round (the torquers then load the wheels).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fsw_helpers import MASTER, fsw_node, load_example, run_without_ros
from ros_helpers import init_rclpy

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
PARAMS = REPO / "examples" / "microsat_unloading.yaml"
EXAMPLE = REPO / "examples" / "fsw_ccsds_unloading.py"
NS = "/fsw_unloading_t"
DURATION_S = 1200.0


def test_the_unloading_flight_software_imports_no_ros():
    r = run_without_ros(EXAMPLE)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.fixture(scope="module")
def fsw(tmp_path_factory):
    init_rclpy()
    example = load_example(EXAMPLE)
    with fsw_node(example, tmp_path_factory.mktemp("fsw_unloading"), [MICROSAT, PARAMS], NS,
                  MASTER) as (link, harness):
        yield example, link, harness


def test_unloading_over_ccsds_holds_fine_pointing_and_unloads_in_lockstep(fsw):
    example, link, harness = fsw
    assert harness.config.physics_rate == 10.0
    ctl = example.UnloadingFsw(link)
    example.run_lockstep(ctl, example.stepper(harness, 1_000_000_000), round(DURATION_S))
    t = np.array([e[0] for e in ctl.errors])
    err = np.array([e[1] for e in ctl.errors])
    frac = np.array(ctl.wheel_fraction)
    assert t[-1] - t[0] > DURATION_S - 1.0
    assert np.all(np.isfinite(err))
    n = math.sqrt(example.MU / example.RADIUS ** 3)
    inertia = example.INERTIA
    loaded = (3 * n * n * (inertia[0, 0] - inertia[2, 2]) * 0.5 * 0.6124 * (t[-1] - t[0])
              / (example.J * example.MAX_SPEED))
    print(f"after 60 s at most {err[t - t[0] > 60].max():.4f} deg; wheels "
          f"{100 * frac[-1]:.2f} % at the end, {100 * loaded:.2f} % without unloading")
    assert err[t - t[0] > 60].max() < 0.05
    assert 0.0 < frac[-1] < 0.8 * loaded
    _, errors, _, datagrams, *bad = ctl.housekeeping
    assert errors == 0 and bad == [0] * 5
    assert datagrams >= 2 * (ctl.commands - 2)  # a wheel and a dipole command each second
