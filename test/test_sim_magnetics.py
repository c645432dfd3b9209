"""Issue 22's devices through the Simulator (no ROS): magnetorquer commands (the wheels'
rules), their torque against m × B by hand, magnetometers and sun sensors against the
Environment's truth evaluated here with numpy, the star tracker's Earth exclusion, a TLE
orbit (gravity gradient, LVLH against the scalar TleOrbit.q_NL), reset reseeding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_helpers import make_simulator

from sdf_rotation_ros.config import ConfigError, build_config, default_values
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.models.orbit import EARTH_MU
from sdf_rotation_ros.models.reaction_wheels import q_BW
from sdf_rotation_ros.simulator import (
    MagnetometerReading,
    Simulator,
    StarTrackerReading,
    SunSensorReading,
)

R_500 = 6_878_137.0
INERTIA = [8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4]
TOPIC = "magnetorquers/command"
Q_BS = quat.normalize((0.9, 0.2, -0.3, 0.1))  # a sensor mount, sensor → body
TLE = ["1 25544U 98067A   19343.69339541  .00001764  00000-0  38792-4 0  9991",
       "2 25544  51.6439 211.2001 0007417  17.6667  85.6398 15.50103472202482"]
TLE_EPOCH = "2019-12-09T17:00:00Z"


def torquers(max_dipole=1.0):
    out = {"magnetorquer_names": ["mtq_x", "mtq_y", "mtq_z"]}
    for n, a in zip(out["magnetorquer_names"], np.eye(3).tolist(), strict=True):
        out[f"magnetorquers.{n}.axis"] = a
        out[f"magnetorquers.{n}.max_dipole"] = max_dipole
    return out


def base(**kw):
    v = {"application_point_names": [], "inertia": INERTIA, "orbit.radius": R_500,
         "orbit.inclination": 1.2, "orbit.raan": 0.3, "magnetic_field.model": "dipole",
         "epoch": "2027-03-20T12:00:00Z"}
    v.update(kw)
    return v


def sim_of(**kw) -> Simulator:
    return make_simulator(0, **base(**kw))


def r_BN(q):
    return np.array(quat.to_rotation_matrix(q)).T


# -- magnetorquer commands ----------------------------------------------------------------
def test_magnetorquer_commands_act_from_the_first_step_at_or_after_their_time():
    sim = sim_of(physics_rate=100.0, publish_rate=100.0, **torquers())
    assert sim.magnetorquer_command(10_500_000, TOPIC, ["mtq_y"], [0.25]) is None
    dip = [s.magnetorquers.dipole_Am2 for s in sim.step(4)]
    # publications 0..4 carry the dipole of the step that ended there: the command
    # (10.5 ms) acts from the step starting at 20 ms, so from publication 3 (30 ms) on
    assert dip == [(0.0, 0.0, 0.0)] * 3 + [(0.0, 0.25, 0.0)] * 2
    assert sim.snapshot()["magnetorquer_commands_accepted"] == 1


def test_a_timed_out_magnetorquer_command_returns_to_zero_and_the_others_hold():
    sim = sim_of(physics_rate=100.0, command_timeout=0.05, **torquers())
    sim.magnetorquer_command(0, TOPIC, ["mtq_x", "mtq_z"], [0.5, -0.5])
    sim.step(5)
    assert sim.magnetorquers().dipole_Am2 == (0.5, 0.0, -0.5)
    sim.step(1)
    assert sim.magnetorquers().dipole_Am2 == (0.0, 0.0, 0.0)
    sim.magnetorquer_command(sim.time_ns, TOPIC, ["mtq_y"], [0.1])
    sim.step(1)
    assert sim.magnetorquers().dipole_Am2 == (0.0, 0.1, 0.0)


def test_magnetorquer_commands_follow_the_stamp_rules():
    sim = sim_of(physics_rate=100.0, command_timing="stamp", **torquers())
    assert sim.magnetorquer_command(0, "c", ["mtq_x"], [0.1]).reason == "stamp"
    assert sim.magnetorquer_command(0, "c", ["mtq_x"], [0.1], stamp_ns=30_000_000) is None
    assert sim.magnetorquer_command(0, "c", ["mtq_x"], [0.1], stamp_ns=20_000_000).reason \
        == "stale_stamp"
    assert sim.magnetorquer_command(0, "c", ["mtq_x"], [0.1], stamp_ns=4000 * 10**9).reason \
        == "future_stamp"
    out = []
    for _ in range(4):
        sim.step(1)
        out.append(sim.magnetorquers().dipole_Am2[0])
    assert out == [0.0, 0.0, 0.0, 0.1]


@pytest.mark.parametrize("names, dipoles, reason", [
    (["mtq_w"], [0.1], "unknown_magnetorquer"),
    (["mtq_x", "mtq_y"], [0.1], "magnetorquer_length_mismatch"),
    (["mtq_x", "mtq_x"], [0.1, 0.1], "duplicate_magnetorquer"),
    (["mtq_x"], [math.nan], "non_finite"),
    (["mtq_y"], [-math.inf], "non_finite"),
    (["mtq_y"], ["a"], "non_finite"),
])
def test_bad_magnetorquer_commands_are_rejected_counted_and_change_nothing(names, dipoles,
                                                                          reason):
    sim = sim_of(**torquers())
    rejection = sim.magnetorquer_command(0, TOPIC, names, dipoles)
    assert rejection.reason == reason and "\n" not in rejection.message
    assert "magnetorquer" in rejection.message
    snap = sim.snapshot()
    assert snap[f"rejected_{reason}"] == 1 and snap["magnetorquer_commands_rejected"] == 1
    assert "wheel_commands_rejected" not in snap
    sim.step(3)
    assert sim.magnetorquers().dipole_Am2 == (0.0, 0.0, 0.0)


def test_a_full_queue_rejects_magnetorquer_commands():
    sim = sim_of(**torquers())
    queue = sim._devices.magnetorquer_commands
    queue.max_pending = 2
    assert sim.magnetorquer_command(10**9, TOPIC, ["mtq_x", "mtq_y"], [0.1, 0.1]) is None
    assert sim.magnetorquer_command(2 * 10**9, TOPIC, ["mtq_z"], [0.1]).reason == "queue_full"


def test_dipoles_beyond_max_dipole_are_clipped_and_counted_per_torquer():
    sim = sim_of(**torquers(max_dipole=0.2))
    sim.magnetorquer_command(0, TOPIC, ["mtq_x", "mtq_y", "mtq_z"], [0.5, -0.1, -3.0])
    sim.step(2)
    assert sim.magnetorquers().dipole_Am2 == (0.2, -0.1, -0.2)
    assert sim.held_dipole_commands == (0.5, -0.1, -3.0)
    snap = sim.snapshot()
    assert (snap["mtq_x_dipole_clipped"], snap["mtq_y_dipole_clipped"],
            snap["mtq_z_dipole_clipped"]) == (1, 0, 1)
    np.testing.assert_array_equal(sim._propagator.dipole_B, (0.2, -0.1, -0.2))


def test_reset_drops_magnetorquer_commands_start_keeps_them():
    sim = sim_of(**torquers())
    sim.magnetorquer_command(0, TOPIC, ["mtq_x"], [0.3])
    sim.step(3)
    sim.reset()
    sim.step(3)
    assert sim.magnetorquers().dipole_Am2 == (0.0, 0.0, 0.0)
    sim2 = make_simulator(0, **base(**torquers()))
    sim2.magnetorquer_command(0, TOPIC, ["mtq_x"], [0.3])
    sim2.start(0)  # keeps commands
    sim2.step(2)
    assert sim2.magnetorquers().dipole_Am2 == (0.3, 0.0, 0.0)


def test_magnetorquers_make_the_body_a_gyrostat():
    cfg = build_config({**default_values(), **base(**torquers())})
    assert cfg.has_dynamics_devices and not cfg.wheels and not cfg.disturbance_torques


def test_the_torque_m_cross_b_changes_omega_as_computed_by_hand():
    """ω from rest over 2 s with a held dipole: Δω = I⁻¹ ∫ m × R_BN B_N dt to first order
    (q turns by ~1e-5 rad, ω × Iω ~ 1e-10 of it); B_N from the Environment on a fine grid,
    integrated by Simpson's rule here."""
    sim = sim_of(physics_rate=200.0, **torquers(max_dipole=2.0))
    m = np.array([0.7, -1.1, 1.6])
    sim.magnetorquer_command(0, TOPIC, ["mtq_x", "mtq_y", "mtq_z"], m.tolist())
    q0, w0 = sim.state()
    sim.step(400)
    w1 = np.array(sim.state()[1])
    t = np.linspace(0.0, 2.0, 401)
    b_B = sim.environment.b_N(t) @ r_BN(q0).T
    tau = np.cross(m, b_B)
    h = t[1] - t[0]
    integral = h / 3 * (tau[0] + tau[-1] + 4 * tau[1:-1:2].sum(0) + 2 * tau[2:-1:2].sum(0))
    expected = np.linalg.solve(np.array(INERTIA).reshape(3, 3), integral)
    assert np.linalg.norm(expected) > 1e-6  # a torque of ~3e-5 N m acted
    np.testing.assert_allclose(w1 - np.array(w0), expected, rtol=1e-4,
                               atol=1e-4 * np.linalg.norm(expected))


# -- magnetometers --------------------------------------------------------------------------
def mag_values(name="mag", rate=50.0, **kw):
    out = {"magnetometer_names": [name], f"magnetometers.{name}.rate": rate,
           f"magnetometers.{name}.orientation": list(quat.to_xyzw(Q_BS))}
    out.update({f"magnetometers.{name}.{k}": v for k, v in kw.items()})
    return out


def test_zero_noise_magnetometer_reads_r_sb_r_bn_b_n_with_the_torquer_coupling():
    coupling = [1e-7, 0.0, -2e-7, 0.0, 3e-7, 0.0, 5e-8, 5e-8, 0.0]
    sim = sim_of(publish_rate=50.0, initial_angular_velocity=[0.05, -0.1, 0.2],
                 **torquers(), **mag_values(torquer_coupling=coupling))
    samples = sim.step(60)  # 1 kHz physics, 50 Hz both
    sim.magnetorquer_command(sim.time_ns, TOPIC, ["mtq_x", "mtq_y"], [0.4, -0.8])
    samples += sim.step(40)
    readings = [r for r in sim.take_readings() if isinstance(r, MagnetometerReading)]
    assert [r.stamp_ns for r in readings] == [s.stamp_ns for s in samples]
    c = np.array(coupling).reshape(3, 3)
    r_sb = np.array(quat.to_rotation_matrix(Q_BS)).T
    for s, r in zip(samples, readings, strict=True):
        b_N = sim.environment.b_N(s.stamp_ns / 1e9)[0]
        m = np.array(s.magnetorquers.dipole_Am2)
        want = r_sb @ r_BN(s.q_NB) @ b_N + c @ m
        np.testing.assert_allclose(r.b_S, want, rtol=0, atol=1e-16)
    assert any(s.magnetorquers.dipole_Am2 != (0.0, 0.0, 0.0) for s in samples)
    assert sim.snapshot()["mag_samples"] == 6


def test_magnetometer_saturation_is_counted():
    sim = sim_of(**mag_values(rate=10.0, range=1e-6))  # |B| ~ 2e-5 T at 500 km
    sim.step(1000)
    sim.take_readings()
    snap = sim.snapshot()
    assert snap["mag_samples"] == 11 and snap["mag_saturated"] == 11


# -- sun sensors ----------------------------------------------------------------------------
def sun_values(*specs):
    out = {"sun_sensor_names": [s[0] for s in specs]}
    for name, kind, q, kw in specs:
        p = f"sun_sensors.{name}"
        out.update({f"{p}.type": kind, f"{p}.rate": 10.0,
                    f"{p}.orientation": list(quat.to_xyzw(q))})
        out.update({f"{p}.{k}": v for k, v in kw.items()})
    return out


def test_coarse_sun_sensor_is_scale_cos_theta_times_illumination():
    """Over an orbit with an eclipse (ephemeris Sun, 500 km, i = 1.2 rad), each reading =
    scale · max(0, cos θ) · illumination at its time, from the Environment's truth."""
    q_up = quat.IDENTITY
    q_side = quat.from_axis_angle((1.0, 0.0, 0.0), math.pi / 2)
    sim = sim_of(physics_rate=10.0, publish_rate=10.0, **{"sun.model": "ephemeris"},
                 initial_angular_velocity=[0.0, 0.01, 0.002], **sun_values(
                     ("css_a", "coarse", q_up, {"scale": 2.5, "seed": 1}),
                     ("css_b", "coarse", q_side, {"scale": 1.0, "seed": 2})))
    samples = sim.step(6000)  # 600 s ... one orbit is 5677 s: use 10 Hz over 10 min
    samples += sim.step(54000)
    by_t = {s.stamp_ns: s for s in samples}
    readings = sim.take_readings()
    assert all(isinstance(r, SunSensorReading) and r.valid and r.kind == "coarse"
               for r in readings)
    env = sim.environment
    t = np.array([r.stamp_ns for r in readings]) / 1e9
    sun_N, lit = env.sun_N(t), env.illumination(t)
    assert lit.min() == 0.0 and lit.max() == 1.0  # umbra and full Sun both seen
    for r, s_N, f in zip(readings, sun_N, lit, strict=True):
        q = q_up if r.name == "css_a" else q_side
        scale = 2.5 if r.name == "css_a" else 1.0
        s_S = np.array(quat.to_rotation_matrix(q)).T @ r_BN(by_t[r.stamp_ns].q_NB) @ s_N
        assert r.output == pytest.approx(scale * max(0.0, s_S[2]) * f, abs=1e-12)


def test_fine_sun_sensor_is_invalid_in_umbra_and_outside_its_fov_counted():
    q = quat.IDENTITY
    sim = sim_of(physics_rate=10.0, publish_rate=10.0, **{"sun.model": "ephemeris"},
                 initial_angular_velocity=[0.0, 0.02, 0.0], **sun_values(
                     ("fss", "fine", q, {"field_of_view": 0.5, "seed": 4})))
    sim.record_invalid_readings(True)
    samples = sim.step(60000)
    by_t = {s.stamp_ns: s for s in samples}
    readings = sim.take_readings()
    env = sim.environment
    t = np.array([r.stamp_ns for r in readings]) / 1e9
    sun_N, lit = env.sun_N(t), env.illumination(t)
    want = {"fov": 0, "umbra": 0}
    for r, s_N, f in zip(readings, sun_N, lit, strict=True):
        s_S = r_BN(by_t[r.stamp_ns].q_NB) @ s_N
        reason = "fov" if s_S[2] < math.cos(0.5) else "umbra" if f == 0.0 else ""
        assert (r.valid, r.reason) == (reason == "", reason)
        if reason:
            want[reason] += 1
            assert r.vector_S == (0.0, 0.0, 0.0)
        else:
            np.testing.assert_allclose(r.vector_S, s_S, atol=1e-12)
    snap = sim.snapshot()
    assert want["fov"] > 0 and want["umbra"] > 0
    assert (snap["fss_invalid_fov"], snap["fss_invalid_umbra"]) == (want["fov"], want["umbra"])
    # without record_invalid_readings an invalid fine reading is not kept
    sim.reset(0)
    sim.record_invalid_readings(False)
    sim.step(60000)
    kept = sim.take_readings()
    assert all(r.valid for r in kept) and len(kept) == len(readings) - sum(want.values())


# -- star tracker ---------------------------------------------------------------------------
def test_star_tracker_is_invalid_within_the_earth_exclusion_of_the_limb():
    """Boresight (+z) held at a fixed angle from nadir in LVLH: invalid 'earth' exactly
    when that angle < the Earth's angular radius + the exclusion angle."""
    margin = math.radians(10.0)
    rho = math.asin(6378137.0 / R_500)  # 1.186 rad (the Environment's EARTH_RADIUS_M)
    out = {}
    for off in (rho + margin - 0.02, rho + margin + 0.02):
        v = base(**{"star_tracker_names": ["st"], "star_trackers.st.rate": 10.0,
                    "star_trackers.st.earth_exclusion_angle": margin}, publish_rate=10.0)
        cfg = build_config({**default_values(), **v})
        # z_L is nadir: the boresight at `off` from it, body at rest in LVLH
        q_LB = quat.from_axis_angle((1.0, 0.0, 0.0), off)
        q_NB = quat.multiply(cfg.orbit.q_NL(0.0), q_LB)
        w_B = quat.rotate_inertial_to_body(q_LB, cfg.orbit.omega_LN_L())
        sim = make_simulator(0, **v, initial_orientation=list(quat.to_xyzw(q_NB)),
                             initial_angular_velocity=list(w_B))
        sim.record_invalid_readings(True)
        sim.step(1000)
        rs = [r for r in sim.take_readings() if isinstance(r, StarTrackerReading)]
        out[off] = ({r.reason for r in rs}, sim.snapshot()["st_invalid_earth"], len(rs))
    inside, outside = out.values()
    assert inside == ({"earth"}, 11, 11)
    assert outside == ({""}, 0, 11)


def test_star_tracker_sun_exclusion_follows_the_ephemeris_sun():
    v = base(**{"star_tracker_names": ["st"], "star_trackers.st.rate": 10.0,
                "star_trackers.st.sun_exclusion_angle": 0.3, "sun.model": "ephemeris",
                "magnetic_field.model": "none"})
    cfg = build_config({**default_values(), **v})
    sim0 = Simulator(cfg)
    sun = sim0.environment.sun_N(0.0)[0]
    # boresight +z onto the ephemeris Sun (a fixed sun_direction along +x elsewhere)
    q = q_BW(tuple(sun))
    sim = make_simulator(0, **v, initial_orientation=list(quat.to_xyzw(q)),
                         sun_direction=[1.0, 0.0, 0.0])
    sim.record_invalid_readings(True)
    sim.step(500)
    rs = sim.take_readings()
    assert {r.reason for r in rs} == {"sun"} and len(rs) == 6


# -- TLE orbit ------------------------------------------------------------------------------
def tle_values(**kw):
    return {"application_point_names": [], "inertia": INERTIA, "orbit.radius": 0.0,
            "orbit.tle": TLE, "epoch": TLE_EPOCH, **kw}


def test_a_tle_orbit_gives_lvlh_and_gravity_gradient():
    sim = make_simulator(0, publish_rate=10.0, physics_rate=100.0,
                         disturbance_torques=["gravity_gradient"], **tle_values())
    tle = sim.config.tle_orbit
    assert tle is not None and sim.config.orbit is None
    q0, _ = sim.state()
    samples = sim.step(2000)
    for s in samples[::37]:
        q_NL = tle.q_NL(s.stamp_ns / 1e9)  # the scalar path, one SGP4 call
        want = quat.multiply(quat.conjugate(q_NL), s.q_NB)
        np.testing.assert_allclose(np.array(s.q_LB) * np.sign(s.q_LB[0] * want[0]), want,
                                   atol=1e-12)
    # gravity gradient: ω from rest over 20 s against ∫ 3μ/r³ r̂_B × I r̂_B dt by hand
    t = np.linspace(0.0, 20.0, 2001)
    r = tle.positions_N(t)
    rn = np.linalg.norm(r, axis=1)
    rb = (r / rn[:, None]) @ r_BN(q0).T
    i_b = np.array(INERTIA).reshape(3, 3)
    tau = (3 * EARTH_MU / rn ** 3)[:, None] * np.cross(rb, rb @ i_b.T)
    integral = np.trapezoid(tau, t, axis=0)
    expected = np.linalg.solve(i_b, integral)
    w1 = np.array(sim.state()[1])
    assert np.linalg.norm(expected) > 1e-7
    np.testing.assert_allclose(w1, expected, rtol=2e-3, atol=2e-3 * np.linalg.norm(expected))


def test_a_tle_orbit_failing_at_the_start_is_a_one_line_start_up_error():
    values = {**default_values(), **tle_values(epoch="2090-01-01T00:00:00Z")}
    with pytest.raises(ConfigError) as err:
        build_config(values)
    assert "orbit.tle" in str(err.value) and "\n" not in str(err.value)


def test_a_tle_orbit_failing_during_the_run_is_a_fault_not_a_traceback():
    sim = make_simulator(0, physics_rate=10.0, publish_rate=1.0,
                         disturbance_torques=["gravity_gradient"], **tle_values())
    tle = sim.config.tle_orbit

    def failing(t):
        t = np.asarray(t, float)
        if np.any(t > 5.0):
            raise ValueError("orbit.tle: sgp4 error 6 at t = 5.1 s: mrt is less than 1.0")
        return tle.positions_N(t)

    # SGP4 failing after 5 s (a decay): in the stepping's gravity gradient and in LVLH
    sim._propagator._orbit = type(sim._propagator._orbit)(EARTH_MU, failing)
    sim._devices.orbit = type("O", (), {"states_N": lambda self, t: (
        failing(t), tle.velocities_N(np.minimum(t, 5.0)))})()
    sim.step(100)
    assert sim.fault is not None and "sgp4 error 6" in sim.fault and "\n" not in sim.fault
    assert all(math.isfinite(c) for c in sim.state()[0])


# -- reset ----------------------------------------------------------------------------------
def test_reset_reseeds_the_new_sensors_same_readings_as_from_the_start():
    v = dict(**torquers(), **mag_values(rate=20.0, noise=1e-7, bias_sigma=1e-8,
                                        bias_correlation_time=100.0, seed=7),
             **sun_values(("css", "coarse", quat.IDENTITY, {"noise": 0.01, "seed": 8}),
                          ("fss", "fine", Q_BS, {"noise": 1e-3, "seed": 9})),
             initial_angular_velocity=[0.01, 0.02, -0.03], **{"sun.model": "ephemeris"})

    def run(sim):
        sim.magnetorquer_command(sim.time_ns, TOPIC, ["mtq_z"], [0.3])
        sim.step(3000)
        return sim.take_readings()

    sim = sim_of(**v)
    first = run(sim)
    sim.reset(0)
    again = run(sim)
    assert again == first and len(first) > 50
    assert {type(r) for r in first} == {MagnetometerReading, SunSensorReading}


def test_the_field_computed_ahead_gives_the_bits_of_the_field_evaluated_per_burst():
    """The Simulator's B_N block cache (bursts cut short by sensors at every step) against
    the propagator calling the Environment directly: the same state, bit for bit."""
    v = dict(physics_rate=100.0, initial_angular_velocity=[0.1, -0.08, 0.12],
             **torquers(max_dipole=0.5), **mag_values(rate=100.0),
             **{"magnetic_field.model": "igrf"})
    runs = []
    for direct in (False, True):
        sim = sim_of(**v)
        if direct:
            sim._propagator.field_N = sim.environment.b_N
        sim.magnetorquer_command(0, TOPIC, ["mtq_x", "mtq_y"], [0.3, -0.4])
        sim.step(500)
        sim.magnetorquer_command(sim.time_ns, TOPIC, ["mtq_z"], [0.2])
        sim.step(9000)  # beyond one block of 4096 steps
        runs.append((sim.state(), sim.take_readings()))
    assert runs[0] == runs[1]
    assert runs[0][0][1] != (0.1, -0.08, 0.12)
