"""startup.py's pieces, in this process: params-file section matching against rclpy's own,
ROS argument parsing, the one-line forms of errors."""

from __future__ import annotations

import pytest
import yaml
from rclpy.node import Node

from sdf_rotation_ros import params_sections as sections
from sdf_rotation_ros.core.checks import clip
from sdf_rotation_ros.ros import startup

from ros_helpers import init_rclpy

KEYS = ["/**", "attitude_sim", "/attitude_sim", "sat1/attitude_sim", "/sat1/attitude_sim",
        "/*/attitude_sim", "/**/attitude_sim", "/sat1/*", "/*", "/other", "/sat1/**",
        "/a/*/attitude_sim", "/attitude_si"]
NAMESPACES = ["/", "/sat1", "/a/b", "/a/b/c"]


@pytest.mark.parametrize("namespace", NAMESPACES)
def test_section_matching_is_rclpys(tmp_path, namespace):
    # One parameter per section: the overrides rclpy gives the node say which applied.
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({k: {"ros__parameters": {f"k{i}": i}}
                                    for i, k in enumerate(KEYS)}))
    init_rclpy()
    node = Node("attitude_sim", namespace=namespace,
                cli_args=["--ros-args", "--params-file", str(path)])
    try:
        fqn = node.get_fully_qualified_name()
        applied = {KEYS[int(name[1:])] for name in node._parameter_overrides}
    finally:
        node.destroy_node()
    assert "/**" in applied  # the test sees what rclpy applies
    assert {k for k in KEYS if sections._section_applies(k, fqn)} == applied, fqn


def test_a_file_keyed_for_another_namespace_is_named_with_the_key_to_use(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("attitude_sim:\n  ros__parameters:\n    publish_rate: 50.0\n"
                    "/**:\n  ros__parameters:\n    use_sim_time: false\n")
    why = sections.unapplied_section(str(path), "/sat1/attitude_sim", {"attitude_sim"})
    assert why is not None and "key it '/sat1/attitude_sim:'" in why
    assert sections.unapplied_section(str(path), "/attitude_sim", {"attitude_sim"}) is None
    # a section for another node of that name does not count when one applies
    path.write_text("/sat1/attitude_sim: {ros__parameters: {a: 1}}\n"
                    "/sat2/attitude_sim: {ros__parameters: {a: 2}}\n")
    assert sections.unapplied_section(str(path), "/sat2/attitude_sim", {"attitude_sim"}) is None
    assert sections.unapplied_section(str(path), "/sat3/attitude_sim", {"attitude_sim"})


def test_params_files_are_read_from_every_ros_args_section():
    argv = ["exe", "--params-file", "not_ros.yaml", "--ros-args", "-p", "--params-file:=1",
            "--params-file", "a.yaml", "--", "--params-file", "user.yaml",
            "--ros-args", "--params-file", "b.yaml"]
    assert startup.params_files_of(argv) == ["a.yaml", "b.yaml"]


def test_errors_become_one_clipped_line():
    rcl = ("failed to initialize rcl: Couldn't parse params file: '--params-file p.yaml'. "
           "Error: Sequences cannot be key at line 1, at /project/src/parse.c:835, at "
           "/project/src/rcl/arguments.c:415")
    assert startup.one_line(RuntimeError(rcl)) == (
        "failed to initialize rcl: Couldn't parse params file: '--params-file p.yaml'. "
        "Error: Sequences cannot be key at line 1")
    assert startup.one_line("a\n  b\n\n c") == "a b c"
    long = startup.one_line("x" * 10_000)
    assert len(long) < startup.LINE_CHARS + 30 and long.endswith("(10000 characters)")
    assert clip("short") == "short"


def test_unknown_names_get_the_closest_known_one():
    known = ["command_timeout", "publish_rate", "physics_rate", "application_point_names"]
    msg = startup.unknown_parameters_message(
        ["comand_timeout", "publish_rte", "zzz", "application_points.b.position"], known,
        points=["a"])
    assert "'comand_timeout' (did you mean 'command_timeout'?)" in msg
    assert "'publish_rte' (did you mean 'publish_rate'?)" in msg
    assert "'zzz'," in msg  # nothing close: no suggestion
    assert "application point 'b' is not in application_point_names ['a']" in msg
    many = startup.unknown_parameters_message([f"n{i}" for i in range(8)], known)
    assert many.endswith("and 3 more")
