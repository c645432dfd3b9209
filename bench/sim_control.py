"""``clock_mode: master`` over loopback DDS: real-time factor at factor 0, and stepping round
trips through the ROS 2 Simulation Interfaces against a bare rclpy service.

Run from the repository root::

    .venv/bin/python bench/sim_control.py --quick    # smoke run: 12 s idle, ~45 s at load 15
    .venv/bin/python bench/sim_control.py            # 10 s windows, 3 repeats
    .venv/bin/python bench/sim_control.py --window 20 --repeats 5 --calls 2000

One ``attitude_sim`` node (its console script, as a user starts it) runs the whole benchmark:
``clock_mode:=master real_time_factor:=0.0 physics_rate:=1000.0 publish_rate:=100.0``,
started paused; ``clock_rate`` as ``--clock-rate`` says (default 0: ``/clock`` at every
publication).

1. Real-time factor at factor 0 (simulated s per wall s). The harness sets the simulation
   playing; each window is measured two ways at once:

   ``diag``
       the node's own ``achieved_real_time_factor`` in ``/diagnostics`` (one value per
       diagnostics period, about 1 s of wall time), time-weighted over the diagnostics
       periods that lie wholly inside the window;
   ``clock``
       ``/clock`` as a follower receives it: a reader process (``--role clock``) subscribed
       with the QoS of rclpy's own TimeSource (best effort, depth 1; ``--clock-reliable``:
       reliable, depth 10), taking raw messages from a wait set; (last − first received
       clock) / (their receipt times, monotonic).

   Four conditions, one window each: ``none`` (nothing subscribes to ``/clock``, pose or
   twist: ``diag`` only), ``state`` (a pose/twist subscriber in a process of its own,
   ``node_timing.py --role subscriber``: raw takes, reliable keep-last 10, as a
   flight-software bridge or ``sdf_rotation_ros.ros.harness`` subscribes; no ``/clock``
   reader, as the harness has none), ``clock`` (the ``/clock`` reader), ``clock+state``
   (both). Odd repeats run them in the reverse order, to spread the machine's drift over
   the conditions. Also printed: ``/clock``
   and pose messages received per second and pose messages lost (DDS sequence gaps: the
   subscriber fell behind and keep-last overwrote them), and the node's CPU over the
   window (``/proc``, all its threads): ``node CPU %`` of one core and ``sim s/CPU s``
   (the factor it would reach with a core of its own; on a shared machine the wall-clock
   factor is mostly the share of CPU it gets). Target: ≥ 50 with one subscriber to
   pose/twist (the lower of ``diag`` and ``clock``); also printed for ``state``, the
   configuration of a harness.

2. Stepping round trips. The harness (``--role harness``, another process) sets the node
   paused and calls ``~/step_simulation`` with ``steps = 10`` (one publish period: each call
   publishes one pose, one twist and one ``/clock`` before it is answered), one call at a
   time; the baseline is a bare rclpy service of the same kind (``--role bare``:
   std_srvs/Trigger answering at once, spun as the node is spun, by
   ``sdf_rotation_ros.ros.spinning.run``) in a process of its own. Both are called the same
   lean way (``send_request`` on the client's handle, then a wait set until the response
   is taken; no executor on the harness side). A repeat is ``--calls`` calls to each,
   alternating in runs of ``--chunk`` (node first in even repeats, bare first in odd
   ones), after 20 discarded warm-up calls each. Printed per server: calls per second
   (1 / mean round trip), round trip p50/p99/max, its CPU per call (``/proc``), refused
   calls; then the ratio node / bare per repeat, its median (the verdict, target ≥ 0.7)
   and the ratio of the median rates.

2b. SimulateSteps throughput (``--role action``, another process): one ``SimulateSteps``
   goal and one ``StepSimulation`` call of the same number of steps (5000 with ``--quick``,
   else 50 000), alternating, 2 (``--quick``) or 2 × ``--repeats`` of each; printed: steps
   per second of wall time of each request, their medians and the ratio action / step.

3. Where the time goes (``--role costs``, in one process, after the others have stopped):
   CPU and wall time per call of the node's fast path at factor 0 with nobody subscribed
   (physics of one publish period, pose + twist, ``/clock``, ``run_steps``) and of the
   executor per callback, on the node and on a bare node; from them, the CPU per simulated
   second the ``FAST_BUDGET_S`` loop needs (one executor callback per budget).

Reused from ``node_timing.py``: the DDS environment check, the subprocess handling
(``Child``), the pose/twist subscriber and the ``/diagnostics`` reader roles. DDS stays on
loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) in a ROS domain of this run's own
(from 10 + pid % 90 on, the first whose DDS ports nobody here has bound; printed;
inherited by every subprocess), both set below before anything can import rclpy; a second
server or ``/clock`` publisher in it (a run that picked the same domain) fails the run. The
main process itself never imports rclpy.
"""

from __future__ import annotations

import os

from dds_domain import free_domain  # bench/ is on sys.path when run as a script

# DDS on loopback only, in this run's own domain: before anything can import rclpy. The
# children (this script and node_timing.py in their roles, attitude_sim) inherit both;
# node_timing's check wants NODE_TIMING_DOMAIN to name the same domain.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
if "NODE_TIMING_DOMAIN" not in os.environ:
    os.environ["NODE_TIMING_DOMAIN"] = str(free_domain(10 + os.getpid() % 90))
os.environ["ROS_DOMAIN_ID"] = os.environ["NODE_TIMING_DOMAIN"]

import argparse
import itertools
import json
import math
import shutil
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import node_timing as nt
import numpy as np

SCRIPT = Path(__file__).resolve()
NODE_NAME = "attitude_sim"
BARE_SERVICE = "/bench_bare_trigger"
PUBLISH_RATE_HZ, PHYSICS_RATE_HZ = 100.0, 1000.0
STEPS_PER_CALL = round(PHYSICS_RATE_HZ / PUBLISH_RATE_HZ)  # one publish period
TARGET_RTF = 50.0
TARGET_STEP_RATIO = 0.7
CONDITIONS = ("none", "state", "clock", "clock+state")
CALL_TIMEOUT_S = 10.0
WARMUP_CALLS = 20
USUAL_CALLS = 300  # part 4: calls the rclpy.spin_until_future_complete way gets per repeat
NS = nt.NS


# ======================================================================================
# Child roles (each runs in its own process)
# ======================================================================================


def _stdin_lines(sink: Callable[[str], None]) -> None:
    """Feed stdin lines to ``sink`` from a daemon thread (os.read: see node_timing)."""

    def read() -> None:
        buf = b""
        while chunk := os.read(0, 4096):
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for line in lines:
                sink(line.decode(errors="replace").strip())

    threading.Thread(target=read, daemon=True).start()


def run_clock_reader(out: str, reliable: bool = False) -> int:
    """Record ``/clock`` (receipt monotonic ns, clock ns) as a follower's TimeSource takes it.

    stdout: ``READY <publishers of /clock>`` after the first message; stdin
    ``END <monotonic ns>``; then writes ``out`` (npz, ``clock``: n × 2 int64) and prints
    ``DONE``.
    """
    nt._check_env()
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    end_ns: list[int] = []
    _stdin_lines(lambda line: end_ns.append(int(line.split()[1])) if line.startswith("END ")
                 else None)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"bench_clock_reader_{os.getpid()}")
    # rclpy's TimeSource subscribes to /clock this way; --clock-reliable: reliable, depth 10
    qos = (QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE) if reliable
           else QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    sub = node.create_subscription(Clock, "/clock", nt._ignore, qos, raw=True)
    wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    unpack_le, unpack_be = struct.Struct("<iI").unpack_from, struct.Struct(">iI").unpack_from
    mono = time.monotonic_ns
    rows: list[int] = []
    ready = False
    while not stop.is_set():
        wait_set.clear_entities()
        wait_set.add_subscription(sub.handle)
        wait_set.wait(20_000_000)
        if sub.handle.pointer in wait_set.get_ready_entities("subscription"):
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                data = taken[0]
                # CDR: 4-byte encapsulation header, then clock.sec (int32), clock.nanosec
                sec, nsec = (unpack_le if data[1] == 1 else unpack_be)(data, 4)
                rows += (mono(), sec * NS + nsec)
        if not ready and rows:
            print(f"READY {node.count_publishers('/clock')}", flush=True)
            ready = True
        if end_ns and mono() >= end_ns[0]:
            break
    if end_ns and not stop.is_set():
        np.savez(out, clock=np.array(rows, dtype=np.int64).reshape(-1, 2))
        print("DONE", flush=True)
    node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()
    return 0


def run_bare_service() -> int:
    """Baseline server: std_srvs/Trigger answering at once, spun as the node is."""
    nt._check_env()
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    from sdf_rotation_ros.ros import spinning

    class BareService(Node):
        def __init__(self) -> None:
            super().__init__("bench_bare_service")
            self.create_service(Trigger, BARE_SERVICE, self._on_call)

        def _on_call(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
            resp.success = True
            return resp

    spinning.run(BareService)
    return 0


def run_harness() -> int:
    """Test-harness side: sets the simulation state and times service round trips.

    stdout: ``READY <servers of each service>`` once the node's services and the bare one
    are there. stdin commands,
    each answered by one line: ``STATE playing|paused`` → ``STATE OK|REFUSED <code> <why>``;
    ``CALLS node|bare N K`` → N calls of each, alternating in runs of K, that one first →
    ``CALLS {json}`` (per service: round-trip times ns, refused calls);
    ``QUIT``.
    """
    nt._check_env()
    import queue

    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerOptions
    from simulation_interfaces.msg import Result, SimulationState
    from simulation_interfaces.srv import SetSimulationState, StepSimulation
    from std_srvs.srv import Trigger

    commands: queue.Queue[str] = queue.Queue()
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    _stdin_lines(commands.put)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"bench_harness_{os.getpid()}")
    clients = {
        "state": node.create_client(SetSimulationState, f"/{NODE_NAME}/set_simulation_state"),
        "node": node.create_client(StepSimulation, f"/{NODE_NAME}/step_simulation"),
        "bare": node.create_client(Trigger, BARE_SERVICE),
    }
    wait_sets = {k: _rclpy.WaitSet(0, 0, 0, 1, 0, 0, node.context.handle) for k in clients}

    def call(key: str, request: Any) -> Any:
        """One round trip: send, wait for this request's response, take it."""
        client, wait_set = clients[key], wait_sets[key]
        handle = client.handle
        with handle:
            seq = handle.send_request(request)
        deadline = time.monotonic() + CALL_TIMEOUT_S
        while time.monotonic() < deadline:
            wait_set.clear_entities()
            wait_set.add_client(handle)
            wait_set.wait(100_000_000)
            if handle.pointer not in wait_set.get_ready_entities("client"):
                continue
            with handle:
                header, response = handle.take_response(client.srv_type.Response)
            if header is not None and header.request_id.sequence_number == seq:
                return response
        raise TimeoutError(f"no response from {client.srv_name} in {CALL_TIMEOUT_S:g} s")

    deadline = time.monotonic() + nt.READY_TIMEOUT_S
    while not all(c.service_is_ready() for c in clients.values()):
        if stop.is_set():
            return 0
        if time.monotonic() > deadline:
            missing = [c.srv_name for c in clients.values() if not c.service_is_ready()]
            print(f"NOSERVICE {' '.join(missing)}", flush=True)
            return 1
        time.sleep(0.05)
    counts = [node.count_services(c.srv_name) for c in clients.values()]
    print(f"READY {' '.join(map(str, counts))}", flush=True)
    step_req = StepSimulation.Request(steps=STEPS_PER_CALL)
    bare_req = Trigger.Request()
    states = {"playing": SimulationState.STATE_PLAYING, "paused": SimulationState.STATE_PAUSED}
    try:
        while not stop.is_set():
            try:
                line = commands.get(timeout=0.1)
            except queue.Empty:
                continue
            if line == "QUIT":
                break
            words = line.split()
            if not words:
                continue
            if words[0] == "STATE":
                req = SetSimulationState.Request()
                req.state.state = states[words[1]]
                res = call("state", req).result
                ok = res.result in (Result.RESULT_OK,
                                    SetSimulationState.Response.ALREADY_IN_TARGET_STATE)
                print(f"STATE {'OK' if ok else 'REFUSED'} {res.result} {res.error_message}",
                      flush=True)
            elif words[0] == "CALLS":
                order = ("node", "bare") if words[1] == "node" else ("bare", "node")
                n, chunk = int(words[2]), int(words[3])
                res = {key: {"lat_ns": [], "refused": 0} for key in order}
                clock = time.perf_counter_ns
                for start in range(0, n, chunk):
                    for key in order:
                        request = step_req if key == "node" else bare_req
                        for _ in range(min(chunk, n - start)):
                            t = clock()
                            resp = call(key, request)
                            res[key]["lat_ns"].append(clock() - t)
                            ok = (resp.result.result == Result.RESULT_OK if key == "node"
                                  else resp.success)
                            res[key]["refused"] += not ok
                print("CALLS " + json.dumps(res), flush=True)
    except TimeoutError as exc:
        print(f"FAILED {exc}", flush=True)
        return 1
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def run_action_throughput(steps: int, repeats: int) -> int:
    """SimulateSteps against StepSimulation, ``steps`` a request, alternating (the action
    first in even repeats); prints ``ACTION {json}`` (wall seconds of each request)."""
    nt._check_env()
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from simulation_interfaces.action import SimulateSteps
    from simulation_interfaces.msg import Result
    from simulation_interfaces.srv import StepSimulation

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"bench_action_{os.getpid()}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    step = node.create_client(StepSimulation, f"/{NODE_NAME}/step_simulation")
    action = ActionClient(node, SimulateSteps, f"/{NODE_NAME}/simulate_steps")

    def wait(future: Any, what: str) -> Any:
        executor.spin_until_future_complete(future, timeout_sec=120.0)
        if not future.done():
            raise TimeoutError(f"no {what} in 120 s")
        return future.result()

    def by_step() -> bool:
        return wait(step.call_async(StepSimulation.Request(steps=steps)),
                    "StepSimulation answer").result.result == Result.RESULT_OK

    def by_action() -> bool:
        goal = wait(action.send_goal_async(SimulateSteps.Goal(steps=steps)), "goal answer")
        if not goal.accepted:
            return False
        return wait(goal.get_result_async(), "goal result").result.result.result == \
            Result.RESULT_OK

    out: dict[str, list[float]] = {"action": [], "step": [], "refused": []}
    try:
        deadline = time.monotonic() + nt.READY_TIMEOUT_S
        while not (step.service_is_ready() and action.server_is_ready()):
            if time.monotonic() > deadline:
                print("FAILED no step_simulation or simulate_steps server", flush=True)
                return 1
            executor.spin_once(timeout_sec=0.05)
        for r in range(repeats):
            order = (("action", by_action), ("step", by_step))
            for key, run in order if r % 2 == 0 else order[::-1]:
                t = time.perf_counter()
                ok = run()
                out[key].append(time.perf_counter() - t)
                if not ok:
                    out["refused"].append(key)
        print("ACTION " + json.dumps(out), flush=True)
    except TimeoutError as exc:
        print(f"FAILED {exc}", flush=True)
        return 1
    finally:
        action.destroy()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def action_part(args: argparse.Namespace, bench: Bench, emit: Callable[[str], None]) -> None:
    """Part 2b: SimulateSteps throughput against StepSimulation, the node paused."""
    steps, repeats = (5000, 2) if args.quick else (50_000, 2 * args.repeats)
    emit("")
    emit(f"2b. SimulateSteps vs StepSimulation, {steps} steps a request, {repeats} each "
         "alternating; steps/s:")
    child = bench.child("action", [*bench.py, "--role", "action", "--calls", str(steps),
                                   "--repeats", str(repeats)])
    try:
        line = child.expect(["ACTION", "FAILED"], 60.0 + 2 * repeats * 120.0,
                            alive=[bench.node])
    finally:
        ended(child)
    if line.startswith("FAILED"):
        raise RuntimeError(f"action: {line}")
    res = json.loads(line[len("ACTION "):])
    rates = {k: [steps / t for t in res[k]] for k in ("action", "step")}
    for k, v in rates.items():
        emit(f"{k:<6} {' '.join(f'{x:.0f}' for x in v)}  median {statistics.median(v):.0f}")
    if res["refused"]:
        raise RuntimeError(f"action: refused requests {res['refused']}")
    a, b = statistics.median(rates["action"]), statistics.median(rates["step"])
    emit(f"RESULT simulate_steps {a:.0f} steps/s vs step_simulation {b:.0f} steps/s: ratio "
         f"{a / b:.2f}")


def run_harness_api(n: int, chunk: int, blind: bool = False) -> int:
    """Part 4: the shipped client, :class:`sdf_rotation_ros.ros.harness.Harness`, as a flight
    software test uses it, against the node (paused) and the bare service, one call at a
    time, alternating in runs of ``chunk``; and ``rclpy.spin_until_future_complete`` (the
    usual way, one node and executor for the whole run, as a test script keeps them) for
    comparison (its first ``USUAL_CALLS`` calls only). Prints ``HARNESS {json}``: per way,
    round-trip times [ns].
    """
    nt._check_env()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from simulation_interfaces.srv import StepSimulation
    from std_srvs.srv import Trigger

    from sdf_rotation_ros.ros.harness import Harness

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    # blind: the same client without pose/twist subscriptions (nobody else has any), to
    # see what a matched subscriber costs the node
    harness = Harness(f"/{NODE_NAME}", states=not blind,
                      name=f"bench_harness_api_{os.getpid()}")
    usual = rclpy.create_node(f"bench_usual_{os.getpid()}")
    executor = SingleThreadedExecutor()
    step_client = usual.create_client(StepSimulation, f"/{NODE_NAME}/step_simulation")
    step_client.wait_for_service(timeout_sec=nt.READY_TIMEOUT_S)
    step_req, bare_req = StepSimulation.Request(steps=STEPS_PER_CALL), Trigger.Request()

    def usual_step() -> None:
        future = step_client.call_async(step_req)
        rclpy.spin_until_future_complete(usual, future, executor=executor)

    ways: dict[str, Callable[[], Any]] = {
        "step": lambda: harness.step(STEPS_PER_CALL),
        "step_nostates": lambda: harness.step(STEPS_PER_CALL, states=False),
        "bare": lambda: harness.call(Trigger, BARE_SERVICE, bare_req),
        "usual": usual_step,
    }
    if blind:
        ways = {"step_blind": ways["step_nostates"], "bare_blind": ways["bare"]}
    for fn in ways.values():  # first calls: connections, caches; discarded
        for _ in range(WARMUP_CALLS):
            fn()
    harness.sync()  # the usual way stepped the node behind the harness's back
    lat: dict[str, list[int]] = {k: [] for k in ways}
    clock = time.perf_counter_ns
    for start in range(0, n, chunk):
        for key, fn in ways.items():
            if key == "usual" and start >= USUAL_CALLS:
                continue  # it only gets slower: 1000 calls took 140 s at load 8
            for _ in range(min(chunk, n - start)):
                t = clock()
                fn()
                lat[key].append(clock() - t)
            if key == "usual":
                harness.sync()  # (not timed) the harness learns the time usual stepped to
    if not blind:
        lat["usual_tasks"] = [len(executor._tasks)]  # what the usual way leaves behind
    lat = {k: v for k, v in lat.items() if v}
    print("HARNESS " + json.dumps(lat), flush=True)
    executor.shutdown()
    usual.destroy_node()
    harness.close()
    rclpy.shutdown()
    return 0


def run_costs(m: int, clock_rate: float | None) -> int:
    """In-process: what the node's fast path costs per publication period at factor 0, with
    nobody subscribed; prints ``COSTS {json}`` (µs per call, CPU of the process and wall).

    The node is built as ``attitude_sim`` builds it (master, factor 0, paused, in namespace
    ``/bench_costs``) and spun, with its input nodes, by the executor
    ``sdf_rotation_ros.ros.spinning`` chooses; the
    executor's cost per callback is measured with a period-0 timer whose callback does
    nothing, on the node and on a bare node with one service.
    """
    nt._check_env()
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import Trigger

    from sdf_rotation_ros.ros import spinning
    from sdf_rotation_ros.ros.attitude_sim import AttitudeSim
    from sdf_rotation_ros.ros.clock_modes import master as master_mod

    params = {"clock_mode": "master", "real_time_factor": "0.0", "start_paused": "true",
              "physics_rate": repr(PHYSICS_RATE_HZ), "publish_rate": repr(PUBLISH_RATE_HZ)}
    if clock_rate is not None:
        params["clock_rate"] = repr(float(clock_rate))
    args = ["--ros-args", "-r", "__ns:=/bench_costs"]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = AttitudeSim()
    bare = Node("bench_costs_bare")
    bare.create_service(Trigger, "trigger", lambda _req, resp: resp)
    master = node.clock
    spp = node.sim.steps_per_publish
    sample = node.sim.step(spp)[-1]
    out: dict[str, Any] = {"executor": spinning.executor_name(),
                           "fast_budget_ms": master_mod.FAST_BUDGET_S * 1e3,
                           "clock_steps": node.config.clock_steps}

    def cost(name: str, fn: Callable[[], Any], batches: int = 5) -> None:
        cpu, wall = [], []
        for _ in range(batches):
            c0, w0 = time.process_time_ns(), time.perf_counter_ns()
            for _ in range(m):
                fn()
            cpu.append((time.process_time_ns() - c0) / m / 1e3)
            wall.append((time.perf_counter_ns() - w0) / m / 1e3)
        out[name] = (statistics.median(cpu), statistics.median(wall))

    cost("physics", lambda: node.sim.step(spp))
    cost("emit", lambda: node.sink.emit([sample]))
    cost("clock", lambda: master._publish_clock(sample.stamp_ns, again=True))
    cost("run_steps", lambda: master.run_steps(spp, final_clock=False))
    for key, which in (("callback_node", node), ("callback_bare", bare)):
        executor = spinning.make_executor(spinning.executor_name())
        spun = [which, *getattr(which, "input_nodes", ())]  # as spinning.run spins them
        for n in spun:
            executor.add_node(n)
        timer = which.create_timer(0.0, lambda: None)
        cost(key, lambda ex=executor: ex.spin_once(timeout_sec=spinning.POLL_S))
        which.destroy_timer(timer)
        for n in spun:
            executor.remove_node(n)
        executor.shutdown()
    print("COSTS " + json.dumps(out), flush=True)
    bare.destroy_node()
    node.destroy_node()
    rclpy.shutdown()
    return 0


# ======================================================================================
# Orchestration (main process; no rclpy here)
# ======================================================================================


def _f(x: float | None, spec: str = ".1f") -> str:
    return "-" if x is None or math.isnan(x) else format(x, spec)


def cpu_s(pid: int) -> float:
    """CPU time [s] the process has used so far, all threads, user + system (0 if gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def clock_metrics(clock: np.ndarray, window: tuple[int, int]) -> dict[str, float]:
    """Real-time factor and receipt rate of ``/clock`` over ``window`` (monotonic ns)."""
    ws, we = window
    sel = clock[(clock[:, 0] >= ws) & (clock[:, 0] <= we)]
    if len(sel) < 2 or sel[-1, 0] == sel[0, 0]:
        return {}
    span_s = (sel[-1, 0] - sel[0, 0]) / NS
    return {"rtf_clock": (sel[-1, 1] - sel[0, 1]) / NS / span_s,
            "clock_rate": (len(sel) - 1) / span_s,
            "clock_back": int(np.count_nonzero(np.diff(sel[:, 1]) < 0))}


def diag_metrics(diags: list, window: tuple[int, int]) -> dict[str, float]:
    """The node's ``achieved_real_time_factor``, time-weighted over the diagnostics periods
    lying wholly inside ``window`` (each value covers the period since the previous one)."""
    ws, we = window
    rows = [(t, v) for t, v in diags if "achieved_real_time_factor" in v]
    num = den = 0.0
    for (t0, _), (t1, v1) in itertools.pairwise(rows):
        if ws <= t0 and t1 <= we:
            num += float(v1["achieved_real_time_factor"]) * (t1 - t0)
            den += t1 - t0
    return {"rtf_diag": num / den} if den else {}


def state_metrics(path: Path, window: tuple[int, int]) -> dict[str, float]:
    """Pose messages received per second and lost (sequence gaps) over ``window``."""
    ws, we = window
    with np.load(path) as npz:
        pose = npz["pose"]
    pose = pose[(pose[:, nt.R_MONO] >= ws) & (pose[:, nt.R_MONO] <= we)]
    if len(pose) < 2:
        return {}
    span_s = (pose[-1, nt.R_MONO] - pose[0, nt.R_MONO]) / NS
    seq = pose[:, nt.SEQ]
    lost = int(np.clip(np.diff(seq) - 1, 0, None).sum()) if (seq >= 0).all() else -1
    return {"pose_rate": (len(pose) - 1) / span_s, "pose_lost": lost}


def ended(child: nt.Child) -> None:
    """Let a child that has finished exit on its own (a SIGINT during its interpreter's
    shutdown would kill it), then collect it; SIGINT only if it does not."""
    try:
        child.proc.wait(nt.STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pass
    child.stop()


class Bench:
    """The node, the harness, the bare service and the /diagnostics reader of one run."""

    def __init__(self, args: argparse.Namespace, tmp: Path, emit: Callable[[str], None]) -> None:
        self.args, self.tmp, self.emit = args, tmp, emit
        self.env = dict(os.environ)  # loopback + this run's domain, set at the top
        self.children: list[nt.Child] = []
        self.py = [sys.executable, str(SCRIPT)]
        self.nt_py = [sys.executable, str(nt.SCRIPT)]

    def child(self, name: str, argv: list[str], protocol: bool = True) -> nt.Child:
        c = nt.Child(name, argv, self.tmp / f"{name}.log", self.env, protocol=protocol)
        self.children.append(c)
        return c

    def start(self) -> None:
        a = self.args
        params = {"clock_mode": "master", "real_time_factor": 0.0, "start_paused": True,
                  "physics_rate": PHYSICS_RATE_HZ, "publish_rate": PUBLISH_RATE_HZ}
        if a.clock_rate is not None:
            params["clock_rate"] = float(a.clock_rate)
        argv = [str(nt.ATTITUDE_SIM), "--ros-args"]
        for k, v in params.items():
            value = "true" if v is True else repr(v)  # doubles as 1000.0, not 1000
            argv += ["-p", f"{k}:={value}"]
        self.node = self.child("node", argv, protocol=False)
        self.diag = self.child("diagnostics", [*self.nt_py, "--role", "diagnostics",
                                               "--out", str(self.tmp / "diag.json")])
        self.bare = self.child("bare", [*self.py, "--role", "bare"], protocol=False)
        self.harness = self.child("harness", [*self.py, "--role", "harness"])
        ready = self.harness.expect(["READY"], nt.READY_TIMEOUT_S, alive=[self.node, self.bare])
        self.check_alone("servers of the harness's services", ready)
        self.diag.expect(["READY"], nt.READY_TIMEOUT_S, alive=[self.node])

    @staticmethod
    def check_alone(what: str, ready: str) -> None:
        """Fail on a READY line counting more than one server or publisher."""
        counts = ready.split()[1:]
        if any(c != "1" for c in counts):
            raise RuntimeError(f"{what}: {'/'.join(counts)}, expected 1 each: another run is "
                               f"in ROS domain {os.environ['ROS_DOMAIN_ID']}")

    def set_state(self, state: str) -> None:
        self.harness.send(f"STATE {state}")
        line = self.harness.expect(["STATE", "FAILED"], nt.READY_TIMEOUT_S, alive=[self.node])
        if not line.startswith("STATE OK"):
            raise RuntimeError(f"SetSimulationState {state}: {line}")

    def settle(self) -> tuple[int, int, float]:
        """Warm-up after a change of subscribers, then the next window: its ends (monotonic
        ns) and the node's CPU time in it [s]."""
        time.sleep(self.args.warmup)
        c0, ws = cpu_s(self.node.proc.pid), time.monotonic_ns()
        time.sleep(self.args.window)
        return ws, time.monotonic_ns(), cpu_s(self.node.proc.pid) - c0

    def rtf_repeat(self, r: int) -> dict[str, dict[str, Any]]:
        """The four conditions of one repeat: windows and where their data are."""
        wait = nt.READY_TIMEOUT_S
        clock_out, state_out = self.tmp / f"clock{r}.npz", self.tmp / f"state{r}.npz"
        windows: dict[str, tuple[int, int, float]] = {}

        def start_clock() -> nt.Child:
            argv = [*self.py, "--role", "clock", "--out", str(clock_out)]
            c = self.child(f"clock{r}", argv + ["--clock-reliable"] * self.args.clock_reliable)
            self.check_alone("publishers of /clock", c.expect(["READY"], wait, alive=[self.node]))
            return c

        def start_state() -> nt.Child:
            c = self.child(f"state{r}", [*self.nt_py, "--role", "subscriber",
                                         "--out", str(state_out)])
            self.check_alone("publishers of pose/twist",
                             c.expect(["READY"], wait, alive=[self.node]))
            return c

        def finish(c: nt.Child, end_ns: int) -> None:
            c.send(f"END {end_ns}", close=True)
            c.expect(["DONE"], wait, alive=[self.node])
            ended(c)

        if r % 2 == 0:  # none, state, clock+state, clock
            windows["none"] = self.settle()
            state = start_state()
            windows["state"] = self.settle()
            clock = start_clock()
            windows["clock+state"] = self.settle()
            finish(state, time.monotonic_ns())
            windows["clock"] = self.settle()
            finish(clock, time.monotonic_ns())
        else:  # the reverse: clock, clock+state, state, none
            clock = start_clock()
            windows["clock"] = self.settle()
            state = start_state()
            windows["clock+state"] = self.settle()
            finish(clock, time.monotonic_ns())
            windows["state"] = self.settle()
            finish(state, time.monotonic_ns())
            windows["none"] = self.settle()
        out: dict[str, dict[str, Any]] = {}
        for cond in CONDITIONS:
            ws, we, cpu = windows[cond]
            m: dict[str, Any] = {"window": (ws, we), "cpu": 100.0 * cpu / ((we - ws) / NS)}
            if cond.startswith("clock"):
                with np.load(clock_out) as npz:
                    m.update(clock_metrics(npz["clock"], (ws, we)))
            if cond.endswith("state"):
                m.update(state_metrics(state_out, (ws, we)))
            out[cond] = m
        for p in (clock_out, state_out):
            p.unlink(missing_ok=True)
        return out

    def calls(self, first: str, n: int) -> dict[str, dict[str, float]]:
        """``n`` round trips to each server, alternating, ``first`` first: per server."""
        servers = {"node": self.node, "bare": self.bare}
        c0 = {k: cpu_s(c.proc.pid) for k, c in servers.items()}
        self.harness.send(f"CALLS {first} {n} {self.args.chunk}")
        line = self.harness.expect(["CALLS", "FAILED"], 2 * n * CALL_TIMEOUT_S,
                                   alive=[self.node, self.bare])
        if line.startswith("FAILED"):
            raise RuntimeError(f"harness: {line}")
        out = {}
        for key, res in json.loads(line[len("CALLS "):]).items():
            cpu = cpu_s(servers[key].proc.pid) - c0[key]
            lat = np.array(res["lat_ns"], dtype=np.float64) / 1e6
            out[key] = {"cps": 1e3 * len(lat) / lat.sum(), "p50": float(np.percentile(lat, 50)),
                        "p99": float(np.percentile(lat, 99)), "max": float(lat.max()),
                        "cpu_ms": 1e3 * cpu / len(lat), "refused": res["refused"]}
        return out

    def stop_all(self) -> list[str]:
        """Stop every child (SIGINT, kill on timeout); notes on those that misbehaved."""
        notes = []
        harness = getattr(self, "harness", None)
        if harness is not None and harness.proc.poll() is None:
            try:
                harness.send("QUIT", close=True)
                ended(harness)
            except OSError:
                pass
        for c in reversed(self.children):
            c.stop()
            if c.killed:
                notes.append(f"{c.name} ignored SIGINT for {nt.STOP_TIMEOUT_S:.0f} s: KILLED")
            elif c.returncode != 0:
                notes.append(f"{c.name} exited with {c.returncode}:\n{c.tail(8)}")
        return notes


RTF_HEADER = (f"{'condition':<12} {'#':>2} {'rtf diag':>9} {'rtf clock':>10} "
              f"{'node CPU %':>11} {'sim s/CPU s':>12} {'clock rcv/s':>12} {'pose rcv/s':>11} "
              f"{'pose lost':>10}")
STEP_HEADER = (f"{'impl':<6} {'#':>2} {'calls/s':>9} {'rtt p50/p99/max ms':>22} "
               f"{'server CPU ms/call':>19} {'refused':>8}")


def rtf_row(cond: str, label: str, m: dict[str, Any]) -> str:
    g = m.get
    rtf = g("rtf_diag", g("rtf_clock"))
    per_cpu = rtf / (g("cpu") / 100.0) if rtf is not None and g("cpu") else None
    return (f"{cond:<12} {label:>2} {_f(g('rtf_diag')):>9} {_f(g('rtf_clock')):>10} "
            f"{_f(g('cpu'), '.0f'):>11} {_f(per_cpu):>12} "
            f"{_f(g('clock_rate'), '.0f'):>12} {_f(g('pose_rate'), '.0f'):>11} "
            f"{_f(g('pose_lost'), '.0f'):>10}")


def step_row(impl: str, label: str, m: dict[str, float]) -> str:
    g = m.get
    rtt = f"{_f(g('p50'), '.2f')}/{_f(g('p99'), '.2f')}/{_f(g('max'), '.1f')}"
    return (f"{impl:<6} {label:>2} {_f(g('cps'), '.0f'):>9} {rtt:>22} "
            f"{_f(g('cpu_ms'), '.3f'):>19} {_f(g('refused'), '.0f'):>8}")


def medians(rows: list[dict[str, Any]]) -> dict[str, float]:
    keys = {k for r in rows for k, v in r.items() if isinstance(v, (int, float))}
    out = {}
    for k in sorted(keys):
        vals = [r[k] for r in rows if k in r and not math.isnan(r[k])]
        if vals:
            out[k] = float(statistics.median(vals))
    return out


def run_costs_child(args: argparse.Namespace, bench: Bench) -> dict[str, Any]:
    """Part 3 in a process of its own, once everything else has stopped."""
    m = 200 if args.quick else 2000
    argv = [*bench.py, "--role", "costs", "--calls", str(m)]
    if args.clock_rate is not None:
        argv += ["--clock-rate", repr(float(args.clock_rate))]
    child = bench.child("costs", argv)
    try:
        line = child.expect(["COSTS"], 120.0)
    finally:
        ended(child)
    return json.loads(line[len("COSTS "):])


def costs_table(c: dict[str, Any]) -> list[str]:
    """Part 3 as printed, with the simulated seconds per CPU second it predicts."""
    budget_us = c["fast_budget_ms"] * 1e3
    run_cpu, run_wall = c["run_steps"]
    cb_node = c["callback_node"][0]
    per_pub = run_cpu + cb_node * run_wall / budget_us  # one executor callback per budget
    per_sim_s_ms = PUBLISH_RATE_HZ * per_pub / 1e3
    rows = [("physics of one publish period (10 RK4 steps)", c["physics"]),
            ("pose + twist: fill, publish() (nobody subscribed)", c["emit"]),
            ("/clock publish()", c["clock"]),
            ("run_steps(10, final_clock=False): all of these", c["run_steps"]),
            ("executor, per callback: the node", c["callback_node"]),
            ("executor, per callback: a bare node, one service", c["callback_bare"])]
    out = [f"3. where the time goes, in-process, nobody subscribed (executor {c['executor']}, "
           f"FAST_BUDGET_S {c['fast_budget_ms']:g} ms, /clock every {c['clock_steps']} "
           "steps), µs per call, CPU / wall:"]
    out += [f"   {name:<52} {cpu:8.1f} / {wall:8.1f}" for name, (cpu, wall) in rows]
    out.append(f"   per simulated second: {PUBLISH_RATE_HZ:g} × (run_steps + the executor's "
               f"callback once per {c['fast_budget_ms']:g} ms) = {per_sim_s_ms:.2f} ms CPU → "
               f"{1e3 / per_sim_s_ms:.0f} simulated s per CPU s (executor "
               f"{100 * cb_node * run_wall / budget_us / per_pub:.0f} %)")
    return out


HARNESS_WAYS = (("step", "harness.step(10)"),
                ("step_nostates", "harness.step(10, states=False)"),
                ("bare", "harness.call(Trigger), bare"),
                ("usual", "rclpy.spin_until_future_complete"),
                ("step_blind", "no pose/twist subscriber: step(10)"),
                ("bare_blind", "no pose/twist subscriber: bare"))


def run_harness_api_child(args: argparse.Namespace, bench: Bench, repeat: int
                          ) -> dict[str, dict[str, float]]:
    """Part 4, one repeat: two processes one after the other (the node and bare service
    running), the second with a harness that subscribes to nothing."""
    res: dict[str, list[int]] = {}
    for blind in (False, True):
        argv = [*bench.py, "--role", "harness-api", "--calls", str(args.calls),
                "--chunk", str(args.chunk)] + ["--out", "blind"] * blind
        child = bench.child(f"harness_api{repeat}{'b' * blind}", argv)
        try:
            line = child.expect(["HARNESS"], 4 * args.calls * CALL_TIMEOUT_S
                                + nt.READY_TIMEOUT_S, alive=[bench.node, bench.bare])
        finally:
            ended(child)
        res.update(json.loads(line[len("HARNESS "):]))
    out: dict[str, dict[str, float]] = {}
    for key, _ in HARNESS_WAYS:
        lat = np.array(res[key], dtype=np.float64) / 1e6
        k = max(1, len(lat) // 10)
        out[key] = {"cps": 1e3 * len(lat) / lat.sum(), "p50": float(np.percentile(lat, 50)),
                    "p99": float(np.percentile(lat, 99)), "first": float(lat[:k].mean()),
                    "last": float(lat[-k:].mean())}
    out["usual"]["tasks"] = res["usual_tasks"][0]
    return out


def harness_row(label: str, r: str, m: dict[str, float]) -> str:
    g = m.get
    return (f"{label:<34} {r:>2} {_f(g('cps'), '.0f'):>9} "
            f"{_f(g('p50'), '.2f'):>7}/{_f(g('p99'), '.2f'):<7} "
            f"{_f(g('first'), '.2f'):>8} {_f(g('last'), '.2f'):>8}")


HARNESS_HEADER = (f"{'way':<34} {'#':>2} {'calls/s':>9} {'p50/p99 ms':>15} "
                  f"{'first ms':>8} {'last ms':>8}")


def harness_part(args: argparse.Namespace, bench: Bench, emit: Callable[[str], None],
                 out: list[dict[str, dict[str, float]]]) -> None:
    """Part 4: the shipped harness client; ``args.repeats`` child processes, one each."""
    emit("")
    emit(f"4. the shipped client (sdf_rotation_ros.ros.harness.Harness), one call at a time, "
         f"{args.calls} calls each way per repeat in runs of {args.chunk}; node paused; "
         "first/last: mean of the first and last tenth of the calls:")
    emit(HARNESS_HEADER)
    bench.set_state("paused")
    for r in range(args.repeats):
        res = run_harness_api_child(args, bench, r)
        out.append(res)
        for key, label in HARNESS_WAYS:
            emit(harness_row(label, str(r + 1), res[key]))
        emit(f"   the usual way left {res['usual']['tasks']:.0f} tasks in its executor")


def harness_summary(rows: list[dict[str, dict[str, float]]],
                    emit: Callable[[str], None]) -> None:
    """Part 4's medians and the ratios to the bare service through the same client."""
    med = {key: medians([r[key] for r in rows]) for key, _ in HARNESS_WAYS}
    emit(HARNESS_HEADER)
    for key, label in HARNESS_WAYS:
        emit(harness_row(label, "", med[key]))
    for key, label in HARNESS_WAYS:
        base = "bare_blind" if key.endswith("_blind") else "bare"
        if key.startswith("bare"):
            continue
        ratios = [r[key]["cps"] / r[base]["cps"] for r in rows]
        emit(f"RESULT {label}: {med[key]['cps']:.0f} calls/s vs bare "
             f"{med[base]['cps']:.0f} calls/s through the same client: ratio "
             f"{statistics.median(ratios):.2f} (per repeat "
             f"{', '.join(f'{x:.2f}' for x in ratios)})")

def run_all(args: argparse.Namespace, emit: Callable[[str], None]) -> int:
    if not nt.ATTITUDE_SIM.exists():
        emit(f"no console script {nt.ATTITUDE_SIM}: install the package into this venv first")
        return 1
    tmp = Path(tempfile.mkdtemp(prefix="sim_control_"))
    clock_desc = ("at every publication" if not args.clock_rate
                  else f"clock_rate {args.clock_rate:g} Hz")
    emit(f"{nt.machine_line('sim_control')}, windows {args.window:g} s after "
         f"{args.warmup:g} s warm-up, {args.repeats} repeat(s), {args.calls} calls to each "
         f"server per repeat in runs of {args.chunk}, executor "
         f"{os.environ.get('SDF_ROTATION_EXECUTOR', 'single')}, logs {tmp}")
    t_start = time.monotonic()
    bench = Bench(args, tmp, emit)
    failed = False
    rtf: dict[str, list[dict[str, Any]]] = {c: [] for c in CONDITIONS}
    steps: dict[str, list[dict[str, float]]] = {"node": [], "bare": []}
    harness_res: list[dict[str, dict[str, float]]] = []
    try:
        bench.start()
        if args.only in (None, "rtf"):
            emit("")
            emit(f"1. real_time_factor 0, physics {PHYSICS_RATE_HZ:g} Hz, pose+twist "
                 f"{PUBLISH_RATE_HZ:g} Hz, /clock {clock_desc}; simulated s per wall s:")
            emit(RTF_HEADER)
            bench.set_state("playing")
            for r in range(args.repeats):
                res = bench.rtf_repeat(r)
                for cond in CONDITIONS:
                    rtf[cond].append(res[cond])
            bench.set_state("paused")
            bench.diag.send("END 0", close=True)
            bench.diag.expect(["DONE"], nt.READY_TIMEOUT_S, alive=[bench.node])
            ended(bench.diag)
            diags = json.loads((tmp / "diag.json").read_text())
            for r in range(args.repeats):
                for cond in CONDITIONS:
                    m = rtf[cond][r]
                    m.update(diag_metrics(diags, m["window"]))
                    emit(rtf_row(cond, str(r + 1), m))
        if args.only in (None, "step"):
            emit("")
            emit(f"2. round trips, one call at a time: StepSimulation of {STEPS_PER_CALL} steps "
                 "(node, paused) vs std_srvs/Trigger (bare):")
            emit(STEP_HEADER)
            bench.calls("node", WARMUP_CALLS)  # first calls: connections, caches; discarded
            for r in range(args.repeats):
                res = bench.calls("node" if r % 2 == 0 else "bare", args.calls)
                for impl in ("node", "bare"):
                    steps[impl].append(res[impl])
                    emit(step_row(impl, str(r + 1), res[impl]))
            action_part(args, bench, emit)
        if args.only in (None, "harness"):
            harness_part(args, bench, emit, harness_res)
    except RuntimeError as exc:
        emit(f"FAILED: {exc}")
        failed = True
    except KeyboardInterrupt:
        emit("interrupted")
        failed = True
    finally:
        notes = bench.stop_all()
    for note in notes:
        emit(f"note: {note}")
    costs = None
    if not failed:
        try:
            costs = run_costs_child(args, bench)
        except RuntimeError as exc:
            emit(f"FAILED: {exc}")
            failed = True
    log = (tmp / "node.log").read_text(errors="replace") if (tmp / "node.log").exists() else ""
    warns = [line for line in log.splitlines() if "WARN" in line or "ERROR" in line]
    if warns:
        emit(f"note: {len(warns)} WARN/ERROR lines in the node's log, first: {warns[0][:160]}")
    emit("")
    emit(f"median over {args.repeats} repeat(s):")
    emit(RTF_HEADER)
    med = {c: medians(rtf[c]) for c in CONDITIONS if rtf[c]}
    for cond, m in med.items():
        emit(rtf_row(cond, "", m))
    emit(STEP_HEADER)
    step_med = {i: medians(steps[i]) for i in steps if steps[i]}
    for impl, m in step_med.items():
        emit(step_row(impl, "", m))
    emit("")
    if "clock+state" in med:
        m = med["clock+state"]
        best = min(m.get("rtf_diag", math.nan), m.get("rtf_clock", math.nan))
        verdict = "ok" if best >= TARGET_RTF else "MISSES"
        emit(f"RESULT rtf with a pose/twist subscriber: diag {_f(m.get('rtf_diag'))}, clock "
             f"{_f(m.get('rtf_clock'))} ({verdict} target ≥ {TARGET_RTF:g}); without: diag "
             f"{_f(med.get('clock', {}).get('rtf_diag'))} (/clock reader only), "
             f"{_f(med.get('none', {}).get('rtf_diag'))} (no subscriber)")
    if "state" in med:
        rtf_state = med["state"].get("rtf_diag", math.nan)
        verdict = "ok" if rtf_state >= TARGET_RTF else "MISSES"
        emit(f"RESULT rtf as a harness subscribes (pose/twist, no /clock reader): diag "
             f"{_f(rtf_state)} ({verdict} target ≥ {TARGET_RTF:g})")
    ratios = [n["cps"] / b["cps"] for n, b in zip(steps["node"], steps["bare"], strict=False)]
    if ratios:
        ratio = statistics.median(ratios)
        verdict = "ok" if ratio >= TARGET_STEP_RATIO else "MISSES"
        node_cps, bare_cps = step_med["node"]["cps"], step_med["bare"]["cps"]
        emit(f"RESULT step {node_cps:.0f} calls/s vs bare {bare_cps:.0f} calls/s: ratio "
             f"{ratio:.2f} ({verdict} target ≥ {TARGET_STEP_RATIO}; median of the per-repeat "
             f"ratios {', '.join(f'{x:.2f}' for x in ratios)}; ratio of the medians "
             f"{node_cps / bare_cps:.2f})")
    if harness_res:
        harness_summary(harness_res, emit)
    if costs is not None:
        emit("")
        for line in costs_table(costs):
            emit(line)
    emit(f"total {time.monotonic() - t_start:.0f} s, load {os.getloadavg()[0]:.2f}")
    if failed or args.keep:
        emit(f"logs kept in {tmp}")
    else:
        shutil.rmtree(tmp, ignore_errors=True)
    return 1 if failed or notes else 0


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 1 repeat, 2 s windows, 100 calls")
    p.add_argument("--repeats", type=int, default=None, help="repeats (default 3, --quick 1)")
    p.add_argument("--window", type=float, default=None,
                   help="real-time-factor window per condition [s] (default 10, --quick 2)")
    p.add_argument("--warmup", type=float, default=None,
                   help="seconds discarded after a change of subscribers (default 1, --quick 0.5)")
    p.add_argument("--calls", type=int, default=None,
                   help="round trips to each server per repeat (default 1000, --quick 100)")
    p.add_argument("--chunk", type=int, default=50,
                   help="calls in a row to one server before switching to the other (50)")
    p.add_argument("--clock-rate", type=float, default=None,
                   help="pass clock_rate to the node (default: not set, /clock at every "
                        "publication)")
    p.add_argument("--clock-reliable", action="store_true",
                   help="the /clock reader subscribes reliable, depth 10 (default: as rclpy's "
                        "TimeSource, best effort, depth 1)")
    p.add_argument("--only", choices=("rtf", "step", "harness"),
                   help="run only part 1, 2 or 4 (the shipped harness client)")
    p.add_argument("--keep", action="store_true", help="keep the logs directory")
    # internal: the roles this script plays in its subprocesses
    p.add_argument("--role", choices=("clock", "bare", "harness", "costs", "action",
                                      "harness-api"),
                   help=argparse.SUPPRESS)
    p.add_argument("--out", default="", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    q = args.quick
    for name, full, quick in (("repeats", 3, 1), ("window", 10.0, 2.0), ("warmup", 1.0, 0.5),
                              ("calls", 1000, 100)):
        if getattr(args, name) is None:
            setattr(args, name, quick if q else full)
    if (args.repeats < 1 or args.window < 1.5 or args.warmup < 0 or args.calls < 1
            or args.chunk < 1):
        p.error("need --repeats >= 1, --window >= 1.5, --warmup >= 0, --calls, --chunk >= 1")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.role == "clock":
        return run_clock_reader(args.out, args.clock_reliable)
    if args.role == "bare":
        return run_bare_service()
    if args.role == "harness":
        return run_harness()
    if args.role == "harness-api":
        return run_harness_api(args.calls, args.chunk, blind=args.out == "blind")
    if args.role == "costs":
        return run_costs(args.calls, args.clock_rate)
    if args.role == "action":
        return run_action_throughput(args.calls, args.repeats)
    return run_all(args, lambda line: print(line, flush=True))


if __name__ == "__main__":
    sys.exit(main())
