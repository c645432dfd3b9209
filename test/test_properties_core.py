"""Property-based tests of the physics core: laws of the model over random bodies.

Hypothesis draws physically valid inertia tensors *with products of inertia*
(``I_B = R diag(I_P) Rᵀ``, principal moments obeying the triangle inequality, scales
1e-3 … 1e4 kg m²), unit attitudes ``q_NB`` (w, x, y, z, body → inertial), body rates
``omega_B`` [rad/s] and held torques ``tau_B`` [N m]; each test states one law of
``../shared/spec/rotational-dynamics.md`` that every such case must obey. Steps are chosen
relative to the body's fastest time-scale: with the triangle inequality every coefficient
``(I_j − I_k)/I_i`` of Euler's equation is at most 1 in size, so ``|ω|`` bounds the rate at
which ``ω`` itself turns, and ``dt·|ω|`` small puts a case in the asymptotic regime.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.inertia import Inertia, InertiaError
from sdf_rotation_ros.core.propagator import Propagator

EPS = float(np.finfo(float).eps)  # 2.2e-16

# Examples per test: the whole file takes ~4 s of CPU on an idle core (budget: 30 s on
# 2 shared cores). RUNS are tests that propagate hundreds to thousands of steps each.
FAST = settings(max_examples=100, deadline=None)
RUNS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --------------------------------------------------------------------------- strategies


def _unit(v: tuple[float, ...]) -> tuple[float, ...]:
    n = math.sqrt(sum(x * x for x in v))
    return tuple(x / n for x in v)


def _not_short(v: tuple[float, ...]) -> bool:
    return sum(x * x for x in v) > 0.01


coords = st.floats(-1.0, 1.0, allow_nan=False)
unit_quaternions = st.tuples(coords, coords, coords, coords).filter(_not_short).map(_unit)
unit_vectors = st.tuples(coords, coords, coords).filter(_not_short).map(_unit)


def rotation_matrix(q_AB: tuple[float, ...]) -> np.ndarray:
    """``R_AB`` with ``v_A = R_AB v_B`` for unit ``q_AB`` (scalar first)."""
    return np.array(quat.to_rotation_matrix(q_AB))


@st.composite
def principal_moments(draw: st.DrawFn, distinct: bool = False) -> np.ndarray:
    """Three principal moments [kg m²] obeying the triangle inequality, in random order.

    Two moments ``lo ≤ hi`` of the unit scale, the third ``hi + f·lo`` with ``f`` in
    [0, 1]: the largest, at most the sum of the other two (``f = 1`` is a flat plate),
    then everything times ``10^s``, ``s`` in [-3, 4]. ``distinct`` keeps the three apart
    (a triaxial body with a clear gap), so torque-free motion is never trivial.
    """
    scale = 10.0 ** draw(st.floats(-3.0, 4.0))
    if distinct:
        lo = draw(st.floats(0.1, 0.45))
        hi = draw(st.floats(0.55, 1.0))
        f = draw(st.floats(0.15, 0.85))
    else:
        lo, hi = sorted((draw(st.floats(0.05, 1.0)), draw(st.floats(0.05, 1.0))))
        f = draw(st.floats(0.0, 1.0))
    moments = [lo * scale, hi * scale, (hi + f * lo) * scale]
    return np.array(draw(st.permutations(moments)))


@st.composite
def bodies(draw: st.DrawFn, distinct: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(I_B, R_BP, moments_P)``: ``I_B = R_BP diag(moments_P) R_BPᵀ``, symmetric exactly.

    ``R_BP`` is a random rotation (so ``I_B`` has products of inertia) or, in some cases,
    the identity (the core's diagonal fast path).
    """
    moments = draw(principal_moments(distinct))
    rotated = draw(st.booleans()) or distinct
    R_BP = rotation_matrix(draw(unit_quaternions)) if rotated else np.eye(3)
    I_B = R_BP @ np.diag(moments) @ R_BP.T
    return 0.5 * (I_B + I_B.T), R_BP, moments


def inertia_of(I_B: np.ndarray) -> Inertia:
    return Inertia.from_matrix(I_B.tolist())


rate_magnitudes = st.floats(-2.0, 2.0).map(lambda s: 10.0**s)  # |ω| 0.01 … 100 rad/s
# 0, or ±(1e-3 … 1): a fraction of a scale, never so small that rounding turns absolute
signed_fractions = st.just(0.0) | st.builds(
    lambda m, s: m * s, st.floats(1e-3, 1.0), st.sampled_from((-1.0, 1.0))
)


@st.composite
def generic_rates_P(draw: st.DrawFn) -> np.ndarray:
    """A principal-axis rate direction with every component at least 0.2 of the largest.

    Away from the principal axes, so torque-free motion is never a steady spin, where
    every scheme is exact and no order can be observed.
    """
    parts = [draw(st.floats(0.2, 1.0)) * draw(st.sampled_from((-1.0, 1.0))) for _ in range(3)]
    return np.array(_unit(tuple(parts)))


# ---------------------------------------------------------------------------- helpers


def energy(I_B: np.ndarray, omega_B: np.ndarray) -> float:
    """``½ ωᵀ I ω`` [J]."""
    return 0.5 * float(omega_B @ I_B @ omega_B)


def run_invariants(
    I_B: np.ndarray, q0: tuple, w0: np.ndarray, dt: float, n: int, every: int,
    integrator: str,
) -> tuple[float, float, float, list[float]]:
    """Torque-free run of ``n·every`` steps: max relative drift of E, |H|, H_N; E samples."""
    prop = Propagator(inertia_of(I_B), q0, tuple(w0), dt=dt, integrator=integrator)
    e0 = prop.kinetic_energy()
    h0 = np.array(prop.angular_momentum_N())
    h0_norm = float(np.linalg.norm(h0))
    d_e = d_h = d_hn = 0.0
    energies = [e0]
    for _ in range(n):
        prop.step(every)
        e = prop.kinetic_energy()
        h = np.array(prop.angular_momentum_N())
        energies.append(e)
        d_e = max(d_e, abs(e - e0) / e0)
        d_h = max(d_h, abs(float(np.linalg.norm(h)) - h0_norm) / h0_norm)
        d_hn = max(d_hn, float(np.linalg.norm(h - h0)) / h0_norm)
    return d_e, d_h, d_hn, energies


# ------------------------------------------------------------------ quaternion algebra


@FAST
@given(unit_quaternions, unit_quaternions, unit_quaternions)
def test_product_is_associative_and_keeps_unit_norm(a, b, c):
    left = quat.multiply(quat.multiply(a, b), c)
    right = quat.multiply(a, quat.multiply(b, c))
    assert np.allclose(left, right, rtol=0, atol=8 * EPS)
    assert abs(quat.norm(left) - 1.0) <= 8 * EPS


@FAST
@given(unit_quaternions, st.floats(1e-3, 1e3))
def test_conjugate_is_the_inverse(q, s):
    assert np.allclose(quat.multiply(q, quat.conjugate(q)), quat.IDENTITY, rtol=0, atol=4 * EPS)
    assert np.allclose(quat.multiply(quat.conjugate(q), q), quat.IDENTITY, rtol=0, atol=4 * EPS)
    # for any norm: q ⊗ q* = (‖q‖², 0, 0, 0)
    p = tuple(s * x for x in q)
    w, x, y, z = quat.multiply(p, quat.conjugate(p))
    assert w == pytest.approx(s * s, rel=4 * EPS)
    assert max(abs(x), abs(y), abs(z)) <= 4 * EPS * s * s


@FAST
@given(unit_quaternions, unit_quaternions, unit_vectors, st.floats(1e-6, 1e6))
def test_rotation_preserves_norms_composes_and_ignores_the_sign(a, b, n, s):
    v = tuple(s * x for x in n)
    va = quat.rotate_body_to_inertial(a, v)
    assert math.hypot(*va) == pytest.approx(s, rel=8 * EPS)
    # the inverse rotation takes it back
    assert np.allclose(quat.rotate_inertial_to_body(a, va), v, rtol=0, atol=8 * EPS * s)
    # q and −q are the same rotation
    minus_a = tuple(-x for x in a)
    assert np.allclose(quat.rotate_body_to_inertial(minus_a, v), va, rtol=0, atol=4 * EPS * s)
    # (a ⊗ b) rotates as a after b: v_N = q_NA ⊗ (q_AB ⊗ v_B ⊗ q_AB*) ⊗ q_NA*
    composed = quat.rotate_body_to_inertial(quat.multiply(a, b), v)
    nested = quat.rotate_body_to_inertial(a, quat.rotate_body_to_inertial(b, v))
    assert np.allclose(composed, nested, rtol=0, atol=16 * EPS * s)
    # the rotation matrix is the same map: v_I = R v_B
    assert np.allclose(rotation_matrix(a) @ np.array(v), va, rtol=0, atol=8 * EPS * s)


@FAST
@given(unit_quaternions)
def test_matrix_and_ros_order_round_trips(q):
    # 16 EPS: the worst of 2e5 random unit quaternions (half with |w| < 1e-6) was 10 EPS,
    # for q = (1.1e-7, 0.577, 0.577, 0.577) hypothesis found det − 1 = −10 EPS
    back = quat.from_rotation_matrix(quat.to_rotation_matrix(q))
    sign = 1.0 if sum(x * y for x, y in zip(back, q, strict=True)) >= 0 else -1.0
    assert np.allclose([sign * x for x in back], q, rtol=0, atol=16 * EPS)
    r = rotation_matrix(q)
    assert np.allclose(r @ r.T, np.eye(3), rtol=0, atol=16 * EPS)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=16 * EPS)
    # ROS order (x, y, z, w) and back: exact, and the scalar goes last
    xyzw = quat.to_xyzw(q)
    assert xyzw == (q[1], q[2], q[3], q[0])
    assert quat.from_xyzw(xyzw) == q
    assert quat.to_xyzw(quat.from_xyzw(xyzw)) == xyzw


@FAST
@given(unit_quaternions, st.floats(1e-6, 1e6))
def test_normalize_is_idempotent_and_keeps_the_direction(q, s):
    p = quat.normalize(tuple(s * x for x in q))
    assert abs(quat.norm(p) - 1.0) <= 2 * EPS
    assert np.allclose(p, q, rtol=0, atol=4 * EPS)
    assert np.allclose(quat.normalize(p), p, rtol=0, atol=2 * EPS)


@FAST
@given(unit_quaternions, unit_vectors, st.floats(0.0, math.pi))
def test_angle_between_is_the_rotation_angle_either_sign(q, axis, angle):
    r = quat.multiply(q, quat.from_axis_angle(axis, angle))
    assert quat.angle_between(q, r) == pytest.approx(angle, abs=32 * EPS)
    assert quat.angle_between(r, q) == pytest.approx(angle, abs=32 * EPS)
    assert quat.angle_between(q, tuple(-x for x in r)) == pytest.approx(angle, abs=32 * EPS)


# --------------------------------------------------------------------- inertia tensors


@FAST
@given(bodies())
def test_every_valid_tensor_is_accepted_with_its_moments_and_inverse(body):
    I_B, _, moments = body
    inertia = inertia_of(I_B)
    scale = float(np.max(moments))
    assert np.allclose(inertia.principal_moments, np.sort(moments), rtol=0, atol=64 * EPS * scale)
    product = np.array(inertia.matrix) @ np.array(inertia.inverse)
    # moments within 1:40, so the inverse is accurate to ~40·eps
    assert np.allclose(product, np.eye(3), rtol=0, atol=1e-13)


@FAST
@given(bodies(), st.sampled_from([(0, 1), (0, 2), (1, 2), (1, 0), (2, 0), (2, 1)]),
       st.floats(-8.0, 0.0), st.sampled_from((-1.0, 1.0)))
def test_asymmetry_beyond_the_tolerance_is_refused(body, ij, log_rel, sign):
    I_B, _, moments = body
    m = I_B.copy()
    m[ij] += sign * 10.0**log_rel * float(np.max(moments))
    with pytest.raises(InertiaError, match="not symmetric"):
        Inertia.from_matrix(m.tolist())


@FAST
@given(bodies(), st.floats(1e-6, 1.0))
def test_a_negative_moment_is_refused(body, rel):
    _, R_BP, moments = body
    k = int(np.argmin(moments))
    bad = moments.copy()
    bad[k] = -rel * float(np.max(moments))
    m = R_BP @ np.diag(bad) @ R_BP.T
    with pytest.raises(InertiaError, match="not positive definite"):
        Inertia.from_matrix((0.5 * (m + m.T)).tolist())


@FAST
@given(bodies(), st.floats(-6.0, 1.0))
def test_breaking_the_triangle_inequality_is_refused(body, log_excess):
    _, R_BP, moments = body
    bad = np.sort(moments)
    bad[2] = (bad[0] + bad[1]) * (1.0 + 10.0**log_excess)
    m = R_BP @ np.diag(bad) @ R_BP.T
    with pytest.raises(InertiaError, match="triangle inequality"):
        Inertia.from_matrix((0.5 * (m + m.T)).tolist())


finite_entries = st.floats(-1e100, 1e100, allow_nan=False, allow_subnormal=False)
any_entries = finite_entries | st.sampled_from((math.nan, math.inf, -math.inf, 0.0))


@settings(max_examples=250, deadline=None)
@given(st.lists(any_entries, min_size=9, max_size=9))
def test_any_nine_numbers_give_a_valid_inertia_or_an_inertia_error(values):
    try:
        inertia = Inertia.from_values(values)
    except InertiaError:
        return
    m = np.array(inertia.matrix)
    inv = np.array(inertia.inverse)
    assert np.all(np.isfinite(m)) and np.all(np.isfinite(inv))
    a, b, c = inertia.principal_moments
    assert 0.0 < a <= b <= c <= (a + b) * (1.0 + 1e-9)


# Entries near the float range made numpy's eigvalsh raise LinAlgError instead of
# InertiaError (issue 6); inertia.py now refuses entries above MAX_ENTRY first.
def test_entries_near_the_float_range_give_an_inertia_error():
    with pytest.raises(InertiaError):
        Inertia.from_matrix([[1e308, 0.0, 0.0], [0.0, 1e308, 0.0], [0.0, 0.0, 1e308]])


# ----------------------------------------------------------------- propagation laws


@st.composite
def torque_runs(draw: st.DrawFn) -> dict:
    """A body, q0, ω0 and a held torque within an envelope of the body's time-scale.

    ``dt = c/|ω0|`` with ``c`` in [0.005, 0.02]; the torque is ``I_B α_B`` with
    ``|α_B| ≤ 0.05 |ω0|²``, so over the 2000-step run (``|ω0|·T`` up to 40 rad) the rate
    at most about triples and ``dt·|ω|`` stays small.
    """
    I_B = draw(bodies())[0]
    w = draw(rate_magnitudes)
    omega0_B = w * np.array(draw(unit_vectors))
    alpha_B = 0.05 * abs(draw(signed_fractions)) * w * w * np.array(draw(unit_vectors))
    return {
        "I_B": I_B,
        "q0": draw(unit_quaternions),
        "omega0_B": omega0_B,
        "tau_B": I_B @ alpha_B,
        "dt": draw(st.floats(0.005, 0.02)) / w,
    }


@RUNS
@given(torque_runs(), st.sampled_from(("rk4", "euler")))
def test_state_stays_finite_and_unit_and_momentum_within_the_torque_bound(run, integrator):
    I_B, tau_B = run["I_B"], run["tau_B"]
    prop = Propagator(inertia_of(I_B), run["q0"], tuple(run["omega0_B"]), dt=run["dt"],
                      integrator=integrator)
    prop.set_torque(tuple(tau_B))
    h0 = float(np.linalg.norm(I_B @ run["omega0_B"]))
    tau = float(np.linalg.norm(tau_B))
    for _ in range(20):
        prop.step(100)
        q, w = prop.state
        assert all(math.isfinite(x) for x in (*q, *w))
        assert abs(prop.norm_error()) <= 2 * EPS  # the integration state, right after a step
        assert abs(quat.norm(q) - 1.0) <= 4 * EPS  # q_NB, mapped back from principal axes
        if integrator == "rk4":
            # d|H|/dt = Hᵀτ/|H| ≤ |τ|: the exact solution obeys |H(t)| ≤ |H0| + |τ| t
            h = float(np.linalg.norm(I_B @ np.array(w)))
            assert h <= (h0 + tau * (prop.t - prop.t0)) * (1.0 + 1e-9)


@st.composite
def torque_free_runs(draw: st.DrawFn) -> dict:
    """A triaxial body tumbling off its axes, torque free, ``dt·|ω0| = c`` in [0.05, 0.1]."""
    I_B, R_BP, _ = draw(bodies(distinct=True))
    w = draw(rate_magnitudes)
    return {
        "I_B": I_B,
        "q0": draw(unit_quaternions),
        "omega0_B": w * (R_BP @ draw(generic_rates_P())),
        "dt": draw(st.floats(0.05, 0.1)) / w,
    }


def observed_orders(run: dict, integrator: str, n: int = 40, every: int = 5, refine: int = 1):
    """Drifts of E, |H|, H_N at dt and dt/2 over the same samples, and log2 of their ratio.

    ``refine`` divides the case's dt (and multiplies the steps) for a scheme that needs a
    smaller step to reach its asymptotic regime over the same time span.
    """
    dt = run["dt"] / refine
    every *= refine
    coarse = run_invariants(run["I_B"], run["q0"], run["omega0_B"], dt, n, every, integrator)
    fine = run_invariants(run["I_B"], run["q0"], run["omega0_B"], 0.5 * dt, n, 2 * every,
                          integrator)
    return coarse, fine, [math.log2(c / f) for c, f in zip(coarse[:3], fine[:3], strict=True)]


@RUNS
@given(torque_free_runs())
def test_rk4_torque_free_drift_of_energy_and_momentum_is_fourth_order(run):
    coarse, fine, orders = observed_orders(run, "rk4")
    assert max(coarse[:3]) < 1e-5, coarse[:3]  # RK4 at dt·|ω| ≤ 0.1 is accurate
    # Halving dt divides the drift by ~16 (order 4); a second- or first-order scheme gives
    # 4 or 2. The order shows where the drift at dt/2 is far above the rounding of its
    # 400 steps (below ~1e-13): always for H_N (≥ 3e-10 on these cases), mostly for E, |H|.
    assert fine[2] > 1e-11, fine
    assert 3.5 <= orders[2] <= 4.5, orders
    for k in (0, 1):
        if fine[k] > 1e-11:
            assert orders[k] >= 3.5, orders


@RUNS
@given(torque_free_runs())
def test_euler_torque_free_drift_is_first_order_and_adds_energy(run):
    # dt·|ω| from 0.005 to 0.01 over the same span: Euler's regime is first order there
    coarse, fine, orders = observed_orders(run, "euler", refine=10)
    assert all(0.95 <= p <= 1.1 for p in orders), orders
    # E_{n+1} − E_n = ½ dt² ω̇ᵀ I ω̇ ≥ 0 exactly for explicit Euler without torque
    for e in (coarse[3], fine[3]):
        steps = np.diff(e)
        assert np.all(steps >= -8 * EPS * e[0]), steps.min()
        assert e[-1] > e[0] * (1.0 + 1e-6)


@st.composite
def frame_changes(draw: st.DrawFn) -> dict:
    """A torqued run, and a constant rotation ``q_BC`` of the body axes (C → B)."""
    run = draw(torque_runs())
    run["q_BC"] = draw(unit_quaternions)
    return run


@RUNS
@given(frame_changes(), st.sampled_from(("rk4", "euler")))
def test_the_same_motion_described_in_rotated_body_axes(run, integrator):
    # The body described in axes C (v_B = R_BC v_C): I_C = R_BCᵀ I_B R_BC, ω_C = R_BCᵀ ω_B,
    # τ_C = R_BCᵀ τ_B, q_NC = q_NB ⊗ q_BC. It is the same motion: the trajectory in C is
    # the trajectory in B seen through the same constant rotation, at every step.
    q_BC = run["q_BC"]
    R_BC = rotation_matrix(q_BC)
    I_B, tau_B, omega0_B = run["I_B"], run["tau_B"], run["omega0_B"]
    I_C = R_BC.T @ I_B @ R_BC
    in_B = Propagator(inertia_of(I_B), run["q0"], tuple(omega0_B), dt=run["dt"],
                      integrator=integrator)
    in_C = Propagator(inertia_of(0.5 * (I_C + I_C.T)), quat.multiply(run["q0"], q_BC),
                      tuple(R_BC.T @ omega0_B), dt=run["dt"], integrator=integrator)
    in_B.set_torque(tuple(tau_B))
    in_C.set_torque(tuple(R_BC.T @ tau_B))
    w_scale = float(np.linalg.norm(omega0_B))
    for _ in range(10):
        in_B.step(25)
        in_C.step(25)
        q_NB, w_B = in_B.state
        q_NC, w_C = in_C.state
        # 250 steps of rounding, |ω| T ≤ 5 rad: measured differences stay below 2e-14
        assert quat.angle_between(quat.multiply(q_NB, q_BC), q_NC) < 1e-12
        assert np.allclose(R_BC @ np.array(w_C), w_B, rtol=0, atol=1e-12 * w_scale)
        assert np.allclose(in_B.angular_momentum_N(), in_C.angular_momentum_N(),
                           rtol=0, atol=1e-12 * float(np.max(I_B)) * w_scale)


@st.composite
def axis_spin_ups(draw: st.DrawFn) -> dict:
    """A torque along principal axis k, the body spinning about that axis (or at rest).

    1000 steps of ``dt = c/w``, ``c`` in [0.001, 0.002], ``|w0| ≤ w``, ``|α| ≤ w²``: the
    body turns at most 4 rad. About the intermediate axis the spin is unstable and
    rounding off the axis grows like ``exp(angle)``: bounding the angle bounds that growth.
    """
    I_B, R_BP, moments = draw(bodies())
    k = draw(st.sampled_from((0, 1, 2)))
    n_B = R_BP[:, k]  # principal axis k in body axes
    w = draw(rate_magnitudes)
    w0 = draw(signed_fractions) * w  # about the axis; 0 is a start from rest
    alpha = draw(signed_fractions) * w * w  # angular acceleration [rad/s²]
    return {
        "I_B": I_B,
        "q0": draw(unit_quaternions),
        "n_B": n_B,
        "w0": w0,
        "alpha": alpha,
        "tau_B": moments[k] * alpha * n_B,
        "dt": draw(st.floats(0.001, 0.002)) / w,
    }


@RUNS
@given(axis_spin_ups(), st.sampled_from(("rk4", "euler")))
def test_torque_about_a_principal_axis_gives_exactly_alpha_t(run, integrator):
    # With ω along principal axis n, ω × Iω = 0: ω(t) = (w0 + α t) n exactly, for either
    # scheme (the increments are exactly α·dt); the axis n is fixed in inertial space, so
    # H_N(t) − H_N(0) = τ_N t with τ_N = R_NB(q0) τ_B constant.
    I_B, n_B, tau_B = run["I_B"], run["n_B"], run["tau_B"]
    prop = Propagator(inertia_of(I_B), run["q0"], tuple(run["w0"] * n_B), dt=run["dt"],
                      integrator=integrator)
    prop.set_torque(tuple(tau_B))
    h0_N = np.array(prop.angular_momentum_N())
    tau_N = np.array(quat.rotate_body_to_inertial(run["q0"], tau_B))
    for _ in range(5):
        prop.step(200)
        t = prop.t - prop.t0
        w_expect = run["w0"] + run["alpha"] * t
        # a sum of n increments rounds by at most ~n·eps of its size (measured: ≤ 430 eps
        # after 1000 steps); a wrong moment, axis or sign is off by O(1)
        tol = (prop.steps + 64) * EPS * (abs(run["w0"]) + abs(run["alpha"]) * t)
        assert np.allclose(prop.omega_B, w_expect * n_B, rtol=0, atol=tol)
        h_N = np.array(prop.angular_momentum_N())
        assert np.allclose(h_N - h0_N, tau_N * t, rtol=0, atol=tol * float(np.max(I_B)))


def textbook_step(integrator: str, I_B: np.ndarray, tau_B: np.ndarray, q: np.ndarray,
                  w: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One step of the spec's scheme, written independently: body axes, full tensor, numpy."""
    I_inv = np.linalg.inv(I_B)

    def f(y: np.ndarray) -> np.ndarray:
        qq, ww = y[:4], y[4:]
        q_dot = 0.5 * np.array(quat.multiply(qq, (0.0, *ww)))  # ½ q ⊗ (0, ω_B)
        w_dot = I_inv @ (tau_B - np.cross(ww, I_B @ ww))  # Euler's equation
        return np.concatenate([q_dot, w_dot])

    y = np.concatenate([q, w])
    if integrator == "euler":
        y1 = y + dt * f(y)
    else:
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        y1 = y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y1[:4] / np.linalg.norm(y1[:4]), y1[4:]


@FAST
@given(torque_runs(), st.sampled_from(("rk4", "euler")), st.floats(1.0, 10.0))
def test_one_step_is_the_textbook_scheme_in_body_axes(run, integrator, longer):
    # The core integrates in principal axes; Euler and RK4 commute with that constant
    # change of variables, so one step equals the scheme applied to (q_NB, ω_B) directly.
    # Catches a scheme of the right order but the wrong stages (e.g. semi-implicit Euler).
    I_B, tau_B = run["I_B"], run["tau_B"]
    dt = run["dt"] * longer  # dt·|ω| up to 0.2: the stages differ visibly
    prop = Propagator(inertia_of(I_B), run["q0"], tuple(run["omega0_B"]), dt=dt,
                      integrator=integrator)
    prop.set_torque(tuple(tau_B))
    q0, w0 = prop.state  # the initial state as the core holds it (normalised)
    prop.step()
    q1, w1 = prop.state
    q_ref, w_ref = textbook_step(integrator, I_B, tau_B, np.array(q0), np.array(w0), dt)
    w_scale = float(np.linalg.norm(w0)) + float(np.linalg.norm(np.linalg.solve(I_B, tau_B))) * dt
    # measured: ≤ 2 eps apart; a different stage is off by ~(dt·|ω|)² or more
    assert np.allclose(q1, q_ref, rtol=0, atol=16 * EPS)
    assert np.allclose(w1, w_ref, rtol=0, atol=16 * EPS * w_scale)
