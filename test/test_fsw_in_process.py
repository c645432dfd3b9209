"""The magnetorquer flight software without ROS (``examples/fsw_ccsds_bdot.py --sun``,
``examples/fsw_ccsds_unloading.py``) over the CCSDS/UDP bus in lockstep, at full length:
against the package's Simulator and its CCSDS port in this process (``--in-process``,
``sdf_rotation_ros.buses.lockstep``: the node's packets and telecommand rule without the
node, which test_fsw_sun_acquisition.py shows gives the node's run bit for bit), so that
the whole acquisition and two whole orbits fit in the suite's time. Through the node the
same tests cover the first 1800 s and 1200 s (test_fsw_sun_acquisition.py,
test_fsw_unloading.py).

- Sun acquisition on ``examples/cubesat_3u_magnetics.yaml``, detumbled (0.3 deg/s):
  +X within 10 deg of the Sun in sunlight from 2.32 orbits (measured; asserted within
  2.5), then through the next eclipse (3.32 to 3.68 orbits): it coasts, +X is within
  10 deg at the exit (2.8 deg measured) and for the whole sunlit rest (run: 3.8 orbits).
  The Sun angle comes from the truth packets and the configured ``sun_direction``, the
  eclipse from a cylindrical shadow of the circular orbit computed here (not the
  package's conical model).
- Momentum unloading on ``config/microsat.yaml`` + ``examples/microsat_unloading.yaml``:
  two orbits (11 354 s) of fine pointing below 0.05 deg after the first minute with every
  wheel below 50 % of ``max_speed`` (8.0 % measured). Without the unloading the wheels
  pass 50 % (59.9 % measured over the bus, once; asserted in-process on the same laws by
  test_magnetic_laws.py and against the closed form through the node by
  test_fsw_unloading.py: a second two-orbit run here would cost the suite ~25 s).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from examples_loader import load_example

REPO = Path(__file__).resolve().parents[1]
CUBESAT = REPO / "examples" / "cubesat_3u_magnetics.yaml"
P = yaml.safe_load(CUBESAT.read_text())["/**"]["ros__parameters"]
ORBIT = P["orbit"]
N = math.sqrt(float(ORBIT["gravitational_parameter"]) / ORBIT["radius"] ** 3)
PERIOD = 2.0 * math.pi / N
EARTH_RADIUS_M = 6378137.0
DETUMBLED = [float(v) * math.radians(0.3) / float(np.linalg.norm(P["initial_angular_velocity"]))
             for v in P["initial_angular_velocity"]]


def _x_axis_N(q_wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = q_wxyz
    return np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)])


def _dark(t: np.ndarray, sun_N: np.ndarray) -> np.ndarray:
    """In the Earth's cylindrical shadow on the configured circular orbit."""
    i, raan = ORBIT["inclination"], ORBIT["raan"]
    p = np.array([math.cos(raan), math.sin(raan), 0.0])
    q = np.array([-math.cos(i) * math.sin(raan), math.cos(i) * math.cos(raan), math.sin(i)])
    u = ORBIT["argument_of_latitude"] + N * t
    r = ORBIT["radius"] * (np.cos(u)[:, None] * p + np.sin(u)[:, None] * q)
    along = r @ sun_N
    return (along < 0.0) & (np.linalg.norm(r - along[:, None] * sun_N, axis=1) < EARTH_RADIUS_M)


def test_sun_acquisition_in_process_acquires_and_holds_through_the_next_eclipse():
    example = load_example(REPO / "examples" / "fsw_ccsds_bdot.py")
    with example.lockstep_node([str(CUBESAT.relative_to(REPO))], "", [
            f"initial_angular_velocity:={DETUMBLED}"], in_process=True) as (link, sim):
        ctl = example.BdotFsw(link, sun=True)
        example.run_lockstep(ctl, example.stepper(sim, example.PERIOD_NS), round(3.8 * PERIOD))
        assert sim.dropped_non_finite == 0 and sim.warnings == []
    t = np.array([r[0] for r in ctl.rates])
    sun_N = np.array(P["sun_direction"]) / np.linalg.norm(P["sun_direction"])
    angle = np.degrees(np.arccos(np.clip([_x_axis_N(q) @ sun_N for q in ctl.attitudes],
                                         -1.0, 1.0)))
    dark = _dark(t, sun_N)
    ok = (angle < 10.0) | dark
    t_acq = t[np.nonzero(~ok)[0][-1] + 1]
    exits = np.nonzero(~dark[1:] & dark[:-1])[0] + 1
    entries = np.nonzero(dark[1:] & ~dark[:-1])[0]
    print(f"within 10 deg in sunlight from {t_acq / PERIOD:.3f} orbits; eclipse "
          f"{t[entries[-1]] / PERIOD:.3f}-{t[exits[-1]] / PERIOD:.3f}, +X at its exit "
          f"{angle[exits[-1]]:.2f} deg")
    assert ctl.modes[5] == "sun" and all(m == "sun" for m in ctl.modes[5:])
    assert t_acq < 2.5 * PERIOD
    # an eclipse after the acquisition, coasted through: +X within 10 deg at its exit
    # and for the whole sunlit rest of the run
    later = [(a, b) for a, b in zip(entries, exits[exits > entries[0]], strict=False)
             if t[a] > t_acq + 60.0]
    assert len(later) == 1 and later[0][1] - later[0][0] > 1500  # ~35 min at beta 20 deg
    b = later[0][1]
    assert angle[b] < 10.0 and t[-1] - t[b] > 300.0
    assert np.max(angle[b:]) < 10.0
    w = np.degrees(ctl.rates[-1][1])
    assert w[0] == pytest.approx(2.0, abs=0.1) and np.all(np.abs(w[1:]) < 0.5)
    _, err, _, datagrams, *bad = ctl.housekeeping
    assert err == 0 and bad == [0] * 5
    assert ctl.commands - 2 <= datagrams <= ctl.commands


def test_unloading_in_process_over_two_orbits():
    example = load_example(REPO / "examples" / "fsw_ccsds_unloading.py")
    orbit = 2.0 * math.pi * math.sqrt(example.RADIUS ** 3 / example.MU)
    with example.lockstep_node(["config/microsat.yaml", "examples/microsat_unloading.yaml"],
                              "", in_process=True) as (link, sim):
        assert sim.config.physics_rate == 10.0
        ctl = example.UnloadingFsw(link)
        example.run_lockstep(ctl, example.stepper(sim, 1_000_000_000), math.ceil(2 * orbit))
        assert sim.dropped_non_finite == 0 and sim.warnings == []
    t = np.array([e[0] for e in ctl.errors])
    err = np.array([e[1] for e in ctl.errors])
    frac = np.array(ctl.wheel_fraction)
    assert t[-1] - t[0] >= 2 * orbit - 1.0 and np.all(np.isfinite(err))
    print(f"unloading: after 60 s at most {err[t - t[0] > 60].max():.4f} deg; "
          f"wheels at most {100 * frac.max():.2f} % of max_speed")
    assert err[t - t[0] > 60].max() < 0.05
    assert frac.max() < 0.5
    _, errors, _, datagrams, *bad = ctl.housekeeping
    assert errors == 0 and bad == [0] * 5
    assert datagrams >= 2 * (ctl.commands - 2)  # a wheel and a dipole command each second
