"""The circular orbit, the LVLH frame and the gravity-gradient torque (models/, no ROS).

References: hand-computed torques; the small-amplitude pitch libration period
2π / (n sqrt(3 (I_x − I_z) / I_y)) (Hughes, ch. 9) from an integration of Euler's equation
with scipy's DOP853 that uses nothing of the core but the torque under test; and a body
aligned with LVLH, minimum axis to nadir, staying aligned.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.inertia import Inertia
from sdf_rotation_ros.models.gravity_gradient import GravityGradient
from sdf_rotation_ros.models.orbit import EARTH_MU, CircularOrbit, q_LB

R_500KM = 6_878_137.0  # Earth's equatorial radius + 500 km [m]


def test_orbit_position_and_lvlh_axes():
    o = CircularOrbit(R_500KM, inclination=math.radians(97.4), raan=0.3, u0=0.2)
    n = math.sqrt(EARTH_MU / R_500KM ** 3)
    assert o.mean_motion == pytest.approx(n, rel=1e-15)
    assert o.period == pytest.approx(5676.98, abs=0.01)  # a 500 km orbit: 94.6 min
    for t in (0.0, 123.4, 2000.0):
        r = np.array(o.position_N(t))
        assert np.linalg.norm(r) == pytest.approx(R_500KM, rel=1e-15)
        # finite-difference velocity is along LVLH x; the orbit normal is -y_L; nadir is z_L
        v = (np.array(o.position_N(t + 1e-3)) - np.array(o.position_N(t - 1e-3))) / 2e-3
        q = o.q_NL(t)
        x_l, y_l, z_l = (np.array(quat.rotate_body_to_inertial(q, e)) for e in np.eye(3))
        assert x_l @ (v / np.linalg.norm(v)) == pytest.approx(1.0, abs=1e-9)
        assert z_l @ (-r / R_500KM) == pytest.approx(1.0, abs=1e-14)
        h = np.cross(r, v)
        assert y_l @ (-h / np.linalg.norm(h)) == pytest.approx(1.0, abs=1e-9)
    # u = u0 + n t: a quarter period later the argument of latitude is 90° on
    assert o.argument_of_latitude(o.period / 4) - o.u0 == pytest.approx(math.pi / 2, rel=1e-15)
    # the equatorial orbit at u = 0, Ω = 0 is on +x, moving along +y
    eq = CircularOrbit(R_500KM)
    assert eq.unit_position_N(0.0) == pytest.approx((1.0, 0.0, 0.0), abs=1e-16)


@pytest.mark.parametrize("bad", [{"radius": 0.0}, {"radius": -1.0}, {"radius": math.inf},
                                 {"radius": 7e6, "mu": 0.0}, {"radius": 7e6, "raan": math.nan},
                                 {"radius": 1e300, "mu": 1e-300}])
def test_orbit_refuses_unusable_parameters(bad):
    with pytest.raises(ValueError):
        CircularOrbit(**bad)


def test_torque_against_hand_computed_values():
    # Body axes = inertial axes, spacecraft on +x: r̂_B = (1, 0, 0): no torque for a diagonal
    # tensor; with I_xy = 0.5: I r̂ = (10, 0.5, 0), r̂ × I r̂ = (0, 0, 0.5), τ = 3n² (0, 0, 0.5).
    o = CircularOrbit(R_500KM)
    k = 3.0 * EARTH_MU / R_500KM ** 3
    diag = GravityGradient(o, Inertia.from_principal(10.0, 20.0, 30.0))
    assert diag.torque_B(0.0, (1.0, 0.0, 0.0, 0.0), (0, 0, 0)) == (0.0, 0.0, 0.0)
    prod = GravityGradient(o, Inertia.from_values([10, 0.5, 0, 0.5, 20, 0, 0, 0, 30]))
    assert prod.torque_B(0.0, (1.0, 0.0, 0.0, 0.0), (0, 0, 0)) == pytest.approx(
        (0.0, 0.0, 0.5 * k), rel=1e-15)
    # Rotated 30° about body z (q_NB): r̂_B = (cos 30°, −sin 30°, 0);
    # τ_z = 3n² (I_y − I_x) r_x r_y = 3n² · 10 · (−sin 30° cos 30°)
    q = quat.from_axis_angle((0, 0, 1), math.radians(30))
    tau = diag.torque_B(0.0, q, (0, 0, 0))
    expected = k * 10.0 * -math.sin(math.radians(30)) * math.cos(math.radians(30))
    assert tau == pytest.approx((0.0, 0.0, expected), rel=1e-14, abs=1e-30)
    assert expected < 0  # the sign: the minimum axis is pulled back to the radial direction


def _integrate(gg: GravityGradient, inertia: Inertia, q0, w0, t_end: float, t_eval):
    """Euler's equation and q̇ = ½ q ⊗ (0, ω) with DOP853; the torque is the model's."""
    i_b = np.array(inertia.matrix)
    i_inv = np.linalg.inv(i_b)

    def f(t, y):
        q, w = y[:4], y[4:]
        tau = np.array(gg.torque_B(t, tuple(q / np.linalg.norm(q)), tuple(w)))
        w_dot = i_inv @ (tau - np.cross(w, i_b @ w))
        q_dot = 0.5 * np.array(quat.multiply(tuple(q), (0.0, *w)))
        return np.concatenate([q_dot, w_dot])

    return solve_ivp(f, (0.0, t_end), np.concatenate([q0, w0]), method="DOP853",
                     rtol=1e-12, atol=1e-14, t_eval=t_eval)


def _lvlh_start(orbit: CircularOrbit, q_LB0):
    """``(q_NB, omega_B)`` of a body at ``q_LB0`` relative to LVLH, turning with LVLH."""
    q_NB = quat.multiply(orbit.q_NL(0.0), q_LB0)
    w_B = quat.rotate_inertial_to_body(q_LB0, orbit.omega_LN_L())  # L axes → B axes
    return np.array(q_NB), np.array(w_B)


def test_small_pitch_libration_has_the_closed_form_period():
    ix, iy, iz = 12.0, 10.0, 6.0  # minimum axis along nadir (z), I_x > I_z: stable in pitch
    inertia = Inertia.from_principal(ix, iy, iz)
    orbit = CircularOrbit(R_500KM, inclination=0.9, raan=0.4)
    gg = GravityGradient(orbit, inertia)
    n = orbit.mean_motion
    period = 2 * math.pi / (n * math.sqrt(3 * (ix - iz) / iy))
    theta0 = math.radians(0.5)  # pitch = rotation about y_L
    q0, w0 = _lvlh_start(orbit, quat.from_axis_angle((0, 1, 0), theta0))
    t = np.linspace(0.0, 3.2 * period, 6001)
    sol = _integrate(gg, inertia, q0, w0, t[-1], t)
    assert sol.success
    pitch = []
    for k in range(len(t)):
        rel = q_LB(orbit, t[k], tuple(sol.y[:4, k] / np.linalg.norm(sol.y[:4, k])))
        s = math.copysign(1.0, rel[0])  # q and -q: the same attitude
        pitch.append(2 * math.atan2(s * rel[2], s * rel[0]))  # small angles: about y_L
    pitch = np.array(pitch)
    assert abs(pitch).max() == pytest.approx(theta0, rel=0.02)  # an oscillation, not a drift
    # downward zero crossings, interpolated: their spacing is the period
    idx = np.nonzero((pitch[:-1] > 0) & (pitch[1:] <= 0))[0]
    crossings = t[idx] + pitch[idx] / (pitch[idx] - pitch[idx + 1]) * (t[idx + 1] - t[idx])
    assert len(crossings) >= 3
    measured = np.diff(crossings).mean()
    assert measured == pytest.approx(period, rel=1e-3)
    # a wrong sign of the torque would make it diverge; a missing factor 3 gives √3 × period
    assert abs(measured - period / math.sqrt(1 / 3)) > 0.1 * period


def test_an_lvlh_aligned_body_with_the_minimum_axis_to_nadir_stays_aligned():
    inertia = Inertia.from_principal(12.0, 10.0, 6.0)
    orbit = CircularOrbit(R_500KM, inclination=1.2)
    gg = GravityGradient(orbit, inertia)
    q0, w0 = _lvlh_start(orbit, (1.0, 0.0, 0.0, 0.0))
    t = np.linspace(0.0, orbit.period, 101)
    sol = _integrate(gg, inertia, q0, w0, t[-1], t)
    worst = max(quat.angle_between(q_LB(orbit, t[k], tuple(sol.y[:4, k])), (1, 0, 0, 0))
                for k in range(len(t)))
    assert worst < 1e-8  # an equilibrium: only the integration error moves it
    # the torque there is zero to rounding
    tau = gg.torque_B(0.0, tuple(q0), tuple(w0))
    assert max(abs(c) for c in tau) < 1e-20
