"""Parameter table, validation and the YAML parameter file (no ROS)."""

import pytest

from sdf_rotation_ros.config import (
    ConfigError,
    build_config,
    default_values,
    load_params_file,
)

from reference import REPO

CONFIG_FILE = REPO / "config" / "attitude_sim.yaml"


def test_shipped_parameter_file_is_the_built_in_spacecraft():
    # the file writes out publish_rate, whose built-in default follows physics_rate (None)
    assert load_params_file(str(CONFIG_FILE)) == {**default_values(), "publish_rate": 100.0}
    cfg = build_config(default_values())
    assert cfg.publish_rate == 100.0 and cfg.max_angular_velocity == 100.0
    assert cfg.step_ns == 1_000_000 and cfg.steps_per_publish == 10
    assert not cfg.inertia.is_diagonal  # products of inertia, as a real spacecraft has


@pytest.mark.parametrize(
    "name, torque_B",
    [("thruster_yaw_pos", (0, 0, 0.5)), ("thruster_yaw_neg", (0, 0, -0.5)),
     ("thruster_pitch_neg", (0, -0.5, 0)), ("thruster_pitch_pos", (0, 0.5, 0))],
)
def test_default_thrusters_give_the_documented_torques(name, torque_B):
    point = build_config(default_values()).points[name]
    wrench = point.to_body((1.0, 0.0, 0.0))  # 1 N along the mount x axis
    assert wrench.torque_B == pytest.approx(torque_B, abs=1e-15)


def test_nested_points_in_a_params_file_are_flattened(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    publish_rate: 50.0\n"
        "attitude_sim:\n  ros__parameters:\n    application_point_names: [a]\n"
        "    application_points:\n      a:\n        position: [0.0, 2.0, 0.0]\n"
    )
    values = load_params_file(str(path))
    assert values["publish_rate"] == 50.0
    assert values["application_points.a.position"] == [0.0, 2.0, 0.0]
    cfg = build_config(values)
    assert list(cfg.points) == ["a"] and cfg.steps_per_publish == 20
    assert cfg.points["a"].to_body((0, 0, 1)).torque_B == (2.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "change, words",
    [
        ({"publish_rate": 2000.0}, "must not exceed physics_rate"),
        ({"publish_rate": 300.0}, "physics_rate / publish_rate must be a whole number"),
        ({"physics_rate": 3000.0, "publish_rate": 100.0}, "1e9 / physics_rate"),
        ({"physics_rate": 0.0}, "outside"),
        ({"command_timeout": -1.0}, "'command_timeout'"),
        ({"initial_orientation": [0.0, 0.0, 0.0, 0.0]}, "initial_orientation"),
        ({"initial_angular_velocity": [0.0, float("nan"), 0.0]}, "not finite"),
        ({"wrench_topics": []}, "wrench_topics"),
        ({"body_frame_id": ""}, "body_frame_id"),
        ({"application_point_names": ["x", "x"]}, "twice"),
        ({"integrator": "rk45"}, "integrator"),
        # configurations that used to start although they should not (issue 6, defect 4)
        ({"command_timeout": 1e-10}, "shorter than one physics step"),
        ({"command_timeout": 0.0009}, "shorter than one physics step"),
        ({"physics_rate": 1e5, "publish_rate": 1e5}, "publications per wall-clock second"),
        ({"physics_rate": 1e5, "publish_rate": 100.0}, "steps per wall-clock second"),
        ({"physics_rate": 4e4, "publish_rate": 100.0, "clock_mode": "master",
          "real_time_factor": 1.0}, "x real_time_factor 1"),
        ({"inertial_frame_id": "body"}, "two frames"),
        ({"application_point_names": ["inertial"]}, "is empty or a frame id"),
        ({"inertia": [1e308, 0, 0, 0, 1e308, 0, 0, 0, 1e308]}, "above 1e"),
    ],
)
def test_invalid_values_name_the_parameter(change, words):
    with pytest.raises(ConfigError, match=words):
        build_config({**default_values(), **change})


def test_initial_orientation_is_read_as_x_y_z_w():
    cfg = build_config({**default_values(), "initial_orientation": [0.0, 0.0, 2.0, 0.0]})
    assert cfg.q0_NB == (0.0, 0.0, 0.0, 1.0)  # scalar first inside: 180° about z


def test_unreadable_params_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_params_file(str(tmp_path / "missing.yaml"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("attitude_sim: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_params_file(str(bad))


@pytest.mark.parametrize("names", [[], None])  # None: how ROS hands over `names: []`
def test_no_application_points_is_a_valid_configuration(names):
    # `application_point_names: []` used to fail with "'NoneType' object is not iterable"
    cfg = build_config({**default_values(), "application_point_names": names})
    assert cfg.points == {}


@pytest.mark.parametrize(
    "change",
    [
        {"command_timeout": 0.001},  # exactly one step
        {"command_timeout": 0.0},  # hold forever
        {"physics_rate": 2e4, "publish_rate": 1e3},  # both at their wall-clock ceilings
        # master mode: the ceilings are per wall-clock second
        {"physics_rate": 1e5, "publish_rate": 1e4, "clock_mode": "master",
         "real_time_factor": 0.1},
        {"physics_rate": 1e5, "publish_rate": 1e5, "clock_mode": "master",
         "real_time_factor": 0.0},  # as fast as possible: no wall-clock rate
    ],
)
def test_limits_are_met_at_their_boundary(change):
    build_config({**default_values(), **change})


@pytest.mark.parametrize(
    "change",
    [
        {"integrator": "x" * 100_000},
        {"command_timeout": "x" * 100_000},
        {"inertia": ["x" * 100_000] * 9},
        {"wrench_topics": ["a" * 100_000] * 2},
        {"body_frame_id": 12345678901234567890 ** 50},
    ],
)
def test_untrusted_values_are_echoed_clipped(change):
    # a 100 kB value used to be echoed whole into the reply and the log
    with pytest.raises(ConfigError) as info:
        build_config({**default_values(), **change})
    message = str(info.value)
    assert len(message) < 400, message
    assert "characters)" in message
