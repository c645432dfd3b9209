"""Output timing of the ``attitude_sim`` node against a bare rclpy timer, over loopback DDS.

Run from the repository root::

    .venv/bin/python bench/node_timing.py --quick              # smoke run, 5 s windows, 3 repeats
    .venv/bin/python bench/node_timing.py --duration 60        # the target run (1 repeat)
    .venv/bin/python bench/node_timing.py --duration 30 --flood 20000
    .venv/bin/python bench/node_timing.py --duration 10 --repeats 5

For each configuration (publish 100 Hz / physics 1 kHz, and publish 1 kHz / physics 10 kHz)
two publishers are measured, alternately (node first, then bare first, … to spread the
machine's noise):

``node``
    the ``attitude_sim`` console script, started as a user would:
    ``attitude_sim --ros-args -p publish_rate:=X -p physics_rate:=Y``;
``bare``
    this script in ``--role bare``: a minimal rclpy node with one ``create_timer`` at the
    same publish rate that stamps (``get_clock().now()``), fills and publishes a reused
    PoseStamped and TwistStamped on the same topics with the same QoS, spun the same way
    as the node (``sdf_rotation_ros.ros.spinning.run``: the executor ``SDF_ROTATION_EXECUTOR``
    names, EventsExecutor by default, and the same signal handling).
    With ``--flood`` it also subscribes to ``wrench`` with a callback that only counts, so
    that it takes the same command traffic as the node.

Each measurement runs in its own processes: a subscriber (``--role subscriber``: a small
rclpy process that takes ``pose``/``twist``, reliable keep-last 10, straight from a wait set
without an executor, so it adds as little load as possible), a reader of the node's
``/diagnostics`` (``--role diagnostics``, apart so that the measuring subscriber takes no more
than it does from the bare timer), the publisher under test and,
with ``--flood RATE``, a flooder (``--role flooder``) that sends geometry_msgs/WrenchStamped
on ``wrench`` (frame_id "", small finite force and torque) as fast as it can up to RATE/s.
Discovery is awaited by publisher / subscription counts and the first messages; the window
(``--duration``) starts ``--warmup`` s (default 1 s) after that, so the warm-up is discarded.
Every process is stopped with SIGINT, waited for, and killed only if that times out (reported).

Printed: one line per measurement as it completes (with notes: a child that had to be
killed, or that exited non-zero after SIGINT, with the last lines of its log), the "where the
time goes" table per measurement, then both tables as medians over the repeats, then the
verdict per configuration. The rates are passed as ``1000.0``, not ``1000``: the node
declares them as doubles and refuses an integer literal (exit 2, "configuration error").

* ``rate``: pose messages per second of receipt time (monotonic clock of the subscriber),
  and in % of the nominal rate.
* ``jitter``: |receipt period − nominal period| of successive pose messages, p50/p99/max [ms].
* ``stamp``: successive pose header stamps not exactly 1/publish_rate apart (``viol``) and
  the ticks missing between them (``miss``: Σ round(Δ/period) − 1); the node stamps on a
  grid, so both should be 0; the bare timer stamps ``now()``, so nearly every spacing
  "violates" and ``miss`` counts its skipped timer periods.
* ``unpair``: pose stamps in the window without a twist of the same stamp, and vice versa.
* ``lost``: gaps in the DDS publication sequence numbers of pose (published, never taken).
* ``drift`` [ms], positive when stamps run ahead of real time, three estimates:
  ``span`` = (last stamp − first stamp) − (receipt time elapsed, monotonic);
  ``lag`` = (receipt wall time − stamp) at the start of the window minus the same at its end
  (both realtime clock, so this is the node's clock against its stamps);
  ``fit`` = (slope − 1) × window of a least-squares line stamp = a + slope × receipt time
  (insensitive to single late messages and catch-up bursts, which move the end points).
* A second table says where the time goes: publisher-side jitter from the DDS
  source_timestamp (when ``publish()`` was called, before transport), the time from the
  stamp to ``publish()`` (the node's lateness behind its grid), the transport + take latency
  (receipt wall − source_timestamp), and for the node its own diagnostics over the window
  (late ticks, caught-up publications, slips, accepted commands/s), with ``--flood`` the
  flooder's achieved send rate.
* Finally, per configuration, the ratio node p99 jitter / bare p99 jitter (target ≤ 1.2) and
  the node's drift (target: none over the window: |fit| ≤ 1 ms).

DDS stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) in a ROS domain of this
run's own (60 + pid % 40, printed; inherited by every subprocess), both set below before
anything imports rclpy. The main process itself never imports rclpy.
"""

from __future__ import annotations

import os

# DDS on loopback only, in this run's own domain: before anything can import rclpy. The
# subprocesses (this script in another role, attitude_sim) inherit NODE_TIMING_DOMAIN.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("NODE_TIMING_DOMAIN", str(60 + os.getpid() % 40))
os.environ["ROS_DOMAIN_ID"] = os.environ["NODE_TIMING_DOMAIN"]

import argparse
import json
import math
import platform
import selectors
import shutil
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

SCRIPT = Path(__file__).resolve()
ATTITUDE_SIM = Path(sys.executable).with_name("attitude_sim")
CONFIGS: tuple[tuple[float, float], ...] = ((100.0, 1000.0), (1000.0, 10000.0))  # publish, physics
TARGET_RATIO = 1.2
DRIFT_TOLERANCE_MS = 1.0  # |fitted drift| over the window that still counts as none
READY_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 10.0
TAIL_MARGIN_NS = 300_000_000  # the subscriber records this long past the window (pairing)
NS = 1_000_000_000
# One recorded message: receipt monotonic, receipt wall (realtime), header stamp,
# DDS source_timestamp, DDS received_timestamp (both realtime), publication sequence number.
FIELDS = ("recv_mono", "recv_wall", "stamp", "source", "received", "seq")
R_MONO, R_WALL, STAMP, SOURCE, RECEIVED, SEQ = range(len(FIELDS))


def _check_env() -> None:
    """Refuse to start rclpy anywhere but on loopback in this run's domain."""
    if (os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST"
            or os.environ.get("ROS_DOMAIN_ID") != os.environ.get("NODE_TIMING_DOMAIN")):
        raise SystemExit("node_timing: DDS environment not set up; refusing to start rclpy")


def _ignore(_msg: Any) -> None:
    """Subscription callback that is never called (messages are taken from a wait set)."""


# ======================================================================================
# Child roles (each runs in its own process)
# ======================================================================================


def run_subscriber(out: str, diag_only: bool = False) -> int:
    """Record pose/twist (raw, from a wait set), or with ``diag_only`` only /diagnostics.

    The node's /diagnostics are read by a process of their own: a subscriber that takes
    them too would measure pose/twist with a load the bare timer does not give it.

    stdout protocol: prints ``READY <pose publishers> <twist publishers>`` once both topics
    have a publisher and a first message; stdin takes ``END <monotonic ns>``; at that time
    it writes ``out`` (npz) and prints ``DONE``.
    """
    _check_env()
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    end_ns: list[int] = []

    def read_stdin() -> None:
        # os.read, not sys.stdin: a daemon thread blocked inside sys.stdin's buffered reader
        # holds its lock and keeps the interpreter from exiting.
        buf = b""
        while chunk := os.read(0, 4096):
            buf += chunk
            *lines, buf = buf.split(b"\n")
            end_ns.extend(int(x.split()[1]) for x in lines if x.startswith(b"END "))

    threading.Thread(target=read_stdin, daemon=True).start()

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"timing_subscriber_{os.getpid()}")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE)
    state_subs = [] if diag_only else [
        node.create_subscription(PoseStamped, "pose", _ignore, qos, raw=True),
        node.create_subscription(TwistStamped, "twist", _ignore, qos, raw=True),
    ]
    diag_sub = node.create_subscription(DiagnosticArray, "/diagnostics", _ignore, 10)
    streams: list[tuple[Any, list[int]]] = [(sub, []) for sub in state_subs]
    diags: list[tuple[int, dict[str, str]]] = []
    wait_set = _rclpy.WaitSet(3, 0, 0, 0, 0, 0, node.context.handle)
    ready = False
    unpack_le, unpack_be = struct.Struct("<iI").unpack_from, struct.Struct(">iI").unpack_from
    mono, wall = time.monotonic_ns, time.time_ns
    while not stop.is_set():
        wait_set.clear_entities()
        for sub in (*state_subs, diag_sub):
            wait_set.add_subscription(sub.handle)
        wait_set.wait(20_000_000)
        ready_ptrs = wait_set.get_ready_entities("subscription")
        for sub, buf in streams:
            if sub.handle.pointer not in ready_ptrs:
                continue
            handle = sub.handle
            while True:
                with handle:
                    taken = handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                t_mono, t_wall = mono(), wall()
                data, info = taken
                # CDR: 4-byte encapsulation header (byte 1 = 1: little endian), then
                # header.stamp.sec (int32), header.stamp.nanosec (uint32).
                sec, nsec = (unpack_le if data[1] == 1 else unpack_be)(data, 4)
                seq = info.get("publication_sequence_number")
                buf.extend((t_mono, t_wall, sec * NS + nsec, info["source_timestamp"],
                            info["received_timestamp"], -1 if seq is None else seq))
        if diag_sub.handle.pointer in ready_ptrs:
            while True:
                with diag_sub.handle:
                    taken = diag_sub.handle.take_message(diag_sub.msg_type, False)
                if taken is None:
                    break
                for status in taken[0].status:
                    diags.append((mono(), {kv.key: kv.value for kv in status.values}))
        if not ready and (diag_only or (streams[0][1] and streams[1][1])):
            print(f"READY {node.count_publishers('pose')} {node.count_publishers('twist')}",
                  flush=True)
            ready = True
        if end_ns and mono() >= end_ns[0]:
            break
    if end_ns and not stop.is_set():
        if diag_only:
            Path(out).write_text(json.dumps(diags))
        else:
            np.savez(out, pose=np.array(streams[0][1], dtype=np.int64).reshape(-1, len(FIELDS)),
                     twist=np.array(streams[1][1], dtype=np.int64).reshape(-1, len(FIELDS)))
        print("DONE", flush=True)
    node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()
    return 0


def run_bare(rate: float, wrench_sub: bool) -> int:
    """Baseline: one timer publishing a reused PoseStamped + TwistStamped, spun as the node."""
    _check_env()
    from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE)

    class BareTimer(Node):
        def __init__(self) -> None:
            super().__init__("bare_timer")
            self._pose_pub = self.create_publisher(PoseStamped, "pose", qos)
            self._twist_pub = self.create_publisher(TwistStamped, "twist", qos)
            self._pose = PoseStamped()
            self._pose.header.frame_id = "inertial"
            self._twist = TwistStamped()
            self._twist.header.frame_id = "body"
            self.commands = 0
            if wrench_sub:
                self.create_subscription(WrenchStamped, "wrench", self._on_wrench, qos)
            self.create_timer(1.0 / rate, self._on_tick)

        def _on_wrench(self, _msg: WrenchStamped) -> None:
            self.commands += 1

        def _on_tick(self) -> None:
            sec, nanosec = divmod(self.get_clock().now().nanoseconds, NS)
            pose, twist = self._pose, self._twist
            pose.header.stamp.sec = twist.header.stamp.sec = sec
            pose.header.stamp.nanosec = twist.header.stamp.nanosec = nanosec
            o = pose.pose.orientation
            o.w, o.x, o.y, o.z = 1.0, 0.0, 0.0, 0.0
            a = twist.twist.angular
            a.x, a.y, a.z = 0.0, 0.0, 0.0
            self._pose_pub.publish(pose)
            self._twist_pub.publish(twist)

    # The same start-up, executor, spin and shutdown as attitude_sim.main().
    from sdf_rotation_ros.ros import spinning

    t_start = time.monotonic()
    node = spinning.run(BareTimer)
    if node is not None and wrench_sub:
        span = time.monotonic() - t_start
        print(f"BARE_COMMANDS {node.commands} {span:.3f}", file=sys.stderr, flush=True)
    return 0


def run_flooder(rate: float) -> int:
    """Send WrenchStamped on ``wrench`` as fast as possible up to ``rate``/s until SIGINT.

    Prints ``FLOODING`` once the publisher is matched (or ``NOMATCH`` after 30 s), and at
    the end ``RESULT {json}`` with (monotonic ns, messages sent) checkpoints every 0.1 s.
    """
    _check_env()
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"wrench_flood_{os.getpid()}")
    pub = node.create_publisher(WrenchStamped, "wrench", QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + READY_TIMEOUT_S
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline and not stop.is_set():
        time.sleep(0.01)
    print("FLOODING" if pub.get_subscription_count() else "NOMATCH", flush=True)
    msg = WrenchStamped()
    msg.header.frame_id = ""  # the body frame at the centre of mass
    msg.wrench.force.x = 1e-3
    torque = msg.wrench.torque
    batch = max(1, min(64, int(rate // 500)))
    t0 = time.monotonic_ns()
    sent = 0
    checkpoints = [(t0, 0)]
    next_checkpoint = t0 + NS // 10
    while not stop.is_set():
        for _ in range(batch):
            torque.z = 1e-4 if sent & 1 else -1e-4
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), NS)
            pub.publish(msg)
            sent += 1
        now = time.monotonic_ns()
        if now >= next_checkpoint:
            checkpoints.append((now, sent))
            next_checkpoint += NS // 10
        ahead = sent - (now - t0) * rate / NS
        if ahead > 0:
            time.sleep(ahead / rate)
    checkpoints.append((time.monotonic_ns(), sent))
    print("RESULT " + json.dumps({"checkpoints": checkpoints}), flush=True)
    node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()
    return 0


# ======================================================================================
# Orchestration (main process; no rclpy here)
# ======================================================================================


class Child:
    """A subprocess with a line protocol on stdout; stderr (or everything) to a log file."""

    def __init__(self, name: str, argv: list[str], log: Path, env: dict[str, str],
                 protocol: bool = True) -> None:
        self.name = name
        self.log_path = log
        self._log = open(log, "wb")  # closed in stop()
        self.proc = subprocess.Popen(
            argv, env=env, bufsize=0,
            stdin=subprocess.PIPE if protocol else subprocess.DEVNULL,
            stdout=subprocess.PIPE if protocol else self._log, stderr=self._log,
        )
        self._buf = b""
        self.eof = False
        self.lines: list[str] = []
        self.killed = False
        self.interrupted = False
        self.returncode: int | None = None

    def send(self, line: str, close: bool = False) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line.encode() + b"\n")
        self.proc.stdin.flush()
        if close:
            self.proc.stdin.close()

    def _read(self, timeout: float) -> bool:
        """Read what is available within ``timeout``; False at EOF."""
        if self.proc.stdout is None or self.eof:
            return False
        with selectors.DefaultSelector() as sel:
            sel.register(self.proc.stdout, selectors.EVENT_READ)
            if not sel.select(timeout):
                return True
        chunk = os.read(self.proc.stdout.fileno(), 65536)
        if not chunk:
            self.eof = True
            return False
        self._buf += chunk
        *done, self._buf = self._buf.split(b"\n")
        self.lines += [d.decode(errors="replace") for d in done]
        return True

    def expect(self, prefixes: Sequence[str], timeout: float,
               alive: Sequence[Child] = ()) -> str:
        """The first stdout line starting with one of ``prefixes``; raises on timeout/exit."""
        deadline = time.monotonic() + timeout
        seen = 0
        while True:
            for line in self.lines[seen:]:
                if line.startswith(tuple(prefixes)):
                    self.lines.remove(line)
                    return line
            seen = len(self.lines)
            # a child that exited is reported once everything it printed has been read
            for other in (self, *alive):
                if other.proc.poll() is not None and (other is not self or self.eof):
                    raise RuntimeError(f"{other.name} exited with {other.proc.returncode} "
                                       f"while waiting for {prefixes}:\n{other.tail()}")
            left = deadline - time.monotonic()
            if left <= 0:
                raise RuntimeError(f"timed out after {timeout:.0f} s waiting for {prefixes} "
                                   f"from {self.name}:\n{self.tail()}")
            if not self._read(min(left, 0.2)):
                time.sleep(0.05)  # EOF: the process is exiting

    def tail(self, n: int = 15) -> str:
        if not self._log.closed:
            self._log.flush()
        text = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(f"    | {line}" for line in text[-n:])

    def interrupt(self) -> None:
        """Send SIGINT once (to stop several children at once, then ``stop`` each)."""
        if not self.interrupted and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        self.interrupted = True

    def stop(self, timeout: float = STOP_TIMEOUT_S) -> int:
        """SIGINT (unless ``interrupt`` sent it), wait (reading stdout to the end), kill only
        if that times out."""
        if self.returncode is not None:
            return self.returncode
        self.interrupt()
        deadline = time.monotonic() + timeout
        while self.proc.stdout is not None and time.monotonic() < deadline:
            if not self._read(0.1):
                break
        try:
            self.proc.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.killed = True
            self.proc.kill()
            self.proc.wait()
        for pipe in (self.proc.stdin, self.proc.stdout):
            if pipe is not None:
                pipe.close()
        self._log.close()
        self.returncode = self.proc.returncode
        return self.returncode


@dataclass
class Run:
    """One measurement: metrics for the table plus notes."""

    config: tuple[float, float]
    impl: str
    repeat: int
    m: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if x.size else float("nan")


def _jitter_ms(times_ns: np.ndarray, period_ns: float) -> tuple[float, float, float]:
    if times_ns.size < 2:
        return (float("nan"),) * 3
    jit = np.abs(np.diff(times_ns).astype(np.float64) - period_ns) / 1e6
    return _pct(jit, 50), _pct(jit, 99), float(jit.max())


def analyse(data: Any, window: tuple[int, int], rate: float, flood: dict | None) -> Run:
    """Metrics of one recording over ``window`` (monotonic ns, both ends inclusive)."""
    period = round(NS / rate)
    ws, we = window
    pose_all, twist_all = data["pose"], data["twist"]
    pose = pose_all[(pose_all[:, R_MONO] >= ws) & (pose_all[:, R_MONO] <= we)]
    twist = twist_all[(twist_all[:, R_MONO] >= ws) & (twist_all[:, R_MONO] <= we)]
    run = Run((rate, 0.0), "", 0)
    m = run.m
    n = len(pose)
    m["n"] = n
    if n < 3:
        run.notes.append(f"only {n} pose messages in the window")
        return run
    recv = pose[:, R_MONO]
    m["rate"] = (n - 1) / ((recv[-1] - recv[0]) / NS)
    m["rate_pct"] = 100.0 * m["rate"] / rate
    m["jit_p50"], m["jit_p99"], m["jit_max"] = _jitter_ms(recv, period)
    stamps = pose[:, STAMP]
    d = np.diff(stamps)
    m["stamp_viol"] = int(np.count_nonzero(d != period))
    m["stamp_nonmono"] = int(np.count_nonzero(d <= 0))
    m["stamp_miss"] = int(np.clip(np.rint(d[d > 0] / period) - 1, 0, None).sum())
    pose_set, twist_set = set(pose_all[:, STAMP].tolist()), set(twist_all[:, STAMP].tolist())
    m["unpaired"] = (sum(s not in twist_set for s in stamps.tolist())
                     + sum(s not in pose_set for s in twist[:, STAMP].tolist()))
    m["dup"] = n - len(set(stamps.tolist()))
    seq = pose[:, SEQ]
    m["lost"] = int(np.clip(np.diff(seq) - 1, 0, None).sum()) if (seq >= 0).all() else -1
    # drift, positive when the stamps run ahead of real time
    m["drift_span"] = ((stamps[-1] - stamps[0]) - (recv[-1] - recv[0])) / 1e6
    lag = pose[:, R_WALL] - stamps
    m["lag0"], m["lag1"] = lag[0] / 1e6, lag[-1] / 1e6
    m["drift_lag"] = m["lag0"] - m["lag1"]
    # least-squares line stamp = a + b·receipt: (b − 1)·window; a burst or a late message
    # barely moves it, unlike the end points above
    t_s = (recv - recv[0]) / NS
    slope = np.polyfit(t_s, (stamps - stamps[0]) / NS, 1)[0]
    m["drift_fit"] = (slope - 1.0) * (recv[-1] - recv[0]) / 1e6
    # where the time goes
    m["pub_p50"], m["pub_p99"], m["pub_max"] = _jitter_ms(pose[:, SOURCE], period)
    late = (pose[:, SOURCE] - stamps) / 1e6
    m["late_p50"], m["late_p99"], m["late_max"] = _pct(late, 50), _pct(late, 99), late.max()
    lat = (pose[:, R_WALL] - pose[:, SOURCE]) / 1e6
    m["lat_p50"], m["lat_p99"], m["lat_max"] = _pct(lat, 50), _pct(lat, 99), lat.max()
    take = (pose[:, R_WALL] - pose[:, RECEIVED]) / 1e6
    m["take_p99"] = _pct(take, 99)
    # the node's own diagnostics over the window (cumulative counters)
    diags = [(t, v) for t, v in json.loads(str(data["diag"])) if "late_ticks" in v]
    inside = [(t, v) for t, v in diags if ws <= t <= we]
    if len(inside) >= 2:
        (t0, d0), (t1, d1) = inside[0], inside[-1]
        dt = (t1 - t0) / NS
        for key, name in (("late_ticks", "diag_late"), ("caught_up_publications", "diag_caught"),
                          ("slips", "diag_slips")):
            m[name] = int(d1[key]) - int(d0[key])
        m["diag_cmd_rate"] = (int(d1["commands_accepted"]) - int(d0["commands_accepted"])) / dt
        m["diag_pub_rate"] = (int(d1["publications"]) - int(d0["publications"])) / dt
        m["diag_slips_total"] = int(d1["slips"])
    if flood is not None:
        cps = np.array(flood["checkpoints"], dtype=np.float64)
        sent = np.interp([ws, we], cps[:, 0], cps[:, 1])
        m["flood_rate"] = (sent[1] - sent[0]) / ((we - ws) / NS)
    return run


def measure(impl: str, config: tuple[float, float], args: argparse.Namespace,
            tmp: Path, tag: str, env: dict[str, str]) -> Run:
    """Start subscriber, publisher (and flooder), record one window, stop, analyse."""
    pub_rate, phys_rate = config
    py = [sys.executable, str(SCRIPT)]
    out = tmp / f"{tag}.npz"
    children: list[Child] = []
    flood_result: dict | None = None
    try:
        sub = Child("subscriber", [*py, "--role", "subscriber", "--out", str(out)],
                    tmp / f"{tag}.subscriber.log", env)
        children.append(sub)
        diag_out = tmp / f"{tag}.diag.json"
        diag = Child("diagnostics", [*py, "--role", "diagnostics", "--out", str(diag_out)],
                     tmp / f"{tag}.diagnostics.log", env)
        children.append(diag)
        if impl == "node":
            argv = [str(ATTITUDE_SIM), "--ros-args", "-p", f"publish_rate:={float(pub_rate)!r}",
                    "-p", f"physics_rate:={float(phys_rate)!r}"]
        else:
            argv = [*py, "--role", "bare", "--rate", f"{pub_rate:g}"]
            if args.flood:
                argv.append("--wrench-sub")
        pub = Child(impl, argv, tmp / f"{tag}.{impl}.log", env, protocol=False)
        children.append(pub)
        flooder = None
        if args.flood:
            flooder = Child("flooder", [*py, "--role", "flooder", "--rate", f"{args.flood:g}"],
                            tmp / f"{tag}.flooder.log", env)
            children.append(flooder)
        ready = sub.expect(["READY"], READY_TIMEOUT_S, alive=[pub])
        diag.expect(["READY"], READY_TIMEOUT_S, alive=[pub])
        if flooder is not None:
            flooding = flooder.expect(["FLOODING", "NOMATCH"], READY_TIMEOUT_S, alive=[pub])
            if flooding != "FLOODING":
                raise RuntimeError(f"the flooder found no subscriber on 'wrench' ({impl})")
        ws = time.monotonic_ns() + round(args.warmup * NS)
        we = ws + round(args.duration * NS)
        for child in (sub, diag):
            child.send(f"END {we + TAIL_MARGIN_NS}", close=True)
        for child in (sub, diag):
            child.expect(["DONE"], args.warmup + args.duration + READY_TIMEOUT_S, alive=[pub])
        if pub.proc.poll() is not None:
            raise RuntimeError(f"{impl} exited during the window:\n{pub.tail()}")
        notes = []
        if flooder is not None:
            flooder.stop()
            result = [line for line in flooder.lines if line.startswith("RESULT ")]
            if result:
                flood_result = json.loads(result[-1][len("RESULT "):])
            else:
                notes.append("flooder printed no result")
        for child in reversed(children):
            child.stop()
        for child in children:
            if child.killed:
                notes.append(f"{child.name} ignored SIGINT for {STOP_TIMEOUT_S:.0f} s: KILLED")
            elif child.returncode != 0:
                last = [x for x in child.tail(40).splitlines() if x.strip(" |")]
                why = " / ".join(x.strip(" |") for x in last[-3:])
                notes.append(f"{child.name} exited with {child.returncode} after SIGINT: {why}")
        pubs = ready.split()[1:]
        if pubs != ["1", "1"]:
            notes.append(f"publishers on pose/twist at start: {'/'.join(pubs)} (expected 1/1)")
        with np.load(out) as npz:
            data = {**npz, "diag": np.array(diag_out.read_text())}
        run = analyse(data, (ws, we), pub_rate, flood_result)
        diag_out.unlink()
        log = (tmp / f"{tag}.{impl}.log").read_text(errors="replace")
        warns = [line for line in log.splitlines() if "WARN" in line or "ERROR" in line]
        bare_cmds = [line.split() for line in log.splitlines()
                     if line.startswith("BARE_COMMANDS ")]
        if bare_cmds:
            n_cmd, span = int(bare_cmds[-1][1]), float(bare_cmds[-1][2])
            notes.append(f"bare took {n_cmd / span:.0f} commands/s (whole run, {span:.1f} s,"
                         " warm-up and start-up included)")
        if warns:
            notes.append(f"{len(warns)} WARN/ERROR log lines, first: {warns[0][:160]}")
        run.config, run.impl = config, impl
        run.notes = notes + run.notes
        out.unlink()
        return run
    finally:
        for child in reversed(children):
            child.stop()


def _cfg_name(config: tuple[float, float]) -> str:
    return f"{config[0]:g}/{config[1]:g} Hz"


def _f(x: float, spec: str = ".2f") -> str:
    return "nan" if math.isnan(x) else format(x, spec)


MAIN_HEADER = (f"{'pub/phys':<18} {'impl':<4} {'rate Hz':>8} {'%nom':>6} "
               f"{'jitter p50/p99/max ms':>22} {'viol':>6} {'miss':>5} {'unpair':>6} "
               f"{'lost':>5}  {'drift span/lag/fit ms':>24}")
WHERE_HEADER = (f"{'pub/phys':<18} {'impl':<4} {'pub-side jit p50/p99/max':>25} "
                f"{'stamp→publish p50/p99/max':>26} {'latency p50/p99/max':>21} "
                f"{'late/caught/slips':>17} {'cmd/s':>7} {'flood/s':>8}")


def main_row(label: str, impl: str, m: dict[str, float]) -> str:
    g = m.get
    nan = float("nan")
    jit = f"{_f(g('jit_p50', nan))}/{_f(g('jit_p99', nan))}/{_f(g('jit_max', nan))}"
    drift = (f"{_f(g('drift_span', nan), '+.2f')}/{_f(g('drift_lag', nan), '+.2f')}/"
             f"{_f(g('drift_fit', nan), '+.2f')}")
    return (f"{label:<18} {impl:<4} {_f(g('rate', nan)):>8} {_f(g('rate_pct', nan), '.1f'):>6} "
            f"{jit:>22} {_f(g('stamp_viol', nan), '.0f'):>6} {_f(g('stamp_miss', nan), '.0f'):>5} "
            f"{_f(g('unpaired', nan), '.0f'):>6} {_f(g('lost', nan), '.0f'):>5}  {drift:>24}")


def where_row(label: str, impl: str, m: dict[str, float]) -> str:
    g = m.get
    nan = float("nan")

    def three(key: str) -> str:
        return f"{_f(g(key + '_p50', nan))}/{_f(g(key + '_p99', nan))}/{_f(g(key + '_max', nan))}"

    diag = (f"{_f(g('diag_late', nan), '.0f')}/{_f(g('diag_caught', nan), '.0f')}/"
            f"{_f(g('diag_slips', nan), '.0f')}" if "diag_late" in m else "-")
    cmd = _f(m["diag_cmd_rate"], ".0f") if "diag_cmd_rate" in m else "-"
    flood = _f(m["flood_rate"], ".0f") if "flood_rate" in m else "-"
    return (f"{label:<18} {impl:<4} {three('pub'):>25} {three('late'):>26} {three('lat'):>21} "
            f"{diag:>17} {cmd:>7} {flood:>8}")


def median_metrics(runs: list[Run]) -> dict[str, float]:
    keys = {k for r in runs for k in r.m}
    out = {}
    for k in sorted(keys):
        vals = [r.m[k] for r in runs if k in r.m and not math.isnan(r.m[k])]
        if vals:
            out[k] = float(statistics.median(vals))
    return out


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="smoke run: 5 s windows")
    p.add_argument("--duration", type=float, default=None,
                   help="measurement window per run [s] (default 60, --quick 5)")
    p.add_argument("--repeats", type=int, default=None,
                   help="runs per (config, impl); medians are reported "
                        "(default 3 for windows under 30 s, else 1)")
    p.add_argument("--warmup", type=float, default=1.0,
                   help="seconds discarded after discovery and the first messages")
    p.add_argument("--flood", type=float, default=0.0, metavar="RATE",
                   help="also flood 'wrench' with up to RATE WrenchStamped/s during the windows")
    p.add_argument("--keep", action="store_true", help="keep the logs directory")
    # internal: the roles this script plays in its subprocesses
    p.add_argument("--role", choices=("subscriber", "diagnostics", "bare", "flooder"),
                   help=argparse.SUPPRESS)
    p.add_argument("--rate", type=float, default=100.0, help=argparse.SUPPRESS)
    p.add_argument("--out", default="", help=argparse.SUPPRESS)
    p.add_argument("--wrench-sub", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.duration is None:
        args.duration = 5.0 if args.quick else 60.0
    if args.repeats is None:
        args.repeats = 3 if args.duration < 30 else 1
    if args.duration < 2.5 or args.repeats < 1 or args.flood < 0:
        p.error("need --duration >= 2.5, --repeats >= 1, --flood >= 0")
    return args


def machine_line(name: str) -> str:
    """``NAME: interpreter, CPUs, load, ROS_DOMAIN_ID (loopback)``: the head of every
    benchmark's report (the domain set at the top of each script, before rclpy)."""
    return (f"{name}: {platform.python_implementation()} {platform.python_version()}, "
            f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}, ROS_DOMAIN_ID="
            f"{os.environ['ROS_DOMAIN_ID']} (loopback)")


def run_all(args: argparse.Namespace, emit: Callable[[str], None]) -> int:
    if not ATTITUDE_SIM.exists():
        emit(f"no console script {ATTITUDE_SIM}: install the package into this venv first")
        return 1
    env = dict(os.environ)  # loopback + this run's domain, set at the top of this file
    tmp = Path(tempfile.mkdtemp(prefix="node_timing_"))
    emit(f"{machine_line('node_timing')}, window {args.duration:g} s after "
         f"{args.warmup:g} s warm-up, {args.repeats} repeat(s)"
         + (f", wrench flood up to {args.flood:g}/s" if args.flood else "") + f", logs {tmp}")
    runs: list[Run] = []
    emit("")
    emit(MAIN_HEADER)
    failed = False
    t_start = time.monotonic()
    try:
        for r in range(args.repeats):
            for ci, config in enumerate(CONFIGS):
                order = ("node", "bare") if (r + ci) % 2 == 0 else ("bare", "node")
                for impl in order:
                    tag = f"r{r}_{config[0]:g}_{impl}"
                    run = measure(impl, config, args, tmp, tag, env)
                    run.repeat = r
                    runs.append(run)
                    emit(main_row(f"{_cfg_name(config)} #{r + 1}", impl, run.m))
                    for note in run.notes:
                        emit(f"    note: {note}")
    except RuntimeError as exc:
        emit(f"FAILED: {exc}")
        failed = True
    except KeyboardInterrupt:
        emit("interrupted")
        failed = True
    if runs:
        emit("")
        emit("per run, where the time goes (columns explained below):")
        emit(WHERE_HEADER)
        for run in runs:
            emit(where_row(f"{_cfg_name(run.config)} #{run.repeat + 1}", run.impl, run.m))
    medians: dict[tuple[tuple[float, float], str], dict[str, float]] = {}
    for config in CONFIGS:
        for impl in ("node", "bare"):
            sel = [r for r in runs if r.config == config and r.impl == impl]
            if sel:
                medians[config, impl] = median_metrics(sel)
    if medians:
        emit("")
        emit(f"median over {args.repeats} repeat(s):")
        emit(MAIN_HEADER)
        for (config, impl), m in medians.items():
            emit(main_row(_cfg_name(config), impl, m))
        emit("")
        emit("where the time goes (pose, medians, ms; pub-side = DDS source_timestamp, "
             "latency = receipt wall − source_timestamp;")
        emit("  late/caught/slips, cmd/s = the node's /diagnostics over the window; "
             "flood/s = the flooder's send rate):")
        emit(WHERE_HEADER)
        for (config, impl), m in medians.items():
            emit(where_row(_cfg_name(config), impl, m))
        emit("")
        for config in CONFIGS:
            node, bare = medians.get((config, "node")), medians.get((config, "bare"))
            if not node or not bare or "jit_p99" not in node or "jit_p99" not in bare:
                continue
            ratio = node["jit_p99"] / bare["jit_p99"]
            per_run = []
            for r in range(args.repeats):
                a = [x for x in runs if x.config == config and x.repeat == r]
                pair = {x.impl: x.m.get("jit_p99", float("nan")) for x in a}
                if len(pair) == 2:
                    per_run.append(pair["node"] / pair["bare"])
            drift = node.get("drift_fit", float("nan"))
            drift_ok = abs(drift) <= DRIFT_TOLERANCE_MS
            emit(f"{_cfg_name(config)}: node p99 / bare p99 = {node['jit_p99']:.2f} / "
                 f"{bare['jit_p99']:.2f} ms = {ratio:.2f} "
                 f"({'ok' if ratio <= TARGET_RATIO else 'MISSES'} target ≤ {TARGET_RATIO}; per "
                 f"repeat {', '.join(f'{x:.2f}' for x in per_run)}); node drift over "
                 f"{args.duration:g} s: span {node.get('drift_span', float('nan')):+.2f}, lag "
                 f"{node.get('drift_lag', float('nan')):+.2f}, fit {drift:+.2f} ms "
                 f"({'none' if drift_ok else 'DRIFTS'}); stamp violations "
                 f"{node.get('stamp_viol', float('nan')):.0f}")
    emit(f"total {time.monotonic() - t_start:.0f} s, load {os.getloadavg()[0]:.2f}")
    if failed or args.keep:
        emit(f"logs kept in {tmp}")
    else:
        shutil.rmtree(tmp, ignore_errors=True)
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.role == "subscriber":
        return run_subscriber(args.out)
    if args.role == "diagnostics":
        return run_subscriber(args.out, diag_only=True)
    if args.role == "bare":
        return run_bare(args.rate, args.wrench_sub)
    if args.role == "flooder":
        return run_flooder(args.rate)
    return run_all(args, lambda line: print(line, flush=True))


if __name__ == "__main__":
    sys.exit(main())
