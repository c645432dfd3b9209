"""The free-running example controller (``examples/attitude_controller.py``): its log is in
simulation time since the simulator's start (not the stamps' Unix time of a realtime
node), and with ``--truth`` it keeps the true pointing error from ``pose``.

The unit test drives the controller's callbacks with hand-made messages stamped as a
realtime node stamps them (Unix time), against closed forms; the end-to-end test runs the
README's free-running command next to a realtime node."""

from __future__ import annotations

import importlib.util
import itertools
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, WrenchStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.ros import harness
from sdf_rotation_ros.ros.messages import set_stamp

from ros_helpers import Probe, init_rclpy, start_sim

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "attitude_controller.py"
MICROSAT = REPO / "config" / "microsat.yaml"
START_NS = 1_797_908_240_040_000_000  # a realtime node's grid start: Unix time
NS = "/ctrl_free_t"


def _example():
    spec = importlib.util.spec_from_file_location("attitude_controller", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _stamped(cls, t_ns: int):
    msg = cls()
    set_stamp(msg.header.stamp, t_ns)
    return msg


def _tracker(t_ns: int, q_wxyz) -> PoseWithCovarianceStamped:
    msg = _stamped(PoseWithCovarianceStamped, t_ns)
    o = msg.pose.pose.orientation
    o.w, o.x, o.y, o.z = q_wxyz
    return msg


def _pose(t_ns: int, q_wxyz) -> PoseStamped:
    msg = _stamped(PoseStamped, t_ns)
    o = msg.pose.orientation
    o.w, o.x, o.y, o.z = q_wxyz
    return msg


@pytest.fixture
def controller():
    init_rclpy()
    example = _example()
    node = example.AttitudeController(truth=True,
                                      parameter_overrides=[Parameter("log_period", value=1.0)])
    node.send = lambda msg: None
    lines: list[str] = []
    node.get_logger().info = lines.append  # what it logs, as text
    node.lines = lines
    yield node
    node.destroy_node()


def test_logs_simulation_time_since_the_start_and_the_true_error(controller):
    # before: the log's t was the stamp in Unix time (t = 1797908240.04 s) and the true
    # error was only known in --stepped runs
    c = controller
    q0 = quat.from_axis_angle([1.0, 2.0, -0.5], 0.7)  # the attitude at the slew's start
    q_true = quat.multiply(q0, quat.from_axis_angle([0.0, 0.0, 1.0], math.radians(10.0)))
    c.on_net_wrench(_stamped(WrenchStamped, START_NS))  # the grid's start
    t_fix = START_NS + 500_000_000  # the first tracker sample, 0.5 s after the start
    c.on_tracker(_tracker(t_fix, q0))
    for k in range(1, 401):  # 2 s of a 200 Hz gyro at rest, 100 Hz poses
        t = t_fix + k * 5_000_000
        if k % 2 == 0:  # a pose before the sensors of its instant, as the node sends them
            c.on_pose(_pose(t, q_true))
        c.on_imu(_stamped(Imu, t))
    assert c.start_from == "net_wrench" and c.sim_time_s(t_fix) == 0.5
    # no pose before the first control instant: said so
    c.true_deg = float("nan")
    assert c.status_line(t_fix).endswith("true (no pose yet)")
    c.true_deg = 20.0
    assert "from t = 0.50 s" in c.lines[0], c.lines
    times = [t for t, _ in c.log]
    # the control instants: start + k·50 ms (not the first sample's stamp + k·50 ms), from
    # the first one after the tracker sample to the last gyro sample (2.5 s)
    assert times == pytest.approx([0.05 * k for k in range(11, 51)], abs=1e-9)
    period = c.control_period_ns * 1e-9
    assert all(b - a == pytest.approx(period, abs=1e-9) for a, b in itertools.pairwise(times))
    # the target is 30 deg about body z from q0; at rest the estimate stays q0 (30 deg off)
    # and the true attitude 10 deg about the same axis (20 deg off)
    assert all(e == pytest.approx(30.0, abs=1e-9) for _, e in c.log)
    assert len(c.truth_log) == 200
    assert [t for t, _ in c.truth_log] == pytest.approx([0.5 + 0.01 * k for k in range(1, 201)],
                                                        abs=1e-9)
    assert all(e == pytest.approx(20.0, abs=1e-9) for _, e in c.truth_log)
    # one line per log_period (1 s) of simulation time, each in sim time, with both errors
    status = [line for line in c.lines if line.startswith("t = ")]
    assert status == [
        "t =     0.55 s  estimated pointing error 30.0000 deg  true 20.0000 deg",
        "t =     1.00 s  estimated pointing error 30.0000 deg  true 20.0000 deg",
        "t =     2.00 s  estimated pointing error 30.0000 deg  true 20.0000 deg"], status


def test_without_net_wrench_time_counts_from_the_first_sample(controller):
    c = controller
    first = START_NS + 3_000_000_000
    c.on_imu(_stamped(Imu, first))
    assert c.start_from == "first sample" and c.sim_time_s(first + 1_000_000_000) == 1.0
    # it waits 1 s (of sample time) for the grid's start before it starts the slew
    c.on_tracker(_tracker(first + 900_000_000, (1.0, 0.0, 0.0, 0.0)))
    assert c.q_target is None
    c.on_tracker(_tracker(first + 1_000_000_000, (1.0, 0.0, 0.0, 0.0)))
    assert c.q_target is not None and "from t = 1.00 s" in c.lines[0]
    assert "from its first sample" in c.lines[0]
    c.on_imu(_stamped(Imu, first + 1_050_000_000))  # the next control instant
    assert c.log == [(pytest.approx(1.05, abs=1e-12), pytest.approx(30.0, abs=1e-9))]
    # the grid's start arriving later (transient local) moves the origin of what was kept
    c.on_net_wrench(_stamped(WrenchStamped, START_NS))
    assert c.start_from == "net_wrench"
    assert c.log[0][0] == pytest.approx(4.05, abs=1e-12)


def test_free_running_with_truth_next_to_a_realtime_node(tmp_path):
    init_rclpy()
    sim = start_sim(tmp_path, extra=["--params-file", str(MICROSAT), "-r", f"__ns:={NS}"])
    probe = Probe("ctrl_free_probe", sim_namespace=NS)
    try:
        probe.wait_for_state(sim, count=5, timeout=60.0)
        run = subprocess.run(
            [sys.executable, str(EXAMPLE), "--truth", "--duration", "2",
             "--ros-args", "-r", f"__ns:={NS}", "-p", "log_period:=0.5"],
            capture_output=True, text=True, timeout=120, check=False)
    finally:
        probe.destroy_node()
        assert sim.stop() == 0, sim.output()
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    status = re.findall(r"t = +(\S+) s  estimated pointing error (\S+) deg  true (\S+) deg", out)
    assert len(status) >= 3, out
    times = [float(t) for t, _, _ in status]
    # simulation time since the node's start: the node ran a few seconds before the
    # controller joined; a Unix time would be ~1.8e9
    assert 0.0 < times[0] < 600.0 and times == sorted(times), out
    # every log_period (0.5 s) on the control instants (50 ms apart) after the first line
    assert all(b - a == pytest.approx(0.5, abs=0.051)
               for a, b in itertools.pairwise(times[1:])), out
    # it starts 30 deg from its target: both errors near 30 deg in the first line
    assert 25.0 < float(status[0][1]) < 35.0 and 25.0 < float(status[0][2]) < 35.0, out
    assert re.search(r"pointing error \(true\), times since the slew began at t = \S+ s:", out)
    assert "not below 1 deg at the end" in out, out


def test_the_node_is_found_in_a_ros_install(tmp_path, monkeypatch):
    # before: --stepped / --lockstep / --start-node ran the attitude_sim beside
    # sys.executable only, which a ROS install (python3 from the system) does not have
    find = harness.attitude_sim_executable
    assert find() == str(Path(sys.executable).with_name("attitude_sim"))
    prefix = tmp_path / "install" / "sdf_rotation_ros"  # a colcon install, sourced
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / "sdf_rotation_ros"
     ).write_text("")
    exe = prefix / "lib" / "sdf_rotation_ros" / "attitude_sim"
    exe.parent.mkdir(parents=True)
    exe.write_text("#!/bin/sh\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    monkeypatch.setattr(sys, "executable", str(tmp_path / "usr" / "bin" / "python3"))
    assert find() == str(exe)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "nothing"))
    with pytest.raises(SystemExit, match="attitude_sim not found"):
        find()


@pytest.mark.parametrize("example", ["attitude_controller.py", "fsw_ccsds_common.py",
                                     "harness_step.py"])
def test_the_examples_start_the_node_through_the_harness_locator(example):
    """Each example that starts the node uses the one locator, not a copy of it."""
    text = (REPO / "examples" / example).read_text()
    assert re.search(r"from sdf_rotation_ros\.ros\.harness import [^\n]*attitude_sim_executable",
                     text), example
    assert "def attitude_sim_executable" not in text, example


def test_the_control_instants_do_not_depend_on_the_first_sample_received(controller):
    # before: they were the first gyro sample's stamp + k·period, so a stepped run whose
    # controller matched after the node's publication 0 (5 ms later) commanded at other
    # instants: two runs of the README's --stepped command differed (0.4094 against
    # 0.4166 deg at 70 s)
    example = _example()
    late = example.AttitudeController()
    late.send = lambda msg: None
    commands = {}
    try:
        for c, first_k in ((controller, 0), (late, 3)):
            sent = commands.setdefault(id(c), [])
            c.send = lambda msg, sent=sent: sent.append(
                (msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, tuple(msg.effort)))
            c.on_net_wrench(_stamped(WrenchStamped, START_NS))
            c.on_tracker(_tracker(START_NS, (1.0, 0.0, 0.0, 0.0)))
            for k in range(first_k, 200):
                imu = _stamped(Imu, START_NS + k * 5_000_000)
                imu.angular_velocity.z = 1e-4
                c.on_imu(imu)
    finally:
        late.destroy_node()
    a, b = commands[id(controller)], commands[id(late)]
    # the first instant with a tracker sample before it: start + 50 ms, for both
    assert [t for t, _ in a] == [START_NS + k * 50_000_000 for k in range(1, 20)]
    assert [t for t, _ in b] == [t for t, _ in a]
    for (_, ua), (_, ub) in zip(a, b, strict=True):  # the same gyro integral, rounded apart
        assert ub == pytest.approx(ua, rel=1e-9, abs=1e-15)
