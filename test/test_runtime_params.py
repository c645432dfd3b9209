"""Runtime parameter changes and /clock input over the real node (loopback DDS): whatever a
client sends, the node stays alive, answers, keeps publishing and counts what it refuses.

Issue 11: single requests used to kill the node (a ``clock_rate`` or ``real_time_factor``
of 5e-324, a negative ``/clock``), and a runtime ``use_sim_time`` silenced it with status OK.
"""

from __future__ import annotations

import math
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rosgraph_msgs.msg import Clock

from sdf_rotation_ros.config import PARAMETERS

from ros_helpers import DiagnosticsProbe, init_rclpy, stamp_ns, start_sim

PHYSICS_HZ = 1000.0
PUBLISH_HZ = 50.0
RUNTIME = [p.name for p in PARAMETERS if not p.read_only]
# What each node is set back to after an accepted change: every example starts from it.
GOOD = {"integrator": "rk4", "command_timeout": 0.0, "max_force": 1e5, "max_torque": 1e4,
        "max_angular_velocity": 100.0, "real_time_factor": 1.0, "clock_rate": 0.0}
MODES = {
    # no application points: a runtime change used to raise in get_parameter for them
    "realtime": {"clock_mode": "realtime", "application_point_names": []},
    "master": {"clock_mode": "master"},
}


def double(v: float) -> ParameterValue:
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)


def value_msg(v) -> ParameterValue:
    """``v`` as a ParameterValue of the type a client would send it with."""
    if v is None:
        return ParameterValue(type=ParameterType.PARAMETER_NOT_SET)
    if isinstance(v, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=v)
    if isinstance(v, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v)
    if isinstance(v, float):
        return double(v)
    if isinstance(v, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
    if all(isinstance(x, float) for x in v):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=v)
    return ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=v)


def plain(msg: ParameterValue):
    return {ParameterType.PARAMETER_DOUBLE: msg.double_value,
            ParameterType.PARAMETER_INTEGER: msg.integer_value,
            ParameterType.PARAMETER_STRING: msg.string_value,
            ParameterType.PARAMETER_BOOL: msg.bool_value}.get(msg.type)


class ParamProbe(DiagnosticsProbe):
    """Probe plus /diagnostics, parameter calls and a /clock publisher."""

    def __init__(self, name: str, ns: str) -> None:
        super().__init__(name, sim_namespace=ns)
        self._clock_pub = None

    def set_values(self, changes: list[tuple[str, ParameterValue]]):
        req = SetParameters.Request(parameters=[ParameterMsg(name=n, value=v)
                                                for n, v in changes])
        return self.call(SetParameters, f"{self.sim_namespace}/attitude_sim/set_parameters",
                         req).results

    def set(self, name: str, value):
        return self.set_values([(name, value_msg(value))])[0]

    def get(self, name: str):
        req = GetParameters.Request(names=[name])
        return plain(self.call(GetParameters,
                               f"{self.sim_namespace}/attitude_sim/get_parameters",
                               req).values[0])

    def counter(self, key: str, timeout: float = 10.0) -> int:
        self.wait_for(lambda: key in self.diagnostics, timeout, f"{key} in the diagnostics")
        return int(self.diagnostics[key])

    def wait_counter(self, key: str, value: int, timeout: float = 10.0) -> None:
        self.wait_for(lambda: self.diagnostics.get(key) == str(value), timeout,
                      f"diagnostics {key} = {value} (now {self.diagnostics.get(key)})")

    def publishing(self, sim, n: int = 3, timeout: float = 10.0) -> None:
        """``n`` new poses arrive (fails early if the node died)."""
        self.clear()
        self.wait_for_state(sim, count=n, timeout=timeout)

    def publish_clock(self, sec: int, nanosec: int) -> None:
        if self._clock_pub is None:
            self._clock_pub = self.create_publisher(Clock, "/clock", 10)
            # rclpy's TimeSource subscribes too (use_sim_time), and the follower itself
            self.wait_for(lambda: self._clock_pub.get_subscription_count() >= 1, 20.0,
                          "the simulator to subscribe to /clock")
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = sec, nanosec
        self._clock_pub.publish(msg)

    def refuse_each(self, sim, bad: list[tuple[int, int]], timeout: float = 20.0) -> int:
        """Send each bad /clock until the node's ``rejected_clock`` has counted it (resent:
        /clock is best effort, one may be lost on a loaded machine); the final count."""
        self.wait_for(lambda: self.diagnostics, timeout, "diagnostics")
        count = int(self.diagnostics.get("rejected_clock", 0))
        for sec, nanosec in bad:
            end = time.monotonic() + timeout
            while int(self.diagnostics.get("rejected_clock", 0)) <= count:
                assert sim.proc.poll() is None, sim.output()
                if time.monotonic() > end:
                    raise AssertionError(f"/clock {sec}, {nanosec} not counted in {timeout} s")
                self.publish_clock(sec, nanosec)
                self.spin_for(1.2)  # the diagnostics come once a second
            count = int(self.diagnostics["rejected_clock"])
        return count

    def clock_until(self, sec: int, predicate, what: str, timeout: float = 20.0) -> None:
        """Publish a good /clock at ``sec`` every 50 ms until ``predicate`` holds (/clock is
        best effort at the node: one may be lost on a loaded machine)."""
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.publish_clock(sec, 0)
            self.spin_for(0.05)


def _start(tmp_path, name: str, params: dict, extra: list[str] | None = None):
    init_rclpy()
    tmp_path.mkdir(parents=True, exist_ok=True)
    base = {"physics_rate": PHYSICS_HZ, "publish_rate": PUBLISH_HZ}
    sim = start_sim(tmp_path, {**base, **params}, extra=["-r", f"__ns:=/{name}", *(extra or [])])
    return sim, ParamProbe(f"{name}_probe", f"/{name}")


def _stop(sim, probe) -> None:
    probe.destroy_node()
    assert sim.stop() == 0, sim.output()
    assert "Traceback" not in sim.output(), sim.output()


@pytest.fixture(scope="class", params=list(MODES))
def node(request, tmp_path_factory):
    mode = request.param
    sim, probe = _start(tmp_path_factory.mktemp(mode), f"rt_{mode}", MODES[mode])
    try:
        probe.wait_for_state(sim, count=3, timeout=30.0)
        yield mode, sim, probe
    finally:
        _stop(sim, probe)


# -- the runtime fuzz ----------------------------------------------------------------------
floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
    st.sampled_from([5e-324, -5e-324, 1e-300, 1e-12, 1e-6, 0.5, 1.0, 100.0, 100.0000001,
                     1e12, 1.7e308, -1.0, 0.0, math.inf, math.nan]),
)
values = st.one_of(
    floats, floats, floats,
    st.integers(-(2**63), 2**63 - 1), st.sampled_from([0, 1, 10, 1000, -1]),
    st.text(max_size=30), st.sampled_from(["rk4", "euler", "", "x" * 1000]),
    st.booleans(), st.none(),
    st.lists(floats, max_size=3), st.lists(st.text(max_size=5), min_size=1, max_size=3),
)
FUZZ = settings(max_examples=40, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


class TestRuntimeChanges:
    """One realtime and one master node, gone before the /clock tests (a master's /clock
    would reach their followers)."""

    # single requests that used to kill the node --------------------------------------------
    def test_derived_overflow_requests_are_refused_named_and_counted(self, node):
        mode, sim, probe = node
        before = probe.counter("rejected_parameter")
        cases = [("clock_rate", 5e-324), ("clock_rate", 1e-300)]
        if mode == "master":  # outside master they are refused as master-only (next test)
            cases += [("real_time_factor", v) for v in (5e-324, 1e-300, 1e-12)]
        for name, value in cases:
            result = probe.set(name, value)
            assert not result.successful, (name, value)
            assert f"'{name}'" in result.reason and len(result.reason) < 400, result.reason
            assert sim.proc.poll() is None, sim.output()
        probe.publishing(sim)
        probe.wait_counter("rejected_parameter", before + len(cases))
        assert probe.get("clock_rate") == 0.0 and probe.get("real_time_factor") == 1.0

    def test_master_only_parameters_are_refused_at_run_time_outside_master(self, node):
        mode, _, probe = node
        if mode == "master":
            assert probe.set("clock_rate", 10.0).successful  # it means something here
            assert probe.set("clock_rate", 0.0).successful
            return
        before = probe.counter("rejected_parameter")
        for name, value in (("real_time_factor", 2.0), ("clock_rate", 10.0)):
            result = probe.set(name, value)
            assert not result.successful and "only in clock_mode master" in result.reason
        probe.wait_counter("rejected_parameter", before + 2)
        assert probe.get("real_time_factor") == 1.0

    def test_use_sim_time_at_run_time_is_refused_and_publication_goes_on(self, node):
        # realtime: it used to be accepted and drop the pose rate to 0 Hz with status OK
        _, sim, probe = node
        before = probe.counter("rejected_parameter")
        result = probe.set("use_sim_time", True)
        assert not result.successful and "use_sim_time" in result.reason, result.reason
        assert probe.get("use_sim_time") is False
        probe.publishing(sim, n=10)
        stamps = [stamp_ns(p) for p in probe.poses]
        assert stamps == sorted(stamps) and stamps[-1] > stamps[0]
        probe.wait_counter("rejected_parameter", before + 1)

    def test_a_good_runtime_change_still_applies(self, node):
        _, _, probe = node
        assert probe.set("command_timeout", 0.5).successful
        assert probe.get("command_timeout") == 0.5
        assert probe.set("command_timeout", 0.0).successful

    def test_random_runtime_changes_never_kill_the_node_and_refusals_are_counted(self, node):
        _, sim, probe = node
        before = probe.counter("rejected_parameter")
        refused = [0]

        @FUZZ
        @given(st.sampled_from(RUNTIME), values)
        def one_change(name, value):
            result = probe.set(name, value)  # answered (call() fails on no answer)
            assert sim.proc.poll() is None, (name, value, sim.output()[-2000:])
            assert len(result.reason) < 400, result.reason
            if result.successful:
                got = probe.get(name)
                assert got == value, (name, value, got)
                assert probe.set(name, GOOD[name]).successful  # back to the known good one
            else:
                refused[0] += 1
                assert probe.get(name) == GOOD[name]  # a refused change changes nothing
            probe.publishing(sim, n=2)

        one_change()
        probe.wait_counter("rejected_parameter", before + refused[0])
        assert probe.reset().success  # a tiny max_angular_velocity may have held the state
        probe.publishing(sim)
        assert "Traceback" not in sim.output()


# -- /clock that is no time ----------------------------------------------------------------
BAD_CLOCKS = [(-5, 0), (-(2**31), 0), (2**31 - 1, 4294967295), (0, 1_000_000_000)]


def test_sim_time_refuses_and_counts_a_clock_that_is_no_time(tmp_path):
    sim, probe = _start(tmp_path, "bad_clock", {"clock_mode": "sim_time"})
    try:
        t = 1000  # s
        probe.clock_until(t, lambda: probe.poses, "the first pose")
        assert probe.refuse_each(sim, BAD_CLOCKS) >= len(BAD_CLOCKS)
        assert probe.diagnostics["clock_jumps_back"] == "0"  # none reached the grid
        # good time goes on from the last good /clock; no stamp wrapped or went back
        probe.clock_until(t + 1, lambda: stamp_ns(probe.poses[-1]) == (t + 1) * 10**9,
                          "a pose at the next clock")
        stamps = [stamp_ns(p) for p in probe.poses]
        assert stamps == sorted(stamps) and stamps[0] >= t * 10**9, stamps[:3]
        assert "/clock refused" in sim.output()
    finally:
        _stop(sim, probe)


def test_use_sim_time_node_survives_a_clock_that_is_no_time(tmp_path):
    # rclpy's own TimeSource (use_sim_time) raised ValueError on a negative /clock
    sim, probe = _start(tmp_path, "ts_clock", {}, extra=["-p", "use_sim_time:=true"])
    try:
        probe.wait_for(lambda: "attitude_sim ready" in sim.output(), 30.0, "the node ready")
        assert probe.refuse_each(sim, BAD_CLOCKS) >= len(BAD_CLOCKS)
        # a good /clock still drives it
        probe.clock_until(50, lambda: any(stamp_ns(p) > 0 for p in probe.poses),
                          "a pose on /clock")
        assert sim.proc.poll() is None, sim.output()
    finally:
        _stop(sim, probe)
