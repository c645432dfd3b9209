"""IMUs and star trackers through the Simulator (issue 12, no ROS): their grids, truth with
zero noise (lever arm included) against the equations evaluated here with numpy, seeded
streams, reset, invalid star-tracker samples, the readings' bound."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_helpers import make_simulator

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.models import devices
from sdf_rotation_ros.simulator import ImuReading, StarTrackerReading

EPOCH = 3_000_000_000
INERTIA = [8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4]
Q_BM = quat.normalize((0.9, 0.2, -0.3, 0.1))  # mount → body
R_IMU = (0.3, -0.2, 0.5)


def imu_values(name="imu", rate=500.0, seed=0, **channel):
    out = {f"imus.{name}.rate": rate, f"imus.{name}.seed": seed,
           f"imus.{name}.orientation": list(quat.to_xyzw(Q_BM)),
           f"imus.{name}.position": list(R_IMU)}
    out.update({f"imus.{name}.{k}": v for k, v in channel.items()})
    return out


def tracker_values(name="st", rate=10.0, **kw):
    return {f"star_trackers.{name}.rate": rate, **{f"star_trackers.{name}.{k}": v
                                                   for k, v in kw.items()}}


def expected_imu(omega, omega_dot, force, mass):
    """Rate and specific force in mount axes, written out with numpy."""
    r_bm = np.array(quat.to_rotation_matrix(Q_BM))
    w, wd, r = np.array(omega), np.array(omega_dot), np.array(R_IMU)
    a = np.array(force) / mass + np.cross(wd, r) + np.cross(w, np.cross(w, r))
    return r_bm.T @ w, r_bm.T @ a


def test_zero_noise_imu_reads_the_truth_in_mount_axes_with_the_lever_arm():
    mass, force, torque = 50.0, (0.4, -0.3, 0.2), (0.05, -0.02, 0.03)
    sim = make_simulator(EPOCH, inertia=INERTIA, publish_rate=500.0, mass=mass,
                         initial_angular_velocity=[0.3, -0.2, 0.4], imu_names=["imu"],
                         **imu_values())
    sim.command(EPOCH, "wrench", "", force, torque)
    samples = sim.step(200)
    readings = sim.take_readings()
    assert [r.stamp_ns for r in readings] == [EPOCH + k * 2_000_000 for k in range(101)]
    assert [s.stamp_ns for s in samples] == [r.stamp_ns for r in readings]
    i_b = np.array(INERTIA).reshape(3, 3)
    for k, (s, r) in enumerate(zip(samples, readings, strict=True)):
        assert isinstance(r, ImuReading) and r.name == "imu"
        t = np.array(torque) if k else np.zeros(3)  # sample 0: nothing acted yet
        f = np.array(force) if k else np.zeros(3)
        w = np.array(s.omega_B)
        wd = np.linalg.solve(i_b, t - np.cross(w, i_b @ w))
        rate, acc = expected_imu(w, wd, f, mass)
        assert np.abs(np.array(r.rate_M) - rate).max() < 1e-15
        assert np.abs(np.array(r.accel_M) - acc).max() < 1e-14
    # the terms are all there: centripetal, angular acceleration and F/m are each > 1e-3
    assert np.linalg.norm(np.cross(wd, R_IMU)) > 1e-3 and np.linalg.norm(f / mass) > 1e-3


def test_zero_noise_imu_with_wheels_uses_the_gyrostat_acceleration():
    j, axes = [0.02, 0.03], [(0.0, 0.0, 1.0), (0.6, 0.8, 0.0)]
    motor = [0.01, -0.02]
    sim = make_simulator(0, inertia=INERTIA, publish_rate=500.0, imu_names=["imu"],
                         initial_angular_velocity=[0.3, -0.2, 0.4], wheel_names=["a", "b"],
                         **{"wheels.a.axis": list(axes[0]), "wheels.a.spin_inertia": j[0],
                            "wheels.a.initial_speed": 30.0,
                            "wheels.b.axis": list(axes[1]), "wheels.b.spin_inertia": j[1]},
                         **imu_values())
    sim.wheel_command(0, "c", ["a", "b"], motor)
    samples = sim.step(100)
    readings = sim.take_readings()
    i_b = np.array(INERTIA).reshape(3, 3)
    a = np.array(axes).T
    m = np.block([[i_b, a @ np.diag(j)], [np.diag(j) @ a.T, np.diag(j)]])
    for s, r in list(zip(samples, readings, strict=True))[1:]:
        w, speeds = np.array(s.omega_B), np.array(s.wheels.speed_rad_s)
        h = i_b @ w + a @ (np.array(j) * speeds)
        acc = np.linalg.solve(m, np.concatenate([-np.cross(w, h), motor]))
        rate, spec_force = expected_imu(w, acc[:3], (0, 0, 0), 1.0)
        assert np.abs(np.array(r.rate_M) - rate).max() < 1e-15
        assert np.abs(np.array(r.accel_M) - spec_force).max() < 1e-13


NOISY = {"gyro.angle_random_walk": 1e-3, "gyro.bias_sigma": 1e-4,
         "gyro.bias_correlation_time": 10.0, "accel.velocity_random_walk": 1e-2}


def _noisy_run(seed_a=1, seed_b=2, steps=4000):
    sim = make_simulator(0, imu_names=["imu_a", "imu_b"], initial_angular_velocity=[0, 0, 0.1],
                         **imu_values("imu_a", seed=seed_a, **NOISY),
                         **imu_values("imu_b", seed=seed_b, **NOISY))
    sim.step(steps)
    return sim, sim.take_readings()


def test_two_imus_have_independent_streams_and_one_seed_repeats_bit_for_bit():
    _, readings = _noisy_run()
    rate_a = np.array([r.rate_M for r in readings if r.name == "imu_a"])
    rate_b = np.array([r.rate_M for r in readings if r.name == "imu_b"])
    assert len(rate_a) == len(rate_b) == 2001
    err_a, err_b = rate_a - rate_a.mean(axis=0), rate_b - rate_b.mean(axis=0)
    for axis in range(3):
        corr = np.corrcoef(err_a[:, axis], err_b[:, axis])[0, 1]
        assert abs(corr) < 0.1
    assert err_a.std() > 1e-2  # noisy: ARW 1e-3 / sqrt(2 ms) ~ 0.022 rad/s
    _, again = _noisy_run()
    assert again == readings


def test_reset_reseeds_the_sensors_so_the_run_repeats_bit_for_bit():
    sim, first = _noisy_run(steps=1000)
    sim.reset(epoch_ns=0)
    sim.step(1000)
    assert sim.take_readings() == first


def test_readings_off_keeps_the_noise_on_the_sample_index():
    _, full = _noisy_run(steps=1000)
    sim = make_simulator(0, imu_names=["imu_a", "imu_b"], initial_angular_velocity=[0, 0, 0.1],
                         **imu_values("imu_a", seed=1, **NOISY),
                         **imu_values("imu_b", seed=2, **NOISY))
    sim.record_readings(False)
    sim.step(500)
    assert sim.take_readings() == []
    sim.record_readings(True)
    sim.step(500)
    later = sim.take_readings()
    assert later == [r for r in full if r.stamp_ns > 500_000_000]


def test_readings_nobody_takes_are_bounded_and_the_drop_counted(monkeypatch):
    monkeypatch.setattr(devices, "MAX_READINGS", 100)
    monkeypatch.setattr(devices, "IMU_BATCH", 16)
    sim = make_simulator(0, imu_names=["imu"], **imu_values(rate=1000.0))
    sim.step(999)
    readings = sim.take_readings()
    assert len(readings) == 100
    assert readings[-1].stamp_ns == 999_000_000  # the newest are kept
    assert sim.snapshot()["dropped_readings"] == 900
    assert sim.snapshot()["imu_samples"] == 1000


def test_readings_come_in_time_order_across_sensors():
    sim = make_simulator(0, imu_names=["imu"], star_tracker_names=["st"],
                         **imu_values(rate=200.0), **tracker_values(rate=10.0))
    sim.step(1000)
    readings = sim.take_readings()
    stamps = [r.stamp_ns for r in readings]
    assert stamps == sorted(stamps)
    trackers = [r for r in readings if isinstance(r, StarTrackerReading)]
    assert [r.stamp_ns for r in trackers] == [k * 100_000_000 for k in range(11)]
    assert len(readings) == 201 + 11


@pytest.mark.parametrize("rate", [300.0, 0.0, -5.0])
def test_a_sensor_rate_that_does_not_divide_physics_rate_is_refused(rate):
    from sdf_rotation_ros.config import ConfigError

    with pytest.raises(ConfigError, match=r"imus\.imu\.rate") as exc:
        make_simulator(0, imu_names=["imu"], **imu_values(rate=rate))
    assert "\n" not in str(exc.value)


# -- star tracker ----------------------------------------------------------------------
def test_zero_noise_star_tracker_reads_the_truth_with_its_covariance():
    q_bs = quat.from_axis_angle((1, 0, 0), math.pi)  # boresight to body -z
    sim = make_simulator(0, star_tracker_names=["st"], initial_angular_velocity=[0.01, 0.02, 0],
                         **tracker_values(orientation=list(quat.to_xyzw(q_bs)),
                                          max_rate=0.1))
    samples = sim.step(1000)
    readings = sim.take_readings()
    assert len(readings) == 11
    by_stamp = {s.stamp_ns: s for s in samples}
    for r in readings:
        assert quat.angle_between(r.q_NB, by_stamp[r.stamp_ns].q_NB) < 1e-15
        assert np.allclose(r.covariance_N, 0.0)
    sim2 = make_simulator(0, star_tracker_names=["st"],
                          **tracker_values(cross_boresight_noise=1e-5, about_boresight_noise=4e-5,
                                           orientation=list(quat.to_xyzw(q_bs))))
    sim2.step(100)
    cov = np.array(sim2.take_readings()[-1].covariance_N)
    r_ns = np.array(quat.to_rotation_matrix(quat.multiply(sim2.state()[0], q_bs)))
    assert np.allclose(cov, r_ns @ np.diag([1e-10, 1e-10, 16e-10]) @ r_ns.T, rtol=0,
                       atol=1e-22)


def test_star_tracker_above_its_rate_limit_gives_no_reading_and_counts_why():
    sim = make_simulator(0, star_tracker_names=["st"], initial_angular_velocity=[0, 0, 0.2],
                         **tracker_values(max_rate=0.1))
    sim.step(1000)
    assert sim.take_readings() == []
    snap = sim.snapshot()
    assert snap["st_invalid_rate"] == 11 and snap["st_invalid_sun"] == 0


@pytest.mark.parametrize("offset, valid", [(-1e-6, False), (1e-6, True)])
def test_sun_exclusion_at_the_cone_boundary(offset, valid):
    cone = 0.5
    angle = cone + offset  # boresight (body z) this far from the Sun (inertial z)
    q0 = quat.from_axis_angle((1, 0, 0), angle)
    sim = make_simulator(0, star_tracker_names=["st"], sun_direction=[0.0, 0.0, 2.0],
                         initial_orientation=list(quat.to_xyzw(q0)),
                         **tracker_values(sun_exclusion_angle=cone))
    sim.step(100)
    readings = sim.take_readings()
    assert len(readings) == (2 if valid else 0)
    assert sim.snapshot()["st_invalid_sun"] == (0 if valid else 2)
