"""Issue 20's three ROS rows, measured: the CCSDS lockstep example, master mode at factor 0,
and the node's CPU in realtime against a bare rclpy publisher of the same messages.

Run from the repository root::

    .venv/bin/python bench/ros_rows.py --quick            # smoke run, a few s per part
    .venv/bin/python bench/ros_rows.py                    # the rows, 3 repeats, medians
    .venv/bin/python bench/ros_rows.py --only rtf --window 10 --repeats 5

Parts (``--only`` one of them):

``lockstep``
    ``examples/fsw_ccsds_pd.py --lockstep --duration D`` (a paused master node on
    ``config/microsat.yaml`` stepped by the package's test harness one control period,
    50 ms, at a time) against ``--in-process`` (the same without ROS: the Simulator and its
    bus in the example's process), each a subprocess, alternating, ``--repeats`` of each:
    wall time and CPU time of the process tree (``resource.getrusage(RUSAGE_CHILDREN)``
    deltas: the node is a waited-for grandchild, so it is counted). The round-trip cost per
    step is estimated as (lockstep − in-process) / steps, with the fixed cost (start-up,
    discovery, shutdown: one run of one step each way, not with ``--quick``) taken off.
    One in-process run of 4 × ``--profile-duration`` simulated s (``--quick``: 1 ×) has its
    stepping loop (``run_lockstep``) profiled (cProfile, thread CPU time): where its time
    goes, by part (the flight software's own Python, the Simulator, packet encoding,
    sockets, …).
    Target (issue 20): D = 200 s in ≤ 10 s wall on a quiet machine.
``rtf``
    ``attitude_sim --params-file config/microsat.yaml -p clock_mode:=master
    -p real_time_factor:=0.0 -p start_paused:=false`` with one ``/clock`` reader (the QoS of
    rclpy's TimeSource: best effort, depth 1; ``sim_control.py --role clock``) and a reader
    of ``/diagnostics`` (``node_timing.py --role diagnostics``); after ``--warmup`` s, a window
    of ``--window`` s: RTF = Δclock / Δwall of the ``/clock`` messages received in it, and
    the node's own ``achieved_real_time_factor`` (time-weighted over the diagnostics periods
    inside the window). The same with ``config/attitude_sim.yaml`` (no devices), alternating,
    so that the device cost shows. Then one microsat node at factor 0 run under cProfile
    (thread CPU time, from ``--warmup`` s after it spins, for ``--profile-duration`` s, with
    the /clock reader): the share of rclpy ``publish()`` (the C call: conversion from
    Python, CDR serialisation, the DDS write), the Simulator step, message building
    (``ros/messages.py``, ``ros/outputs.py``, ``ros/device_publishers.py``), rclpy's
    executor and the rest. The profile slows the node several times while the executor's
    callbacks come per wall time, so it overstates the executor; hence also, without a
    profiler (``--role costs``, a child per parameter file, not with ``--quick``): the
    node in-process, nobody subscribed, CPU per simulated second of its whole fast path
    (``run_steps``) and of its parts (the Simulator's steps, the sensor readings taken at
    emission, the output guard, ``publish()`` of every message and its
    ``serialize_message`` alone, the rest), against the running node's CPU per simulated
    second (the rest of it: the executor, DDS's threads, the reader's delivery).
    Target (issue 20): RTF ≥ 100 with microsat.
``cpu``
    the node in realtime with microsat, nobody subscribed, for ``--window`` s after
    ``--warmup`` s: its CPU time (``/proc/<pid>/stat`` utime + stime, all threads) per wall
    second. The baseline (``--role bare``, a child): first a probe (``--role discover``,
    once, against a running node) lists what the node publishes — for each topic its type,
    QoS (``get_publishers_info_by_topic``) and rate (subscribed and counted for
    ``--discover`` s, one message of each kept) — then a plain rclpy node publishes those
    kept messages (header stamps refreshed) on the same topics with the same QoS at the same
    rates, spun as the node is (``sdf_rotation_ros.ros.spinning.run``: SingleThreadedExecutor
    unless ``SDF_ROTATION_EXECUTOR`` says otherwise), two ways: ``bare``, one timer at the
    highest rate with a divisor per topic (as the issue has it), and ``bare@<publish
    rate>``, the timer at the node's own tick (the rate of pose) and a faster topic
    published twice a tick, as the node publishes its 200 Hz IMU. Node and the two bare
    ones run in turn, never together, each first once in three repeats; the verdict is
    the median of the per-repeat ratios node / the cheaper bare one (the floor).
    Target (issue 20): ≤ 1.3×.

Printed: each part's runs, then the three rows with their targets and verdicts, then the
profile summaries. Nothing here asserts a time. The nodes and children import the package
of this checkout (``PYTHONPATH`` = the repository, prepended). DDS stays on loopback in a
ROS domain of this run's own (``NODE_TIMING_DOMAIN`` if set, else the first free one from
10 + pid % 90), set below before anything can import rclpy; the main process never
imports rclpy.
"""

from __future__ import annotations

import os

from dds_domain import free_domain  # bench/ is on sys.path when run as a script

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
if "NODE_TIMING_DOMAIN" not in os.environ:
    os.environ["NODE_TIMING_DOMAIN"] = str(free_domain(10 + os.getpid() % 90))
os.environ["ROS_DOMAIN_ID"] = os.environ["NODE_TIMING_DOMAIN"]

import argparse
import json
import math
import pickle
import pstats
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import node_timing as nt
import numpy as np
import sim_control as sc

SCRIPT = Path(__file__).resolve()
REPO = SCRIPT.parent.parent
EXAMPLE = REPO / "examples" / "fsw_ccsds_pd.py"
MICROSAT, PLAIN = REPO / "config" / "microsat.yaml", REPO / "config" / "attitude_sim.yaml"
CONTROL_PERIOD_S = 0.05  # the example's control rate, 20 Hz: one lockstep step
NS = nt.NS
TARGET_LOCKSTEP_S, TARGET_RTF, TARGET_CPU_RATIO = 10.0, 100.0, 1.3
READY_TIMEOUT_S = nt.READY_TIMEOUT_S
# The node, as its console script starts it (entry.attitude_sim), but from this checkout
NODE_CODE = "from sdf_rotation_ros.entry import attitude_sim; attitude_sim()"
# The same under cProfile, from the first executor round $ROS_ROWS_PROFILE_DELAY s after the
# node started spinning (start-up left out) to SIGINT, dumped to $ROS_ROWS_PROFILE
NODE_PROFILE_CODE = """
import cProfile, os, sys, time
from sdf_rotation_ros.entry import finish, quiet_start
quiet_start()
from sdf_rotation_ros.ros import spinning
from sdf_rotation_ros.ros.attitude_sim import main
prof = cProfile.Profile(time.thread_time)  # CPU of this thread: not the machine's load
delay = float(os.environ["ROS_ROWS_PROFILE_DELAY"])
start = []
spin_once = spinning.OrderedExecutor.spin_once
def profiled_spin_once(self, *args, **kwargs):
    if not start:
        start.append(time.monotonic() + delay)
    elif start[0] and time.monotonic() >= start[0]:
        start[0] = 0
        prof.enable()
    return spin_once(self, *args, **kwargs)
spinning.OrderedExecutor.spin_once = profiled_spin_once
code = main()
prof.disable()
prof.dump_stats(os.environ["ROS_ROWS_PROFILE"])
finish(code)
"""
# The example in-process, its run_lockstep loop under cProfile (thread CPU time): set-up and
# imports left out. argv: example, profile out, then the example's arguments.
EXAMPLE_PROFILE_CODE = """
import cProfile, runpy, sys, time
from pathlib import Path
example, out = sys.argv[1], sys.argv[2]
sys.path.insert(0, str(Path(example).parent))
import fsw_ccsds_common
prof = cProfile.Profile(time.thread_time)
run_lockstep = fsw_ccsds_common.run_lockstep
def profiled(*args, **kwargs):
    t0 = time.perf_counter()
    prof.enable()
    try:
        return run_lockstep(*args, **kwargs)
    finally:
        prof.disable()
        print(f"LOOP_WALL {time.perf_counter() - t0:.6f}", file=sys.stderr, flush=True)
fsw_ccsds_common.run_lockstep = profiled
sys.argv = [example, *sys.argv[3:]]
try:
    runpy.run_path(example, run_name="__main__")
except SystemExit as exc:
    if exc.code:
        raise
prof.dump_stats(out)
"""
# Topics every rclpy node has; not part of what the node publishes for its users
ROS_OWN_TOPICS = ("/rosout", "/parameter_events")


def child_env(**extra: str) -> dict[str, str]:
    """This process's environment (loopback, this run's domain) with this checkout first on
    PYTHONPATH, so that every child imports the package measured here."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH")) if p)
    env.update(extra)
    return env


def node_argv(params: Path, *assignments: str, profile: bool = False) -> list[str]:
    argv = [sys.executable, "-c", NODE_PROFILE_CODE if profile else NODE_CODE, "--ros-args",
            "--params-file", str(params)]
    for a in assignments:
        argv += ["-p", a]
    return argv


def wait_log(child: nt.Child, text: str, timeout: float = READY_TIMEOUT_S) -> None:
    """Wait until ``text`` appears in the child's log (the node's "attitude_sim ready")."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if child.proc.poll() is not None:
            raise RuntimeError(f"{child.name} exited with {child.proc.returncode}:\n"
                               f"{child.tail()}")
        child._log.flush()
        if text in child.log_path.read_text(errors="replace"):
            return
        time.sleep(0.1)
    raise RuntimeError(f"{child.name}: no {text!r} in {timeout:.0f} s:\n{child.tail()}")


def stop_checked(child: nt.Child, notes: list[str]) -> None:
    child.stop()
    if child.killed:
        notes.append(f"{child.name} ignored SIGINT: KILLED")
    elif child.returncode != 0:
        notes.append(f"{child.name} exited with {child.returncode}:\n{child.tail(8)}")


def _f(x: float | None, spec: str = ".2f") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _med(xs: list[float]) -> float:
    return float(statistics.median(xs)) if xs else float("nan")


# ======================================================================================
# Profiles: cProfile's tottime by part (what no part matches goes to its main caller's)
# ======================================================================================


def _part_of(func: tuple[str, int, str], parts: list[tuple[str, Callable[[str, str], bool]]]
             ) -> str | None:
    filename, _, name = func
    for label, match in parts:
        if match(filename, name):
            return label
    return None


def profile_parts(path: Path, parts: list[tuple[str, Callable[[str, str], bool]]],
                  top: int = 12) -> tuple[float, dict[str, float], list[str]]:
    """(total tottime, tottime per part, the top entries by tottime) of a cProfile dump.
    A function no part matches (a built-in, the standard library's ``contextlib``, …) is
    charged to the part of its heaviest caller (up to three callers up)."""
    st = pstats.Stats(str(path))
    raw: dict[Any, Any] = st.stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in raw.values())
    share: dict[str, float] = {label: 0.0 for label, _ in parts}
    share["other"] = 0.0

    def part(func: Any, depth: int = 0) -> str:
        label = _part_of(func, parts)
        if label is not None:
            return label
        callers = raw.get(func, (0, 0, 0, 0, {}))[4]
        if callers and depth < 3:
            caller = max(callers, key=lambda c: callers[c][2])
            return part(caller, depth + 1)
        return "other"

    for func, (_, _, tt, _, _) in raw.items():
        share[part(func)] += tt
    rows = sorted(raw.items(), key=lambda kv: -kv[1][2])[:top]
    lines = []
    for (filename, line, name), (_, nc, tt, ct, _) in rows:
        where = name if filename == "~" else f"{_short(filename)}:{line}({name})"
        lines.append(f"   {tt:7.3f} s {100 * tt / total:5.1f} %  {nc:9d} calls  "
                     f"cum {ct:7.3f} s  {where}")
    return total, share, lines


def publish_callers(path: Path) -> list[str]:
    """rclpy's ``Publisher.publish`` by caller: calls and cumulative s (the /clock
    publication, with a reader in another process, against the rest)."""
    raw: dict[Any, Any] = pstats.Stats(str(path)).stats  # type: ignore[attr-defined]
    out = []
    for func, (_, _, _, _, callers) in raw.items():
        if func[0].endswith("rclpy/publisher.py") and func[2] == "publish":
            for (f, line, name), (_, nc, _, ct) in sorted(callers.items(),
                                                        key=lambda kv: -kv[1][3]):
                per = 1e6 * ct / nc if nc else float("nan")
                out.append(f"     {ct:7.3f} s {nc:8d} calls {per:7.1f} µs/call  from "
                           f"{_short(f)}:{line}({name})")
    return out


def _short(filename: str) -> str:
    for marker in ("site-packages/", "sdf_rotation_ros/", "examples/"):
        if marker in filename:
            head = "" if marker == "site-packages/" else marker
            return head + filename.split(marker, 1)[1]
    return Path(filename).name


def _pkg(filename: str, *subs: str) -> bool:
    return any(f"sdf_rotation_ros/{s}" in filename for s in subs)


def _startup(f: str, n: str) -> bool:
    return "importlib" in f or any(k in f for k in ("numba/", "llvmlite/", "/yaml/"))


LOCKSTEP_PARTS: list[tuple[str, Callable[[str, str], bool]]] = [
    ("start-up (imports, numba, YAML)", _startup),
    ("flight software (examples/)", lambda f, n: "/examples/" in f),
    ("packet encoding (buses/, ccsds)", lambda f, n: _pkg(f, "buses/")),
    ("sockets (send/recv/select)", lambda f, n: f == "~" and any(
        k in n for k in ("sendto", "recv", "select", "poll", "socket"))),
    ("Simulator (the rest of sdf_rotation_ros)", lambda f, n: "sdf_rotation_ros/" in f),
    ("numpy (Python side)", lambda f, n: "numpy/" in f),
]

NODE_PARTS: list[tuple[str, Callable[[str, str], bool]]] = [
    ("start-up (imports, numba, YAML)", _startup),
    ("rclpy publish() C call (conversion, CDR, DDS write)",
     lambda f, n: f == "~" and "publish" in n and "rclpy" in n),
    ("rclpy Python (publisher, executor, timers)", lambda f, n: "/rclpy/" in f),
    ("message building (ros/messages, outputs, device_publishers)",
     lambda f, n: _pkg(f, "ros/messages.py", "ros/outputs.py", "ros/device_publishers.py")),
    ("generated message classes (setters, asserts)", lambda f, n: "_msg/_" in f
     or "/msg/_" in f),
    ("rest of the node (ros/)", lambda f, n: _pkg(f, "ros/")),
    ("Simulator step (the rest of sdf_rotation_ros)", lambda f, n: "sdf_rotation_ros/" in f),
    ("numpy (Python side)", lambda f, n: "numpy/" in f),
]


def part_lines(total: float, share: dict[str, float]) -> list[str]:
    return [f"   {label:<52} {t:7.3f} s {100 * t / total:5.1f} %"
            for label, t in sorted(share.items(), key=lambda kv: -kv[1]) if t >= 5e-4]


# ======================================================================================
# Part 1: the CCSDS lockstep example
# ======================================================================================


def run_example(mode: str, duration: float, tmp: Path) -> dict[str, float]:
    """One run of the example (``--lockstep`` or ``--in-process``): wall and tree CPU [s]."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, str(EXAMPLE), f"--{mode}", "--duration",
                          f"{duration:g}"], check=False, capture_output=True, text=True,
                         env=child_env(), cwd=tmp, timeout=600)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise RuntimeError(f"{EXAMPLE.name} --{mode} exited with {res.returncode}:\n"
                           f"{res.stdout[-800:]}{res.stderr[-1500:]}")
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"wall": wall, "cpu": cpu}


def lockstep_part(args: argparse.Namespace, tmp: Path, emit: Callable[[str], None]
                  ) -> dict[str, Any]:
    d = args.duration
    steps = round(d / CONTROL_PERIOD_S)
    emit(f"1. CCSDS lockstep example: {EXAMPLE.name} --duration {d:g} ({steps} steps of "
         f"{CONTROL_PERIOD_S * 1e3:g} ms), {args.repeats} repeat(s), alternating; "
         "wall and CPU of the process tree [s]")
    emit(f"   {'mode':<12} {'#':>2} {'wall':>8} {'CPU':>8}")
    runs: dict[str, list[dict[str, float]]] = {"lockstep": [], "in-process": []}
    for r in range(args.repeats):
        for mode in (("lockstep", "in-process") if r % 2 == 0 else ("in-process", "lockstep")):
            m = run_example(mode, d, tmp)
            runs[mode].append(m)
            emit(f"   {mode:<12} {r + 1:>2} {m['wall']:8.2f} {m['cpu']:8.2f}")
    med = {mode: {k: _med([m[k] for m in ms]) for k in ("wall", "cpu")}
           for mode, ms in runs.items()}
    # the fixed cost (start-up, the node's discovery, shutdown): one run of one step each
    # way, unless --quick; the per-step round trip is what remains
    one = {mode: run_example(mode, CONTROL_PERIOD_S, tmp) for mode in runs} if not args.quick \
        else {mode: {"wall": 0.0, "cpu": 0.0} for mode in runs}
    n = steps - 1 if not args.quick else steps
    per_step = {k: 1e3 * ((med["lockstep"][k] - one["lockstep"][k])
                          - (med["in-process"][k] - one["in-process"][k])) / n
                for k in ("wall", "cpu")}
    per_step_ms, per_step_cpu_ms = per_step["wall"], per_step["cpu"]
    if not args.quick:
        emit(f"   one step only (the fixed cost: start-up, discovery, shutdown): lockstep "
             f"{one['lockstep']['wall']:.2f} s wall / {one['lockstep']['cpu']:.2f} s CPU, "
             f"in-process {one['in-process']['wall']:.2f} s / {one['in-process']['cpu']:.2f} s")
    emit(f"   median: lockstep {med['lockstep']['wall']:.2f} s wall / "
         f"{med['lockstep']['cpu']:.2f} s CPU, in-process {med['in-process']['wall']:.2f} s "
         f"/ {med['in-process']['cpu']:.2f} s; per step, lockstep − in-process"
         f"{', fixed costs taken off' if not args.quick else ''}: {per_step_ms:.2f} ms wall, "
         f"{per_step_cpu_ms:.2f} ms CPU (the harness round trip through the node)")
    # one in-process run under cProfile
    prof = tmp / "lockstep_in_process.prof"
    pd = args.profile_duration if args.quick else 4 * args.profile_duration
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", EXAMPLE_PROFILE_CODE, str(EXAMPLE), str(prof),
                          "--in-process", "--duration", f"{pd:g}"], check=False,
                         capture_output=True, text=True, env=child_env(), cwd=tmp, timeout=600)
    whole = time.perf_counter() - t0
    profile: list[str] = []
    loop = [float(ln.split()[1]) for ln in res.stderr.splitlines() if ln.startswith("LOOP_WALL")]
    if res.returncode != 0 or not prof.exists() or not loop:
        profile.append(f"   (profile run failed, exit {res.returncode}: {res.stderr[-400:]})")
    else:
        total, share, top = profile_parts(prof, LOCKSTEP_PARTS)
        profile.append(f"in-process example, --duration {pd:g} ({round(pd / CONTROL_PERIOD_S)} "
                       f"steps): the process {whole:.2f} s wall, its stepping loop "
                       f"(run_lockstep) {loop[0]:.2f} s wall under cProfile; the loop's "
                       f"{total:.2f} s of CPU (thread time, cProfile's overhead in it), by part:")
        profile += part_lines(total, share)
        profile.append("   top entries by tottime:")
        profile += top
    return {"median": med, "one": one, "steps": steps, "per_step_ms": per_step_ms,
            "per_step_cpu_ms": per_step_cpu_ms, "profile": profile, "duration": d}


# ======================================================================================
# Part 2: master mode at factor 0
# ======================================================================================


def rtf_once(params: Path, args: argparse.Namespace, tmp: Path, tag: str,
             notes: list[str]) -> dict[str, float]:
    """One node at factor 0 with a /clock reader and a /diagnostics reader: one window."""
    env = child_env()
    clock_out, diag_out = tmp / f"clock_{tag}.npz", tmp / f"diag_{tag}.json"
    node = nt.Child(f"node_{tag}", node_argv(
        params, "clock_mode:=master", "real_time_factor:=0.0", "start_paused:=false"),
        tmp / f"node_{tag}.log", env, protocol=False)
    children = [node]
    try:
        diag = nt.Child(f"diag_{tag}", [sys.executable, str(nt.SCRIPT), "--role",
                                        "diagnostics", "--out", str(diag_out)],
                        tmp / f"diag_{tag}.log", env)
        children.append(diag)
        clock = nt.Child(f"clock_{tag}", [sys.executable, str(sc.SCRIPT), "--role", "clock",
                                          "--out", str(clock_out)], tmp / f"clock_{tag}.log", env)
        children.append(clock)
        diag.expect(["READY"], READY_TIMEOUT_S, alive=[node])
        sc.Bench.check_alone("publishers of /clock",
                             clock.expect(["READY"], READY_TIMEOUT_S, alive=[node]))
        time.sleep(args.warmup)
        c0, ws = sc.cpu_s(node.proc.pid), time.monotonic_ns()
        time.sleep(args.window)
        we, cpu = time.monotonic_ns(), sc.cpu_s(node.proc.pid) - c0
        for c in (clock, diag):
            c.send(f"END {we}", close=True)
        for c in (clock, diag):
            c.expect(["DONE"], READY_TIMEOUT_S, alive=[node])
            sc.ended(c)
        with np.load(clock_out) as npz:
            m = sc.clock_metrics(npz["clock"], (ws, we))
        m.update(sc.diag_metrics(json.loads(diag_out.read_text()), (ws, we)))
        m["cpu_pct"] = 100.0 * cpu / ((we - ws) / NS)
        if m.get("rtf_clock"):
            m["cpu_ms_per_sim_s"] = 1e3 * cpu / (m["rtf_clock"] * (we - ws) / NS)
        return m
    finally:
        for c in reversed(children):
            stop_checked(c, notes)


def rtf_profile(args: argparse.Namespace, tmp: Path, notes: list[str]) -> list[str]:
    """The microsat node at factor 0 under cProfile with the /clock reader attached."""
    prof = tmp / "node_factor0.prof"
    env = child_env(ROS_ROWS_PROFILE=str(prof), ROS_ROWS_PROFILE_DELAY=str(args.warmup),
                    SDF_ROTATION_EXECUTOR="single")
    node = nt.Child("node_profile", node_argv(
        MICROSAT, "clock_mode:=master", "real_time_factor:=0.0", "start_paused:=false",
        profile=True), tmp / "node_profile.log", env, protocol=False)
    children = [node]
    try:
        clock = nt.Child("clock_profile", [sys.executable, str(sc.SCRIPT), "--role", "clock",
                                           "--out", str(tmp / "clock_profile.npz")],
                         tmp / "clock_profile.log", env)
        children.append(clock)
        clock.expect(["READY"], READY_TIMEOUT_S, alive=[node])
        time.sleep(args.warmup)
        c0 = sc.cpu_s(node.proc.pid)
        time.sleep(args.profile_duration)
        process_cpu = sc.cpu_s(node.proc.pid) - c0
    finally:
        for c in reversed(children):
            stop_checked(c, notes)
    out: list[str] = []
    if not prof.exists():
        return [f"   (no profile written: {node.tail(5)})"]
    total, share, top = profile_parts(prof, NODE_PARTS)
    out.append(f"microsat node at factor 0 under cProfile, ~{args.profile_duration:g} s after "
               f"{args.warmup:g} s of spinning, /clock reader attached: the executor's thread "
               f"{total:.2f} s CPU (thread time, cProfile's overhead in it) of the process's "
               f"{process_cpu:.2f} s (/proc; the rest: DDS's own threads, and the profile's "
               "start lies up to 0.1 s apart), by part:")
    out += part_lines(total, share)
    out.append("   top entries by tottime:")
    out += top
    out.append("   rclpy Publisher.publish by caller (cumulative thread CPU; the C publish() "
               "inside the running node costs several times what it costs alone, below):")
    out += publish_callers(prof)[:8]
    return out


def run_costs(out: str, params: str) -> int:
    """Child role: the factor-0 fast path per simulated second, in parts, without a profiler.

    One paused master node of ``params`` in this process (a namespace of its own, nobody
    subscribed), no executor: CPU (``time.process_time``, best of 3 simulated seconds) of
    the Simulator alone (``sim.step`` of one publication period at a time, nothing emitted)
    and of the node's whole fast path (``run_steps``: the Simulator, the messages, every
    ``publish()``, ``/clock``); and per message the node publishes, ``serialize_message``
    (Python → CDR) and ``publish()`` [µs, best of 5 × 200] and how many go out per
    simulated second. Writes ``out`` (JSON).
    """
    nt._check_env()
    import rclpy
    from rclpy.serialization import serialize_message
    from rclpy.signals import SignalHandlerOptions

    from sdf_rotation_ros.ros.attitude_sim import AttitudeSim

    rclpy.init(args=["--ros-args", "--params-file", params, "-r",
                     f"__ns:=/ros_rows_costs_{os.getpid()}", "-p", "clock_mode:=master",
                     "-p", "real_time_factor:=0.0", "-p", "start_paused:=true"],
               signal_handler_options=SignalHandlerOptions.NO)
    node = AttitudeSim()
    kept: dict[str, tuple[Any, Any]] = {}
    counts: dict[str, int] = {}
    ns = node.get_namespace()
    pubs = list(node.publishers)
    for pub in pubs:
        orig = pub.publish
        name = pub.topic_name.replace(ns, "", 1).lstrip("/")  # as the node's users see it

        def wrapped(msg: Any, _orig: Any = orig, _name: str = name) -> None:
            kept.setdefault(_name, (_orig, msg))
            counts[_name] = counts.get(_name, 0) + 1
            _orig(msg)

        pub.publish = wrapped  # type: ignore[method-assign]
    sim, master = node.sim, node.clock
    spp = sim.steps_per_publish
    periods = round(NS / sim.publish_ns)  # one simulated second
    master.run_steps(spp * periods, final_clock=False)  # warm-up: every device published
    counts.clear()
    master.run_steps(spp * periods, final_clock=False)  # what one simulated s publishes
    per_s = dict(counts)
    for pub in pubs:
        del pub.publish  # the class's own again: no wrapper in the timings below

    def per_sim_s(call: Callable[[], Any]) -> float:
        """CPU ms of one simulated second of ``call`` (one period each), best of 3."""
        rounds = []
        for _ in range(3):
            t0 = time.process_time()
            for _ in range(periods):
                call()
            rounds.append(1e3 * (time.process_time() - t0))
        return min(rounds)

    fast_ms = per_sim_s(lambda: master.run_steps(spp, final_clock=False))
    sim_ms = per_sim_s(lambda: sim.step(spp))
    # inside emission: the sensor readings (the device layer samples its sensors when they
    # are taken) and the output guard, timed by wrapping them for one more second
    from sdf_rotation_ros.ros import outputs

    spent = {"readings": 0.0, "guard": 0.0}

    def timed(key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def call(*a: Any) -> Any:
            t0 = time.process_time()
            try:
                return fn(*a)
            finally:
                spent[key] += time.process_time() - t0
        return call

    take_readings, guard = sim.take_readings, outputs.finite_outputs
    sim.take_readings = timed("readings", take_readings)  # type: ignore[method-assign]
    outputs.finite_outputs = timed("guard", guard)  # type: ignore[assignment]
    for _ in range(periods):
        master.run_steps(spp, final_clock=False)
    sim.take_readings, outputs.finite_outputs = take_readings, guard  # type: ignore
    readings_ms = 1e3 * spent["readings"]
    guard_ms = 1e3 * spent["guard"]
    n = 200

    def best(call: Callable[[], Any]) -> float:
        """µs per call: the best of 5 rounds of n (the shared machine's noise is one-sided)."""
        rounds = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(n):
                call()
            rounds.append(1e6 * (time.perf_counter() - t0) / n)
        return min(rounds)

    msgs = {topic: (best(lambda m=msg: serialize_message(m)),
                    best(lambda p=publish, m=msg: p(m)), per_s.get(topic, 0))
            for topic, (publish, msg) in sorted(kept.items())}
    Path(out).write_text(json.dumps({"fast_ms": fast_ms, "sim_ms": sim_ms, "messages": msgs,
                                     "readings_ms": readings_ms, "guard_ms": guard_ms}))
    node.destroy_node()
    rclpy.shutdown()
    return 0


def costs(params: Path, tmp: Path) -> dict[str, Any] | str:
    """:func:`run_costs` in a child process: its JSON, or why it failed."""
    out = tmp / f"costs_{params.stem}.json"
    res = subprocess.run([sys.executable, str(SCRIPT), "--role", "costs", "--out", str(out),
                          "--params", str(params)], check=False, capture_output=True,
                         text=True, env=child_env(), timeout=300)
    if res.returncode != 0 or not out.exists():
        return f"costs child failed, exit {res.returncode}: {res.stderr[-400:]}"
    return json.loads(out.read_text())


def costs_lines(name: str, c: dict[str, Any], live_ms: float) -> list[str]:
    """The fast path of one parameter file per simulated second, in parts."""
    msgs = c["messages"]
    pub_ms = sum(pub * k for _, pub, k in msgs.values()) / 1e3
    ser_ms = sum(ser * k for ser, _, k in msgs.values()) / 1e3
    n_msgs = sum(k for _, _, k in msgs.values())
    build_ms = c["fast_ms"] - c["sim_ms"] - pub_ms - c["readings_ms"] - c["guard_ms"]
    rest_ms = live_ms - c["fast_ms"]
    rows = [("Simulator alone (sim.step, nothing emitted)", c["sim_ms"]),
            ("sensor readings, sampled when taken (sim.take_readings)", c["readings_ms"]),
            ("output guard (finite_outputs: every value checked)", c["guard_ms"]),
            (f"publish() of {n_msgs} messages (nobody subscribed)", pub_ms),
            ("  of which serialize_message (Python → CDR)", ser_ms),
            ("the rest: filling the messages, /clock, glue", build_ms),
            ("fast path in all (run_steps, in-process)", c["fast_ms"]),
            ("the running node (rtf part, median), /clock reader attached", live_ms),
            ("  executor, DDS threads, the reader's delivery (node − fast path)", rest_ms)]
    out = [f"   {name}: CPU ms per simulated s (factor 100 with a core of its own needs ≤ 10):"]
    out += [f"     {label:<66} {ms:7.2f}" for label, ms in rows]
    return out


def rtf_part(args: argparse.Namespace, tmp: Path, emit: Callable[[str], None],
             notes: list[str]) -> dict[str, Any]:
    emit("")
    emit(f"2. master mode at factor 0, one /clock reader (best effort, depth 1), window "
         f"{args.window:g} s after {args.warmup:g} s, {args.repeats} repeat(s), alternating")
    emit(f"   {'config':<22} {'#':>2} {'rtf clock':>10} {'rtf diag':>9} {'clock rcv/s':>12} "
         f"{'node CPU %':>11} {'CPU ms/sim s':>13}")
    cases = {"microsat.yaml": MICROSAT, "attitude_sim.yaml": PLAIN}
    runs: dict[str, list[dict[str, float]]] = {k: [] for k in cases}
    for r in range(args.repeats):
        order = list(cases) if r % 2 == 0 else list(reversed(cases))
        for name in order:
            m = rtf_once(cases[name], args, tmp, f"{name.split('.')[0]}{r}", notes)
            runs[name].append(m)
            emit(f"   {name:<22} {r + 1:>2} {_f(m.get('rtf_clock'), '.1f'):>10} "
                 f"{_f(m.get('rtf_diag'), '.1f'):>9} {_f(m.get('clock_rate'), '.0f'):>12} "
                 f"{_f(m.get('cpu_pct'), '.0f'):>11} {_f(m.get('cpu_ms_per_sim_s'), '.1f'):>13}")
    med = {name: {k: _med([m[k] for m in ms if k in m])
                  for k in ("rtf_clock", "rtf_diag", "clock_rate", "cpu_pct",
                            "cpu_ms_per_sim_s")}
           for name, ms in runs.items()}
    for name, m in med.items():
        emit(f"   median {name:<15} rtf clock {_f(m['rtf_clock'], '.1f')}, diag "
             f"{_f(m['rtf_diag'], '.1f')}, node CPU {_f(m['cpu_pct'], '.0f')} % of a core, "
             f"{_f(m['cpu_ms_per_sim_s'], '.1f')} ms CPU per simulated s (factor 100 needs "
             "≤ 10 ms with a core of its own)")
    ratio = med["microsat.yaml"]["rtf_clock"] / med["attitude_sim.yaml"]["rtf_clock"]
    emit(f"   microsat / no devices (rtf clock): {ratio:.2f}")
    profile = rtf_profile(args, tmp, notes)
    if args.quick:
        profile.append("   (the fast path per simulated s in parts: not with --quick)")
    else:
        microsat_msgs = None
        profile.append("the fast path at factor 0 per simulated second, in parts, without a "
                       "profiler (a child process each: bench/ros_rows.py --role costs):")
        for name, params in cases.items():
            c = costs(params, tmp)
            if isinstance(c, str):
                profile.append(f"   ({name}: {c})")
                continue
            profile += costs_lines(name, c, med[name]["cpu_ms_per_sim_s"])
            if params == MICROSAT:
                microsat_msgs = c["messages"]
        if microsat_msgs is not None:
            profile.append("   microsat, per message: serialize_message / publish() µs per "
                           "call (nobody subscribed), calls per simulated s:")
            for topic, (ser, pub, k) in microsat_msgs.items():
                profile.append(f"     {topic:<22} {ser:7.1f} / {pub:7.1f} µs {k:6d}/s")
    return {"median": med, "ratio": ratio, "profile": profile}


# ======================================================================================
# Part 3: node CPU in realtime against a bare publisher of the same messages
# ======================================================================================


def get_message(type_name: str) -> Any:
    """The message class of ``pkg/msg/Name`` (rosidl_runtime_py is not installed here)."""
    import importlib

    pkg, sub, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{sub}"), name)


def run_discover(out: str, seconds: float) -> int:
    """Child role: what ``/attitude_sim`` publishes: per topic its type, QoS, rate over
    ``seconds`` and one message (CDR bytes); pickled to ``out``, then ``DONE``."""
    nt._check_env()
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"ros_rows_discover_{os.getpid()}")
    deadline = time.monotonic() + READY_TIMEOUT_S
    topics: list[tuple[str, list[str]]] = []
    while time.monotonic() < deadline:
        try:
            topics = node.get_publisher_names_and_types_by_node("attitude_sim", "/")
        except Exception:  # not discovered yet (NodeNameNonExistentError)
            topics = []
        if any(t == "/pose" for t, _ in topics):
            break
        time.sleep(0.2)
    time.sleep(1.0)  # let every publisher of the node be discovered
    topics = node.get_publisher_names_and_types_by_node("attitude_sim", "/")
    found: dict[str, dict[str, Any]] = {}
    subs = []
    for topic, types in topics:
        if topic in ROS_OWN_TOPICS:
            continue
        infos = [i for i in node.get_publishers_info_by_topic(topic)
                 if i.node_name == "attitude_sim"]
        q = infos[0].qos_profile
        depth = q.depth if q.history == HistoryPolicy.KEEP_LAST and q.depth > 0 else 10
        qos = {"reliability": int(q.reliability), "durability": int(q.durability),
               "depth": depth}
        rec: dict[str, Any] = {"type": types[0], "qos": qos, "count": 0, "msg": None,
                               "first": None, "last": None}
        found[topic] = rec

        def on_msg(data: bytes, _rec: dict[str, Any] = rec) -> None:
            now = time.monotonic()
            _rec["count"] += 1
            _rec["first"] = _rec["first"] or now
            _rec["last"] = now
            if _rec["msg"] is None:
                _rec["msg"] = bytes(data)

        sub_qos = QoSProfile(depth=depth, reliability=q.reliability,
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL
                                         if q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                         else DurabilityPolicy.VOLATILE))
        subs.append(node.create_subscription(get_message(types[0]), topic, on_msg, sub_qos,
                                             raw=True))
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.5:  # matching
        rclpy.spin_once(node, timeout_sec=0.05)
    for rec in found.values():
        rec["count"], rec["first"] = 0, None
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        rclpy.spin_once(node, timeout_sec=0.05)
    span = time.monotonic() - t0
    for rec in found.values():
        rec["rate"] = rec["count"] / span
    Path(out).write_bytes(pickle.dumps(found))
    print("DONE", flush=True)
    node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()
    return 0


def plan_rates(found: dict[str, dict[str, Any]], tick: float = 0.0
               ) -> tuple[float, dict[str, tuple[int, int]]]:
    """The bare timer's rate and, per topic, (divisor, copies): published ``copies`` times
    every ``divisor``-th tick; divisor 0: once at the start (a latched topic seen once).

    ``tick`` 0: the timer at the highest topic rate (whole Hz), every topic a divisor.
    Else the timer at ``tick`` Hz (the node's own: its publish rate) and a faster topic
    ``copies`` times a tick, as the node publishes its 200 Hz IMU two samples a period."""
    rates = {t: r["rate"] for t, r in found.items() if r["msg"] is not None}
    top = float(max(round(max(rates.values())), 1)) if not tick else tick
    plan = {}
    for t, rate in rates.items():
        if found[t]["count"] <= 1 and found[t]["qos"]["durability"] == 1:  # transient local
            plan[t] = (0, 1)
        elif rate > top * 1.5:
            plan[t] = (1, round(rate / top))
        else:
            plan[t] = (max(1, round(top / max(rate, 1e-9))), 1)
    return top, plan


def run_bare_publisher(plan_path: str, tick: float) -> int:
    """Child role: publish the kept messages on the same topics, QoS and rates."""
    nt._check_env()
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message

    from sdf_rotation_ros.ros import spinning

    found = pickle.loads(Path(plan_path).read_bytes())
    rate, plan = plan_rates(found, tick)

    def stamped(msg: Any) -> list[Any]:
        """The header stamps in ``msg`` (its own, or those of its transforms)."""
        if hasattr(msg, "header"):
            return [msg.header.stamp]
        if hasattr(msg, "transforms"):
            return [t.header.stamp for t in msg.transforms]
        if hasattr(msg, "clock"):
            return [msg.clock]
        return []

    class BarePublisher(Node):
        def __init__(self) -> None:
            super().__init__("ros_rows_bare")
            self._pubs = []
            for topic, rec in found.items():
                if topic not in plan:
                    continue
                q = rec["qos"]
                qos = QoSProfile(depth=q["depth"],
                                 reliability=ReliabilityPolicy(q["reliability"]),
                                 durability=DurabilityPolicy(q["durability"]))
                cls = get_message(rec["type"])
                msg = deserialize_message(rec["msg"], cls)
                pub = self.create_publisher(cls, topic, qos)
                div, copies = plan[topic]
                if div == 0:
                    pub.publish(msg)
                    continue
                self._pubs.append((div, copies, pub, msg, stamped(msg)))
            self._tick = 0
            self.create_timer(1.0 / rate, self._on_tick)
            print("READY", flush=True)

        def _on_tick(self) -> None:
            sec, nanosec = divmod(self.get_clock().now().nanoseconds, NS)
            k = self._tick
            self._tick += 1
            for d, copies, pub, msg, stamps in self._pubs:
                if k % d == 0:
                    for s in stamps:
                        s.sec, s.nanosec = sec, nanosec
                    for _ in range(copies):
                        pub.publish(msg)

    spinning.run(BarePublisher)
    return 0


def cpu_window(child: nt.Child, args: argparse.Namespace) -> float:
    """CPU s per wall s of ``child`` over a window after the warm-up."""
    time.sleep(args.warmup)
    c0, t0 = sc.cpu_s(child.proc.pid), time.monotonic()
    time.sleep(args.window)
    return (sc.cpu_s(child.proc.pid) - c0) / (time.monotonic() - t0)


def cpu_part(args: argparse.Namespace, tmp: Path, emit: Callable[[str], None],
             notes: list[str]) -> dict[str, Any]:
    env = child_env()
    emit("")
    emit(f"3. node CPU in realtime (microsat.yaml, nobody subscribed) against a bare rclpy "
         f"publisher of the same messages; window {args.window:g} s after {args.warmup:g} s, "
         f"{args.repeats} repeat(s), alternating, never together")
    plan = tmp / "plan.pickle"
    node = nt.Child("node_discover", node_argv(MICROSAT), tmp / "node_discover.log", env,
                    protocol=False)
    try:
        wait_log(node, "attitude_sim ready")
        probe = nt.Child("discover", [sys.executable, str(SCRIPT), "--role", "discover",
                                      "--out", str(plan), "--discover", f"{args.discover:g}"],
                         tmp / "discover.log", env)
        try:
            probe.expect(["DONE"], READY_TIMEOUT_S + args.discover + 10, alive=[node])
        finally:
            sc.ended(probe)
    finally:
        stop_checked(node, notes)
    found = pickle.loads(plan.read_bytes())
    rate, div = plan_rates(found)
    # the node's own tick: its publication rate, the rate of pose
    tick = float(round(found["/pose"]["rate"])) if "/pose" in found else rate
    _, div_tick = plan_rates(found, tick)
    emit(f"   what the node publishes (measured over {args.discover:g} s); 'bare' ticks at "
         f"{rate:g} Hz (the highest rate, a divisor per topic), 'bare@{tick:g}' at the "
         f"node's {tick:g} Hz (a faster topic twice a tick, as the node does):")
    emit(f"   {'topic':<28} {'type':<44} {'rel/dur/depth':>13} {'rate Hz':>8} "
         f"{'bare':>5} {f'bare@{tick:g}':>9}")

    def cell(p: dict[str, tuple[int, int]], t: str) -> str:
        if t not in p:
            return "-"
        d, copies = p[t]
        return "once" if d == 0 else (f"/{d}" if copies == 1 else f"×{copies}")

    for t, rec in sorted(found.items()):
        q = rec["qos"]
        rel = {1: "rel", 2: "be"}.get(q["reliability"], str(q["reliability"]))
        dur = {1: "tl", 2: "vol"}.get(q["durability"], str(q["durability"]))
        qos = f"{rel}/{dur}/{q['depth']}"
        emit(f"   {t:<28} {rec['type']:<44} {qos:>13} {rec['rate']:8.1f} "
             f"{cell(div, t):>5} {cell(div_tick, t):>9}")
    emit(f"   {'impl':<9} {'#':>2} {'CPU s per wall s':>17}")
    impls = ("node", "bare", f"bare@{tick:g}")
    runs: dict[str, list[float]] = {k: [] for k in impls}
    for r in range(args.repeats):
        order = impls[r % 3:] + impls[:r % 3]  # each first once in three repeats
        for impl in order:
            log = tmp / f"{impl.replace('@', '_')}{r}.log"
            if impl == "node":
                c = nt.Child(f"node_cpu{r}", node_argv(MICROSAT), log, env, protocol=False)
            else:
                c = nt.Child(f"{impl}_{r}", [sys.executable, str(SCRIPT), "--role", "bare",
                                             "--out", str(plan), "--tick",
                                             "0" if impl == "bare" else str(tick)], log, env)
            try:
                if impl == "node":
                    wait_log(c, "attitude_sim ready")
                else:
                    c.expect(["READY"], READY_TIMEOUT_S)
                x = cpu_window(c, args)
            finally:
                stop_checked(c, notes)
            runs[impl].append(x)
            emit(f"   {impl:<9} {r + 1:>2} {x:17.4f}")
    med = {k: _med(v) for k, v in runs.items()}
    ratios = {k: [n / b for n, b in zip(runs["node"], runs[k], strict=True)] for k in impls[1:]}
    # the floor: the cheaper of the two bare publishers (the same messages at the same rates)
    floor = min(impls[1:], key=lambda k: med[k])
    for k in impls[1:]:
        emit(f"   node / {k}: per repeat {', '.join(f'{x:.2f}' for x in ratios[k])}, median "
             f"{_med(ratios[k]):.2f}")
    emit("   median CPU s per wall s: " + ", ".join(f"{k} {med[k]:.4f}" for k in impls)
         + f"; the floor is {floor}")
    return {"node": med["node"], "bare": med[floor], "floor": floor,
            "ratio": _med(ratios[floor]), "all": med,
            "ratios": {k: _med(v) for k, v in ratios.items()}}


# ======================================================================================
# Orchestration
# ======================================================================================


def verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def rows_table(res: dict[str, Any], args: argparse.Namespace) -> list[str]:
    out = ["| row | measured | baseline | target | verdict |", "|---|---|---|---|---|"]
    if "lockstep" in res:
        lk = res["lockstep"]
        med = lk["median"]
        # the target is for 200 s; a shorter run (--quick) has no verdict: its wall time is
        # mostly start-up, which does not scale with the duration
        wall = med["lockstep"]["wall"]
        full = lk["duration"] == 200.0
        out.append(f"| CCSDS lockstep example, {lk['duration']:g} s at 1 kHz: wall | "
                   f"{wall:.2f} s (CPU {med['lockstep']['cpu']:.2f} s) | in-process "
                   f"{med['in-process']['wall']:.2f} s (CPU {med['in-process']['cpu']:.2f} s) "
                   f"| ≤ {TARGET_LOCKSTEP_S:g} s for 200 s | "
                   f"{verdict(wall <= TARGET_LOCKSTEP_S) if full else 'n/a (not 200 s)'} |")
    if "rtf" in res:
        m = res["rtf"]["median"]
        ms, pl = m["microsat.yaml"], m["attitude_sim.yaml"]
        out.append(f"| master mode, factor 0, microsat, one /clock reader: RTF | "
                   f"{ms['rtf_clock']:.1f} (diag {_f(ms['rtf_diag'], '.1f')}) | no devices "
                   f"{pl['rtf_clock']:.1f} (diag {_f(pl['rtf_diag'], '.1f')}) | "
                   f"≥ {TARGET_RTF:g} | {verdict(ms['rtf_clock'] >= TARGET_RTF)} |")
    if "cpu" in res:
        c = res["cpu"]
        others = "; ".join(f"{k} {c['all'][k]:.4f}, ratio {r:.2f}"
                           for k, r in c["ratios"].items() if k != c["floor"])
        out.append(f"| node CPU in realtime, microsat: CPU s per wall s | {c['node']:.4f} "
                   f"(node / {c['floor']} {c['ratio']:.2f}) | {c['floor']} {c['bare']:.4f} "
                   f"({others}) | "
                   f"≤ {TARGET_CPU_RATIO:g}× | {verdict(c['ratio'] <= TARGET_CPU_RATIO)} |")
    return out


def run_all(args: argparse.Namespace, emit: Callable[[str], None]) -> int:
    tmp = Path(tempfile.mkdtemp(prefix="ros_rows_"))
    emit(f"{nt.machine_line('ros_rows')}, parts {args.only or 'lockstep, rtf, cpu'}, "
         f"{args.repeats} repeat(s), logs {tmp}")
    res: dict[str, Any] = {}
    notes: list[str] = []
    failed = False
    t_start = time.monotonic()
    try:
        if args.only in (None, "lockstep"):
            res["lockstep"] = lockstep_part(args, tmp, emit)
        if args.only in (None, "rtf"):
            res["rtf"] = rtf_part(args, tmp, emit, notes)
        if args.only in (None, "cpu"):
            res["cpu"] = cpu_part(args, tmp, emit, notes)
    except RuntimeError as exc:
        emit(f"FAILED: {exc}")
        failed = True
    except KeyboardInterrupt:
        emit("interrupted")
        failed = True
    emit("")
    emit("issue 20's ROS rows (medians):")
    for line in rows_table(res, args):
        emit(line)
    for key, title in (("lockstep", "where the in-process example's time goes"),
                       ("rtf", "where the node's time goes at factor 0")):
        if key in res and res[key]["profile"]:
            emit("")
            emit(f"profile: {title}")
            for line in res[key]["profile"]:
                emit(line)
    for note in notes:
        emit(f"note: {note}")
    emit(f"total {time.monotonic() - t_start:.0f} s, load {os.getloadavg()[0]:.2f}")
    if failed or args.keep:
        emit(f"logs kept in {tmp}")
    else:
        shutil.rmtree(tmp, ignore_errors=True)
    return 1 if failed else 0


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="smoke run: a few seconds per part")
    p.add_argument("--only", choices=("lockstep", "rtf", "cpu"))
    p.add_argument("--repeats", type=int, default=None, help="default 3, --quick 1")
    p.add_argument("--duration", type=float, default=None,
                   help="lockstep: simulated s of the example (default 200, --quick 2)")
    p.add_argument("--window", type=float, default=None, help="rtf, cpu: window [s] "
                   "(default 10, --quick 1)")
    p.add_argument("--warmup", type=float, default=None, help="[s] (default 2, --quick 0.3)")
    p.add_argument("--discover", type=float, default=None,
                   help="cpu: seconds the probe counts the node's topics (default 5, --quick 1)")
    p.add_argument("--profile-duration", type=float, default=None,
                   help="s of the profiled runs: wall s of the node (default 5, --quick 1); "
                        "the example runs 4 times that in simulated s (not with --quick)")
    p.add_argument("--keep", action="store_true", help="keep the logs directory")
    p.add_argument("--role", choices=("discover", "bare", "costs"), help=argparse.SUPPRESS)
    p.add_argument("--out", default="", help=argparse.SUPPRESS)
    p.add_argument("--params", default=str(MICROSAT), help=argparse.SUPPRESS)
    p.add_argument("--tick", type=float, default=0.0, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    q = args.quick
    args.repeats = args.repeats or (1 if q else 3)
    args.duration = args.duration or (2.0 if q else 200.0)
    args.window = args.window or (1.0 if q else 10.0)
    args.warmup = args.warmup if args.warmup is not None else (0.3 if q else 2.0)
    args.discover = args.discover or (1.0 if q else 5.0)
    args.profile_duration = args.profile_duration or (1.0 if q else 5.0)
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.role == "discover":
        return run_discover(args.out, args.discover)
    if args.role == "bare":
        return run_bare_publisher(args.out, args.tick)
    if args.role == "costs":
        return run_costs(args.out, args.params)
    return run_all(args, lambda line: print(line, flush=True))


if __name__ == "__main__":
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    sys.exit(main())
