"""The control plane under a command flood (issue 6, defect 9).

Before the fix, 4 publishers sending WrenchStamped as fast as they could made the node's
one DDS participant drop a share of whatever reached it, service requests and parameter
calls included; a lost request waits for the client's next heartbeat (Fast DDS: 3 s), so
``~/pause`` had a p99 of ~3 s and some calls went unanswered for more than 5 s. How long a
call takes is measured by ``bench/flood.py``, not here: a test must not fail on time.

What this test checks, none of it depending on the machine's speed:
- the commands arrive on a DDS participant of their own, not the one that serves the
  services and parameters (the endpoint GIDs' participant prefix differs). This is what
  the fix changes, and it failed before the fix: everything shared one participant;
- under a 4-publisher flood that demonstrably reaches the node (its accepted commands go
  up), N service and parameter calls all get the right answer, each within a generous
  bound;
- publication goes on on its grid (stamps a whole number of periods apart, increasing)
  and the node ends cleanly.
"""

import itertools
import signal
import subprocess
import sys
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from std_srvs.srv import SetBool, Trigger

from ros_helpers import Probe, init_rclpy, stamp_ns, start_sim

FLOODER = Path(__file__).resolve().with_name("flooder.py")
FLOODERS = 4
CALL_ROUNDS = 40  # 5 calls each: pause on, pause off, reset, get and set a parameter
CALL_BOUND_S = 10.0  # generous: before the fix a lost request took up to ~3 s per loss
PERIOD_NS = 10_000_000  # the node's default publish_rate, 100 Hz
NODE = "/attitude_sim"
# Service request readers as rmw_fastrtps names their DDS topics.
REQUEST_TOPICS = [f"rq{NODE}/{s}Request" for s in ("reset", "pause", "get_parameters",
                                                    "set_parameters")]


def participant(info) -> bytes:
    """The DDS participant of a graph endpoint: the 12-byte prefix of its RTPS GUID."""
    return bytes(info.endpoint_gid[:12])


class FloodProbe(Probe):
    def __init__(self):
        super().__init__("flood_probe")
        self.accepted: list[int] = []
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)

    def _on_diag(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.startswith("attitude_sim") and "commands_accepted" in values:
                self.accepted.append(int(values["commands_accepted"]))

    def answer(self, client, request, what):
        future = client.call_async(request)
        self.wait_for(future.done, CALL_BOUND_S, f"an answer to {what} under the flood")
        return future.result()


def start_flooders(probe, n):
    procs = [subprocess.Popen([sys.executable, str(FLOODER)], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for _ in range(n)]
    for p in procs:
        line = p.stdout.readline()  # blocks until the flooder is matched (or dies)
        assert line.strip() == "FLOODING", f"flooder did not start: {line}{p.stdout.read()}"
    return procs


def stop_flooders(procs):
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    outputs = []
    for p in procs:
        try:
            out, _ = p.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate()
            raise AssertionError("a flooder ignored SIGINT") from None
        outputs.append(out)
    return outputs


def test_control_plane_answers_and_publication_goes_on_under_a_command_flood(tmp_path):
    init_rclpy()
    sim = start_sim(tmp_path)
    probe = FloodProbe()
    flooders = []
    try:
        probe.wait_for_state(sim, count=5)
        probe.wait_for(lambda: len(probe.accepted) >= 1, 10.0, "the node's diagnostics")

        # Commands and control plane on different participants (the fix). Receiving poses
        # and diagnostics does not mean the probe's graph cache lists every endpoint yet.
        def graph():
            return (probe.get_subscriptions_info_by_topic("/wrench"),
                    [i for t in REQUEST_TOPICS
                     for i in probe.get_subscriptions_info_by_topic(t, no_mangle=True)],
                    probe.get_publishers_info_by_topic("/pose"))

        # (an endpoint can be listed before its participant's node names have arrived:
        # its node_name then reads _NODE_NAME_UNKNOWN_, seen once in CI)
        def known() -> bool:
            found = graph()
            return (all(len(e) >= n for e, n in
                        zip(found, (1, len(REQUEST_TOPICS), 1), strict=True))
                    and all(i.node_name != "_NODE_NAME_UNKNOWN_" for e in found for i in e))

        probe.wait_for(known, 20.0, "the node's endpoints and their node names in the graph")
        wrench_subs, requests, pose_pubs = graph()
        assert [s.node_name for s in wrench_subs] == ["attitude_sim_commands"]
        assert len(requests) == len(REQUEST_TOPICS), [i.topic_type for i in requests]
        control = {participant(i) for i in requests + pose_pubs}
        assert len(control) == 1, "services and state publishers should share a participant"
        assert participant(wrench_subs[0]) not in control

        clients = {
            "pause": probe.create_client(SetBool, f"{NODE}/pause"),
            "reset": probe.create_client(Trigger, f"{NODE}/reset"),
            "get": probe.create_client(GetParameters, f"{NODE}/get_parameters"),
            "set": probe.create_client(SetParameters, f"{NODE}/set_parameters"),
        }
        for name, client in clients.items():
            probe.wait_for(client.service_is_ready, 20.0, f"service {name}")

        flooders = start_flooders(probe, FLOODERS)
        accepted_before = probe.accepted[-1]
        n_before = len(probe.poses)
        set_req = SetParameters.Request(parameters=[Parameter(
            name="command_timeout",
            value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.0))])
        answered = 0
        for _ in range(CALL_ROUNDS):
            for on in (True, False):
                r = probe.answer(clients["pause"], SetBool.Request(data=on), "~/pause")
                assert r.success and r.message.startswith("paused: state held" if on else "running")
                answered += 1
            assert probe.answer(clients["reset"], Trigger.Request(), "~/reset").success
            r = probe.answer(clients["get"], GetParameters.Request(names=["command_timeout"]),
                             "get_parameters")
            assert [v.type for v in r.values] == [ParameterType.PARAMETER_DOUBLE]
            r = probe.answer(clients["set"], set_req, "set_parameters")
            assert [x.successful for x in r.results] == [True], r.results
            answered += 3
        assert answered == 5 * CALL_ROUNDS

        # The flood reached the node, and publication went on while it did.
        probe.wait_for(lambda: len(probe.accepted) >= 2 and probe.accepted[-1] > accepted_before,
                       10.0, "diagnostics showing commands accepted during the flood")
        probe.wait_for(lambda: len(probe.poses) >= n_before + 100, 20.0,
                       "100 more poses under the flood")
        assert sim.proc.poll() is None, sim.output()
        outputs = stop_flooders(flooders)
        flooders = []
        sent = [int(o.split()[-1]) for o in outputs]
        assert all(s > 0 for s in sent), outputs

        stamps = [stamp_ns(p) for p in probe.poses[n_before:]]
        steps = [b - a for a, b in itertools.pairwise(stamps)]
        assert all(d > 0 and d % PERIOD_NS == 0 for d in steps), sorted(set(steps))[:10]
    finally:
        if flooders:
            stop_flooders(flooders)
        probe.destroy_node()
        code = sim.stop()
    assert code == 0, sim.output()
    assert "Traceback" not in sim.output()
