"""Every way to misconfigure attitude_sim ends in one line on stderr and exit code 2.

The node is started through its launcher, as a user does, in many configurations at once
(startup_helpers.run_all). A refused start prints exactly one line, ``[attitude_sim] …``,
that names what is wrong, and no traceback; the configurations that must start do, and stop
with exit code 0 on SIGINT.
"""

from __future__ import annotations

import pytest
import yaml

from startup_helpers import Case, run_all


def params(body: dict, key: str = "/**") -> str:
    return yaml.safe_dump({key: {"ros__parameters": body}})


def ros(*args: str) -> list[str]:
    return ["--ros-args", *args]


F = ["--params-file", "p.yaml"]
# (case, words the one line must contain)
REFUSED: list[tuple[Case, str]] = [
    # params files that rcl's parser rejects, or that cannot be read
    (Case("yaml_malformed", ros(*F), files={"p.yaml": "attitude_sim: [unclosed\n"}),
     "Couldn't parse params file"),
    (Case("yaml_tabs", ros(*F), files={
        "p.yaml": "attitude_sim:\n\tros__parameters:\n\t\tpublish_rate: 50.0\n"}),
     "Couldn't parse params file"),
    (Case("yaml_top_level_list", ros(*F), files={"p.yaml": "- a\n- b\n"}),
     "Sequences cannot be key"),
    (Case("yaml_value_before_ros_parameters", ros(*F), files={
        "p.yaml": "attitude_sim:\n  publish_rate: 50.0\n"}),
     "Cannot have a value before ros__parameters"),
    (Case("yaml_mixed_type_list", ros(*F), files={
        "p.yaml": "/**:\n  ros__parameters:\n    inertia: [1.0, \"a\", 0.0]\n"}),
     "Sequence should be of same type"),
    (Case("params_file_missing", ros("--params-file", "nope.yaml")),
     "'nope.yaml': cannot read it: No such file or directory"),
    (Case("params_file_is_a_directory", ros("--params-file", ".")),
     "cannot read it: Is a directory"),
    # -p, -r, --log-level and other ROS arguments
    (Case("p_without_value", ros("-p", "publish_rate")), "parameter override rule"),
    (Case("p_without_name", ros("-p", ":=3")), "parameter override rule"),
    (Case("p_use_sim_time_not_bool", ros("-p", "use_sim_time:=maybe")),
     "invalid parameter: Trying to set parameter 'use_sim_time' to 'maybe'"),
    (Case("p_inertia_not_numbers", ros("-p", "inertia:=maybe")),
     "parameter 'inertia' must be a list of 9 numbers"),
    (Case("log_level_bogus", ros("--log-level", "bogus")), "Couldn't parse log level"),
    (Case("remap_without_target", ros("-r", "foo")), "Couldn't parse remap rule"),
    (Case("remap_namespace_relative", ros("-r", "__ns:=bad")), "Couldn't parse remap rule"),
    (Case("remap_node_name_with_space", ros("-r", "__node:=bad name")),
     "Couldn't parse remap rule"),
    (Case("unknown_ros_argument", ros("--bogus")), "unknown ROS arguments: ['--bogus']"),
    # command topics: rclpy raised when subscribing, or the node subscribed one topic twice
    (Case("topic_with_space", ros("-p", "wrench_topics:=['bad topic']")),
     "'bad topic' is not a valid topic name"),
    (Case("topic_leading_digit", ros("-p", "wrench_topics:=[1abc]")),
     "'1abc' is not a valid topic name"),
    (Case("topic_is_an_output", ros("-p", "wrench_topics:=[wrench, pose]")),
     "one of this node's own topics"),
    (Case("topic_twice_relative_and_absolute", ros("-p", "wrench_topics:=[wrench, /wrench]",
                                                   "-r", "__ns:=/")),
     "'wrench' and '/wrench' are both /wrench: each command would count twice"),
    (Case("topic_twice_by_namespace", ros("-p", "wrench_topics:=[a, /ns/a]", "-r", "__ns:=/ns")),
     "are both /ns/a"),
    (Case("topic_twice_by_remapping", ros("-p", "wrench_topics:=[wrench, wrench_b]",
                                          "-r", "wrench_b:=wrench")),
     "are both /topic_twice_by_remapping/wrench"),
    # values that the validator refuses (some used to start, some to crash)
    (Case("inertia_1e308", ros(*F), files={"p.yaml": params(
        {"inertia": [1e308, 0.0, 0.0, 0.0, 1e308, 0.0, 0.0, 0.0, 1e308]})}),
     "parameter 'inertia': inertia has an entry of magnitude 1e+308"),
    (Case("command_timeout_below_one_step", ros("-p", "command_timeout:=1e-10")),
     "shorter than one physics step"),
    (Case("rates_beyond_what_can_be_met", ros("-p", "physics_rate:=100000.0",
                                              "-p", "publish_rate:=100000.0")),
     "publications per wall-clock second"),
    (Case("frames_equal", ros("-p", "inertial_frame_id:=body")), "need two frames"),
    (Case("point_listed_twice", ros(*F), files={"p.yaml": params(
        {"application_point_names": ["a", "a"],
         "application_points": {"a": {"position": [1.0, 0.0, 0.0]}}})}),
     "parameter 'application_point_names' lists a name twice: ['a']"),
    # environment
    (Case("executor_unknown", ros(), env={"SDF_ROTATION_EXECUTOR": "bogus"}),
     "SDF_ROTATION_EXECUTOR = 'bogus' is not a known executor"),
    (Case("domain_id_not_a_number", ros(), env={"ROS_DOMAIN_ID": "abc"}),
     "ROS_DOMAIN_ID is not an integral number"),
    (Case("domain_id_without_ports", ros(), env={"ROS_DOMAIN_ID": "300"}),
     "ROS_DOMAIN_ID = '300' is above 232"),
    (Case("rmw_not_installed", ros(), env={"RMW_IMPLEMENTATION": "rmw_bogus"}),
     "RMW_IMPLEMENTATION = 'rmw_bogus' is not an installed RMW implementation"),
    # names that reach no parameter
    (Case("unknown_name_by_p", ros("-p", "comand_timeout:=1.0")),
     "'comand_timeout' (did you mean 'command_timeout'?)"),
    (Case("unknown_names_in_file", ros(*F), files={"p.yaml": params(
        {"publish_rte": 50.0, "intergrator": "euler"})}),
     "'intergrator' (did you mean 'integrator'?), 'publish_rte' (did you mean 'publish_rate'?)"),
    (Case("unknown_point_parameter", ros(*F), files={"p.yaml": params(
        {"application_points": {"nozzle": {"position": [0.0, 0.0, 1.0]}}})}),
     "application point 'nozzle' is not in application_point_names"),
    (Case("section_keyed_without_namespace", ros(*F, "-r", "__ns:=/sat1"), files={
        "p.yaml": params({"publish_rate": 50.0}, key="attitude_sim")}),
     "not this node /sat1/attitude_sim, so none of it applies; key it '/sat1/attitude_sim:'"),
    (Case("huge_value", ros("-p", "integrator:=" + "x" * 100_000)),
     "parameter 'integrator' must be one of euler, rk4, got 'xxxx"),
    # issue 11: numbers within range whose derived quantities cannot be used (a tiny factor
    # gave two lines with a raw pybind TypeError, a tiny clock_rate an OverflowError)
    (Case("real_time_factor_1e_12", ros("-p", "clock_mode:=master",
                                        "-p", "real_time_factor:=1e-12")),
     "parameter 'real_time_factor' = 1e-12 is too small"),
    # (rcl reads a subnormal such as 5e-324 as a string: refused as not a number)
    (Case("real_time_factor_1e_300", ros("-p", "clock_mode:=master",
                                         "-p", "real_time_factor:=1e-300")),
     "parameter 'real_time_factor' = 1e-300 is too small"),
    (Case("clock_rate_1e_300", ros("-p", "clock_mode:=master", "-p", "clock_rate:=1e-300")),
     "parameter 'clock_rate' = 1e-300: physics_rate / clock_rate must be a whole number"),
    # an empty points list beside an unknown name: the unknown one is named
    (Case("no_points_and_an_unknown_name", ros("-p", "application_point_names:=[]",
                                               "-p", "comand_timeout:=1.0")),
     "'comand_timeout' (did you mean 'command_timeout'?)"),
    # every digit: not "100 Hz must not exceed 100 Hz"
    (Case("rate_just_above", ros("-p", "physics_rate:=100.0",
                                 "-p", "publish_rate:=100.0000001")),
     "publish_rate (100.0000001 Hz) must not exceed physics_rate (100.0 Hz)"),
    # issue 12: device parameters, through the node (declared per name like points)
    (Case("wheel_zero_axis", ros(*F), files={"p.yaml": (
        "/**:\n  ros__parameters:\n    wheel_names: [rw_a]\n    wheels:\n      rw_a:\n"
        "        axis: [0.0, 0.0, 0.0]\n        spin_inertia: 1.0e-4\n")}),
     "parameter 'wheels.rw_a.axis' must not be zero"),
    (Case("imu_rate_not_dividing", ros("-p", "imu_names:=[imu]", "-p", "imus.imu.rate:=300.0")),
     "parameter 'imus.imu.rate' = 300.0: physics_rate / rate"),
    (Case("gravity_gradient_without_orbit", ros("-p", "disturbance_torques:=[gravity_gradient]")),
     "gravity_gradient needs an orbit"),
    (Case("unknown_device_parameter", ros("-p", "wheel_names:=[rw_a]",
                                          "-p", "wheels.rw_a.axis:=[0.0, 0.0, 1.0]",
                                          "-p", "wheels.rw_a.spin_inertia:=1.0e-4",
                                          "-p", "wheels.rw_a.max_torqe:=0.1")),
     "wheels.rw_a.max_torqe"),
]


def _with_namespace(case: Case) -> Case:
    """Each case in a namespace of its own unless it sets one."""
    if not any("__ns:=" in a for a in case.args):
        case.args = [*case.args, "-r", f"__ns:=/{case.name}"]
    return case


@pytest.fixture(scope="module")
def refused(tmp_path_factory):
    cases = [_with_namespace(c) for c, _ in REFUSED]
    return run_all(cases, tmp_path_factory.mktemp("refused"))


@pytest.mark.parametrize("case, words", REFUSED, ids=[c.name for c, _ in REFUSED])
def test_misconfiguration_is_one_line_and_exit_code_2(refused, case, words):
    r = refused[case.name]
    assert "Traceback" not in r.stderr + r.stdout, r.stderr
    assert r.code == 2, f"exit {r.code}:\n{r.stderr}"
    assert len(r.lines) == 1, r.stderr  # exactly one line, nothing before it
    line = r.lines[0]
    assert line.startswith("[attitude_sim] configuration error: "), line
    assert words in line, line
    assert len(line) < 400, f"{len(line)} characters"  # untrusted text is clipped
    assert r.stdout == ""


# -- configurations that must start ----------------------------------------------------------
STARTS = [
    # an empty list of application points: no points ("'NoneType' object is not iterable")
    (Case("no_application_points", ros("-p", "application_point_names:=[]",
                                       "-r", "__ns:=/no_points")),
     ["points=[]"], ["application_point_names"]),
    # a section keyed with the node's namespace applies to it
    (Case("section_keyed_with_namespace", ros(*F, "-r", "__ns:=/sat1"), files={
        "p.yaml": params({"publish_rate": 50.0}, key="/sat1/attitude_sim")}),
     ["publish=50 Hz"], ["publish_rate"]),
    # /** applies to every node
    (Case("wildcard_section", ros(*F, "-r", "__ns:=/sat2"), files={
        "p.yaml": params({"publish_rate": 25.0, "inertia": [2, 0, 0, 0, 3, 0, 0, 0, 4]})}),
     ["publish=25 Hz"], ["inertia", "publish_rate"]),
    # one file for two instances: the section of the other one does not count against it
    (Case("file_for_two_instances", ros(*F, "-r", "__ns:=/sat4"), files={
        "p.yaml": params({"publish_rate": 20.0}, key="/sat3/attitude_sim")
        + params({"publish_rate": 10.0}, key="/sat4/attitude_sim")}),
     ["publish=10 Hz"], ["publish_rate"]),
    # nothing set
    (Case("defaults", ros("-r", "__ns:=/defaults")),
     ["publish=100 Hz", "max_angular_velocity=100 rad/s"], []),
    # issue 11: the defaults of publish_rate and max_angular_velocity follow physics_rate
    # (a file setting only physics_rate: 100 was refused on max_angular_velocity)
    (Case("physics_rate_100_alone", ros("-p", "physics_rate:=100.0", "-r", "__ns:=/p100")),
     ["physics=100 Hz publish=100 Hz (1 steps each)", "max_angular_velocity=50 rad/s"],
     ["physics_rate"]),
    (Case("physics_rate_50_alone", ros("-p", "physics_rate:=50.0", "-r", "__ns:=/p50")),
     ["publish=50 Hz", "max_angular_velocity=25 rad/s"], ["physics_rate"]),
    (Case("physics_rate_250_alone", ros("-p", "physics_rate:=250.0", "-r", "__ns:=/p250")),
     ["publish=83.3333 Hz (3 steps each)", "max_angular_velocity=100 rad/s"],
     ["physics_rate"]),
    # master-only parameters in another mode: one WARN naming them, and it runs
    (Case("master_only_in_realtime", ros("-p", "real_time_factor:=2.0", "-p",
                                         "start_paused:=true", "-r", "__ns:=/mo")),
     ["parameters real_time_factor, start_paused act only in clock_mode master; this node "
      "runs realtime"], ["real_time_factor", "start_paused"]),
]


@pytest.fixture(scope="module")
def started(tmp_path_factory):
    cases = [c for c, *_ in STARTS]
    for c in cases:
        c.stop_after = "attitude_sim ready"
    return run_all(cases, tmp_path_factory.mktemp("started"))


@pytest.mark.parametrize("case, words, overridden", STARTS, ids=[c.name for c, *_ in STARTS])
def test_valid_configuration_starts_and_logs_the_names_it_sets(started, case, words,
                                                               overridden):
    r = started[case.name]
    out = r.stderr
    assert r.code == 0 and "Traceback" not in out, f"exit {r.code}:\n{out}"
    assert "attitude_sim ready" in out
    for w in words:
        assert w in out, out
    if case.name != "master_only_in_realtime":
        assert "act only in clock_mode master" not in out, out
    expected = (f"parameters set at start-up (params file or -p): {', '.join(overridden)}"
                if overridden else "no parameters set at start-up")
    assert expected in out, out
