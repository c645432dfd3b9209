"""Start-up validation hardening (issue 19, no ROS): every device noise, bias, angle and
length has a physical bound in the one table, enforced by build_config with one line naming
the key; derived quantities (F / m, lever arm x omega^2, the mean motion, the friction time
constant) are checked; device names may not take a frame or a topic of the node; CCSDS
telemetry may not go to the node itself or to a non-unicast address; device counts are
bounded. Each case below was accepted before (or ended in another exception)."""

from __future__ import annotations

import math
import re
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from sdf_rotation_ros.config import (
    ACCEL_BOUNDS,
    GYRO_BOUNDS,
    MAX_DEVICES,
    MAX_LENGTH_M,
    RESERVED_TOPICS,
    ConfigError,
    build_config,
    default_values,
    imu_specs,
    named_range,
    named_specs,
    point_specs,
    star_tracker_specs,
    wheel_specs,
)
from sdf_rotation_ros.simulator import Simulator

REPO = Path(__file__).resolve().parents[1]

DEVICES = {
    "wheel_names": ["rw"], "wheels.rw.axis": [0.0, 0.0, 1.0], "wheels.rw.spin_inertia": 0.01,
    "imu_names": ["imu"], "imus.imu.rate": 100.0,
    "star_tracker_names": ["st"], "star_trackers.st.rate": 10.0,
}


def values(**changes):
    v = default_values()
    v.update(DEVICES)
    v.update(changes)
    return v


def refused(changes: dict, key: str) -> str:
    """build_config refuses ``changes`` with one line naming ``key``; returns the line."""
    with pytest.raises(ConfigError) as info:
        build_config({**values(), **changes})
    message = str(info.value)
    assert "\n" not in message and len(message) < 400, message
    assert key in message, message
    return message


def run_finite(config, steps: int = 200, force=(0.0, 0.0, 0.0)) -> int:
    """Run ``config`` with a held force at the first point; every sample and reading is
    finite and no numpy warning is raised. Returns the readings' count."""
    sim = Simulator(config)
    sim.record_readings(True)
    sim.start(0)
    point = next(iter(config.points), "body")
    sim.command(0, config.wrench_topics[0], point, force, (0.0, 0.0, 0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        samples = sim.step(steps)
        readings = sim.take_readings()
    for s in samples:
        assert all(math.isfinite(x) for x in (*s.q_NB, *s.omega_B))
    for r in readings:
        numbers = [*getattr(r, "rate_M", ()), *getattr(r, "accel_M", ()),
                   *getattr(r, "q_NB", ())]
        assert all(math.isfinite(x) for x in numbers), r
    return len(readings)


# -- item 1 / 7: every noise, bias, angle and length has a bound, named in one line -----

# each per-name number parameter, its bound (from the table), and the key's unit
BOUNDED = [
    ("star_trackers.st.cross_boresight_noise", 0.1),
    ("star_trackers.st.about_boresight_noise", 0.1),
    ("star_trackers.st.max_rate", 1e3),
    ("imus.imu.gyro.angle_random_walk", GYRO_BOUNDS[0]),
    ("imus.imu.gyro.rate_random_walk", GYRO_BOUNDS[1]),
    ("imus.imu.gyro.bias_sigma", GYRO_BOUNDS[2]),
    ("imus.imu.gyro.range", GYRO_BOUNDS[4]),
    ("imus.imu.gyro.resolution", GYRO_BOUNDS[5]),
    ("imus.imu.gyro.bias_correlation_time", 1e9),
    ("imus.imu.accel.velocity_random_walk", ACCEL_BOUNDS[0]),
    ("imus.imu.accel.acceleration_random_walk", ACCEL_BOUNDS[1]),
    ("imus.imu.accel.bias_sigma", ACCEL_BOUNDS[2]),
    ("imus.imu.accel.range", ACCEL_BOUNDS[4]),
    ("imus.imu.accel.resolution", ACCEL_BOUNDS[5]),
    ("imus.imu.accel.bias_correlation_time", 1e9),
    ("wheels.rw.max_torque", 1e6),
    ("wheels.rw.max_speed", 1e5),
    ("wheels.rw.coulomb_friction", 1e3),
    ("wheels.rw.spin_inertia", 1e4),
]


@pytest.mark.parametrize("key, bound", BOUNDED)
def test_a_finite_absurd_value_is_refused_naming_its_key(key, bound):
    """1e300 passed validation before (cross_boresight_noise killed the node at the first
    tracker sample; ARW 1e300, VRW 1e160, resolution 1e308 ended in OverflowError (34))."""
    extra = {"imus.imu.gyro.bias_correlation_time": 10.0,
             "imus.imu.accel.bias_correlation_time": 10.0}  # bias_sigma needs one
    if key == "wheels.rw.spin_inertia":  # the body must hold the wheel
        extra["inertia"] = [1e5, 0.0, 0.0, 0.0, 1e5, 0.0, 0.0, 0.0, 1e5]
    for v in (1e300, 1e160, 1e308, bound * (1 + 1e-9)):
        message = refused({**extra, key: v}, key)
        assert f"<= {bound:g}" in message, message
    assert named_range(key)[1] == bound  # the table holds the bound
    build_config(values(**{**extra, key: bound}))  # the bound itself is taken


@pytest.mark.parametrize("key, bound", [
    ("imus.imu.position", MAX_LENGTH_M), ("application_points.thruster_yaw_pos.position",
                                          MAX_LENGTH_M),
    ("imus.imu.gyro.constant_bias", GYRO_BOUNDS[3]),
    ("imus.imu.accel.constant_bias", ACCEL_BOUNDS[3]),
    ("imus.imu.gyro.misalignment", 0.1), ("imus.imu.accel.misalignment", 0.1),
])
def test_each_component_of_a_bounded_vector_is_checked(key, bound):
    for v in ([1e308, 0.0, 0.0], [0.0, -1e300, 0.0], [0.0, 0.0, bound * (1 + 1e-9)]):
        message = refused({key: v}, key)
        assert f"{bound:g}" in message, message
    build_config(values(**{key: [bound, -bound, 0.0]}))


def test_the_star_tracker_at_its_noise_bound_gives_finite_samples():
    cfg = build_config(values(**{"star_trackers.st.cross_boresight_noise": 0.1,
                                 "star_trackers.st.about_boresight_noise": 0.1}))
    assert run_finite(cfg) > 0


def test_imus_at_every_bound_give_finite_readings():
    """Every gyro and accelerometer parameter at its bound at once, a far IMU, the lightest
    mass, the largest force and the fastest spin the envelopes allow: finite readings."""
    extra = {}
    for ch, (_, _, sigma, bias, rng, res) in (("gyro", GYRO_BOUNDS),
                                              ("accel", ACCEL_BOUNDS)):
        p = f"imus.imu.{ch}"
        extra.update({f"{p}.bias_sigma": sigma, f"{p}.bias_correlation_time": 1e-9,
                      f"{p}.constant_bias": [bias, -bias, bias], f"{p}.range": rng,
                      f"{p}.resolution": res, f"{p}.scale_factor": [0.99, -0.99, 0.5],
                      f"{p}.misalignment": [0.1, -0.1, 0.1]})
    extra["imus.imu.gyro.angle_random_walk"] = GYRO_BOUNDS[0]
    extra["imus.imu.gyro.rate_random_walk"] = GYRO_BOUNDS[1]
    extra["imus.imu.accel.velocity_random_walk"] = ACCEL_BOUNDS[0]
    extra["imus.imu.accel.acceleration_random_walk"] = ACCEL_BOUNDS[1]
    cfg = build_config(values(
        mass=1e-3, max_force=1e12, physics_rate=20000.0, publish_rate=100.0,
        initial_angular_velocity=[0.0, 0.0, 99.0], **{"imus.imu.rate": 20000.0},
        **{"imus.imu.position": [MAX_LENGTH_M] * 3}, **extra))
    assert run_finite(cfg, 400, force=(1e5, 0.0, 0.0)) > 0


def test_the_table_is_the_single_source_of_the_bounds():
    """Every noise, bias, angle, length and limit of a device has a range in its
    ParamSpec, and its constraint text states the bound the parameter reference shows."""
    names = {"application_point_names": ["p"], "wheel_names": ["w"], "imu_names": ["i"],
             "star_tracker_names": ["s"]}
    specs = [s for s in named_specs(names) if not s.name.startswith("uart")]
    unbounded = {"wheels.w.axis", "application_points.p.orientation", "imus.i.orientation",
                 "star_trackers.s.orientation", "imus.i.seed", "star_trackers.s.seed",
                 "imus.i.rate", "star_trackers.s.rate",  # rates: <= physics_rate
                 "imus.i.gyro.scale_factor", "imus.i.accel.scale_factor"}  # (-1, 1)
    for s in specs:
        if s.name in unbounded:
            continue
        assert s.range is not None, s.name
        hi = s.range[1]
        assert math.isfinite(hi) and hi <= 1e9, s.name
        assert f"{hi:g}" in s.constraints or (hi == math.pi and "pi" in s.constraints), (
            s.name, s.constraints)
    # the table the user reads: the generated parameter reference (docs/reference/
    # parameters.md, where the README's device table went), one row per device parameter
    sys.path.insert(0, str(REPO / "docs" / "_ext"))
    import params_reference

    for spec_of, name in ((wheel_specs, "W"), (imu_specs, "I"), (star_tracker_specs, "S"),
                          (point_specs, "N")):
        rows = {r[0]: r for r in params_reference.rows_of(
            list(spec_of(params_reference.PLACEHOLDER)))}
        for s in spec_of(name):
            if s.range is None or s.name.startswith("application_points"):
                continue
            row = rows.get(s.name.replace(f".{name}.", f".{params_reference.PLACEHOLDER}.", 1))
            assert row is not None, s.name
            limits = row[4]  # the "Range / constraints" cell
            assert limits.startswith(f"[{s.range[0]:g}, {s.range[1]:g}]"), (s.name, limits)
            assert s.constraints in limits, (s.name, s.constraints, limits)


# -- item 3: F / m, lever arms, the inertia: refused at start-up -------------------------

def test_a_tiny_mass_is_refused_naming_it():
    """mass 1e-307 with 100 N: most Imu messages were non-finite, status OK."""
    refused({"mass": 1e-307}, "'mass'")
    refused({"mass": 5e-324}, "'mass'")
    cfg = build_config(values(mass=1e-3, max_force=1e12))
    assert run_finite(cfg, force=(1e12, 0.0, 0.0)) > 0


def test_a_far_imu_on_a_tiny_inertia_is_refused_by_the_derived_specific_force():
    """omega_dot <= (max_torque + w^2 I_max) / I_min: with I ~ 1e-300 kg m^2 an IMU 1 m
    from the CoM could read ~1e304 m/s^2 (overflow after the errors)."""
    tiny = [1e-300, 0.0, 0.0, 0.0, 1e-300, 0.0, 0.0, 0.0, 1e-300]
    message = refused({"inertia": tiny, "wheel_names": [],
                       "imus.imu.position": [1.0, 0.0, 0.0]}, "imus.imu.position")
    assert "specific force" in message
    # the same body with the IMU at the CoM reads only omega and F / m: taken
    build_config(values(inertia=tiny, wheel_names=[],
                        **{"imus.imu.position": [0.0, 0.0, 0.0]}))


def test_the_orbit_radius_and_mean_motion_are_bounded():
    refused({"orbit.radius": 1e-300}, "orbit.radius")
    refused({"orbit.radius": 50.0}, "orbit.radius")
    # mu 1e22 at 1 km: n = sqrt(1e22 / 1e9) ~ 3e6 rad/s, above max_angular_velocity
    message = refused({"orbit.radius": 1e3, "orbit.gravitational_parameter": 1e22},
                      "orbit.radius")
    assert "mean motion" in message
    build_config(values(**{"orbit.radius": 7e6}))


def test_viscous_friction_faster_than_a_step_is_refused():
    # J 0.01, 1 kHz: c = 11 gives a time constant J / c < 1 ms (RK4 blew up: c dt / J > 2.8)
    message = refused({"wheels.rw.viscous_friction": 11.0}, "wheels.rw.viscous_friction")
    assert "time constant" in message
    build_config(values(**{"wheels.rw.viscous_friction": 10.0}))


def test_a_spin_inertia_too_small_is_refused():
    refused({"wheels.rw.spin_inertia": 1e-300}, "wheels.rw.spin_inertia")


# -- item 7: an axis whose norm overflows is not "zero" ----------------------------------

@pytest.mark.parametrize("axis, words", [
    ([1e308, 1e308, 0.0], "out of bounds"), ([1e200, 0.0, 0.0], "out of bounds"),
    ([1e-200, 0.0, 0.0], "too small to normalise"), ([0.0, 0.0, 0.0], "must not be zero"),
])
def test_an_axis_message_says_what_is_wrong(axis, words):
    """[1e308, 1e308, 0] was reported as 'must not be zero' (a ValueError traceback)."""
    message = refused({"wheels.rw.axis": axis}, "wheels.rw.axis")
    assert words in message, message


def test_a_sun_direction_too_small_or_large_to_normalise_is_refused():
    refused({"sun_direction": [5e-324, 5e-324, 0.0]}, "sun_direction")
    refused({"sun_direction": [1e300, 1e300, 1e300]}, "sun_direction")
    assert build_config(values(sun_direction=[0.0, 0.0, 0.0])).sun_direction_N == (0, 0, 0)


# -- item 4: device names colliding with a frame or a topic ------------------------------

@pytest.mark.parametrize("list_name, key", [("imu_names", "imus.{}.rate"),
                                            ("star_tracker_names", "star_trackers.{}.rate"),
                                            ("wheel_names", None)])
@pytest.mark.parametrize("name", ["body_lvlh", "net_wrench", "body", "inertial", "pose",
                                  "tf", "wheels", "wrench", "thruster_yaw_pos"])
def test_a_device_named_like_a_frame_or_topic_is_refused(list_name, key, name):
    """body_lvlh gave the LVLH frame two parents on /tf; net_wrench a two-line RCLError."""
    changes = {**DEVICES, list_name: [name]}
    if key is not None:
        changes[key.format(name)] = 100.0 if list_name == "imu_names" else 10.0
    else:
        changes.update({f"wheels.{name}.axis": [0.0, 0.0, 1.0],
                        f"wheels.{name}.spin_inertia": 0.01})
    for other in ("imu_names", "star_tracker_names", "wheel_names"):
        if other != list_name:
            changes[other] = []
    message = refused(changes, list_name)
    assert "already" in message


def test_the_lvlh_frame_follows_body_frame_id_and_every_node_topic_is_reserved():
    refused({"body_frame_id": "sat", "imu_names": ["sat_lvlh"],
             "imus.sat_lvlh.rate": 100.0}, "imu_names")
    build_config(values(body_frame_id="sat", imu_names=["body_lvlh"],
                        **{"imus.body_lvlh.rate": 100.0}))
    published = set()
    outputs = (REPO / "sdf_rotation_ros" / "ros" / "outputs.py").read_text()
    for topic in re.findall(r'quiet_publisher\(node, \w+, "([^"]+)"', outputs):
        published.add(topic.lstrip("/").split("/")[0])
    assert published <= set(RESERVED_TOPICS), published - set(RESERVED_TOPICS)


def test_two_devices_with_one_name_are_refused():
    refused({"star_tracker_names": ["imu"], "star_trackers.imu.rate": 10.0}, "imu")


# -- item 5: CCSDS telemetry to the node itself or to a non-unicast address --------------

CCSDS = {"ccsds_udp.enabled": True}


@pytest.mark.parametrize("changes, key", [
    ({"ccsds_udp.telemetry_port": 47000, "ccsds_udp.listen_port": 47000},
     "ccsds_udp.telemetry_port"),
    ({"ccsds_udp.telemetry_port": 5000, "ccsds_udp.listen_port": 5000,
      "ccsds_udp.telemetry_address": "127.0.0.2"}, "ccsds_udp.telemetry_port"),
    ({"ccsds_udp.telemetry_port": 5000, "ccsds_udp.listen_port": 5000,
      "ccsds_udp.listen_address": "0.0.0.0", "ccsds_udp.telemetry_address": "10.1.2.3"},
     "ccsds_udp.telemetry_port"),
    ({"ccsds_udp.telemetry_address": "255.255.255.255"}, "ccsds_udp.telemetry_address"),
    ({"ccsds_udp.telemetry_address": "224.0.0.1"}, "ccsds_udp.telemetry_address"),
    ({"ccsds_udp.telemetry_address": "239.255.255.250"}, "ccsds_udp.telemetry_address"),
    ({"ccsds_udp.telemetry_address": "0.0.0.0"}, "ccsds_udp.telemetry_address"),
    ({"ccsds_udp.telemetry_address": "240.0.0.1"}, "ccsds_udp.telemetry_address"),
    ({"ccsds_udp.listen_address": "224.0.0.1"}, "ccsds_udp.listen_address"),
    ({"ccsds_udp.listen_address": "255.255.255.255"}, "ccsds_udp.listen_address"),
])
def test_ccsds_telemetry_to_itself_or_not_unicast_is_refused(changes, key):
    refused({**CCSDS, **changes}, key)


def test_ccsds_unicast_addresses_and_a_remote_same_port_are_taken():
    for changes in ({}, {"ccsds_udp.listen_address": "0.0.0.0"},
                    {"ccsds_udp.telemetry_address": "10.1.2.3"},
                    {"ccsds_udp.telemetry_address": "10.1.2.3",
                     "ccsds_udp.telemetry_port": 47000}):  # another host's 47000
        assert build_config(values(**CCSDS, **changes)).ccsds_udp is not None


# -- item 6: device counts -------------------------------------------------------------

@pytest.mark.parametrize("list_name", sorted(MAX_DEVICES))
def test_device_counts_are_bounded(list_name):
    """1000 wheels were accepted, and the node's pose rate fell to 20/s."""
    most = MAX_DEVICES[list_name]

    def with_count(n):
        names = [f"d{i}" for i in range(n)]
        v = values(**{list_name: names})
        for i, d in enumerate(names):
            if list_name == "wheel_names":
                a = np.array([math.cos(i), math.sin(i), 0.5])
                v[f"wheels.{d}.axis"] = list(a)
                v[f"wheels.{d}.spin_inertia"] = 1e-4
            elif list_name == "imu_names":
                v.update({f"imus.{d}.rate": 100.0, f"imus.{d}.seed": i})
            elif list_name == "star_tracker_names":
                v.update({f"star_trackers.{d}.rate": 10.0, f"star_trackers.{d}.seed": i})
            elif list_name == "magnetometer_names":  # issue 22
                v.update({f"magnetometers.{d}.rate": 10.0, f"magnetometers.{d}.seed": i})
            elif list_name == "sun_sensor_names":
                v.update({f"sun_sensors.{d}.rate": 10.0, f"sun_sensors.{d}.seed": i})
            elif list_name == "magnetorquer_names":
                v.update({f"magnetorquers.{d}.axis": [math.cos(i), math.sin(i), 0.5],
                          f"magnetorquers.{d}.max_dipole": 0.1, "orbit.radius": 7.0e6,
                          "magnetic_field.model": "dipole"})
            else:
                v[f"application_points.{d}.position"] = [0.1, 0.0, 0.0]
                v[f"application_points.{d}.orientation"] = [0.0, 0.0, 0.0, 1.0]
        return v

    build_config(with_count(most))
    with pytest.raises(ConfigError, match=rf"'{list_name}' lists {most + 1} names: at most "
                                          rf"{most}"):
        build_config(with_count(most + 1))
    with pytest.raises(ConfigError, match=f"'{list_name}' lists 1000 names"):
        build_config(with_count(1000))
