"""Fault injection through the node (issue 23): the ``faults.<device>.mode`` / ``.value``
parameters (a start-up parameter file, runtime sets), the latched ``faults`` topic, the
fault counters in ``/diagnostics``, an IMU channel off in sensor_msgs/Imu, and the reset
rule (ResetSimulation and ``~/reset`` clear every fault; the parameters read back none).

One node, master mode, started paused and stepped by the Harness, so that "from the next
step" is checked against the stamps of what the node publishes.
"""

from __future__ import annotations

import ast
import math
import time

import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState, MagneticField
from std_srvs.srv import Trigger

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.ros import messages
from sdf_rotation_ros.ros.outputs import FAULTS_QOS

from ros_helpers import StampedMessages, init_rclpy, start_sim, stepped_node
from startup_helpers import Case, run_all

NS = "/faults_t"
START = 1_000_000_000  # start_time 1 s
STEP = 5_000_000  # 200 Hz
PARAMS = {
    "clock_mode": "master", "start_paused": True, "start_time": 1.0,
    "physics_rate": 200.0, "publish_rate": 50.0,
    "orbit.radius": 6.9e6, "magnetic_field.model": "dipole",
    "magnetometer_names": ["mag"], "magnetometers.mag.rate": 50.0,
    "imu_names": ["imu0"], "imus.imu0.rate": 50.0, "imus.imu0.gyro.angle_random_walk": 1e-4,
    "wheel_names": ["rw_a"], "wheels.rw_a.axis": [1.0, 0.0, 0.0],
    "wheels.rw_a.spin_inertia": 0.01, "wheels.rw_a.max_torque": 0.1,
    "magnetorquer_names": ["mtq_x"], "magnetorquers.mtq_x.axis": [1.0, 0.0, 0.0],
    "magnetorquers.mtq_x.max_dipole": 5.0,
    "faults.mtq_x.mode": False,  # written as an unquoted off below
}
TOPICS = {"mag": MagneticField, "imu0": Imu, "wheels/state": JointState,
          "magnetorquers/state": JointState}
DEVICES = ["imu0.gyro", "imu0.accel", "mag", "rw_a", "mtq_x"]  # faults.device_order
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def params_text() -> str:
    """PARAMS as a parameter file, with the mode written ``off`` unquoted (YAML 1.1's
    false, as a user writes it)."""
    text = yaml.safe_dump({"/**": {"ros__parameters": PARAMS}})
    assert "faults.mtq_x.mode: false" in text
    return text.replace("faults.mtq_x.mode: false", "faults.mtq_x.mode: off")


class Probe(StampedMessages, Node):
    """Device topics by stamp, every ``faults`` message, parameter calls."""

    def __init__(self, ns: str = NS) -> None:
        super().__init__("faults_probe", namespace=ns)
        self.ns = ns
        reliable = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
        self.msgs: dict[str, dict[int, object]] = {t: {} for t in TOPICS}
        for topic, msg_type in TOPICS.items():
            self.create_subscription(
                msg_type, topic, lambda m, t=topic: self.msgs[t].__setitem__(
                    messages.stamp_to_ns(m.header.stamp), m), reliable)
        self.faults: list[DiagnosticArray] = []
        self.create_subscription(DiagnosticArray, "faults", self.faults.append, LATCHED)
        self._set = self.create_client(SetParameters, f"{ns}/attitude_sim/set_parameters")
        self._get = self.create_client(GetParameters, f"{ns}/attitude_sim/get_parameters")
        self._atomic = self.create_client(SetParametersAtomically,
                                          f"{ns}/attitude_sim/set_parameters_atomically")

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.02)

    def _call(self, client, request):
        assert client.wait_for_service(20.0)
        future = client.call_async(request)
        self.spin_until(future.done)
        return future.result()

    def set(self, **changes):
        """One SetParameters request (one parameter after the other, as ``ros2 param set``
        and ``ros2 param load``; ``faults.<dev>.mode`` as ``dev__mode`` ...): the results."""
        return self._call(self._set, SetParameters.Request(
            parameters=fault_params(changes))).results

    def set_atomic(self, **changes):
        """One SetParametersAtomically request: its one result."""
        return self._call(self._atomic, SetParametersAtomically.Request(
            parameters=fault_params(changes))).result

    def srv_reset(self) -> Trigger.Response:
        client = self.create_client(Trigger, f"{self.ns}/attitude_sim/reset")
        return self._call(client, Trigger.Request())

    def get(self, names: list[str]) -> list:
        values = self._call(self._get, GetParameters.Request(names=names)).values
        return [plain(v) for v in values]

    def fault_params(self) -> dict[str, object]:
        names = [f"faults.{d}.{w}" for d in DEVICES for w in ("mode", "value")]
        return dict(zip(names, self.get(names), strict=True))

    def wait_faults(self, n: int) -> DiagnosticArray:
        self.spin_until(lambda: len(self.faults) >= n)
        return self.faults[-1]


def fault_params(changes: dict) -> list[ParameterMsg]:
    params = []
    for key, v in changes.items():
        device, what = key.rsplit("__", 1)
        params.append(ParameterMsg(name=f"faults.{device.replace('__', '.')}.{what}",
                                   value=value_msg(v)))
    return params


def value_msg(v) -> ParameterValue:
    if isinstance(v, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=v)
    if isinstance(v, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
    if all(isinstance(x, str) for x in v) and v:
        return ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=v)
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                          double_array_value=[float(x) for x in v])


def plain(v: ParameterValue):
    return {ParameterType.PARAMETER_STRING: v.string_value,
            ParameterType.PARAMETER_BOOL: v.bool_value,
            ParameterType.PARAMETER_DOUBLE_ARRAY: list(v.double_array_value),
            ParameterType.PARAMETER_BYTE_ARRAY: list(v.byte_array_value),
            ParameterType.PARAMETER_NOT_SET: None}.get(v.type, ("type", v.type))


def faults_of(msg: DiagnosticArray, ns: str = NS) -> dict[str, tuple[str, list[float], str]]:
    """device -> (mode, value, since_s) of a faults message; checks the fixed fields."""
    out = {}
    for s in msg.status:
        kv = {k.key: k.value for k in s.values}
        assert s.level == s.WARN and s.message == kv["mode"]
        assert s.hardware_id == f"{ns}/attitude_sim"
        out[s.name] = (kv["mode"], ast.literal_eval(kv["value"]), kv["since_s"])
    return out


def since(t_ns: int) -> str:
    return f"{t_ns // 10**9}.{t_ns % 10**9:09d}"


@pytest.fixture(scope="module")
def node(tmp_path_factory):
    init_rclpy()
    tmp = tmp_path_factory.mktemp("faults")
    (tmp / "params.yaml").write_text(params_text())
    with stepped_node(tmp, None, ["--params-file", str(tmp / "params.yaml")], NS,
                      Probe) as node:
        yield node


def test_a_start_up_unquoted_off_acts_from_the_first_step(node):
    harness, probe, _ = node
    first = probe.wait_faults(1)  # latched: the set at start-up
    assert messages.stamp_to_ns(first.header.stamp) == START
    assert faults_of(first) == {"mtq_x": ("off", [], since(START))}
    assert probe.get(["faults.mtq_x.mode"]) == ["off"]  # YAML's false reads back "off"
    harness.magnetorquer_command({"mtq_x": 3.0})
    harness.step(4)
    st = probe.msgs["magnetorquers/state"]
    probe.spin_until(lambda: harness.time_ns in st)
    assert st[harness.time_ns].effort[0] == 0.0  # commanded 3 A m², off


def test_a_runtime_off_stops_a_sensor_from_the_next_step(node):
    harness, probe, _ = node
    harness.step(4)
    mags = probe.msgs["mag"]
    probe.spin_until(lambda: harness.time_ns in mags)  # it publishes before the fault
    t0 = harness.time_ns
    n = len(probe.faults)
    # `ros2 param set faults.mag.mode off` sends the boolean false
    assert [r.successful for r in probe.set(mag__mode=False)] == [True]
    assert probe.get(["faults.mag.mode"]) == ["off"]
    msg = probe.wait_faults(n + 1)
    assert messages.stamp_to_ns(msg.header.stamp) == t0
    assert faults_of(msg) == {"mtq_x": ("off", [], since(START)), "mag": ("off", [], since(t0))}
    harness.step(20)
    imus = probe.msgs["imu0"]
    probe.spin_until(lambda: harness.time_ns in imus)  # the IMU (50 Hz too) goes on
    assert max(mags) == t0  # not one magnetometer message after the change
    assert [r.successful for r in probe.set(mag__mode="none")] == [True]
    t1 = harness.time_ns
    cleared = probe.wait_faults(n + 2)
    assert messages.stamp_to_ns(cleared.header.stamp) == t1
    assert set(faults_of(cleared)) == {"mtq_x"}
    harness.step(4)
    probe.spin_until(lambda: t1 + 4 * STEP in mags)


def test_wheel_derated_value_and_mode_in_one_request_then_value_alone(node):
    harness, probe, _ = node
    harness.wheel_command({"rw_a": 0.05})
    harness.step(4)
    ws = probe.msgs["wheels/state"]
    probe.spin_until(lambda: harness.time_ns in ws)
    assert ws[harness.time_ns].effort[0] == 0.05
    t0 = harness.time_ns
    assert probe.set_atomic(rw_a__mode="derated", rw_a__value=[0.02]).successful
    harness.step(4)
    probe.spin_until(lambda: harness.time_ns in ws)
    for k in range(1, 5):  # every publication after the change: at the derated limit
        if t0 + k * STEP in ws:
            assert ws[t0 + k * STEP].effort[0] == 0.02
    assert ws[harness.time_ns].effort[0] == 0.02
    assert probe.set(rw_a__value=[0.01])[0].successful  # the mode in force: derated
    harness.step(4)
    probe.spin_until(lambda: harness.time_ns in ws)
    assert ws[harness.time_ns].effort[0] == 0.01
    f = faults_of(probe.faults[-1])["rw_a"]
    assert f[:2] == ("derated", [0.01])
    # one at a time, mode first (as `ros2 param load` sends a file): the mode waits for its
    # value, the fault in force unchanged, then the pair acts
    n = len(probe.faults)
    assert probe.set(rw_a__mode="none")[0].successful
    assert probe.wait_faults(n + 1) and "rw_a" not in faults_of(probe.faults[-1])
    assert probe.set(rw_a__value=[0.03])[0].successful  # mode none: kept
    assert probe.set(rw_a__value=[])[0].successful
    assert [r.successful for r in probe.set(rw_a__mode="derated", rw_a__value=[0.04])] == \
        [True, True]
    assert faults_of(probe.wait_faults(n + 2))["rw_a"][:2] == ("derated", [0.04])
    assert len(probe.faults) == n + 2  # the waiting mode published nothing
    harness.step(4)
    probe.spin_until(lambda: harness.time_ns in ws)
    assert ws[harness.time_ns].effort[0] == 0.04


def test_an_imu_channel_off_has_covariance_minus_one(node):
    harness, probe, _ = node
    assert probe.set(imu0__gyro__mode="off")[0].successful
    harness.step(4)
    imus = probe.msgs["imu0"]
    probe.spin_until(lambda: harness.time_ns in imus)
    m = imus[harness.time_ns]
    assert m.angular_velocity_covariance[0] == -1.0
    assert (m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z) == (0, 0, 0)
    assert m.linear_acceleration_covariance[0] == 0.0  # the accelerometer: no noise set
    assert m.orientation_covariance[0] == -1.0
    assert probe.set(imu0__gyro__mode="none")[0].successful
    harness.step(4)
    probe.spin_until(lambda: harness.time_ns in imus)
    values = default_values()
    values.update(PARAMS)
    variance = build_config(values).imus[0].rate_covariance()[0][0]
    assert variance > 0.0
    assert imus[harness.time_ns].angular_velocity_covariance[0] == variance  # back


def test_values_round_trip_exactly_on_the_faults_topic(node):
    _, probe, _ = node
    n = len(probe.faults)
    bias = [0.1, -2.5e-7, 3.0000000000000004]
    assert probe.set_atomic(imu0__accel__mode="bias", imu0__accel__value=bias).successful
    got = faults_of(probe.wait_faults(n + 1))["imu0.accel"]
    assert got[0] == "bias" and got[1] == bias  # exact floats
    assert probe.set(imu0__accel__mode="none")[0].successful


def _diagnostics(probe: Probe, key: str) -> dict[str, str]:
    seen: dict[str, str] = {}

    def on(msg):
        for s in msg.status:
            if s.hardware_id == f"{NS}/attitude_sim":
                seen.clear()
                seen.update({kv.key: kv.value for kv in s.values})
    sub = probe.create_subscription(DiagnosticArray, "/diagnostics", on, 10)
    try:
        probe.spin_until(lambda: key in seen)
    finally:
        probe.destroy_subscription(sub)
    return dict(seen)


def test_bad_changes_are_refused_with_the_reason_and_change_nothing(node):
    harness, probe, _ = node
    before = probe.fault_params()
    n = len(probe.faults)
    rejected0 = int(_diagnostics(probe, "faults_active").get("faults_rejected", 0))
    single = [  # one parameter each (ros2 param set)
        ({"rw_a__mode": "bogus"}, "rw_a: unknown mode 'bogus'"),
        ({"mag__mode": True}, "write the mode in quotes"),
        ({"mag__value": ["a"]}, "is not a list of numbers"),
        ({"mag__value": [math.inf]}, "is not finite"),
        ({"mtq_x__mode": "derated"}, "mtq_x: unknown mode 'derated'"),
        ({"rw_a__value": [-1.0]}, "rw_a derated: value -1 outside [0, 1e+06]"),
    ]
    atomic = [  # mode and value together (SetParametersAtomically)
        ({"mag__mode": "bias", "mag__value": []}, "mag bias: value needs 3 numbers, got 0"),
        ({"mag__mode": "intermittent", "mag__value": [1.5]}, "outside [0, 1]"),
        ({"mag__mode": "bias", "mag__value": [math.nan, 0.0, 0.0]}, "is not finite"),
        # one bad fault refuses the whole request: mag stays as it is
        ({"mag__mode": "off", "rw_a__mode": "bogus"}, "unknown mode 'bogus'"),
    ]
    for changes, reason in single:
        (result,) = probe.set(**changes)
        assert not result.successful, changes
        assert reason in result.reason and "\n" not in result.reason, (changes, result.reason)
    for changes, reason in atomic:
        result = probe.set_atomic(**changes)
        assert not result.successful, changes
        assert reason in result.reason and "\n" not in result.reason, (changes, result.reason)
    cases = single + atomic
    # a device with no parameters: rclpy refuses (not declared)
    assert not probe.set(nosuch__mode="off")[0].successful
    assert probe.fault_params() == before
    harness.step(4)
    probe.spin_for(0.3)
    assert len(probe.faults) == n  # no change published
    diag = _diagnostics(probe, "faults_active")
    while int(diag.get("faults_rejected", 0)) < rejected0 + len(cases):  # a newer one
        diag = _diagnostics(probe, "faults_active")
    assert int(diag["faults_rejected"]) == rejected0 + len(cases)
    assert int(diag["faults_active"]) == 2  # mtq_x off, rw_a derated
    assert diag["fault.rw_a"].startswith("derated [0.04] since ")
    assert diag["fault.mtq_x"] == f"off [] since {since(START)} s"


def _late_joiner(probe: Probe) -> DiagnosticArray:
    got: list[DiagnosticArray] = []
    sub = probe.create_subscription(DiagnosticArray, "faults", got.append, FAULTS_QOS)
    try:
        probe.spin_until(lambda: bool(got))
        probe.spin_for(0.2)
        assert len(got) == 1  # depth 1: the set in force, once
    finally:
        probe.destroy_subscription(sub)
    return got[0]


def test_reset_clears_every_fault_and_the_parameters_read_none(node):
    harness, probe, _ = node
    assert set(faults_of(_late_joiner(probe))) == {"mtq_x", "rw_a"}
    assert probe.set(mag__mode="off")[0].successful
    n = len(probe.faults)
    harness.step(8)
    assert probe.srv_reset().success  # ~/reset
    harness.sync()  # time went back to start_time
    msg = probe.wait_faults(n + 1)
    assert msg.status == [] and messages.stamp_to_ns(msg.header.stamp) == START
    params = probe.fault_params()
    assert params == {k: ("none" if k.endswith(".mode") else []) for k in params}
    assert _late_joiner(probe).status == []
    # ResetSimulation (the Harness's reset) too
    assert probe.set_atomic(rw_a__mode="seized", rw_a__value=[2.0]).successful
    assert faults_of(probe.wait_faults(n + 2))["rw_a"] == ("seized", [2.0], since(START))
    harness.step(4)
    harness.reset()
    assert probe.wait_faults(n + 3).status == []
    assert probe.get(["faults.rw_a.mode", "faults.rw_a.value"]) == ["none", []]
    # a value alone while none is kept for the next mode; a reset sets it back to []
    assert probe.set(mag__value=[0.25])[0].successful
    assert len(probe.faults) == n + 3  # no fault changed
    assert probe.set(mag__mode="intermittent")[0].successful
    assert faults_of(probe.wait_faults(n + 4))["mag"][:2] == ("intermittent", [0.25])
    harness.reset()
    assert probe.get(["faults.mag.mode", "faults.mag.value"]) == ["none", []]


def test_bad_start_up_faults_are_one_line_and_exit_2(tmp_path):
    base = yaml.safe_dump({"/**": {"ros__parameters": {
        "application_point_names": [], "wheel_names": ["rw_a"],
        "wheels.rw_a.axis": [1.0, 0.0, 0.0], "wheels.rw_a.spin_inertia": 0.01,
        "wheels.rw_a.max_torque": 0.1, "faults.rw_a.mode": "MODE"}}})
    cases = [
        Case("on", ["--ros-args", "--params-file", "p.yaml"],
             files={"p.yaml": base.replace("MODE", "on")}),
        Case("seized_no_value", ["--ros-args", "--params-file", "p.yaml"],
             files={"p.yaml": base.replace("MODE", "seized")}),
        Case("unknown_mode", ["--ros-args", "-p", "application_point_names:=[]",
                              "-p", "wheel_names:=[rw_a]", "-p", "wheels.rw_a.axis:=[1.0,0.0,0.0]",
                              "-p", "wheels.rw_a.spin_inertia:=0.01",
                              "-p", "faults.rw_a.mode:=bogus"]),
    ]
    results = run_all(cases, tmp_path)
    want = {"on": "write the mode in quotes",
            "seized_no_value": "rw_a seized: value needs 1 number, got 0",
            "unknown_mode": "rw_a: unknown mode 'bogus'"}
    for name, text in want.items():
        r = results[name]
        assert r.code == 2, (name, r.stderr)
        assert len(r.lines) == 1 and r.lines[0].startswith("[attitude_sim] configuration "
                                                            "error: "), (name, r.stderr)
        assert text in r.lines[0] and "faults.rw_a.mode" in r.lines[0], (name, r.lines)


def test_realtime_a_start_up_fault_then_reset(tmp_path):
    """realtime mode (the clock cannot stop): a start-up fault acts from the first step of
    the wall-clock grid; ~/reset clears it and the parameters read back none."""
    init_rclpy()
    ns = "/faults_rt"
    params = {"application_point_names": ["p"], "application_points.p.position": [0.0] * 3,
              "faults.p.mode": "stuck"}
    sim = start_sim(tmp_path, params, extra=["-r", f"__ns:={ns}"])
    probe = Probe(ns)
    try:
        first = probe.wait_faults(1)
        t0 = messages.stamp_to_ns(first.header.stamp)
        assert t0 > 10**18  # the wall-clock grid (2027), not 0
        assert faults_of(first, ns) == {"p": ("stuck", [], since(t0))}
        assert probe.get(["faults.p.mode"]) == ["stuck"]
        assert probe.set(p__mode="off")[0].successful
        second = probe.wait_faults(2)
        t1 = messages.stamp_to_ns(second.header.stamp)
        assert t1 >= t0  # the time reached (t0 itself if no step ran since)
        assert faults_of(second, ns) == {"p": ("off", [], since(t1))}
        assert probe.srv_reset().success
        assert probe.wait_faults(3).status == []
        assert probe.get(["faults.p.mode", "faults.p.value"]) == ["none", []]
    finally:
        probe.destroy_node()
        assert sim.stop() == 0, sim.output()
    assert "Traceback" not in sim.output()
