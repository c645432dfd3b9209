"""Devices through the Simulator (issue 12, no ROS): gravity gradient and reaction wheels.

References are independent of the code under test: the pitch-libration closed form, the
LVLH equilibrium, momentum conservation and the motor work, closed-form friction spin-down,
the motor limits' rules counted by hand, and a DOP853 integration (scipy) of the coupled
equations in their block-matrix form with the models' GravityGradient.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from sim_helpers import make_simulator

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.models.gravity_gradient import GravityGradient
from sdf_rotation_ros.models.orbit import CircularOrbit
from sdf_rotation_ros.simulator import Simulator

R_500 = 6_878_137.0
_B = math.radians(54.7356)
PYRAMID = [(math.sin(_B) * math.cos(k * math.pi / 2), math.sin(_B) * math.sin(k * math.pi / 2),
            math.cos(_B)) for k in range(4)]
INERTIA = [8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4]


def wheel_values(names, axes, j, **per_wheel):
    out = {"wheel_names": list(names)}
    for i, n in enumerate(names):
        out[f"wheels.{n}.axis"] = list(axes[i])
        out[f"wheels.{n}.spin_inertia"] = j[i] if isinstance(j, list) else j
        for key, v in per_wheel.items():
            out[f"wheels.{n}.{key}"] = v[i] if isinstance(v, list) else v
    return out


def no_points():
    return {"application_point_names": []}


def orbit_values(inclination=0.0, raan=0.0, u0=0.0, gg=True):
    return {"orbit.radius": R_500, "orbit.inclination": inclination, "orbit.raan": raan,
            "orbit.argument_of_latitude": u0,
            "disturbance_torques": ["gravity_gradient"] if gg else []}


# -- gravity gradient ------------------------------------------------------------------
def lvlh_start(orbit, q_LB=quat.IDENTITY):
    """q_NB and omega_B of a body at q_LB relative to LVLH, at rest in LVLH."""
    q_NB = quat.multiply(orbit.q_NL(0.0), q_LB)
    w_B = quat.rotate_inertial_to_body(q_LB, orbit.omega_LN_L())
    return q_NB, w_B


def start_values(q_NB, w_B):
    return {"initial_orientation": list(quat.to_xyzw(q_NB)),
            "initial_angular_velocity": list(w_B)}


def test_small_pitch_libration_has_the_closed_form_period():
    ix, iy, iz = 4.2, 5.0, 2.8  # Lagrange region: iy > ix > iz (y along -orbit normal)
    orbit = CircularOrbit(R_500, inclination=1.2, raan=0.4, u0=0.3)
    theta0 = 0.01
    q_NB, w_B = lvlh_start(orbit, quat.from_axis_angle((0, 1, 0), theta0))
    sim = make_simulator(0, inertia=[ix, 0, 0, 0, iy, 0, 0, 0, iz], physics_rate=1.0,
                         publish_rate=1.0, **orbit_values(1.2, 0.4, 0.3), **no_points(),
                         **start_values(q_NB, w_B))
    n = orbit.mean_motion
    period = 2 * math.pi / (n * math.sqrt(3 * (ix - iz) / iy))
    samples = sim.step(int(3.3 * period))
    pitch = np.array([2 * math.atan(s.q_LB[2] / s.q_LB[0]) for s in samples])  # q ~ -q
    t = np.array([s.stamp_ns * 1e-9 for s in samples])
    assert abs(pitch).max() == pytest.approx(theta0, rel=1e-3)  # librates, pitch only
    assert max(abs(s.q_LB[1]) + abs(s.q_LB[3]) for s in samples) < 1e-9
    k = np.nonzero((pitch[:-1] > 0) & (pitch[1:] <= 0))[0]  # downward zero crossings
    crossings = t[k] + pitch[k] / (pitch[k] - pitch[k + 1]) * (t[k + 1] - t[k])
    assert len(crossings) >= 3
    measured = np.diff(crossings).mean()
    assert measured == pytest.approx(period, rel=1e-3)
    assert measured != pytest.approx(orbit.period, rel=1e-2)  # not the orbit's own period


def test_lvlh_aligned_body_with_minimum_axis_to_nadir_stays_aligned():
    orbit = CircularOrbit(R_500, inclination=1.7, raan=2.0, u0=-0.5)
    q_NB, w_B = lvlh_start(orbit)
    sim = make_simulator(0, inertia=[4.2, 0, 0, 0, 5.0, 0, 0, 0, 2.8], physics_rate=2.0,
                         publish_rate=0.5, **orbit_values(1.7, 2.0, -0.5), **no_points(),
                         **start_values(q_NB, w_B))
    samples = sim.step(int(2 * orbit.period * 2))  # two orbits at 2 Hz
    worst = max(quat.angle_between(s.q_LB, quat.IDENTITY) for s in samples)
    assert worst < 1e-9
    # the inertial attitude did go round (the test is not vacuous)
    assert quat.angle_between(samples[0].q_NB, samples[len(samples) // 4].q_NB) > 1.0


def test_an_orbit_without_torques_changes_nothing_in_the_dynamics():
    base = dict(inertia=INERTIA, initial_angular_velocity=[0.1, -0.2, 0.05])
    plain = make_simulator(0, **base)
    orbiting = make_simulator(0, **base, **orbit_values(0.5, gg=False))
    a, b = plain.step(500), orbiting.step(500)
    assert [(s.q_NB, s.omega_B) for s in a] == [(s.q_NB, s.omega_B) for s in b]
    assert a[0].q_LB is None and b[0].q_LB is not None and b[0].wheels is None


# -- reaction wheels -------------------------------------------------------------------
def test_internal_torques_conserve_total_momentum_and_do_the_motor_work():
    motor = [1e-3, -2e-3, 0.5e-3, 1.5e-3]
    names = ["rw_a", "rw_b", "rw_c", "rw_d"]
    sim = make_simulator(0, inertia=INERTIA, physics_rate=50.0, publish_rate=0.1,
                         initial_orientation=list(quat.to_xyzw(quat.normalize(
                             (0.9, 0.1, -0.3, 0.2)))),
                         initial_angular_velocity=[0.05, -0.03, 0.02],
                         **wheel_values(names, PYRAMID, [0.02, 0.02, 0.025, 0.018],
                                        initial_speed=[10.0, -5.0, 20.0, 0.0]))
    assert sim.wheel_command(0, "wheels/command", names, motor) is None
    h0 = np.array(sim.angular_momentum_N())
    e0 = sim.kinetic_energy()
    drift = 0.0
    for _ in range(100):  # 1000 s
        sim.step(500)
        drift = max(drift, np.linalg.norm(np.array(sim.angular_momentum_N()) - h0))
    assert drift / np.linalg.norm(h0) < 1e-10
    wheels = sim.wheels()
    assert wheels.torque_Nm == tuple(motor)
    assert abs(wheels.speed_rad_s[0] - 10.0) > 10.0  # the wheels did spin up
    work = sum(u * a for u, a in zip(motor, wheels.angle_rad, strict=True))  # Σ u_i Δθ_i
    assert sim.kinetic_energy() - e0 == pytest.approx(work, rel=1e-9)
    assert abs(work) > 0.1 * e0


def test_viscous_friction_spins_a_wheel_down_as_the_closed_form_says():
    iz, j, cv, w0 = 6.0, 0.05, 2e-4, 300.0
    sim = make_simulator(0, inertia=[8.0, 0, 0, 0, 7.0, 0, 0, 0, iz], physics_rate=20.0,
                         publish_rate=20.0,
                         **wheel_values(["rw"], [(0, 0, 1)], j, viscous_friction=cv,
                                        initial_speed=w0))
    tau = j * (iz - j) / (cv * iz)
    samples = sim.step(4000)  # 200 s
    for k in (1000, 2000, 4000):
        t = k / 20.0
        assert samples[k].wheels.speed_rad_s[0] == pytest.approx(w0 * math.exp(-t / tau),
                                                                 rel=1e-9)
        assert iz * samples[k].omega_B[2] + j * samples[k].wheels.speed_rad_s[0] == \
            pytest.approx(j * w0, rel=1e-12)


def test_torque_clipping_is_counted_per_step_and_exact():
    sim = make_simulator(0, physics_rate=100.0,
                         **wheel_values(["rw"], [(0, 0, 1)], 0.01, max_torque=0.002,
                                        max_speed=100.0))
    sim.wheel_command(0, "wheels/command", ["rw"], [0.005])
    sim.step(37)
    w = sim.wheels()
    assert w.torque_Nm == (0.002,)
    assert sim.snapshot()["rw_torque_clipped"] == 37
    assert sim.snapshot()["rw_speed_limited"] == 0
    # the wheel's angular-momentum change relative to inertial is exactly the torque · t
    h_wheel = 0.01 * (w.speed_rad_s[0] + sim.state()[1][2])
    assert h_wheel == pytest.approx(0.002 * 0.37, rel=1e-12)


def test_at_the_speed_limit_spinning_up_is_cut_and_braking_is_allowed():
    sim = make_simulator(0, physics_rate=100.0,
                         **wheel_values(["rw", "rw2"], [(0, 0, 1), (1, 0, 0)], 0.01,
                                        max_torque=0.01, max_speed=100.0,
                                        initial_speed=[100.0, 0.0]))
    sim.wheel_command(0, "c", ["rw", "rw2"], [0.001, 0.001])
    sim.step(10)
    snap = sim.snapshot()
    assert snap["rw_speed_limited"] >= 1 and snap["rw2_speed_limited"] == 0
    # limits act at a step's start: at most one step's spin-up (u/J dt, plus the body's
    # reaction u/I dt) beyond the limit
    assert sim.wheels().speed_rad_s[0] <= 100.0 + 0.001 / 0.01 * 0.01 * 1.01
    limited = snap["rw_speed_limited"]
    # each limited step applied 0; the others u: the count is exactly the steps at the limit
    speeds = [100.0]
    sim2 = make_simulator(0, physics_rate=100.0,
                          **wheel_values(["rw", "rw2"], [(0, 0, 1), (1, 0, 0)], 0.01,
                                         max_torque=0.01, max_speed=100.0,
                                         initial_speed=[100.0, 0.0]))
    sim2.wheel_command(0, "c", ["rw", "rw2"], [0.001, 0.001])
    hand = 0
    for _ in range(10):
        hand += abs(speeds[-1]) >= 100.0
        sim2.step(1)
        speeds.append(sim2.wheels().speed_rad_s[0])
    assert hand == limited
    sim.wheel_command(sim.time_ns, "c", ["rw"], [-0.001])  # braking
    sim.step(5)
    assert sim.wheels().speed_rad_s[0] < 100.0 - 0.004 and sim.wheels().torque_Nm[0] == -0.001
    assert sim.snapshot()["rw_speed_limited"] == limited


def _one_wheel(**kw):
    return make_simulator(0, physics_rate=100.0, **kw,
                          **wheel_values(["rw_a", "rw_b"], [(0, 0, 1), (0, 1, 0)], 0.01))


def test_wheel_commands_act_from_the_first_step_at_or_after_their_time():
    sim = _one_wheel()
    assert sim.wheel_command(10_500_000, "wheels/command", ["rw_b"], [1e-3]) is None
    torques = []
    for _ in range(4):
        sim.step(1)
        torques.append(sim.wheels().torque_Nm)
    # steps start at 0, 10, 20, 30 ms: the command (10.5 ms) acts from the 20 ms step
    assert torques == [(0.0, 0.0), (0.0, 0.0), (0.0, 1e-3), (0.0, 1e-3)]


def test_a_timed_out_wheel_command_returns_to_zero_torque():
    sim = _one_wheel(command_timeout=0.05)
    sim.wheel_command(0, "wheels/command", ["rw_a", "rw_b"], [1e-3, -1e-3])
    sim.step(5)
    assert sim.wheels().torque_Nm == (1e-3, -1e-3)
    sim.step(1)  # the step at 50 ms: the command is 50 ms old
    assert sim.wheels().torque_Nm == (0.0, 0.0)
    # a newer command for one wheel only keeps the other at 0
    sim.wheel_command(sim.time_ns, "wheels/command", ["rw_a"], [2e-3])
    sim.step(1)
    assert sim.wheels().torque_Nm == (2e-3, 0.0)


def test_wheel_commands_follow_the_stamp_rules():
    sim = _one_wheel(command_timing="stamp")
    assert sim.wheel_command(0, "c", ["rw_a"], [1e-3]).reason == "stamp"
    assert sim.wheel_command(0, "c", ["rw_a"], [1e-3], stamp_ns=30_000_000) is None
    assert sim.wheel_command(0, "c", ["rw_a"], [1e-3], stamp_ns=20_000_000).reason == \
        "stale_stamp"
    assert sim.wheel_command(0, "c", ["rw_a"], [1e-3], stamp_ns=4000 * 10**9).reason == \
        "future_stamp"
    torques = []
    for _ in range(4):
        sim.step(1)
        torques.append(sim.wheels().torque_Nm[0])
    assert torques == [0.0, 0.0, 0.0, 1e-3]


@pytest.mark.parametrize("names, efforts, reason", [
    (["rw_x"], [1e-3], "unknown_wheel"),
    (["rw_a", "rw_b"], [1e-3], "wheel_length_mismatch"),
    (["rw_a", "rw_a"], [1e-3, 1e-3], "duplicate_wheel"),
    (["rw_a"], [math.nan], "non_finite"),
    (["rw_b"], [math.inf], "non_finite"),
])
def test_bad_wheel_commands_are_rejected_counted_and_change_nothing(names, efforts, reason):
    sim = _one_wheel()
    rejection = sim.wheel_command(0, "wheels/command", names, efforts)
    assert rejection.reason == reason and "\n" not in rejection.message
    snap = sim.snapshot()
    assert snap[f"rejected_{reason}"] == 1 and snap["wheel_commands_rejected"] == 1
    sim.step(3)
    assert sim.wheels().torque_Nm == (0.0, 0.0)


def test_reset_restores_the_wheels_and_drops_their_commands_set_state_keeps_them():
    sim = _one_wheel(**{"wheels.rw_a.initial_speed": 5.0})
    sim.wheel_command(0, "c", ["rw_a"], [1e-3])
    first = sim.step(50)
    sim.set_state(quat.IDENTITY, (0.0, 0.0, 0.0))
    assert sim.wheels().speed_rad_s[0] != 5.0  # set_state leaves the wheels as they are
    sim.reset(epoch_ns=0)
    assert sim.wheels().speed_rad_s == (5.0, 0.0) and sim.wheels().angle_rad == (0.0, 0.0)
    sim.wheel_command(0, "c", ["rw_a"], [1e-3])
    again = sim.step(50)
    assert again == first


def test_leaving_the_rate_envelope_with_wheels_stops_at_the_last_good_state():
    sim = _one_wheel(max_angular_velocity=0.5, initial_angular_velocity=[0.0, 0.0, 0.4])
    sim.command(0, "wrench", "", (0, 0, 0), (0, 0, 5.0))
    samples = sim.step(200)
    assert sim.fault is not None and "max_angular_velocity" in sim.fault
    last = sim.state()[1][2]
    assert last <= 0.5 and samples[-1].omega_B[2] == last
    sim.step(10)
    assert sim.state()[1][2] == last


# -- against a high-precision integration ------------------------------------------------
def _reference(inertia, axes, js, motor, tau_ext, y0, t_end):
    """[[I_B, A J], [J Aᵀ, J]] (ω̇, Ω̇) = (τ − ω × H, u): the coupled equations as one linear
    system, integrated with DOP853 at tight tolerances."""
    i_b = np.array(inertia).reshape(3, 3)
    a = np.array(axes).T
    jd = np.diag(js)
    m = np.block([[i_b, a @ jd], [jd @ a.T, jd]])
    n = len(js)

    def f(t, y):
        q, w, s = y[:4] / np.linalg.norm(y[:4]), y[4:7], y[7:7 + n]
        h = i_b @ w + a @ (np.array(js) * s)
        rhs = np.concatenate([tau_ext(t, q) - np.cross(w, h), np.array(motor)])
        acc = np.linalg.solve(m, rhs)
        q_dot = 0.5 * np.array(quat.multiply(tuple(q), (0.0, *w)))
        return np.concatenate([q_dot, acc, s])

    return solve_ivp(f, (0.0, t_end), y0, method="DOP853", rtol=1e-13, atol=1e-15)


def test_gravity_gradient_with_wheels_against_a_high_precision_integration():
    names = ["rw_a", "rw_b", "rw_c", "rw_d"]
    js = [0.02, 0.02, 0.025, 0.018]
    motor = [2e-3, -1e-3, 0.0, 1e-3]
    speeds = [50.0, -30.0, 0.0, 80.0]
    q0 = quat.normalize((0.7, 0.2, -0.4, 0.5))
    w0 = (0.01, -0.02, 0.015)
    orbit = CircularOrbit(R_500, inclination=1.2, raan=0.3, u0=0.7)
    values = default_values()
    values.update(inertia=INERTIA, physics_rate=100.0, publish_rate=1.0,
                  initial_orientation=list(quat.to_xyzw(q0)), initial_angular_velocity=list(w0),
                  **orbit_values(1.2, 0.3, 0.7),
                  **wheel_values(names, PYRAMID, js, initial_speed=speeds))
    cfg = build_config(values)
    sim = Simulator(cfg)
    sim.start(0)
    sim.command(0, "wrench", "", (0, 0, 0), (1e-4, 0.0, -2e-4))
    sim.wheel_command(0, "wheels/command", names, motor)
    t_end = 200.0
    last = sim.step(int(t_end * 100))[-1]
    gg = GravityGradient(orbit, cfg.inertia)
    ref = _reference(INERTIA, PYRAMID, js, motor,
                     lambda t, q: np.array((1e-4, 0.0, -2e-4)) + np.array(
                         gg.torque_B(t, tuple(q), (0.0, 0.0, 0.0))),
                     np.array([*q0, *w0, *speeds, 0, 0, 0, 0], dtype=float), t_end)
    assert ref.success
    yr = ref.y[:, -1]
    assert quat.angle_between(last.q_NB, tuple(yr[:4] / np.linalg.norm(yr[:4]))) < 1e-9
    assert np.abs(np.array(last.omega_B) - yr[4:7]).max() < 1e-11
    assert np.abs(np.array(last.wheels.speed_rad_s) - yr[7:11]).max() < 1e-9
    assert np.abs(np.array(last.wheels.angle_rad) - yr[11:]).max() < 1e-7
    # the gravity gradient matters at this precision: without it the result differs
    values["disturbance_torques"] = []
    free = Simulator(build_config(values))
    free.start(0)
    free.command(0, "wrench", "", (0, 0, 0), (1e-4, 0.0, -2e-4))
    free.wheel_command(0, "wheels/command", names, motor)
    assert quat.angle_between(free.step(int(t_end * 100))[-1].q_NB, last.q_NB) > 1e-6


def test_the_fused_step_equals_the_general_rk4_of_the_gyrostat():
    """Fused (no friction) and general paths (a negligible friction forces the general
    one) agree to rounding over 20 s of GG + wheels + held torques."""
    names = ["rw_a", "rw_b", "rw_c", "rw_d"]
    base = dict(inertia=INERTIA, physics_rate=100.0, publish_rate=1.0,
                initial_angular_velocity=[0.01, -0.02, 0.015], **orbit_values(1.2, 0.3, 0.7))
    runs = []
    for friction in (0.0, 1e-300):
        sim = make_simulator(0, **base, **wheel_values(names, PYRAMID, 0.02,
                                                       initial_speed=[100.0, 0, -50.0, 10.0],
                                                       coulomb_friction=friction))
        sim.wheel_command(0, "c", names, [1e-3, -2e-3, 0.5e-3, 3e-3])
        runs.append(sim.step(2000)[-1])
    a, b = runs
    assert quat.angle_between(a.q_NB, b.q_NB) < 1e-13
    assert np.abs(np.array(a.omega_B) - b.omega_B).max() < 1e-14
    assert np.abs(np.array(a.wheels.speed_rad_s) - b.wheels.speed_rad_s).max() < 1e-10


def test_q_lb_and_omega_dot_with_gravity_gradient_match_the_models():
    """Sample.q_LB against models.orbit.q_LB; Simulator.omega_dot_B (what an IMU reads)
    against the block system solved here with the models' GravityGradient."""
    from sdf_rotation_ros.models.orbit import q_LB

    names = ["rw_a", "rw_b", "rw_c", "rw_d"]
    js = [0.02, 0.02, 0.025, 0.018]
    sim = make_simulator(0, inertia=INERTIA, physics_rate=100.0, publish_rate=10.0,
                         initial_angular_velocity=[0.01, -0.02, 0.015],
                         **orbit_values(1.2, 0.3, 0.7),
                         **wheel_values(names, PYRAMID, js, initial_speed=[50.0, 0, -30.0, 5.0],
                                        viscous_friction=1e-4))
    sim.wheel_command(0, "c", names, [1e-3, -2e-3, 0.0, 5e-4])
    sim.command(0, "wrench", "", (0, 0, 0), (1e-4, 0.0, -2e-4))
    orbit = CircularOrbit(R_500, inclination=1.2, raan=0.3, u0=0.7)
    gg = GravityGradient(orbit, build_config(default_values() | {"inertia": INERTIA}).inertia)
    i_b = np.array(INERTIA).reshape(3, 3)
    a = np.array(PYRAMID).T
    jd = np.diag(js)
    m = np.block([[i_b, a @ jd], [jd @ a.T, jd]])
    for s in sim.step(300)[1:]:
        t = s.stamp_ns * 1e-9
        assert quat.angle_between(s.q_LB, q_LB(orbit, t, s.q_NB)) < 1e-14
    t = sim.physics_steps * 0.01
    q, w = sim.state()
    speeds = np.array(sim.wheels().speed_rad_s)
    h = i_b @ np.array(w) + a @ (np.array(js) * speeds)
    tau = np.array((1e-4, 0.0, -2e-4)) + np.array(gg.torque_B(t, q, w))
    motor = np.array(sim.wheels().torque_Nm) - 1e-4 * speeds
    acc = np.linalg.solve(m, np.concatenate([tau - np.cross(w, h), motor]))
    assert np.abs(np.array(sim.omega_dot_B()) - acc[:3]).max() < 1e-15


def test_results_do_not_depend_on_how_the_steps_are_requested():
    """The same run stepped one step at a time, in random requests and in one request:
    every publication (wheels included) and reading equal bit for bit, through motor
    commands, the speed-limit cut and a set state."""
    import random

    from sdf_rotation_ros.config import load_params_file

    repo = Path(__file__).resolve().parents[1]
    values = load_params_file(str(repo / "config" / "microsat.yaml"))
    values["wheels.rw_b.initial_speed"] = 628.0  # 0.3 rad/s below its limit

    events = {400: ("rw_a", 0.0015), 900: ("rw_b", 0.002), 1500: ("rw_c", -0.001)}

    def run(chunks) -> tuple[list, list]:
        sim = Simulator(build_config(values))
        sim.start(0)
        out, readings = sim.step(0), []
        j = 0
        for n in chunks:
            end = j + n
            while j < end:
                if j in events:  # at the step it acts from, whatever the requests
                    name, u = events[j]
                    assert sim.wheel_command(sim.time_ns, "w", [name], [u]) is None
                    if j == 1500:
                        sim.set_state(sim.state()[0], (0.001, -0.002, 0.0005))
                nxt = min([e for e in events if e > j] + [end])
                out += sim.step(nxt - j)
                readings += sim.take_readings()
                j = nxt
        return out, readings

    rng = random.Random(5)
    total = 2000
    cuts = []
    left = total
    while left:
        cuts.append(min(left, rng.randint(1, 37)))
        left -= cuts[-1]
    one_by_one = run([1] * total)
    assert run(cuts) == one_by_one
    assert run([total]) == one_by_one
    samples = one_by_one[0]
    assert samples[-1].wheels.torque_Nm[1] == 0.0  # rw_b reached its limit: cut
    assert samples[-1].wheels.speed_rad_s[0] != 0.0


# -- random wheel commands never raise (property test, as the wrench commands') -----------
_floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
_names = st.one_of(st.sampled_from(["rw_a", "rw_b", "rw_c", "rw_d"]), st.text(max_size=20))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.lists(_names, max_size=5), st.lists(_floats, max_size=5),
                          st.one_of(st.none(), st.integers(-2**63, 2**63 - 1))),
                min_size=1, max_size=6))
def test_random_wheel_commands_are_applied_or_counted_never_raised(commands):
    from sdf_rotation_ros.config import load_params_file

    repo = Path(__file__).resolve().parents[1]
    values = load_params_file(str(repo / "config" / "microsat.yaml"))
    values["command_timing"] = "stamp"
    sim = Simulator(build_config(values))
    sim.start(0)
    for i, (names, efforts, stamp) in enumerate(commands):
        sim.wheel_command(i * 1_000_000, "wheels/command", names, efforts, stamp_ns=stamp)
    out = sim.step(300)
    c = sim.counters
    assert c["wheel_commands_accepted"] + c["wheel_commands_rejected"] == len(commands)
    for s in out:  # whatever was accepted, the state and the wheels stay finite and bounded
        assert all(math.isfinite(x) for x in (*s.q_NB, *s.omega_B, *s.wheels.speed_rad_s))
        assert all(abs(u) <= 0.002 for u in s.wheels.torque_Nm)  # max_torque holds
    assert sim.fault is None
