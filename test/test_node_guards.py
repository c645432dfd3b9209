"""Over the real node: another node with the same name is refused or reported, and
untrusted strings are echoed clipped.

Two attitude_sim nodes with one fully qualified name used to run side by side,
interleaving two states on /pose; a 1 MB frame_id was repeated in every WARN line and a
100 kB parameter value echoed whole into the reply and the log.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter

from ros_helpers import Probe, init_rclpy, start_sim
from startup_helpers import Case, run_all, start, stop

WINDOW_S = 3.0  # startup.NAMESAKE_WINDOW_S


class DiagProbe(Probe):
    """A probe that also keeps the latest diagnostics status of each hardware id."""

    def __init__(self, name: str, sim_namespace: str) -> None:
        super().__init__(name, sim_namespace=sim_namespace)
        self.status: dict[str, DiagnosticStatus] = {}
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.status[s.hardware_id] = s

    def set_param(self, name: str, value, node: str):
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return self.call(SetParameters, f"{node}/set_parameters", req).results[0]


def test_a_second_node_with_the_same_name_is_refused_and_a_late_one_is_an_error(tmp_path):
    init_rclpy()
    fqn = "/dup/attitude_sim"
    first = start_sim(tmp_path, extra=["-r", "__ns:=/dup"])
    probe = DiagProbe("dup_probe", "/dup")
    try:
        probe.wait_for_state(first, count=3, timeout=60.0)
        started = time.monotonic()
        # the newcomer sees the first one while it starts: exit 2, one line saying so
        second = run_all([Case("second", ["--ros-args", "-r", "__ns:=/dup"])],
                         tmp_path)["second"]
        refused_after = time.monotonic() - started
        assert second.code == 2, second.stderr
        assert "Traceback" not in second.stderr
        last = second.lines[-1]
        assert last.startswith(f"[attitude_sim] cannot start: another node named {fqn} is "
                               "running"), last
        print(f"newcomer refused {refused_after:.2f} s after it was started")

        # a node of that name appearing once the first is past its start-up window (here:
        # one made in this process): ERROR in its log and diagnostics while it is there
        probe.wait_for(lambda: "ready" in first.output() and time.monotonic() - started
                       > WINDOW_S, 30.0, "the first node past its start-up window")
        impostor = Node("attitude_sim", namespace="/dup")
        try:
            probe.wait_for(
                lambda: fqn in probe.status and probe.status[fqn].level
                == DiagnosticStatus.ERROR, 30.0, "diagnostics at ERROR")
            assert f"another node named {fqn} in the graph" in probe.status[fqn].message
            assert first.proc.poll() is None  # it goes on running
        finally:
            impostor.destroy_node()
        probe.wait_for(lambda: probe.status[fqn].level != DiagnosticStatus.ERROR, 30.0,
                       "diagnostics back from ERROR once the other node is gone")
    finally:
        probe.destroy_node()
        code = first.stop()
    out = first.output()
    assert code == 0 and "Traceback" not in out, out
    assert "[ERROR]" in out and f"another node named {fqn} is running" in out, out
    assert f"the other node named {fqn} is gone" in out, out


def test_untrusted_strings_are_echoed_clipped(tmp_path):
    init_rclpy()
    sim = start_sim(tmp_path, extra=["-r", "__ns:=/echo"])
    probe = DiagProbe("echo_probe", "/echo")
    node = "/echo/attitude_sim"
    try:
        probe.wait_for_state(sim, count=3, timeout=60.0)
        huge_frame = "f" * 1_000_000
        for _ in range(15):
            probe.send_wrench(torque=(1.0, 0.0, 0.0), frame_id=huge_frame)
            probe.spin_for(0.1)
        for name, value in (("integrator", "v" * 100_000), ("command_timeout", "v" * 100_000),
                            ("inertia", [1.0] * 9), ("p" * 100_000, 1.0)):
            result = probe.set_param(name, value, node)
            assert not result.successful
            assert len(result.reason) < 400, f"{name[:20]}: {len(result.reason)} characters"
        probe.wait_for(
            lambda: node in probe.status and {kv.key: kv.value for kv in
                                              probe.status[node].values}
            .get("rejected_unknown_frame") == "15", 20.0, "15 rejected commands counted")
        assert all(t.twist.angular.x == 0.0 for t in probe.twists)  # nothing was applied
    finally:
        probe.destroy_node()
        code = sim.stop()
    out = sim.output()
    assert code == 0, out
    assert "(1000000 characters)" in out and "(100002 characters)" in out, out[-2000:]
    # 15 MB of frame_id and 300 kB of parameters went in; a few short lines came out
    assert len(out.encode()) < 20_000, f"{len(out.encode())} bytes of log"


def test_two_nodes_started_together_leave_the_older_running(tmp_path):
    # Started 0.2 s apart, they discover each other while both start: the one that began
    # later (its diagnostics say when) ends with exit code 2, naming the other's process.
    logs = [tmp_path / "a.log", tmp_path / "b.log"]
    procs = []
    for log in logs:
        procs.append(start(["--ros-args", "-r", "__ns:=/twin"], log))
        time.sleep(0.2)
    try:
        end = time.monotonic() + 60.0
        while all(p.poll() is None for p in procs) and time.monotonic() < end:
            time.sleep(0.1)
        ended = [i for i, p in enumerate(procs) if p.poll() is not None]
        assert len(ended) == 1, [log.read_text() for log in logs]
        loser, survivor = ended[0], 1 - ended[0]
        out = logs[loser].read_text()
        assert procs[loser].returncode == 2, out
        last = out.strip().splitlines()[-1]
        assert last.startswith("[attitude_sim] cannot start: another node named "
                               "/twin/attitude_sim is running"), last
        assert f":{procs[survivor].pid}'" in last, last  # it names the survivor's process
        time.sleep(2.0)
        assert procs[survivor].poll() is None, logs[survivor].read_text()
    finally:
        codes = [stop(p) for p in procs]
    assert codes[survivor] == 0 and "Traceback" not in logs[survivor].read_text()
