"""Start ``attitude_sim`` as a user would (its console script) and probe it over DDS.

conftest.py has already put DDS on loopback and chosen this run's ROS_DOMAIN_ID; the
node subprocess inherits both.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import SetBool, Trigger

assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"

ATTITUDE_SIM = Path(sys.executable).with_name("attitude_sim")
RECORD = Path(sys.executable).with_name("record")
PROPAGATE = Path(sys.executable).with_name("propagate")
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def write_params(path: Path, params: dict) -> Path:
    """A ROS 2 parameter file for the attitude_sim node."""
    # "/**" applies to the node in any namespace (a plain "attitude_sim:" key does not)
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    return path


class SimProcess:
    """``attitude_sim`` in a subprocess; stop() sends SIGINT and fails if it must kill."""

    def __init__(self, args: list[str], log: Path, executable: Path | str = ATTITUDE_SIM,
                 env: dict | None = None, cwd: Path | None = None) -> None:
        self.log_path = log
        self._log = open(log, "wb")  # closed in stop()
        self.proc = subprocess.Popen([str(executable), *args], stdout=self._log,
                                     stderr=subprocess.STDOUT, env=env, cwd=cwd)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self, timeout: float = 10.0, sig: int = signal.SIGINT) -> int:
        """Send ``sig``, wait; returns the exit code. Raises if it had to be killed."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                self._log.close()
                raise AssertionError(f"process ignored signal {sig}:\n{self.output()}") from None
        self._log.close()
        return self.proc.returncode


def start_sim(tmp_path: Path, params: dict | None = None, extra: list[str] | None = None,
              **kwargs) -> SimProcess:
    """Start the node with ``params`` written to a parameter file (plus ``extra`` args)."""
    args = ["--ros-args"]
    if params is not None:
        args += ["--params-file", str(write_params(tmp_path / "params.yaml", params))]
    args += extra or []
    return SimProcess(args, tmp_path / "attitude_sim.log", **kwargs)


class Probe(Node):
    """Test-side node: records pose/twist with receipt times, sends wrenches, calls services."""

    def __init__(self, name: str = "probe", sim_namespace: str = "") -> None:
        super().__init__(name)
        self.sim_namespace = sim_namespace  # where the attitude_sim under test lives
        self.poses: list[PoseStamped] = []
        self.twists: list[TwistStamped] = []
        ns = sim_namespace
        self._state_subs = (
            self.create_subscription(PoseStamped, f"{ns}/pose", self.poses.append, RELIABLE),
            self.create_subscription(TwistStamped, f"{ns}/twist", self.twists.append, RELIABLE),
        )
        self._wrench_pubs: dict[str, object] = {}
        self.executor_ = SingleThreadedExecutor()
        self.executor_.add_node(self)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor_.spin_once(timeout_sec=0.02)

    def wait_for(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor_.spin_once(timeout_sec=0.02)

    def wait_matched(self, timeout: float = 20.0) -> None:
        """Wait until the simulator's pose and twist writers match this probe's readers:
        what the node publishes before that (volatile QoS) never reaches the probe."""
        self.wait_for(lambda: all(s.get_publisher_count() > 0 for s in self._state_subs),
                      timeout, "the simulator's pose and twist publishers to match")

    def wait_for_state(self, sim: SimProcess, count: int = 5, timeout: float = 20.0) -> None:
        """Wait until ``count`` poses and twists have arrived (fails early if sim died)."""
        def ready() -> bool:
            if sim.proc.poll() is not None:
                raise AssertionError(f"attitude_sim exited {sim.proc.returncode}:\n{sim.output()}")
            return len(self.poses) >= count and len(self.twists) >= count
        self.wait_for(ready, timeout, f"{count} pose and twist messages")

    def wrench_publisher(self, topic: str = "wrench"):
        if topic not in self._wrench_pubs:
            pub = self.create_publisher(WrenchStamped, f"{self.sim_namespace}/{topic}", 10)
            self._wrench_pubs[topic] = pub
            self.wait_for(lambda: pub.get_subscription_count() > 0, 20.0,
                          f"attitude_sim to subscribe to {topic}")
        return self._wrench_pubs[topic]

    def send_wrench(self, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0), frame_id: str = "",
                    topic: str = "wrench") -> None:
        msg = WrenchStamped()
        msg.header.frame_id = frame_id
        msg.header.stamp = self.get_clock().now().to_msg()
        (msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z) = force
        (msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z) = torque
        self.wrench_publisher(topic).publish(msg)

    def call(self, srv_type, name: str, request, timeout: float = 20.0):
        client = self.create_client(srv_type, name)
        self.wait_for(client.service_is_ready, timeout, f"service {name}")
        future = client.call_async(request)
        self.wait_for(future.done, timeout, f"reply from {name}")
        self.destroy_client(client)
        return future.result()

    def reset(self):
        return self.call(Trigger, f"{self.sim_namespace}/attitude_sim/reset", Trigger.Request())

    def pause(self, on: bool):
        return self.call(SetBool, f"{self.sim_namespace}/attitude_sim/pause",
                         SetBool.Request(data=on))

    def clear(self) -> None:
        self.poses.clear()
        self.twists.clear()


class DiagnosticsProbe(Probe):
    """Probe plus the simulator's latest ``/diagnostics`` values and level, and its
    private services by name (``srv``)."""

    def __init__(self, name: str = "probe", sim_namespace: str = "") -> None:
        super().__init__(name, sim_namespace)
        self.diagnostics: dict[str, str] = {}
        self.level = None
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.hardware_id == f"{self.sim_namespace}/attitude_sim":
                self.diagnostics = {kv.key: kv.value for kv in s.values}
                self.level = s.level

    def srv(self, srv_type, name: str, request):
        return self.call(srv_type, f"{self.sim_namespace}/attitude_sim/{name}", request)


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def quat_wxyz(pose: PoseStamped) -> tuple[float, float, float, float]:
    o = pose.pose.orientation
    return (o.w, o.x, o.y, o.z)


def omega(twist: TwistStamped) -> tuple[float, float, float]:
    a = twist.twist.angular
    return (a.x, a.y, a.z)


def init_rclpy() -> None:
    if not rclpy.ok():
        rclpy.init()


class StampedMessages:
    """For a probe node keeping ``self.msgs`` (topic → {stamp [ns]: message})."""

    msgs: dict[str, dict[int, object]]

    def spin_until(self, done: Callable[[], bool], timeout: float = 20.0) -> None:
        """Spin until ``done()``; asserts it, listing the stamps kept per topic."""
        end = time.monotonic() + timeout
        while not done() and time.monotonic() < end:
            rclpy.spin_once(self, timeout_sec=0.05)
        assert done(), {t: sorted(m) for t, m in self.msgs.items()}

    def clear(self) -> None:
        for m in self.msgs.values():
            m.clear()


@contextmanager
def stepped_node(tmp_path: Path, params: dict | None, extra: list[str], ns: str,
                 make_probe: Callable[[], Node]) -> Iterator[tuple[Any, Node, SimProcess]]:
    """The node (:func:`start_sim`) in namespace ``ns``, a probe and a harness on it:
    yields (harness, probe, process); at the end the node must stop cleanly, without a
    traceback."""
    from sdf_rotation_ros.ros.harness import Harness

    sim = start_sim(tmp_path, params, extra=[*extra, "-r", f"__ns:={ns}"])
    try:
        probe = make_probe()
        harness = Harness(f"{ns}/attitude_sim")
    except BaseException:
        sim.stop()
        raise
    try:
        yield harness, probe, sim
    finally:
        harness.close()
        probe.destroy_node()
        assert sim.stop() == 0, sim.output()
        assert "Traceback" not in sim.output()


def assert_same_runs(runs: list[dict[str, dict[int, object]]]) -> None:
    """The two runs' messages (topic → {stamp: message}) are equal at every stamp both
    have, and each topic of the second has all but at most two of the first's stamps."""
    for topic in runs[0]:
        a, b = runs[0][topic], runs[1][topic]
        common = sorted(set(a) & set(b))
        assert len(common) >= len(a) - 2
        for t in common:
            assert a[t] == b[t], (topic, t)


def record_stepped_run(tmp_path: Path, params: Path, ns: str, topics: list[str],
                       drive: Callable[[Any], None], probe_name: str) -> Path:
    """A stepped run of the node of ``params`` in namespace ``ns``, recorded live by
    ``record`` to ``tmp_path/live_bag``: once record listens on every one of ``topics``
    (relative to ``ns``) the harness resets (the start-time publications again) and
    ``drive(harness)`` steps and commands it. Both processes must stop cleanly; returns
    the bag."""
    from sdf_rotation_ros.ros.harness import Harness

    bag = tmp_path / "live_bag"
    rec = SimProcess(["--output", str(bag), "--namespace", ns, "--params-file", str(params)],
                     tmp_path / "record.log", executable=RECORD)
    sim = SimProcess(["--ros-args", "--params-file", str(params), "-r", f"__ns:={ns}"],
                     tmp_path / "sim.log", executable=ATTITUDE_SIM)
    probe = Probe(probe_name, ns)
    try:
        harness = Harness(f"{ns}/attitude_sim")
        full = [f"{ns}/{t}" for t in topics]
        probe.wait_for(lambda: all(any(i.node_name == "record" for i in
                                       probe.get_subscriptions_info_by_topic(t))
                                   for t in full), 20.0, "record to subscribe")
        harness.reset()  # the start-time publications again, now that record listens
        drive(harness)
        probe.spin_for(1.0)
        harness.close()
    finally:
        probe.destroy_node()
        assert sim.stop() == 0, sim.output()
        assert rec.stop() == 0, rec.output()
    return bag


def propagate_replay(params: Path, bag: Path, topic: str, duration_s: float,
                     out: Path) -> subprocess.CompletedProcess:
    """``propagate`` replaying the commands on ``topic`` of ``bag`` for ``duration_s`` [s]
    with ``params``, to the bag ``out``."""
    return subprocess.run(
        [str(PROPAGATE), "--params-file", str(params), "--commands", str(bag),
         "--topics", topic, "--duration", str(duration_s), "--output", str(out), "--quiet"],
        capture_output=True, text=True, timeout=120, check=False)
