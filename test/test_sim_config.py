"""The device parameters in the one table (issue 12, no ROS): every bad value gives one
line naming its parameter; named_specs; config/microsat.yaml is accepted as the node reads
it."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sdf_rotation_ros.config import (
    SPECS,
    ConfigError,
    build_config,
    default_values,
    load_params_file,
    named_specs,
    point_specs,
)
from sdf_rotation_ros.simulator import Simulator

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"

GOOD = {
    "orbit.radius": 7.0e6,
    "disturbance_torques": ["gravity_gradient"],
    "wheel_names": ["rw"], "wheels.rw.axis": [0.0, 0.0, 1.0], "wheels.rw.spin_inertia": 0.01,
    "wheels.rw.max_speed": 600.0,
    "imu_names": ["imu"], "imus.imu.rate": 100.0,
    "star_tracker_names": ["st"], "star_trackers.st.rate": 10.0,
}


def build(**changes):
    values = default_values()
    values.update(GOOD)
    values.update(changes)
    return build_config(values)


def test_the_good_values_build_and_a_default_config_has_no_devices():
    cfg = build()
    assert cfg.orbit.radius == 7.0e6 and cfg.wheels[0].name == "rw"
    assert cfg.imus[0].rate == 100.0 and cfg.imu_steps == (10,)
    assert cfg.star_trackers[0].name == "st" and cfg.star_tracker_steps == (100,)
    plain = build_config(default_values())
    assert (plain.orbit, plain.wheels, plain.imus, plain.star_trackers) == (None, (), (), ())
    assert plain.publish_tf is True and not plain.has_dynamics_devices


@pytest.mark.parametrize("name, value", [
    ("orbit.radius", -1.0), ("orbit.radius", math.nan), ("orbit.radius", "far"),
    ("orbit.gravitational_parameter", 0.0), ("orbit.inclination", math.inf),
    ("orbit.raan", "x"), ("orbit.argument_of_latitude", math.nan),
    ("disturbance_torques", ["solar_pressure"]), ("disturbance_torques", "gravity_gradient"),
    ("mass", -1.0), ("mass", math.inf),
    ("sun_direction", [1.0, 0.0]), ("sun_direction", [math.nan, 0, 0]),
    ("publish_tf", "yes"),
    ("wheel_names", ["rw", "rw"]), ("wheel_names", ["9rw"]), ("wheel_names", ["rw/a"]),
    ("wheel_names", ["a__b"]), ("wheel_names", ["pose"]), ("wheel_names", ["body"]),
    ("wheel_names", ["thruster_yaw_pos"]), ("wheel_names", ["imu"]),
    ("wheels.rw.axis", [0.0, 0.0, 0.0]), ("wheels.rw.axis", [1.0, 0.0]),
    ("wheels.rw.axis", None), ("wheels.rw.spin_inertia", 0.0),
    ("wheels.rw.spin_inertia", 100.0), ("wheels.rw.max_torque", -1.0),
    ("wheels.rw.max_speed", math.nan), ("wheels.rw.viscous_friction", -1e-3),
    ("wheels.rw.coulomb_friction", math.inf), ("wheels.rw.initial_speed", 700.0),
    ("imus.imu.rate", 300.0), ("imus.imu.rate", 0.0), ("imus.imu.rate", 2000.0),
    ("imus.imu.orientation", [0.0, 0.0, 0.0, 0.0]), ("imus.imu.position", [0.0, math.nan, 0]),
    ("imus.imu.seed", -1), ("imus.imu.seed", 1.5), ("imus.imu.seed", True),
    ("imus.imu.gyro.angle_random_walk", -1.0), ("imus.imu.gyro.rate_random_walk", math.nan),
    ("imus.imu.gyro.bias_sigma", 1e-4), ("imus.imu.gyro.constant_bias", [0.0, 0.0]),
    ("imus.imu.gyro.scale_factor", [1.0, 0.0, 0.0]), ("imus.imu.gyro.misalignment", "0"),
    ("imus.imu.gyro.range", -1.0), ("imus.imu.gyro.resolution", math.inf),
    ("imus.imu.accel.velocity_random_walk", -1.0),
    ("imus.imu.accel.acceleration_random_walk", -1.0),
    ("imus.imu.accel.bias_correlation_time", -1.0),
    ("star_trackers.st.rate", 7.0), ("star_trackers.st.orientation", [1.0, 2.0]),
    ("star_trackers.st.cross_boresight_noise", -1e-5),
    ("star_trackers.st.about_boresight_noise", math.nan),
    ("star_trackers.st.max_rate", -0.1), ("star_trackers.st.sun_exclusion_angle", 4.0),
    ("star_trackers.st.seed", "1"),
])
def test_each_bad_device_value_gives_one_line_naming_the_parameter(name, value):
    with pytest.raises(ConfigError) as exc:
        build(**{name: value})
    message = str(exc.value)
    assert "\n" not in message
    head = name.split(".")[0] if name.endswith("_names") else name
    if name == "wheels.rw.spin_inertia" and value == 100.0:
        head = "wheel_names"  # too large for the body: the wheel set is refused
    assert head in message, message


def test_gravity_gradient_needs_an_orbit_and_sensor_seeds_must_differ():
    with pytest.raises(ConfigError, match="gravity_gradient needs an orbit"):
        build(**{"orbit.radius": 0.0})
    with pytest.raises(ConfigError, match=r"imus\.b\.seed"):
        build(imu_names=["imu", "b"], **{"imus.b.rate": 100.0})


def test_named_specs_lists_every_per_name_parameter_and_point_specs_still_works():
    values = {"application_point_names": ["p"], "wheel_names": ["rw"], "imu_names": ["imu"],
              "star_tracker_names": ["st"]}
    names = [s.name for s in named_specs(values)]
    assert names[:2] == [s.name for s in point_specs("p")]
    for expected in ("wheels.rw.axis", "wheels.rw.initial_speed", "imus.imu.gyro.range",
                     "imus.imu.accel.velocity_random_walk", "imus.imu.seed",
                     "star_trackers.st.sun_exclusion_angle", "star_trackers.st.seed"):
        assert expected in names
    assert len(names) == len(set(names))
    assert named_specs({"wheel_names": "rw", "imu_names": None}) == []
    assert all(s.read_only for s in named_specs(values)[2:])
    for top in ("orbit.radius", "disturbance_torques", "mass", "wheel_names", "imu_names",
                "star_tracker_names", "sun_direction", "publish_tf"):
        assert SPECS[top].read_only


def test_microsat_yaml_is_accepted_as_the_node_reads_it():
    values = load_params_file(str(MICROSAT))
    cfg = build_config(values)
    assert [w.name for w in cfg.wheels] == ["rw_a", "rw_b", "rw_c", "rw_d"]
    assert cfg.disturbance_torques == ("gravity_gradient",)
    assert cfg.orbit.radius == 6_878_137.0
    assert math.degrees(cfg.orbit.inclination) == pytest.approx(97.4, abs=1e-6)
    assert cfg.physics_rate == 1000.0 and cfg.publish_rate == 100.0
    assert cfg.imus[0].rate == 200.0 and cfg.star_trackers[0].rate == 10.0
    assert cfg.mass == 50.0
    # it runs: the body starts aligned with LVLH and the star tracker sees stars
    sim = Simulator(cfg)
    sim.start(0)
    samples = sim.step(1000)
    from sdf_rotation_ros.core import quaternion as quat

    assert quat.angle_between(samples[0].q_LB, quat.IDENTITY) < 1e-12
    readings = sim.take_readings()
    assert sum(r.name == "star_tracker" for r in readings) == 11
    assert sum(r.name == "imu" for r in readings) == 201


def test_an_unknown_device_parameter_in_a_params_file_is_refused(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    wheel_names: [rw]\n    wheels:\n"
                    "      rw:\n        axis: [0.0, 0.0, 1.0]\n        spin_inertia: 0.01\n"
                    "        max_sped: 600.0\n")
    with pytest.raises(ConfigError, match=r"wheels\.rw\.max_sped"):
        load_params_file(str(path))
