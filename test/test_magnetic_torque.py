"""The magnetorquers' torque ``m_B × B_B`` in the one compiled formulation (issue 22):
``GyrostatPropagator.set_dipole`` and its ``field_N`` source (B_N held over each step at
the step's midpoint, rotated with every RK4 stage's own quaternion).

The references are independent of core/formulas.py: hand-computed torques, and
scipy's DOP853 at tight tolerances on the full state (q, ω, wheel speeds) written here
from Euler's equations of a gyrostat, with the field evaluated at the true time.
ROS-free.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sdf_rotation_ros.core import formulas
from sdf_rotation_ros.core.gyrostat import (
    CircularGravityGradient,
    GyrostatPropagator,
    OrbitGravityGradient,
    WheelSet,
)
from sdf_rotation_ros.core.inertia import Inertia

MU = 3.986004418e14  # [m³/s²]
R_ORBIT = 6.9e6  # [m]
N_ORBIT = math.sqrt(MU / R_ORBIT ** 3)  # [rad/s]
B0 = 3.0e-5  # [T] equatorial dipole field at the Earth's surface (rounded)
R_EARTH = 6.371e6  # [m]
INCL = math.radians(97.0)
TILT = math.radians(10.0)

I_B = [[12.0, 0.3, -0.2], [0.3, 9.0, 0.1], [-0.2, 0.1, 7.0]]
AXES = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
J_W = [0.02, 0.02, 0.02]
SPEEDS0 = [30.0, -20.0, 10.0]  # [rad/s] relative to the body
Q0 = (0.9, 0.1, -0.2, 0.3)
W0 = (0.03, -0.02, 0.04)  # [rad/s]
M_B = (4.0, -3.0, 5.0)  # [A m²]


def tilted_dipole_N(t: np.ndarray) -> np.ndarray:
    """B_N [T] (n, 3) of a centred dipole tilted 10° from −z (fixed in N: the Earth's
    rotation left out) at a circular polar orbit's position r̂(t) = cos u P + sin u Q:
    ``B = B0 (R_E/r)³ (3 (m̂·r̂) r̂ − m̂)``. It turns at about twice the orbital rate."""
    t = np.asarray(t, dtype=float)
    u = 0.4 + N_ORBIT * t
    p = np.array([1.0, 0.0, 0.0])
    q = np.array([0.0, math.cos(INCL), math.sin(INCL)])
    r = np.cos(u)[:, None] * p + np.sin(u)[:, None] * q
    m = np.array([math.sin(TILT), 0.0, -math.cos(TILT)])
    k = B0 * (R_EARTH / R_ORBIT) ** 3
    return k * (3.0 * (r @ m)[:, None] * r - m)


def _wheels(speeds=SPEEDS0, n=3) -> WheelSet:
    inf = math.inf
    return WheelSet(AXES[:n], J_W[:n], [inf] * n, [inf] * n, [0.0] * n, [0.0] * n,
                    list(speeds[:n]))


def _prop(dt: float, field=tilted_dipole_N, integrator: str = "rk4", wheels=None,
          q0=Q0, w0=W0) -> GyrostatPropagator:
    return GyrostatPropagator(Inertia.from_matrix(I_B), q0, w0, dt, integrator, 10.0,
                              wheels if wheels is not None else _wheels(), field_N=field)


def _r_nb(q) -> np.ndarray:
    """Rotation matrix body → inertial of the unit quaternion q = (w, x, y, z)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _gyrostat():
    """I_B [kg m²], the wheel axes (rows), their spin inertias J [kg m²] and the 6×6 mass
    matrix of (ω̇, Ω̇) of the free-wheel gyrostat: ``[[I_B, (J a)ᵀ], [J a, diag J]]``."""
    inertia = np.array(I_B)
    a = np.array(AXES)
    jw = np.array(J_W)
    big = np.zeros((6, 6))
    big[:3, :3] = inertia
    big[:3, 3:] = (jw[:, None] * a).T
    big[3:, :3] = jw[:, None] * a
    big[3:, 3:] = np.diag(jw)
    return inertia, a, jw, big


def _reference(t_end: float, m_B=M_B, field=tilted_dipole_N, rtol: float = 1e-13):
    """DOP853 on y = (q, ω, Ω_1..3, ∫ τ_N dt): Euler's equations of the gyrostat with
    free wheels (no motor torque), ``I_B ω̇ + Σ J Ω̇ a = τ − ω × H``,
    ``J (a·ω̇ + Ω̇) = 0``, ``τ_B = m_B × R_NBᵀ B_N(t)``, ``q̇ = ½ q ⊗ (0, ω)``; the last
    three components integrate ``R_NB τ_B`` (= (R_NB m_B) × B_N)."""
    inertia, a, jw, big = _gyrostat()
    m = np.array(m_B)

    def f(t, y):
        q, w, s = y[0:4], y[4:7], y[7:10]
        r = _r_nb(q / np.linalg.norm(q))
        b_b = r.T @ field(np.array([t]))[0]
        tau = np.cross(m, b_b)
        h = inertia @ w + (jw * s) @ a
        rhs = np.concatenate([tau - np.cross(w, h), np.zeros(3)])
        acc = np.linalg.solve(big, rhs)
        qw, qx, qy, qz = q
        wx, wy, wz = w
        qd = 0.5 * np.array([-qx * wx - qy * wy - qz * wz, qw * wx + qy * wz - qz * wy,
                             qw * wy - qx * wz + qz * wx, qw * wz + qx * wy - qy * wx])
        return np.concatenate([qd, acc, r @ tau])

    q0 = np.array(Q0) / np.linalg.norm(Q0)
    y0 = np.concatenate([q0, W0, SPEEDS0, np.zeros(3)])
    sol = solve_ivp(f, (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=1e-15)
    assert sol.success
    return sol.y[:, -1]


def _h_n(q, w, speeds) -> np.ndarray:
    """Total angular momentum R_NB (I_B ω + Σ J Ω a) [N m s], written here."""
    h = np.array(I_B) @ np.array(w) + (np.array(J_W) * np.array(speeds)) @ np.array(AXES)
    return _r_nb(np.array(q) / np.linalg.norm(q)) @ h


# -- the torque itself ------------------------------------------------------------------


def test_the_torque_is_m_cross_b_in_body_axes_by_hand():
    """m along x_B, B along y_B → +z (identity attitude); rotated 90° about z (body x
    = inertial y), B_N along y_N is B_B along +x_B: m along y_B gives −z, along x_B none."""
    assert formulas.magnetic_torque(1.0, 0.0, 0.0, 0.0, 0.0, 2e-5, 0.0, 3.0, 0.0, 0.0
                                    ) == pytest.approx((0.0, 0.0, 6e-5), rel=1e-15, abs=0.0)
    # every component: (1, 2, 3) × (4, 5, 6) = (2·6 − 3·5, 3·4 − 1·6, 1·5 − 2·4)
    assert formulas.magnetic_torque(1.0, 0.0, 0.0, 0.0, 4.0, 5.0, 6.0, 1.0, 2.0, 3.0) == (
        -3.0, 6.0, -3.0)
    c = math.sqrt(0.5)
    tx, ty, tz = formulas.magnetic_torque(c, 0.0, 0.0, c, 0.0, 2e-5, 0.0, 0.0, 3.0, 0.0)
    assert (tx, ty) == pytest.approx((0.0, 0.0), abs=1e-18)
    assert tz == pytest.approx(-6e-5, rel=1e-15)
    tau = formulas.magnetic_torque(c, 0.0, 0.0, c, 0.0, 2e-5, 0.0, 3.0, 0.0, 0.0)
    assert tau == pytest.approx((0.0, 0.0, 0.0), abs=1e-18)


def test_the_propagator_applies_the_dipole_with_the_right_sign():
    """At rest, no wheels, diagonal inertia: ω̇ = I⁻¹ (m × B) now, and one step moves ω
    by it (to the step's own accuracy): m = 2 x_B in B = 3e-5 y_B gives +z."""
    diag = [[10.0, 0.0, 0.0], [0.0, 8.0, 0.0], [0.0, 0.0, 5.0]]
    prop = GyrostatPropagator(Inertia.from_matrix(diag), (1.0, 0.0, 0.0, 0.0),
                              (0.0, 0.0, 0.0), 0.01, "rk4", 10.0, _wheels(n=0),
                              field_N=lambda t: np.tile([0.0, 3e-5, 0.0], (len(t), 1)))
    prop.set_dipole((2.0, 0.0, 0.0))
    assert prop.omega_dot_B() == pytest.approx((0.0, 0.0, 6e-5 / 5.0), rel=1e-15,
                                               abs=1e-25)
    prop.step(1)
    wx, wy, wz = prop.w
    assert wz == pytest.approx(6e-5 / 5.0 * 0.01, rel=1e-9)
    assert abs(wx) < 1e-15 and abs(wy) < 1e-15


def test_a_dipole_without_a_field_or_not_finite_is_refused():
    prop = _prop(0.01, field=None)
    with pytest.raises(ValueError, match="field"):
        prop.set_dipole((1.0, 0.0, 0.0))
    prop.set_dipole((0.0, 0.0, 0.0))  # off: allowed
    prop = _prop(0.01)
    with pytest.raises(ValueError, match="dipole"):
        prop.set_dipole((math.nan, 0.0, 0.0))


def test_a_field_of_the_wrong_shape_is_refused_by_name():
    prop = _prop(0.01, field=lambda t: np.zeros(3))
    prop.set_dipole(M_B)
    with pytest.raises(ValueError, match="field_N"):
        prop.step(5)


# -- against an independent integration ----------------------------------------------------


def test_momentum_change_over_an_orbit_equals_the_integral_of_m_cross_b():
    """One orbit (~95 min) with a constant dipole in a tilted dipole field: the change of
    the total H_N equals ∫ (R_NB m_B) × B_N dt of the independent integration, and the
    state agrees. A sign error (2× the change) or a first-order scheme (Euler, same dt)
    fails the tolerance by orders of magnitude."""
    period = 2.0 * math.pi / N_ORBIT
    dt = 0.05
    steps = int(period / dt)
    t_end = steps * dt
    ref = _reference(t_end)
    dh_ref = ref[10:13]
    assert np.linalg.norm(dh_ref) > 0.05  # the torque matters (H ~ 0.6 N m s)

    def run(integrator: str):
        prop = _prop(dt, integrator=integrator)
        prop.set_dipole(M_B)
        h0 = _h_n(prop.q, prop.w, prop.speeds)
        assert prop.step(steps) == steps
        return prop, _h_n(prop.q, prop.w, prop.speeds) - h0

    prop, dh = run("rk4")
    tol = 1e-7 * np.linalg.norm(dh_ref)
    assert np.linalg.norm(dh - dh_ref) < tol
    # and the propagator's own H_N (its formulas) agrees with the one written here
    assert np.allclose(prop.angular_momentum_N(), _h_n(prop.q, prop.w, prop.speeds),
                       rtol=0, atol=1e-14)
    assert np.linalg.norm(np.array(prop.w) - ref[4:7]) < 1e-8
    assert np.linalg.norm(np.array(prop.speeds) - ref[7:10]) < 1e-6
    _, dh_euler = run("euler")
    assert np.linalg.norm(dh_euler - dh_ref) > 100 * tol
    assert np.linalg.norm(-dh - dh_ref) > 1e6 * tol  # what a sign error would give


def _constant_field(t: np.ndarray) -> np.ndarray:
    return np.tile(tilted_dipole_N(np.array([0.0]))[0], (len(t), 1))


def _errors(field, dts, t_end=400.0, m_B=(40.0, -30.0, 50.0)):
    """State errors (q, ω, wheel speeds) against the reference after ``t_end`` [s] with
    a large dipole (~1e-3 N m: the torque's part of the state is large)."""
    ref = _reference(t_end, m_B=m_B, field=field)
    errs = []
    for dt in dts:
        prop = _prop(dt, field=field)
        prop.set_dipole(m_B)
        steps = round(t_end / dt)
        assert prop.step(steps) == steps
        state = np.concatenate([prop.q, prop.w, prop.speeds])
        errs.append(float(np.linalg.norm(state - ref[0:10])))
    return errs


def test_rk4_with_the_magnetic_torque_converges_at_fourth_order():
    """Constant B_N: halving dt divides the state error by ~16 (the torque's dependence on
    the attitude, m_B × R_BN B_N with each stage's q, keeps RK4's order)."""
    e = _errors(_constant_field, (0.4, 0.2, 0.1))
    r1, r2 = e[0] / e[1], e[1] / e[2]
    assert 14.0 < r1 < 18.5 and 14.0 < r2 < 18.5, (e, r1, r2)


def test_holding_the_midpoint_field_is_second_order_and_negligible_at_1_ms():
    """B_N turning at ~2 n: at large dt the attitude's fourth-order error dominates (ratio
    ~16); at small dt the held field's own second-order term shows (ratio ~4: the midpoint
    rule's (w dt)²/24 and the cross term with the body's rotation, ~w ω dt²/12).
    Extrapolated to dt = 1 ms that term is below 1e-10 of what the torque does to the
    state over the run."""
    e = _errors(tilted_dipole_N, (0.8, 0.4, 0.1, 0.05))
    assert 14.0 < e[0] / e[1] < 19.0, e
    assert 3.5 < e[2] / e[3] < 4.8, e
    effect = np.linalg.norm(np.array(_reference(400.0, m_B=(40.0, -30.0, 50.0))[4:10])
                            - np.array(_reference(400.0, m_B=(0.0, 0.0, 0.0))[4:10]))
    at_1ms = e[3] * (0.001 / 0.05) ** 2
    assert at_1ms < 1e-10 * effect, (at_1ms, effect)


# -- bits ----------------------------------------------------------------------------------


def _run_bits(impl_interpreted: bool, dipole=M_B, field=tilted_dipole_N, split=(700, 1300)):
    prop = _prop(0.001, field=field)
    if impl_interpreted:
        prop._gyro_steps = formulas.gyro_steps
        prop._wheels_now = formulas.wheels_now
        prop._wheel_plan = formulas.wheel_plan
        prop._gyro_omega_dot = formulas.gyro_omega_dot
    prop.set_dipole(dipole)
    prop.set_motor_commands([0.01, -0.02, 0.005])
    for n in split:
        assert prop.step(n) == n
    return np.array([*prop.q, *prop.w, *prop.speeds, *prop.angles, *prop.omega_dot_B()])


def test_compiled_and_interpreted_give_the_same_bits_with_the_dipole():
    a = _run_bits(False)
    b = _run_bits(True)
    assert a.tobytes() == b.tobytes()


def test_the_bits_do_not_depend_on_how_the_steps_are_requested():
    """B_N's midpoint times come from the step index: chunks of one call (2000 steps, the
    field in one vectorised call a FIELD_CHUNK) and of many small calls agree."""
    a = _run_bits(False, split=(2000,))
    b = _run_bits(False, split=(1, 333, 1, 1000, 665))
    assert a.tobytes() == b.tobytes()


def test_no_dipole_is_the_path_without_magnetorquers_bit_for_bit():
    """A zero dipole (the field never evaluated) gives the bits of a propagator without a
    field source: the magnetorquer-free path is today's arithmetic (checked against the
    pre-issue-22 code when this was written: same sha256 of a gyrostat run with gravity
    gradient and wheels, compiled and interpreted)."""
    calls = []

    def counting(t):
        calls.append(len(t))
        return tilted_dipole_N(t)

    a = _run_bits(False, dipole=(0.0, 0.0, 0.0), field=counting)
    b = _run_bits(False, dipole=(0.0, 0.0, 0.0), field=None)
    assert a.tobytes() == b.tobytes()
    assert calls == []
    c = _run_bits(False, dipole=(1e-3, 0.0, 0.0))  # and a dipole does change them
    assert a.tobytes() != c.tobytes()


def test_the_general_path_holds_the_same_midpoint_field():
    """RK4 with a torque source (the general path) and the fused path agree to rounding:
    the same held B_N, the same stage rotations."""

    class Zero:
        name = "zero"

        def torque_B(self, t, q, w):
            return (0.0, 0.0, 0.0)

    fused = _prop(0.01)
    general = GyrostatPropagator(Inertia.from_matrix(I_B), Q0, W0, 0.01, "rk4", 10.0,
                                 _wheels(), sources=[Zero()], field_N=tilted_dipole_N)
    for p in (fused, general):
        p.set_dipole(M_B)
        assert p.step(3000) == 3000
    assert np.allclose(fused.w, general.w, rtol=0, atol=1e-13)
    assert np.allclose(fused.q, general.q, rtol=0, atol=1e-13)
    assert np.allclose(fused.speeds, general.speeds, rtol=0, atol=1e-10)


# -- gravity gradient on an orbit given by its positions (a TLE's, an eccentric one) -------

A_ECC, E_ECC = 8.0e6, 0.1  # [m], [-]: perigee 7200 km, apogee 8800 km


def kepler_positions_N(t: np.ndarray) -> np.ndarray:
    """r_N [m] (n, 3) of a Keplerian ellipse (Newton on Kepler's equation), inclined
    INCL about x, perigee on x at t = 0."""
    t = np.asarray(t, dtype=float)
    n = math.sqrt(MU / A_ECC ** 3)
    m = n * t
    e_anom = m.copy()
    for _ in range(30):
        e_anom = e_anom - (e_anom - E_ECC * np.sin(e_anom) - m) / (1.0 - E_ECC * np.cos(e_anom))
    x = A_ECC * (np.cos(e_anom) - E_ECC)
    y = A_ECC * math.sqrt(1.0 - E_ECC ** 2) * np.sin(e_anom)
    return np.column_stack([x, y * math.cos(INCL), y * math.sin(INCL)])


def _reference_gg(t_end: float, positions, rtol: float = 1e-13):
    """DOP853 on (q, ω, Ω) with ``τ_B = 3 μ/r³ r̂_B × (I_B r̂_B)``, r from ``positions``
    at the true time; the same free-wheel gyrostat as :func:`_reference`."""
    inertia, a, jw, big = _gyrostat()

    def f(t, y):
        q, w, s = y[0:4], y[4:7], y[7:10]
        r_n = positions(np.array([t]))[0]
        rad = np.linalg.norm(r_n)
        r_b = _r_nb(q / np.linalg.norm(q)).T @ (r_n / rad)
        tau = 3.0 * MU / rad ** 3 * np.cross(r_b, inertia @ r_b)
        h = inertia @ w + (jw * s) @ a
        acc = np.linalg.solve(big, np.concatenate([tau - np.cross(w, h), np.zeros(3)]))
        qw, qx, qy, qz = q
        wx, wy, wz = w
        qd = 0.5 * np.array([-qx * wx - qy * wy - qz * wz, qw * wx + qy * wz - qz * wy,
                             qw * wy - qx * wz + qz * wx, qw * wz + qx * wy - qy * wx])
        return np.concatenate([qd, acc])

    y0 = np.concatenate([np.array(Q0) / np.linalg.norm(Q0), W0, SPEEDS0])
    sol = solve_ivp(f, (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=1e-15)
    assert sol.success
    return sol.y[:, -1]


def _gg_prop(dt, gg, integrator="rk4", sources=()):
    return GyrostatPropagator(Inertia.from_matrix(I_B), Q0, W0, dt, integrator, 10.0,
                              _wheels(), gravity_gradient=gg, sources=sources)


def test_gravity_gradient_on_an_eccentric_orbit_against_an_independent_integration():
    """e = 0.1 (3μ/r³ varies by 1.8× along the orbit): the state after 1000 s agrees with
    DOP853 and converges at fourth order (the positions at the three stage times); taking
    the orbit as circular at its semi-major axis does not agree."""
    t_end, dt = 1000.0, 0.1
    ref = _reference_gg(t_end, kepler_positions_N)
    errs = []
    for h in (2 * dt, dt):
        prop = _gg_prop(h, OrbitGravityGradient(MU, kepler_positions_N))
        assert prop.step(round(t_end / h)) == round(t_end / h)
        errs.append(np.linalg.norm(np.concatenate([prop.q, prop.w, prop.speeds]) - ref))
    err = errs[1]
    assert err < 3e-9 and 14.0 < errs[0] / errs[1] < 18.5, errs
    circ = _gg_prop(dt, CircularGravityGradient.of_orbit(MU, A_ECC, INCL, 0.0, 0.0))
    circ.step(10000)
    assert np.linalg.norm(np.array(circ.w) - ref[4:7]) > 1e4 * err
    # the general path (a torque source: stage positions one at a time) agrees
    gen = _gg_prop(dt, OrbitGravityGradient(MU, kepler_positions_N),
                   sources=[_ZeroSource()])
    fused = _gg_prop(dt, OrbitGravityGradient(MU, kepler_positions_N))
    assert gen.step(1500) == fused.step(1500) == 1500
    assert np.linalg.norm(np.array(gen.w) - np.array(fused.w)) < 1e-14


class _ZeroSource:
    name = "zero"

    def torque_B(self, t, q, w):
        return (0.0, 0.0, 0.0)


def test_a_circular_orbit_given_by_positions_matches_the_closed_form():
    """The same circular orbit through OrbitGravityGradient (positions in metres) and
    CircularGravityGradient (closed form): states to rounding, ω̇ now to 1e-15 relative."""
    radius, raan, u0 = 6.9e6, 0.3, 0.2
    closed = CircularGravityGradient.of_orbit(MU, radius, INCL, raan, u0)

    def circle(t):
        u = closed.u0 + closed.n * np.asarray(t)
        return radius * (np.cos(u)[:, None] * np.array(closed.P)
                         + np.sin(u)[:, None] * np.array(closed.Q))

    a = _gg_prop(0.01, closed)
    b = _gg_prop(0.01, OrbitGravityGradient(MU, circle))
    for p in (a, b):
        p.set_motor_commands([0.01, -0.02, 0.0])
        assert p.step(20000) == 20000
    assert np.allclose(a.w, b.w, rtol=0, atol=1e-13)
    assert np.allclose(a.q, b.q, rtol=0, atol=1e-12)
    assert np.allclose(a.omega_dot_B(), b.omega_dot_B(), rtol=1e-12, atol=1e-18)
    assert a.omega_dot_B() != _gg_prop(0.01, None).omega_dot_B()


def test_orbit_positions_of_the_wrong_shape_are_refused_by_name():
    prop = _gg_prop(0.01, OrbitGravityGradient(MU, lambda t: np.zeros((len(t), 2))))
    with pytest.raises(ValueError, match="positions_N"):
        prop.step(3)
