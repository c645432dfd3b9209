"""The ``attitude_sim`` node under a command flood: publication, memory, commands, control plane.

Run from the repository root::

    .venv/bin/python bench/flood.py                 # 60 s windows (about 3.5 min in all)
    .venv/bin/python bench/flood.py --quick         # smoke run: 2 s windows, 15-25 s
    .venv/bin/python bench/flood.py --duration 30 --no-bare --keep

One run, in this order, every process started and stopped (SIGINT, then kill only if it
times out, reported) by this script:

1. ``quiet``: ``attitude_sim`` started through its console script on its defaults
   (100 Hz publish / 1 kHz physics), a subscriber recording pose/twist receipt times, a
   reader of its ``/diagnostics`` and a control-plane client, each in a process of its own
   (the subscriber and the reader are ``bench/node_timing.py``'s roles). For ``--duration``
   s the client calls, one after the other every ``--call-period`` s (default 20 ms), in
   turn: ``~/pause`` (true), ``~/pause`` (false), ``~/reset``, ``get_parameters`` and
   ``set_parameters`` (rcl_interfaces, on ``command_timeout``, set to its default 0.0).
2. ``flood``: ``--publishers`` (default 4) flooder processes (node_timing's flooder role)
   send geometry_msgs/WrenchStamped on ``wrench`` as fast as they can (reliable, keep-last
   10, frame_id "", a tiny torque); after 1 s of flood (``--flood-warmup``) the same client
   loop runs for
   ``--duration`` s. The node's RSS and CPU time are read from /proc at the start and end of
   that window (and RSS every second), its accepted commands from ``/diagnostics``.
3. ``bare``: node_timing's bare rclpy timer node (same topics, QoS, executor and spin loop
   as the node, plus a counting ``wrench`` subscription) under the same flood for
   ``--duration`` s: the baseline for rate and jitter (``--no-bare`` skips it).

A call that has no answer ``--unanswered-after`` s (default 5) after it was sent counts as
unanswered and the client goes on with the next; answers that come later are counted
(``late``). Latency = client-side time from ``call_async`` to the response taken by the
client's executor; unanswered calls count as infinite in the percentiles. Calls slower
than 100 ms are listed in the client's log with the wall time they were sent at
(``--keep`` keeps the logs), to be set against the node's log of the same call.

Printed: per phase the poses received in the window (and in % of the nominal count: the
rate verdict), the jitter |receipt period − nominal| p50/p99/max and stamp checks (from
node_timing's analysis), the node's slips and accepted commands per second (its
``/diagnostics``), the flooders' send rate and the CPU share of the node (or bare timer);
the latency table p50/p99/max, slow (> 100 ms) and unanswered per call and phase; RSS over
the flood window; then the targets and whether each is met: control-plane p99 ≤ 100 ms under
the flood (each call), publication ≥ 99 % of nominal under the flood, RSS growth ≤ 5 MiB
over 60 s (scaled from the window, judged only for windows ≥ 30 s: RSS rises by 1-2 MiB in
the first ~15 s of a flood and then stays flat). Last, where the run's time went.
The exit code is 0 once the run completed, whether or not the targets are met; 1 if it
failed.

DDS stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) in a ROS domain of this
run's own (10 + pid % 90, printed; inherited by every subprocess), both set below before
anything can import rclpy (node_timing's checks use the same variables). The main process
itself never imports rclpy.
"""

from __future__ import annotations

import os

# DDS on loopback only, in this run's own domain: before anything can import rclpy.
# node_timing (imported below) keeps NODE_TIMING_DOMAIN if it is set and copies it to
# ROS_DOMAIN_ID; its child roles refuse to start rclpy without both.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("NODE_TIMING_DOMAIN", str(10 + os.getpid() % 90))
os.environ["ROS_DOMAIN_ID"] = os.environ["NODE_TIMING_DOMAIN"]

import argparse
import itertools
import json
import math
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import node_timing as nt  # after the DDS environment is set

SCRIPT = Path(__file__).resolve()
NS = nt.NS
PUBLISH_RATE = 100.0  # the node's default publish_rate [Hz]
FLOOD_RATE = 1e9  # "as fast as it can": the flooder's rate limit never bites
CALLS = ("pause", "reset", "get_param", "set_param")
TARGET_P99_MS = 100.0
TARGET_RATE_PCT = 99.0
TARGET_RSS_MIB_PER_60S = 5.0
RSS_MIN_WINDOW_S = 30.0  # shorter flood windows: RSS growth printed, not judged
SLOW_NS = 100_000_000  # calls slower than this are listed in the client's log


# ======================================================================================
# Child role: the control-plane client
# ======================================================================================


def _call_loop(phase: str, seconds: float, period_s: float, unanswered_after_s: float,
               sequence: list[tuple[Any, str, Any]], spin: Any,
               stop: threading.Event) -> dict[str, Any]:
    """Call ``sequence`` (client, kind, request) in turn, one call every ``period_s``.

    A call not answered within ``unanswered_after_s`` is left pending and the next one
    sent; at the end pending calls get ``unanswered_after_s`` more. Returns per kind the
    latencies [ns] (-1: not answered within ``unanswered_after_s``) and the counts
    ``late`` (answered after that) and ``never``.
    """
    limit_ns = round(unanswered_after_s * NS)
    end = time.monotonic_ns() + round(seconds * NS)
    period_ns = round(period_s * NS)
    # [kind, t_sent (monotonic ns), future, latency [ns] or None, t_sent (wall s)]
    calls: list[list[Any]] = []
    pending: list[list[Any]] = []

    def sweep() -> None:
        now = time.monotonic_ns()
        for c in pending[:]:
            if c[2].done():
                c[3] = now - c[1]
                pending.remove(c)
                if c[3] > SLOW_NS:  # to the log, with the wall time it was sent at
                    print(f"slow {phase} {c[0]} sent {c[4]:.6f} took {c[3] / 1e6:.1f} ms",
                          file=sys.stderr, flush=True)

    i = 0
    while not stop.is_set() and time.monotonic_ns() < end:
        client, kind, request = sequence[i % len(sequence)]
        i += 1
        t_sent = time.monotonic_ns()
        call = [kind, t_sent, client.call_async(request), None, time.time()]
        calls.append(call)
        pending.append(call)
        while (not stop.is_set() and not call[2].done()
               and time.monotonic_ns() - t_sent < limit_ns):
            spin(min(0.05, (t_sent + limit_ns - time.monotonic_ns()) / NS))
            sweep()
        sweep()
        next_at = t_sent + period_ns
        while not stop.is_set() and time.monotonic_ns() < next_at:
            spin((next_at - time.monotonic_ns()) / NS)
            sweep()
    grace_end = time.monotonic_ns() + limit_ns
    while pending and not stop.is_set() and time.monotonic_ns() < grace_end:
        spin(0.05)
        sweep()
    result: dict[str, Any] = {k: [] for k in CALLS}
    late = 0
    for kind, _t, _f, lat, _wall in calls:
        if lat is not None and lat > limit_ns:
            late += 1
        result[kind].append(-1 if lat is None or lat > limit_ns else lat)
    result["late"] = late
    result["never"] = len(pending)
    return result


def run_client(node_name: str, unanswered_after_s: float) -> int:
    """Call the node's services and parameter services on request, record the latencies.

    stdin protocol: ``RUN <phase> <seconds> <period s>`` makes one calling loop; at its end
    (plus a grace of ``unanswered_after_s`` for late answers) it prints
    ``RESULT <phase> {json}``: per call kind a list of latencies [ns], -1 for unanswered,
    and the count of answers that came after ``unanswered_after_s``. ``READY`` once every
    service has a server. Ends on SIGINT or at EOF.
    """
    nt._check_env()
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import SetBool, Trigger

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"flood_client_{os.getpid()}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    base = f"/{node_name}"
    set_req = SetParameters.Request(parameters=[Parameter(
        name="command_timeout",
        value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.0))])
    clients = {
        "pause": node.create_client(SetBool, f"{base}/pause"),
        "reset": node.create_client(Trigger, f"{base}/reset"),
        "get_param": node.create_client(GetParameters, f"{base}/get_parameters"),
        "set_param": node.create_client(SetParameters, f"{base}/set_parameters"),
    }
    # one round: (kind, request); pause on and off both count as "pause"
    sequence = [
        ("pause", SetBool.Request(data=True)),
        ("pause", SetBool.Request(data=False)),
        ("reset", Trigger.Request()),
        ("get_param", GetParameters.Request(names=["command_timeout"])),
        ("set_param", set_req),
    ]

    def spin(seconds: float) -> None:
        executor.spin_once(timeout_sec=max(0.0, seconds))

    while not stop.is_set() and not all(c.service_is_ready() for c in clients.values()):
        spin(0.05)
    print("READY", flush=True)

    lines: list[str] = []
    lock = threading.Condition()

    def read_stdin() -> None:
        buf = b""
        while chunk := os.read(0, 4096):
            buf += chunk
            *done, buf = buf.split(b"\n")
            with lock:
                lines.extend(d.decode() for d in done)
                lock.notify()
        with lock:
            lines.append("EOF")
            lock.notify()

    threading.Thread(target=read_stdin, daemon=True).start()
    while not stop.is_set():
        with lock:
            if not lines:
                lock.wait(0.1)
            line = lines.pop(0) if lines else ""
        if line == "EOF":
            break
        if not line.startswith("RUN "):
            continue
        _, phase, seconds, period = line.split()
        result = _call_loop(phase, float(seconds), float(period), unanswered_after_s,
                            [(clients[kind], kind, req) for kind, req in sequence], spin, stop)
        print(f"RESULT {phase} " + json.dumps(result), flush=True)
    node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()
    return 0


# ======================================================================================
# Orchestration (main process; no rclpy here)
# ======================================================================================


def proc_rss_kib(pid: int) -> int:
    """Resident set size of ``pid`` [KiB] from /proc/<pid>/status (VmRSS)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for pid {pid}")


def proc_cpu_s(pid: int) -> float:
    """User + system CPU time of ``pid`` [s] from /proc/<pid>/stat."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    fields = stat[stat.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@dataclass
class Phase:
    """What one phase measured."""

    name: str
    window: tuple[int, int] = (0, 0)  # monotonic ns
    m: dict[str, float] = field(default_factory=dict)  # node_timing.analyse metrics
    calls: dict[str, Any] = field(default_factory=dict)
    rss_kib: list[tuple[int, int]] = field(default_factory=list)  # (monotonic ns, KiB)
    cpu_s: tuple[float, float] = (math.nan, math.nan)
    flood_rate: float = math.nan
    notes: list[str] = field(default_factory=list)


TIMELINE: list[tuple[str, float]] = []  # (what ended, monotonic s): where a run's time goes


def _mark(what: str) -> None:
    TIMELINE.append((what, time.monotonic()))


def _stop_all(children: list[nt.Child], notes: list[str], tested: nt.Child) -> None:
    """Stop every child; notes on those that had to be killed or exited non-zero.

    This script's own roles get SIGINT all at once; ``tested`` (the node or the bare timer)
    gets its one SIGINT once the children started after it (flooders, client) have exited.
    """
    for child in children:
        if child is not tested:
            child.interrupt()
    for child in reversed(children):
        child.stop()
    for child in children:
        if child.killed:
            notes.append(f"{child.name} ignored SIGINT for {nt.STOP_TIMEOUT_S:.0f} s: KILLED")
        elif child.returncode not in (0, None):
            notes.append(f"{child.name} exited with {child.returncode} after SIGINT:\n"
                         f"{child.tail(5)}")


def _let_exit(children: list[nt.Child]) -> None:
    """Wait for children that end by themselves after ``DONE`` (a SIGINT while rclpy is
    shutting down there ends them with -2); ``Child.stop`` deals with any still running."""
    for child in children:
        try:
            child.proc.wait(nt.STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pass


def _spawn_flooders(args: argparse.Namespace, tmp: Path, tag: str, env: dict[str, str],
                    children: list[nt.Child]) -> list[nt.Child]:
    """Start ``--publishers`` flooder processes (added to ``children`` at once)."""
    py = [sys.executable, str(SCRIPT)]
    flooders = [nt.Child(f"flooder{i}", [*py, "--role", "flooder", "--rate", f"{FLOOD_RATE:g}"],
                         tmp / f"{tag}.flooder{i}.log", env) for i in range(args.publishers)]
    children += flooders
    return flooders


def _await_flooders(flooders: list[nt.Child], alive: list[nt.Child]) -> None:
    """Wait until every flooder is matched and flooding."""
    for f in flooders:
        if f.expect(["FLOODING", "NOMATCH"], nt.READY_TIMEOUT_S, alive=alive) != "FLOODING":
            raise RuntimeError(f"{f.name} found no subscriber on 'wrench'")


def _stop_flooders(flooders: list[nt.Child]) -> None:
    """SIGINT to all at once, then wait for each."""
    for f in flooders:
        f.interrupt()
    for f in flooders:
        f.stop()


def _flood_rate(flooders: list[nt.Child], window: tuple[int, int]) -> float:
    """Sum of the flooders' send rates over ``window`` [msg/s] (after they were stopped)."""
    total = 0.0
    ws, we = window
    for f in flooders:
        result = [line for line in f.lines if line.startswith("RESULT ")]
        if not result:
            return math.nan
        cps = np.array(json.loads(result[-1][len("RESULT "):])["checkpoints"], dtype=np.float64)
        sent = np.interp([ws, we], cps[:, 0], cps[:, 1])
        total += (sent[1] - sent[0]) / ((we - ws) / NS)
    return total


def _client_run(client: nt.Child, phase: Phase, args: argparse.Namespace,
                alive: list[nt.Child], on_second: Any = None) -> None:
    """One calling loop of the client over ``--duration`` s; fills ``phase.calls``."""
    ws = time.monotonic_ns()
    client.send(f"RUN {phase.name} {args.duration!r} {args.call_period!r}")
    we = ws + round(args.duration * NS)
    while time.monotonic_ns() < we:
        time.sleep(min(1.0, max(0.0, (we - time.monotonic_ns()) / NS)))
        if on_second is not None:
            on_second()
        for child in alive:
            if child.proc.poll() is not None:
                raise RuntimeError(f"{child.name} exited with {child.proc.returncode} "
                                   f"during {phase.name}:\n{child.tail()}")
    phase.window = (ws, we)
    line = client.expect([f"RESULT {phase.name} "], args.unanswered_after + nt.READY_TIMEOUT_S,
                         alive=alive)
    phase.calls = json.loads(line.split(" ", 2)[2])


def run_node_phases(args: argparse.Namespace, tmp: Path,
                    env: dict[str, str]) -> tuple[Phase, Phase]:
    """Phases 1 and 2: the node without and with the flood."""
    py = [sys.executable, str(SCRIPT)]
    quiet, flood = Phase("quiet"), Phase("flood")
    children: list[nt.Child] = []
    flooders: list[nt.Child] = []
    out, diag_out = tmp / "node.npz", tmp / "node.diag.json"
    try:
        sub = nt.Child("subscriber", [*py, "--role", "subscriber", "--out", str(out)],
                       tmp / "node.subscriber.log", env)
        diag = nt.Child("diagnostics", [*py, "--role", "diagnostics", "--out", str(diag_out)],
                        tmp / "node.diagnostics.log", env)
        node = nt.Child("attitude_sim", [str(nt.ATTITUDE_SIM)], tmp / "node.log", env,
                        protocol=False)
        client = nt.Child("client", [*py, "--role", "client", "--unanswered-after",
                                     f"{args.unanswered_after!r}"], tmp / "client.log", env)
        children += [sub, diag, node, client]
        for child in (sub, diag, client):
            child.expect(["READY"], nt.READY_TIMEOUT_S, alive=[node])
        _mark("node start-up")
        time.sleep(args.warmup)
        pid = node.proc.pid

        _client_run(client, quiet, args, [node])
        _mark("quiet")
        flooders = _spawn_flooders(args, tmp, "flood", env, children)
        _await_flooders(flooders, [node])
        _mark("flooders start-up")
        time.sleep(args.flood_warmup)
        cpu0 = proc_cpu_s(pid)
        flood.rss_kib.append((time.monotonic_ns(), proc_rss_kib(pid)))
        _client_run(client, flood, args, [node], on_second=lambda: flood.rss_kib.append(
            (time.monotonic_ns(), proc_rss_kib(pid))))
        flood.rss_kib.append((time.monotonic_ns(), proc_rss_kib(pid)))
        flood.cpu_s = (cpu0, proc_cpu_s(pid))
        _mark("flood")
        _stop_flooders(flooders)
        flood.flood_rate = _flood_rate(flooders, flood.window)
        for child in (sub, diag):
            child.send(f"END {time.monotonic_ns() + nt.TAIL_MARGIN_NS}", close=True)
        for child in (sub, diag):
            child.expect(["DONE"], nt.READY_TIMEOUT_S, alive=[node])
        _let_exit([sub, diag])
        _stop_all(children, quiet.notes, tested=node)
        _mark("node stop")
        with np.load(out) as npz:
            data = {**npz, "diag": np.array(diag_out.read_text())}
        for phase in (quiet, flood):
            phase.m = nt.analyse(data, phase.window, PUBLISH_RATE, None).m
        warns = [x for x in node.tail(10_000).splitlines() if "WARN" in x or "ERROR" in x]
        if warns:
            quiet.notes.append(f"{len(warns)} WARN/ERROR lines from the node, first: "
                               f"{warns[0].strip(' |')[:160]}")
        return quiet, flood
    finally:
        for child in reversed(children):
            child.stop()


def run_bare_phase(args: argparse.Namespace, tmp: Path, env: dict[str, str]) -> Phase:
    """Phase 3: the bare timer under the same flood (rate and jitter baseline)."""
    py = [sys.executable, str(SCRIPT)]
    bare = Phase("bare")
    children: list[nt.Child] = []
    out = tmp / "bare.npz"
    try:
        sub = nt.Child("subscriber", [*py, "--role", "subscriber", "--out", str(out)],
                       tmp / "bare.subscriber.log", env)
        pub = nt.Child("bare", [*py, "--role", "bare", "--rate", f"{PUBLISH_RATE:g}",
                                "--wrench-sub"], tmp / "bare.log", env, protocol=False)
        children += [sub, pub]
        # started with the bare timer: they flood it from its first match on, and the
        # window opens only after both warm-ups
        flooders = _spawn_flooders(args, tmp, "bare", env, children)
        sub.expect(["READY"], nt.READY_TIMEOUT_S, alive=[pub])
        _await_flooders(flooders, [pub])
        _mark("bare start-up")
        time.sleep(args.warmup + args.flood_warmup)
        ws = time.monotonic_ns()
        we = ws + round(args.duration * NS)
        pid = pub.proc.pid
        cpu0 = proc_cpu_s(pid)
        bare.rss_kib.append((time.monotonic_ns(), proc_rss_kib(pid)))
        sub.send(f"END {we + nt.TAIL_MARGIN_NS}", close=True)
        while time.monotonic_ns() < we:
            time.sleep(min(1.0, max(0.0, (we - time.monotonic_ns()) / NS)))
            bare.rss_kib.append((time.monotonic_ns(), proc_rss_kib(pid)))
        bare.cpu_s = (cpu0, proc_cpu_s(pid))
        sub.expect(["DONE"], nt.READY_TIMEOUT_S, alive=[pub])
        _let_exit([sub])
        _mark("bare")
        bare.window = (ws, we)
        _stop_flooders(flooders)
        bare.flood_rate = _flood_rate(flooders, bare.window)
        _stop_all(children, bare.notes, tested=pub)
        _mark("bare stop")
        with np.load(out) as npz:
            data = {**npz, "diag": np.array("[]")}
        bare.m = nt.analyse(data, bare.window, PUBLISH_RATE, None).m
        return bare
    finally:
        for child in reversed(children):
            child.stop()


# -- report ------------------------------------------------------------------------------


def latency_stats(lat_ns: list[int]) -> dict[str, float]:
    """n, unanswered, slow (> the p99 target), p50/p99/max [ms] of one call kind.

    Unanswered calls (-1) count as infinite.
    """
    x = np.array([math.inf if v < 0 else v / 1e6 for v in lat_ns], dtype=np.float64)
    if not x.size:
        return {"n": 0, "unanswered": 0, "slow": 0, "p50": math.nan, "p99": math.nan,
                "max": math.nan}
    return {"n": int(x.size), "unanswered": int(np.isinf(x).sum()),
            "slow": int((x > TARGET_P99_MS).sum()),
            "p50": float(np.percentile(x, 50, method="higher")),
            "p99": float(np.percentile(x, 99, method="higher")), "max": float(x.max())}


def _ms(x: float) -> str:
    if math.isinf(x):
        return "inf"
    return "nan" if math.isnan(x) else (f"{x:.1f}" if x < 100 else f"{x:.0f}")


def report(quiet: Phase, flood: Phase, bare: Phase | None, args: argparse.Namespace,
           emit: Any) -> bool:
    """Print the tables and the verdict; True if every target is met."""
    nan = math.nan
    emit("")
    emit("publication (pose receipt times; poses = received in the window, %nom = poses / "
         "(window × 100 Hz);")
    emit("  jitter = |receipt period − 10 ms|; slips and cmd/s from the node's /diagnostics):")
    emit(f"{'phase':<14} {'poses':>6} {'%nom':>6} {'jitter p50/p99/max ms':>22} "
         f"{'stamp viol':>10} {'lost':>5} {'slips':>5} {'cmd/s':>7} {'flood msg/s':>11} "
         f"{'CPU %':>6}")
    rows = [("node quiet", quiet), ("node flood", flood)] + ([("bare flood", bare)]
                                                            if bare else [])
    for label, p in rows:
        g = p.m.get
        jit = f"{nt._f(g('jit_p50', nan))}/{nt._f(g('jit_p99', nan))}/{nt._f(g('jit_max', nan))}"
        dt = (p.window[1] - p.window[0]) / NS
        cpu = 100 * (p.cpu_s[1] - p.cpu_s[0]) / dt if dt > 0 else nan
        p.m["count_pct"] = 100 * g("n", 0) / (dt * PUBLISH_RATE) if dt > 0 else nan
        emit(f"{label:<14} {g('n', 0):>6.0f} {nt._f(p.m['count_pct'], '.1f'):>6} "
             f"{jit:>22} {nt._f(g('stamp_viol', nan), '.0f'):>10} "
             f"{nt._f(g('lost', nan), '.0f'):>5} {nt._f(g('diag_slips', nan), '.0f'):>5} "
             f"{nt._f(g('diag_cmd_rate', nan), '.0f'):>7} {nt._f(p.flood_rate, '.0f'):>11} "
             f"{nt._f(cpu, '.0f'):>6}")
    emit("")
    emit(f"control plane (client in its own process, one call every {args.call_period:g} s; "
         f"latency p50/p99/max ms;")
    emit(f"  slow = over {TARGET_P99_MS:g} ms, unans = no answer after "
         f"{args.unanswered_after:g} s):")
    emit(f"{'call':<10} {'quiet n':>7} {'p50/p99/max':>20} {'slow':>4} {'unans':>5}   "
         f"{'flood n':>7} {'p50/p99/max':>20} {'slow':>4} {'unans':>5}")
    worst_p99 = 0.0
    for kind in CALLS:
        cells = []
        for p in (quiet, flood):
            st = latency_stats(p.calls.get(kind, []))
            three = f"{_ms(st['p50'])}/{_ms(st['p99'])}/{_ms(st['max'])}"
            cells.append(f"{st['n']:>7} {three:>20} {st['slow']:>4} {st['unanswered']:>5}")
        worst_p99 = max(worst_p99, st["p99"]) if st["n"] else math.inf
        emit(f"{kind:<10} {cells[0]}   {cells[1]}")
    for p in (quiet, flood):
        if p.calls.get("late") or p.calls.get("never"):
            emit(f"  {p.name}: {p.calls['late']} answers came after {args.unanswered_after:g} s,"
                 f" {p.calls['never']} never within {args.unanswered_after:g} s more")
    emit("")
    scaled = nan
    for label, p in (("node", flood), ("bare", bare)):
        if p is None or len(p.rss_kib) < 2:
            continue
        rss = p.rss_kib
        dt_rss = (rss[-1][0] - rss[0][0]) / NS
        growth_mib = (rss[-1][1] - rss[0][1]) / 1024
        per_60 = growth_mib * 60.0 / dt_rss if dt_rss > 0 else nan
        if label == "node":
            scaled = per_60
        series = " ".join(f"{r / 1024:.1f}" for _, r in rss[::max(1, len(rss) // 12)])
        emit(f"{label} RSS over the flood window: {rss[0][1] / 1024:.1f} -> "
             f"{rss[-1][1] / 1024:.1f} MiB in {dt_rss:.0f} s: {growth_mib:+.2f} MiB"
             + (f" ({per_60:+.2f} MiB per 60 s)" if dt_rss < 59 else "")
             + f"; samples [MiB]: {series}")
    for p in (quiet, flood) + ((bare,) if bare else ()):
        for note in p.notes:
            emit(f"  note ({p.name}): {note}")
    rate_pct = flood.m.get("count_pct", nan)
    ok_lat = worst_p99 <= TARGET_P99_MS
    ok_rate = rate_pct >= TARGET_RATE_PCT
    # RSS grows by 1-2 MiB in the first ~15 s of a flood, then stays flat: a shorter
    # window scaled to 60 s would judge that step, not a leak.
    judge_rss = args.duration >= RSS_MIN_WINDOW_S
    ok_rss = scaled <= TARGET_RSS_MIB_PER_60S or not judge_rss
    emit("")
    emit("targets:")
    emit(f"  control-plane p99 under the flood ≤ {TARGET_P99_MS:g} ms: worst call "
         f"{_ms(worst_p99)} ms: {'met' if ok_lat else 'MISSED'}")
    bare_pct = bare.m.get("count_pct", nan) if bare else nan
    emit(f"  publication rate under the flood ≥ {TARGET_RATE_PCT:g} %: {nt._f(rate_pct, '.2f')} %"
         f" (bare timer {nt._f(bare_pct, '.2f')} %): {'met' if ok_rate else 'MISSED'}")
    verdict = ("met" if ok_rss else "MISSED") if judge_rss else \
        f"not judged (window < {RSS_MIN_WINDOW_S:g} s)"
    emit(f"  RSS growth ≤ {TARGET_RSS_MIB_PER_60S:g} MiB over 60 s: {scaled:+.2f} MiB: {verdict}")
    return ok_lat and ok_rate and ok_rss


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 2 s windows, 0.5 s warm-ups")
    p.add_argument("--duration", type=float, default=None,
                   help="window of each phase [s] (default 60, --quick 2)")
    p.add_argument("--publishers", type=int, default=4, help="flooder processes (default 4)")
    p.add_argument("--call-period", type=float, default=0.02,
                   help="one control-plane call every this many seconds (default 0.02)")
    p.add_argument("--unanswered-after", type=float, default=5.0,
                   help="a call without answer after this many seconds is unanswered")
    p.add_argument("--warmup", type=float, default=None,
                   help="seconds after discovery before the first window (default 1, --quick 0.5)")
    p.add_argument("--flood-warmup", type=float, default=None,
                   help="seconds of flood before its window (default 1, --quick 0.5)")
    p.add_argument("--no-bare", action="store_true", help="skip the bare-timer phase")
    p.add_argument("--keep", action="store_true", help="keep the logs directory")
    # internal: the roles this script plays in its subprocesses
    p.add_argument("--role", choices=("subscriber", "diagnostics", "bare", "flooder", "client"),
                   help=argparse.SUPPRESS)
    p.add_argument("--rate", type=float, default=100.0, help=argparse.SUPPRESS)
    p.add_argument("--out", default="", help=argparse.SUPPRESS)
    p.add_argument("--wrench-sub", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--node-name", default="attitude_sim", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.duration is None:
        args.duration = 2.0 if args.quick else 60.0
    for name in ("warmup", "flood_warmup"):
        if getattr(args, name) is None:
            setattr(args, name, 0.5 if args.quick else 1.0)
    if args.duration < 1 or args.publishers < 1 or args.call_period <= 0:
        p.error("need --duration >= 1, --publishers >= 1, --call-period > 0")
    return args


def run_all(args: argparse.Namespace, emit: Any) -> int:
    if not nt.ATTITUDE_SIM.exists():
        emit(f"no console script {nt.ATTITUDE_SIM}: install the package into this venv first")
        return 1
    env = dict(os.environ)  # loopback + this run's domain, set at the top of this file
    tmp = Path(tempfile.mkdtemp(prefix="flood_"))
    emit(f"{nt.machine_line('flood')}, executor "
         f"{env.get('SDF_ROTATION_EXECUTOR', 'single')}, {args.publishers} flood publishers, "
         f"windows {args.duration:g} s, logs {tmp}")
    t_start = time.monotonic()
    _mark("start")
    try:
        quiet, flood = run_node_phases(args, tmp, env)
        bare = None if args.no_bare else run_bare_phase(args, tmp, env)
    except RuntimeError as exc:
        emit(f"FAILED: {exc}")
        emit(f"logs kept in {tmp}")
        return 1
    ok = report(quiet, flood, bare, args, emit)
    steps = ", ".join(f"{what} {t - t_prev:.1f}"
                      for (_, t_prev), (what, t) in itertools.pairwise(TIMELINE))
    emit(f"total {time.monotonic() - t_start:.0f} s ({steps} s), load {os.getloadavg()[0]:.2f}")
    if args.keep:
        emit(f"logs kept in {tmp}")
    else:
        shutil.rmtree(tmp, ignore_errors=True)
    emit("all targets met" if ok else "some targets MISSED")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.role == "client":
        return run_client(args.node_name, args.unanswered_after)
    if args.role in ("subscriber", "diagnostics"):
        return nt.run_subscriber(args.out, diag_only=args.role == "diagnostics")
    if args.role == "bare":
        return nt.run_bare(args.rate, args.wrench_sub)
    if args.role == "flooder":
        return nt.run_flooder(args.rate)
    return run_all(args, lambda line: print(line, flush=True))


if __name__ == "__main__":
    sys.exit(main())
