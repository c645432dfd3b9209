"""The propagator against high-precision references, convergence order and invariants.

The references are computed at test time (``reference.py``: DOP853, rtol 1e-13, checked
against closed forms here and against ``../shared`` in ``test_shared_validation.py``).
"""

import math

import numpy as np
import pytest

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.dynamics import RigidBody, make_body_derivative
from sdf_rotation_ros.core.inertia import Inertia
from sdf_rotation_ros.core.propagator import Propagator

from reference import (
    CASES,
    RK4_WHOLE_RUN,
    analytic_reference,
    attitude_errors,
    hp_reference,
    invariants,
    scenario,
)

ANALYTIC = ("s_sanity_spin_z", "a_pure_spin", "b_torque_spinup", "d_axisym_nutation")
TORQUE_FREE_ASYMMETRIC = ("c_dzhanibekov", "f_long_asym")


def run_errors(name, integrator="rk4", dt=None, until=None):
    """Max attitude error and max |Δω| of a run against the hp reference (optionally up to t)."""
    got = np.array(list(scenario(name).run(integrator, dt)))
    ref = hp_reference(name)
    assert got.shape == ref.shape
    assert np.array_equal(got[:, 0], ref[:, 0])  # the very same sample times
    if until is not None:
        keep = ref[:, 0] <= until + 1e-9
        got, ref = got[keep], ref[keep]
    att = attitude_errors(got[:, 1:5], ref[:, 1:5]).max()
    rate = np.linalg.norm(got[:, 5:8] - ref[:, 5:8], axis=1).max()
    return att, rate


def test_every_case_has_its_accuracy_figure():
    assert set(CASES) == set(RK4_WHOLE_RUN)


@pytest.mark.parametrize("name", ANALYTIC)
def test_reference_matches_the_closed_form_solution(name):
    # The reference integrator itself, where the motion has a closed form; the validation
    # README puts the references' mutual agreement below 1e-12 rad.
    ref, exact = hp_reference(name), analytic_reference(name)
    assert exact is not None and exact.shape == ref.shape
    assert np.array_equal(ref[:, 0], exact[:, 0])
    assert attitude_errors(ref[:, 1:5], exact[:, 1:5]).max() < 1e-12
    assert np.abs(ref[:, 5:8] - exact[:, 5:8]).max() < 1e-12


def test_closed_form_sanity_case_ends_where_its_description_says():
    end = analytic_reference("s_sanity_spin_z")[-1]
    assert end[0] == 10.0
    assert np.allclose(end[1:5], [math.cos(0.5), 0, 0, math.sin(0.5)], rtol=0, atol=1e-15)
    assert analytic_reference("c_dzhanibekov") is None  # no closed form claimed for these


@pytest.mark.parametrize("name", TORQUE_FREE_ASYMMETRIC)
def test_reference_conserves_energy_and_inertial_momentum(name):
    # No closed form for the attitude of an asymmetric tumble: check what it must conserve.
    inv = invariants(hp_reference(name), CASES[name]["inertia"])
    assert np.abs(inv[:, 1] / inv[0, 1] - 1).max() < 2e-12
    assert np.linalg.norm(inv[:, 2:5] - inv[0, 2:5], axis=1).max() / inv[0, 5] < 2e-12
    assert np.abs(inv[:, 6]).max() < 1e-11  # not renormalised, and still unit to 1e-11


@pytest.mark.parametrize("name", sorted(RK4_WHOLE_RUN))
def test_rk4_matches_high_precision_reference(name):
    att, rate = run_errors(name)
    att_ref, rate_ref = RK4_WHOLE_RUN[name]
    assert att <= max(3 * att_ref, 1e-12), att
    assert rate <= max(3 * rate_ref, 1e-12), rate


def test_euler_matches_the_framework_baseline_figures():
    # The published Euler figures pin the baseline down: a different scheme misses them.
    att, rate = run_errors("c_dzhanibekov", "euler", until=10.0)
    assert att == pytest.approx(9.1e-2, rel=0.05)
    assert rate == pytest.approx(6.7e-2, rel=0.05)


@pytest.mark.parametrize("integrator, order, tol", [("euler", 1, 0.2), ("rk4", 4, 0.5)])
def test_convergence_order_on_dzhanibekov(integrator, order, tol):
    e1, _ = run_errors("c_dzhanibekov", integrator, dt=0.01, until=10.0)
    e2, _ = run_errors("c_dzhanibekov", integrator, dt=0.005, until=10.0)
    observed = math.log2(e1 / e2)
    assert abs(observed - order) <= tol, observed


def drift(name, integrator):
    """Relative change over the scenario of T, of |H_N| and of the vector H_N."""
    sc = scenario(name)
    prop = Propagator(sc.inertia, sc.q0, sc.w0, dt=sc.dt, integrator=integrator)
    t0, h0 = prop.kinetic_energy(), np.array(prop.angular_momentum_N())
    prop.step(round(sc.duration / sc.dt))
    t1, h1 = prop.kinetic_energy(), np.array(prop.angular_momentum_N())
    n0 = np.linalg.norm(h0)
    return (t1 - t0) / t0, (np.linalg.norm(h1) - n0) / n0, np.linalg.norm(h1 - h0) / n0


@pytest.mark.parametrize(
    "name, vector_tol",
    # The direction of H_N is only as good as the attitude: on the intermediate-axis
    # case RK4 at dt = 0.01 s is 3.2e-8 rad off after 100 s (validation README).
    [("a_pure_spin", 1e-12), ("c_dzhanibekov", 1e-8), ("d_axisym_nutation", 1e-10),
     ("f_long_asym", 1e-11), ("s_sanity_spin_z", 1e-12)],
)
def test_rk4_conserves_energy_and_inertial_momentum_torque_free(name, vector_tol):
    d_energy, d_norm, d_vector = drift(name, "rk4")
    assert abs(d_energy) < 1e-9
    assert abs(d_norm) < 1e-9
    assert d_vector < vector_tol


def test_invariants_match_those_of_the_reference_under_torque():
    name = "e_full_inertia_torque"
    sc = scenario(name)
    inv = invariants(hp_reference(name), CASES[name]["inertia"])
    assert abs(inv[-1, 1] / inv[0, 1] - 1) > 0.1  # the torque changes both: not a trivial check
    prop = Propagator(sc.inertia, sc.q0, sc.w0, dt=sc.dt)
    prop.set_torque(sc.torque)
    for t, energy, hx, hy, hz, *_ in inv[::100]:
        prop.step(round(t / sc.dt) - prop.steps)
        assert prop.kinetic_energy() == pytest.approx(energy, rel=1e-10)
        assert prop.angular_momentum_N() == pytest.approx((hx, hy, hz), rel=1e-10, abs=1e-12)


def test_euler_visibly_gains_energy():
    d_energy, d_norm, _ = drift("c_dzhanibekov", "euler")
    assert d_energy > 0.05  # |ω| grows from 2.00005 to 2.23 in 100 s on this case
    assert d_norm > 0.05


def test_norm_stays_unit_after_every_step():
    sc = scenario("f_long_asym")
    for integrator in ("rk4", "euler"):
        prop = Propagator(sc.inertia, sc.q0, sc.w0, dt=sc.dt, integrator=integrator)
        worst = 0.0
        for _ in range(100_000):
            prop.step()
            worst = max(worst, abs(prop.norm_error()))
        assert worst < 1e-14, (integrator, worst)
        assert abs(quat.norm(prop.q_NB) - 1.0) < 1e-14


def test_principal_axes_model_equals_the_body_frame_equations():
    inertia = Inertia.from_matrix([[12, -1.5, 0.8], [-1.5, 9, -0.6], [0.8, -0.6, 7]])
    body = RigidBody(inertia)
    assert body.q_BP is not None
    f_body = make_body_derivative(inertia)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = quat.normalize(rng.normal(size=4))
        w = tuple(rng.normal(size=3))
        tau = tuple(rng.normal(size=3))
        y = body.to_internal(q, w)
        back_q, back_w = body.from_internal(y)
        assert quat.angle_between(back_q, q) < 1e-14
        assert np.allclose(back_w, w, rtol=0, atol=1e-14)
        # d/dt of (q_NB, ω_B) from the principal model, mapped back, equals the body form
        dy = body.derivative(*y, *body.input_from_torque(tau))
        dq_B = quat.multiply(dy[:4], quat.conjugate(body.q_BP))
        dw_B = quat.rotate_body_to_inertial(body.q_BP, dy[4:])
        expect = f_body(*q, *w, *tau)
        assert np.allclose(dq_B, expect[:4], rtol=0, atol=1e-13)
        assert np.allclose(dw_B, expect[4:], rtol=0, atol=1e-13)


def test_gyroscopic_term_changes_rates_without_torque():
    prop = Propagator(Inertia.from_principal(1, 2, 3), omega0_B=(0.01, 2.0, 0.01), dt=0.01)
    prop.step(1100)  # about one half-period of the intermediate-axis flip
    assert prop.omega_B[1] < 0.0  # the spin about y has flipped sign


def test_constant_torque_about_principal_axis_is_analytic():
    prop = Propagator(Inertia.from_principal(2, 3, 4), dt=0.001)
    prop.set_torque((0.0, 0.0, 0.8))  # alpha = 0.2 rad/s²
    prop.step(5000)
    assert prop.omega_B[2] == pytest.approx(0.2 * 5.0, rel=1e-13)
    angle = quat.angle_between(quat.IDENTITY, prop.q_NB)
    assert angle == pytest.approx(0.5 * 0.2 * 5.0**2, rel=1e-12)
    assert prop.q_NB[3] > 0  # positive torque about z gives positive rotation about z
    assert prop.t == 5.0


def test_reset_returns_to_initial_state_and_zero_torque():
    prop = Propagator(Inertia.from_principal(1, 2, 3), (1, 0, 0, 0), (0.1, 0.2, 0.3))
    prop.set_torque((1, 1, 1))
    prop.step(10)
    prop.reset()
    assert prop.state == ((1.0, 0.0, 0.0, 0.0), (0.1, 0.2, 0.3))
    assert prop.torque_B == (0.0, 0.0, 0.0) and prop.steps == 0
    with pytest.raises(ValueError, match="torque is not finite"):
        prop.set_torque((math.nan, 0, 0))
    assert prop.torque_B == (0.0, 0.0, 0.0)
