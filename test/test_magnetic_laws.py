"""The magnetorquer flight-software laws (``examples/magnetic_laws.py``): each against
its closed form, then in closed loop in-process (``examples/magnetic_closed_loop.py``:
the package's GyrostatPropagator with the IGRF field, gravity gradient, and the
magnetometer and sun sensor models; no ROS, no bus) reaching the figures the docs state:

- Sun acquisition on the 3U cubesat after the detumble: +X within 10 deg of the Sun in
  sunlight from 2.31 orbits (of 5 run), holding through two later eclipses (coast, then
  reacquired), from six coarse sun sensors and the gyro only;
- momentum unloading on the microsat held 45 deg off nadir in LVLH: pointing below
  0.05 deg for two orbits, every wheel below 50 % of max_speed with the cross-product law
  (7.5 % measured) and above it without (59.7 % measured, 50 % from ~1.67 orbits).

The detumble over the bus is test_fsw_bdot.py. Nothing is given to the closed loops but
their initial state: the figures come out of the physics."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import magnetic_closed_loop as loop
import magnetic_laws as laws

RNG = np.random.default_rng(11)
PERIOD = loop.ORBIT.period


# -- the laws against their closed forms ---------------------------------------------------
def test_the_plain_cross_product_law_gives_the_torque_part_normal_to_b():
    for _ in range(20):
        b, tau = RNG.normal(size=3) * 3e-5, RNG.normal(size=3) * 1e-6
        m = laws.weighted_dipole(tau, b, np.eye(3) * 0.7)  # isotropic: the plain law
        u = b / np.linalg.norm(b)
        np.testing.assert_allclose(np.cross(m, b), tau - (tau @ u) * u, atol=1e-18)


def test_the_weighted_law_minimises_the_angular_acceleration_error_over_the_plane():
    inertia = loop.CUBESAT_INERTIA
    inv = np.linalg.inv(inertia)
    for _ in range(10):
        b, tau = RNG.normal(size=3) * 3e-5, RNG.normal(size=3) * 1e-6
        got = np.cross(laws.weighted_dipole(tau, b, inertia), b)
        assert abs(got @ b) < 1e-12 * np.linalg.norm(got) * np.linalg.norm(b)
        u = b / np.linalg.norm(b)
        e1 = np.cross(u, RNG.normal(size=3))
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        # brute force over the plane normal to B: no torque there does better
        best = min(np.linalg.norm(inv @ (x * e1 + y * e2 - tau))
                   for x in np.linspace(-3e-6, 3e-6, 121) for y in np.linspace(-3e-6, 3e-6, 121))
        assert np.linalg.norm(inv @ (got - tau)) <= best + 1e-9


def test_unloading_torque_is_minus_k_times_the_wheel_momentum_normal_to_b():
    for _ in range(20):
        b, h = RNG.normal(size=3) * 3e-5, RNG.normal(size=3) * 1e-2
        m = laws.unloading_dipole(h, b, 1e-3, [1e3] * 3)
        u = b / np.linalg.norm(b)
        np.testing.assert_allclose(np.cross(m, b), -1e-3 * (h - (h @ u) * u), atol=1e-18)
    m = laws.unloading_dipole([0.05, 0.0, 0.0], [0.0, 3e-5, 0.0], 1.0, [5.0, 5.0, 5.0])
    assert np.max(np.abs(m)) == pytest.approx(5.0)  # saturated, direction kept


def test_coarse_sun_vector_is_exact_for_cosine_sensors_and_none_in_the_dark():
    for _ in range(20):
        s = RNG.normal(size=3)
        s /= np.linalg.norm(s)
        out = np.maximum(laws.CSS_NORMALS @ s, 0.0)
        np.testing.assert_allclose(laws.coarse_sun_vector(out), s, atol=1e-15)
    assert laws.coarse_sun_vector(np.zeros(6)) is None


def test_bdot_opposes_the_measured_field_rate_and_is_off_in_the_off_window():
    law = laws.BdotDetumbler([0.2, 0.3, 0.4], 1.0, 0.8)
    law.measure(0.9, [1e-5, 2e-5, -3e-5])
    assert not law.command.any()  # one sample: no rate yet
    law.measure(1.9, [2e-5, 1e-5, -3.5e-5])
    np.testing.assert_array_equal(law.command, [-0.2, 0.3, 0.4])
    assert law.dipole(2.85).tolist() == [0.0, 0.0, 0.0]
    np.testing.assert_array_equal(law.dipole(2.1), law.command)
    law = laws.BdotDetumbler([1.0] * 3, 1.0, 0.8, mode="proportional", gain=2e-3)
    law.measure(0.9, [3e-5, 0.0, 0.0])
    law.measure(1.9, [3e-5, 1e-7, 0.0])
    np.testing.assert_allclose(law.command, [0.0, -2e-3 * 1e-7 / (9e-10 + 1e-14), 0.0])


def test_the_sun_law_is_zero_at_its_equilibrium_and_precesses_towards_the_sun():
    law = laws.SunAcquisition(loop.CUBESAT_INERTIA, loop.CUBESAT_M_MAX, 0.035, 1e-3, 5e-3)
    x = np.array([1.0, 0.0, 0.0])
    assert np.allclose(law.torque(0.035 * x, x), 0.0, atol=1e-20)
    s = np.array([0.8, 0.6, 0.0])
    tau = law.torque(0.035 * x, s)
    assert tau[0] == pytest.approx(0.0, abs=1e-20) and tau[1] > 0.0  # towards +y (the Sun)
    np.testing.assert_allclose(law.torque(0.035 * x, None), 0.0, atol=1e-20)  # eclipse


# -- in closed loop ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def sun_run():
    return loop.run_cubesat(5.0 * PERIOD, True)


def test_sun_acquisition_points_plus_x_within_10_deg_and_holds_through_eclipses(sun_run):
    run = sun_run
    t, angle, lit = np.array(run.t), np.array(run.sun_angle), np.array(run.lit)
    start = t[run.mode.index("sun")]
    assert start < 1.1 * PERIOD  # the detumble handed over (gyro below 0.5 deg/s)
    ok = (angle < 10.0) | (lit < 0.99)
    t_acq = loop.last_crossing(t, ok)
    print(f"sun mode from {start / PERIOD:.2f} orbits; within 10 deg in sunlight from "
          f"{t_acq / PERIOD:.2f} orbits")
    assert t_acq < 3.0 * PERIOD
    # after the acquisition: eclipses came and went, +X within 10 deg at each exit and
    # for the whole sunlit rest (coast, then reacquired)
    dark = lit < 0.5
    entries = np.nonzero(dark[1:] & ~dark[:-1])[0]
    exits = np.nonzero(~dark[1:] & dark[:-1])[0] + 1
    later = [(a, b) for a, b in zip(entries, exits[exits > entries[0]], strict=False)
             if t[a] > t_acq]
    assert len(later) >= 1, "no eclipse after the acquisition"
    for a, b in later:
        assert b - a > 1500  # a real eclipse (~35 min at beta 20 deg)
        assert angle[b] < 10.0, (t[b] / PERIOD, angle[b])
    assert np.max(angle[(t > t_acq) & (lit > 0.99)]) < 10.0
    # spinning about +X at the commanded 2 deg/s, the other rates damped
    w = np.degrees(np.array(run.omega[-1]))
    assert w[0] == pytest.approx(2.0, abs=0.1) and np.all(np.abs(w[1:]) < 0.2)


@pytest.fixture(scope="module")
def unloading_runs():
    return (loop.run_unloading(2.0 * PERIOD, True), loop.run_unloading(2.0 * PERIOD, False))


def test_unloading_keeps_the_wheels_below_half_speed_and_fine_pointing(unloading_runs):
    on, off = unloading_runs
    for run in (on, off):
        assert run.t[-1] > 2.0 * PERIOD - 1.0
        assert np.all(np.isfinite(run.pointing_deg))
        assert np.max(run.pointing_deg[run.t > 60.0]) < 0.05  # held from the first minute
    peak_on, peak_off = on.wheel_fraction.max(), off.wheel_fraction.max()
    t50 = off.t[np.argmax(off.wheel_fraction.max(axis=1) >= 0.5)]
    print(f"max wheel {100 * peak_on:.1f} % with unloading, {100 * peak_off:.1f} % without "
          f"(50 % from {t50 / PERIOD:.2f} orbits)")
    assert peak_on < 0.5
    assert peak_off >= 0.5
    # without unloading the wheels take the gravity gradient's secular pitch momentum:
    # 3 n^2 (I_xx - I_zz) sin 45 cos 45 about y, split 0.612 onto rw_b and rw_d
    n = loop.ORBIT.mean_motion
    inertia = loop.MICROSAT_INERTIA
    rate = 3 * n * n * (inertia[0, 0] - inertia[2, 2]) * 0.5 * 0.6124 / (
        loop.MICROSAT_J * loop.MICROSAT_MAX_SPEED)
    assert peak_off == pytest.approx(rate * off.t[-1], rel=0.1)
    assert math.isfinite(t50)


def test_bdot_in_process_detumbles_within_1_1_orbits_and_stays_for_two():
    run = loop.run_cubesat(2.0 * PERIOD, False)
    t = np.array(run.t)
    w = np.array(run.omega)
    assert math.degrees(np.linalg.norm(w[0])) > 9.0  # it started near 10 deg/s
    t_det = loop.last_crossing(t, np.max(np.abs(w), axis=1) < math.radians(0.5))
    print(f"in-process: below 0.5 deg/s per axis from {t_det / PERIOD:.2f} orbits")
    assert t_det < 1.1 * PERIOD
    # bang-bang: every command component is +-m_max once B-dot has two samples (0 only
    # for an exactly zero rate component)
    d = np.array(run.dipole[2:])
    assert np.all(np.isclose(np.abs(d), 0.2) | (d == 0.0))
