"""Parameter table, validation and the YAML parameter file (no ROS)."""

import os
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sdf_rotation_ros.config import (
    PARAMETERS,
    ConfigError,
    build_config,
    default_values,
    load_params_file,
)

from reference import REPO

CONFIG_FILE = REPO / "config" / "attitude_sim.yaml"
DAY_S = 86_400.0  # the longest a master at real_time_factor > 0 may take per publication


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


# -- issue 11 ------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["realtime", "master", "sim_time"])
@pytest.mark.parametrize(
    "change, words",
    [
        # inside the range, but physics_rate / clock_rate is inf: round() raised OverflowError
        ({"clock_rate": 5e-324}, "parameter 'clock_rate' = 5e-324: physics_rate / clock_rate"),
        ({"clock_rate": 1e-300}, "parameter 'clock_rate' = 1e-300"),
        # one publication per 1e14 s or never: the master's timer overflowed rclpy's int64 ns
        ({"real_time_factor": 5e-324}, "parameter 'real_time_factor' = 5e-324 is too small"),
        ({"real_time_factor": 1e-300}, "parameter 'real_time_factor' = 1e-300 is too small"),
        ({"real_time_factor": 1e-12}, "parameter 'real_time_factor' = 1e-12 is too small"),
        ({"real_time_factor": 1e-7}, "parameter 'real_time_factor' = 1e-07 is too small"),
        # integers without a float (a YAML literal): math.isfinite raised OverflowError
        ({"physics_rate": 10**400}, "parameter 'physics_rate' must be a finite number"),
        ({"max_force": -(10**400)}, "parameter 'max_force' must be a finite number"),
        ({"start_time": 2**1024}, "parameter 'start_time' must be a finite number"),
    ],
)
def test_numbers_whose_derived_quantities_overflow_are_refused_by_name(change, words, mode):
    with pytest.raises(ConfigError, match=re.escape(words)):
        build_config({**default_values(), "clock_mode": mode, **change})


def test_the_smallest_usable_real_time_factor_is_accepted():
    # one publication per wall-clock day at most: 100 Hz x 1.16e-7 = 1 / 86 400 s
    base = {**default_values(), "clock_mode": "master"}
    limit = 1.0 / (100.0 * DAY_S)
    assert build_config({**base, "real_time_factor": limit * 1.000001}).real_time_factor > 0
    with pytest.raises(ConfigError, match="real_time_factor"):
        build_config({**base, "real_time_factor": limit * 0.999999})
    assert build_config({**base, "real_time_factor": 0.0}).real_time_factor == 0.0


def _allowed_physics_rates() -> list[float]:
    """Every whole rate up to the realtime ceiling whose step is a whole number of ns, and
    non-whole rates of whole-ns steps (1e9 / k)."""
    whole = [float(r) for r in range(1, 20_001) if 1_000_000_000 % r == 0]
    steps = [50_000, 50_001, 77_777, 333_333, 999_999, 3_000_001, 123_456_789, 999_999_999]
    return whole + [1e9 / k for k in steps]


@pytest.mark.parametrize("mode", ["realtime", "sim_time", "master"])
def test_every_default_is_valid_for_every_allowed_physics_rate(mode):
    # a file that set only physics_rate: 100 was refused on max_angular_velocity (100 rad/s
    # above 0.5 * 100), and publish_rate 100 for every physics_rate below 100 or not a
    # multiple of 100
    rates = _allowed_physics_rates()
    assert len(rates) == 56
    for rate in rates:
        cfg = build_config({**default_values(), "clock_mode": mode, "physics_rate": rate})
        n = cfg.steps_per_publish
        assert cfg.publish_rate <= 100.0 and cfg.publish_rate * n == pytest.approx(rate)
        assert n == 1 or rate / (n - 1) > 100.0  # the fastest publication up to 100 Hz
        assert cfg.max_angular_velocity == min(100.0, 0.5 * rate)
    # a value set stays what it is: still refused when it does not fit
    with pytest.raises(ConfigError, match=re.escape("max_angular_velocity' = 100.0 rad/s")):
        build_config({**default_values(), "physics_rate": 100.0, "max_angular_velocity": 100.0})


@pytest.mark.parametrize(
    "change, words",
    [
        ({"physics_rate": 100.0, "publish_rate": 100.0000001},
         "publish_rate (100.0000001 Hz) must not exceed physics_rate (100.0 Hz)"),
        ({"physics_rate": 200.0, "max_angular_velocity": 100.0000001},
         "'max_angular_velocity' = 100.0000001 rad/s is above 0.5 * physics_rate = 100.0"),
        ({"initial_angular_velocity": [0.0, 0.0, 100.0000001]},
         "above max_angular_velocity (100.0 rad/s)"),
        ({"publish_rate": 100.001}, "'publish_rate' = 100.001: physics_rate / publish_rate"),
    ],
)
def test_messages_show_every_digit_of_the_value(change, words):
    with pytest.raises(ConfigError, match=re.escape(words)):
        build_config({**default_values(), **change})


# The pure fuzz: any value for any parameter gives a configuration or a ConfigError.
_floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
                    st.sampled_from([5e-324, -5e-324, 1e-300, 1e-12, 0.0, -0.0, 0.5, 1.0,
                                     100.0, 1000.0, 1e5, 1e12, 1e40, 1.7e308]))
_scalars = st.one_of(_floats, _floats, st.integers(-(2**1100), 2**1100),
                     st.integers(-10, 2000), st.booleans(), st.none(), st.text(max_size=12),
                     st.sampled_from(["rk4", "euler", "master", "sim_time", "realtime",
                                      "stamp", "receipt", "body", "inertial", "wrench"]))
_values = st.one_of(_scalars, st.lists(_scalars, max_size=10), st.lists(_floats, min_size=3,
                                                                          max_size=9),
                    st.dictionaries(st.text(max_size=4), _scalars, max_size=2))
_names = st.sampled_from([*(p.name for p in PARAMETERS),
                          "application_points.thruster_yaw_pos.position",
                          "application_points.thruster_yaw_neg.orientation"])


# CONFIG_FUZZ_EXAMPLES=20000 for a longer hunt (1000 took 3-13 s here, by load)
@settings(max_examples=int(os.environ.get("CONFIG_FUZZ_EXAMPLES", "1000")), deadline=None,
          database=None)
@given(st.dictionaries(_names, _values, max_size=5))
def test_build_config_gives_a_config_or_a_config_error_for_anything(change):
    values = {**default_values(), **change}
    try:
        cfg = build_config(values)
    except ConfigError as exc:
        assert len(str(exc)) < 400, str(exc)
        return
    # what it accepted can be run: every derived quantity fits
    assert 1 <= cfg.step_ns <= 1_000_000_000 and cfg.steps_per_publish >= 1
    assert cfg.clock_steps >= 1 and 0 <= cfg.start_time_ns < 2**63
    assert cfg.max_angular_velocity <= 0.5 * cfg.physics_rate
    if cfg.real_time_factor > 0:
        assert cfg.publish_rate * cfg.real_time_factor * DAY_S >= 1.0
