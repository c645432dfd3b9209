"""Rigid body with reaction wheels (core/gyrostat.py, models/reaction_wheels.py; no ROS).

References: conservation of the inertial angular momentum with internal torques only;
the kinetic energy changing by exactly the motor work; closed-form viscous and Coulomb
spin-down; a DOP853 integration of the coupled equations in their block-matrix form
(an independent formulation); the motor limits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.gyrostat import Gyrostat, rk4_step
from sdf_rotation_ros.core.inertia import Inertia, InertiaError
from sdf_rotation_ros.models.gravity_gradient import GravityGradient
from sdf_rotation_ros.models.orbit import CircularOrbit
from sdf_rotation_ros.models.reaction_wheels import MotorLimits, WheelSpec

INERTIA = Inertia.from_values([8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4])
_B = math.radians(54.7356)  # a four-wheel pyramid, each 54.7° from body z
PYRAMID = [(math.sin(_B) * math.cos(k * math.pi / 2), math.sin(_B) * math.sin(k * math.pi / 2),
            math.cos(_B)) for k in range(4)]
J = [0.02, 0.02, 0.025, 0.018]


def _run(body, f, y, dt, steps, t0=0.0):
    out = [list(y)]
    for k in range(steps):
        y = rk4_step(f, t0 + k * dt, y, dt)
        out.append(y)
    return out


def _h_n(body, y):
    return np.array(quat.rotate_body_to_inertial(y[:4], body.momentum_B(y[4:7], y[7:11])))


def test_internal_torques_conserve_the_inertial_momentum_and_do_the_motor_work():
    body = Gyrostat(INERTIA, PYRAMID, J)
    motor = [1e-3, -2e-3, 0.5e-3, 1.5e-3]  # N m, held
    f = body.derivative(motor, (0.0, 0.0, 0.0))
    y0 = [*quat.normalize((0.9, 0.1, -0.3, 0.2)), 0.05, -0.03, 0.02, 10.0, -5.0, 20.0, 0.0,
          0.0, 0.0, 0.0, 0.0]
    traj = _run(body, f, y0, 0.02, 50_000)  # 1000 s
    h0 = _h_n(body, y0)
    drift = max(np.linalg.norm(_h_n(body, y) - h0) for y in traj[::500])
    assert drift / np.linalg.norm(h0) < 1e-10
    yn = traj[-1]
    assert abs(yn[7] - y0[7]) > 10.0  # the wheels did spin up: the test is not vacuous
    e0 = body.kinetic_energy(y0[4:7], y0[7:11])
    e1 = body.kinetic_energy(yn[4:7], yn[7:11])
    # held torques: the motor work is Σ u_i Δθ_i (θ̇ = Ω), integrated with the state
    work = sum(u * (yn[11 + i] - y0[11 + i]) for i, u in enumerate(motor))
    assert e1 - e0 == pytest.approx(work, rel=1e-9)
    assert abs(work) > 0.1 * e0


def test_viscous_friction_spins_a_wheel_down_as_the_closed_form_says():
    iz, j, cv = 6.0, 0.05, 2e-4
    body = Gyrostat(Inertia.from_principal(8.0, 7.0, iz), [(0.0, 0.0, 1.0)], [j], viscous=[cv])
    f = body.derivative([0.0], (0.0, 0.0, 0.0))
    w0 = 300.0
    y = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, w0, 0.0]
    dt, steps = 0.05, 4000  # 200 s
    traj = _run(body, f, y, dt, steps)
    tau = j * (iz - j) / (cv * iz)  # internal friction: the body takes up the momentum
    for k in (1000, 2000, 4000):
        t = k * dt
        assert traj[k][7] == pytest.approx(w0 * math.exp(-t / tau), rel=1e-9)
        assert iz * traj[k][6] + j * traj[k][7] == pytest.approx(j * w0, rel=1e-12)


def test_coulomb_friction_decelerates_linearly_and_stops():
    iz, j, cc = 6.0, 0.05, 1e-3
    body = Gyrostat(Inertia.from_principal(8.0, 7.0, iz), [(0.0, 0.0, 1.0)], [j], coulomb=[cc])
    f = body.derivative([0.0], (0.0, 0.0, 0.0))
    rate = cc * iz / (j * (iz - j))  # rad/s²
    w0, dt = 0.5, 0.01  # stops after 24.8 s
    traj = _run(body, f, [1.0, 0, 0, 0, 0, 0, 0, w0, 0.0], dt, 3000)
    t_stop = w0 / rate
    for k in (100, 200, int(0.9 * t_stop / dt)):
        assert traj[k][7] == pytest.approx(w0 - rate * k * dt, rel=1e-12)
    assert all(abs(y[7]) <= rate * dt for y in traj[int(t_stop / dt) + 2:])


def _reference(inertia, axes, js, motor, cv, tau_ext, y0, t_end, t_eval):
    """The coupled equations as one linear system [[I_B, A J], [J Aᵀ, J]] (ω̇, Ω̇) = rhs."""
    i_b = np.array(inertia.matrix)
    a = np.array(axes).T  # 3 × N
    jd = np.diag(js)
    m = np.block([[i_b, a @ jd], [jd @ a.T, jd]])
    n = len(js)

    def f(t, y):
        q, w, s = y[:4] / np.linalg.norm(y[:4]), y[4:7], y[7:7 + n]
        h = i_b @ w + a @ (np.array(js) * s)
        rhs = np.concatenate([tau_ext(t, q, w) - np.cross(w, h),
                              np.array(motor) - np.array(cv) * s])
        acc = np.linalg.solve(m, rhs)
        q_dot = 0.5 * np.array(quat.multiply(tuple(q), (0.0, *w)))
        return np.concatenate([q_dot, acc, s])

    return solve_ivp(f, (0.0, t_end), y0, method="DOP853", rtol=1e-13, atol=1e-15,
                     t_eval=t_eval)


def test_trajectory_with_wheels_and_gravity_gradient_against_a_high_precision_integration():
    orbit = CircularOrbit(6_878_137.0, inclination=1.2, raan=0.3)
    gg = GravityGradient(orbit, INERTIA)
    motor, cv = [2e-3, -1e-3, 0.0, 1e-3], [1e-5, 2e-5, 0.0, 1e-5]
    body = Gyrostat(INERTIA, PYRAMID, J, viscous=cv)
    f = body.derivative(motor, (1e-4, 0.0, -2e-4), sources=[gg])
    y0 = [*quat.normalize((0.7, 0.2, -0.4, 0.5)), 0.01, -0.02, 0.015, 50.0, -30.0, 0.0, 80.0,
          0, 0, 0, 0]
    dt, steps = 0.01, 20_000  # 200 s at 100 Hz
    traj = _run(body, f, y0, dt, steps)
    ref = _reference(INERTIA, PYRAMID, J, motor, cv,
                     lambda t, q, w: np.array((1e-4, 0.0, -2e-4)) + np.array(
                         gg.torque_B(t, tuple(q), tuple(w))),
                     np.array(y0), steps * dt, [steps * dt])
    assert ref.success
    yr = ref.y[:, -1]
    yn = traj[-1]
    assert quat.angle_between(yn[:4], tuple(yr[:4] / np.linalg.norm(yr[:4]))) < 1e-9
    assert np.abs(np.array(yn[4:7]) - yr[4:7]).max() < 1e-11
    assert np.abs(np.array(yn[7:11]) - yr[7:11]).max() < 1e-9
    assert np.abs(np.array(yn[11:]) - yr[11:]).max() < 1e-7  # wheel angles [rad]
    # the sources' torque matters here: without gravity gradient the result differs
    f_free = body.derivative(motor, (1e-4, 0.0, -2e-4))
    y_free = _run(body, f_free, y0, dt, steps)[-1]
    assert quat.angle_between(y_free[:4], yn[:4]) > 1e-6


def test_motor_limits_clip_and_cut_at_the_speed_limit():
    wheels = [WheelSpec("a", (0, 0, 2.0), 0.02, max_torque=0.01, max_speed=600.0),
              WheelSpec("b", (1.0, 0, 0), 0.02, max_torque=0.01, max_speed=600.0)]
    assert wheels[0].unit_axis_B == (0.0, 0.0, 1.0)
    limits = MotorLimits(wheels)
    assert limits.apply([0.02, -0.005], [0.0, 0.0]) == [0.01, -0.005]
    assert limits.clipped == [1, 0]
    # at the limit: speeding up is cut, braking is allowed
    assert limits.apply([0.005, -0.005], [600.0, 600.0]) == [0.0, -0.005]
    assert limits.apply([-0.005, -0.005], [-600.0, 599.9]) == [0.0, -0.005]
    assert limits.speed_limited == [2, 0]


@pytest.mark.parametrize("bad", [{"axis_B": (0, 0, 0)}, {"spin_inertia": 0.0},
                                 {"max_torque": -1.0}, {"viscous_friction": math.nan},
                                 {"initial_speed": 700.0}])
def test_bad_wheel_parameters_are_refused(bad):
    kw = {"name": "w", "axis_B": (0, 0, 1), "spin_inertia": 0.02, "max_speed": 600.0} | bad
    with pytest.raises(ValueError):
        WheelSpec(**kw)


def test_wheels_too_large_for_the_body_are_refused():
    with pytest.raises(InertiaError):
        Gyrostat(Inertia.from_principal(1.0, 1.0, 1.0), [(0, 0, 1)], [1.0])
