"""SIGINT or SIGTERM at a random instant, from 0 ms after exec to a running node: the
process ends with exit code 0, without a traceback, and the signal is never lost.

Each trial starts the node through its launcher, waits a random time (uniform over
0 … MAX_DELAY_S, every fifth trial exactly 0), reads the process's signal state from /proc
and sends the signal. The launcher's env(1) blocks both signals before anything of the
process runs; before that instant, while the kernel and the dynamic loader start env
itself (~1 ms), no code of the process exists and the kernel's default action ends it
(exit -SIGINT / -SIGTERM, no output). A trial that finds the process in that state is
allowed only that outcome; every other trial, from env's first instruction to shutdown,
must end with exit code 0.
"""

from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from ros_helpers import ATTITUDE_SIM

BUDGET_S = 30.0  # trials are started until then (100-190 here)
WORKERS = 3  # trials at once (each node in a namespace of its own)
MAX_DELAY_S = 1.5  # the node is running by then (on a quiet machine from ~0.6 s)
EXIT_BOUND_S = 10.0  # generous: the figures below are what it takes
ENV = os.path.realpath("/usr/bin/env")


@dataclass
class Trial:
    sig: signal.Signals
    delay_s: float
    protected: bool  # the signal blocked or caught when it was sent
    exe: str  # what the process was running then
    code: int | None  # None: still running EXIT_BOUND_S after the signal (lost)
    exit_s: float  # signal to exit
    output: str


def _signal_state(pid: int, sig: int) -> tuple[bool, str]:
    """Whether ``sig`` is blocked or caught in process ``pid``, and its executable.

    The executable is read first: once env has blocked the signals, every later state of
    the process (bash, Python, the re-exec of Python, the handlers) has them blocked or
    caught, so "exe is env" read before "unprotected" means env had not blocked them yet.
    """
    exe = os.path.realpath(f"/proc/{pid}/exe")
    status = Path(f"/proc/{pid}/status").read_text()
    masks = {k: int(v, 16) for k, v in re.findall(r"^(SigBlk|SigCgt):\s*([0-9a-f]+)$",
                                                   status, re.MULTILINE)}
    bit = 1 << (sig - 1)
    return bool((masks["SigBlk"] | masks["SigCgt"]) & bit), exe


def _trial(n: int, sig: signal.Signals, delay_s: float, root: Path) -> Trial:
    log = root / f"trial{n}.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([str(ATTITUDE_SIM), "--ros-args", "-r", f"__ns:=/sig{n}"],
                                stdout=out, stderr=subprocess.STDOUT)
    if delay_s:
        time.sleep(delay_s)
    protected, exe = _signal_state(proc.pid, sig)
    t0 = time.monotonic()
    proc.send_signal(sig)
    try:
        code: int | None = proc.wait(EXIT_BOUND_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        code = None
    return Trial(sig, delay_s, protected, exe, code, time.monotonic() - t0,
                 log.read_text(errors="replace"))


def _worker(first: int, stride: int, end: float, root: Path, rng: random.Random
            ) -> list[Trial]:
    trials = []
    n = first
    while time.monotonic() < end:
        sig = (signal.SIGINT, signal.SIGTERM)[n % 2]
        delay = 0.0 if n % 5 == 0 else rng.uniform(0.0, MAX_DELAY_S)
        trials.append(_trial(n, sig, delay, root))
        n += stride
    return trials


def _failure(t: Trial) -> str | None:
    what = f"{t.sig.name} after {t.delay_s * 1e3:.1f} ms (exe {t.exe}, protected {t.protected})"
    if t.code is None:
        return f"{what}: lost, still running {EXIT_BOUND_S} s later\n{t.output}"
    if "Traceback" in t.output or "IMPORTANT" in t.output:
        return f"{what}: exit {t.code} with\n{t.output}"
    if t.protected and t.code != 0:
        return f"{what}: exit {t.code}\n{t.output}"
    if not t.protected and (t.exe != ENV or t.code not in (0, -t.sig)):
        return f"{what}: unprotected outside the launcher's loader, exit {t.code}\n{t.output}"
    return None


def _percentile(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def test_signal_at_any_instant_ends_the_node_with_exit_code_0(tmp_path):
    seed = int(os.environ.get("SIGNAL_TRIALS_SEED", random.randrange(1 << 30)))
    end = time.monotonic() + BUDGET_S
    with ThreadPoolExecutor(WORKERS) as pool:
        runs = [pool.submit(_worker, w, WORKERS, end, tmp_path, random.Random(seed + w))
                for w in range(WORKERS)]
        trials = [t for r in runs for t in r.result()]
    exits = [t.exit_s for t in trials if t.code is not None]
    unprotected = [t for t in trials if not t.protected]
    summary = (
        f"{len(trials)} trials (seed {seed}; "
        f"{sum(t.sig == signal.SIGINT for t in trials)} SIGINT, "
        f"{sum(t.delay_s == 0 for t in trials)} at 0 ms); signal to exit: "
        f"p50 {_percentile(exits, 0.5):.3f} s, p90 {_percentile(exits, 0.9):.3f} s, "
        f"max {max(exits):.3f} s; exit 0: {sum(t.code == 0 for t in trials)}; "
        f"sent before env had blocked them: {len(unprotected)} "
        f"(delays {sorted(round(t.delay_s * 1e3, 1) for t in unprotected)} ms), exit codes "
        f"{sorted({t.code for t in unprotected}, key=str)}"
    )
    print(summary)
    failures = [f for f in map(_failure, trials) if f]
    assert not failures, f"{summary}\n{len(failures)} failed:\n" + "\n".join(failures[:5])
    assert len(trials) >= 20, summary  # enough trials to mean something
    # the trials covered the whole start-up, not only a running node
    assert sum(t.delay_s < 0.05 for t in trials) >= 5, summary


STUCK_NODE = """
import sys, threading
from rclpy.node import Node
from sdf_rotation_ros.ros import spinning

class Stuck(Node):
    def __init__(self):
        super().__init__("stuck_node")
        print("ready", flush=True)

    def destroy_node(self):  # as a DDS participant that never finishes its clean-up
        threading.Event().wait()

spinning.run(Stuck, sys.argv[1:], shutdown_grace_s=float(sys.argv[1]))
"""


def test_a_shutdown_that_hangs_ends_the_process_after_the_grace(tmp_path):
    """The watchdog: a node whose clean-up never returns still ends, exit code 0, with one
    line naming the stage it was stuck in."""
    grace = 1.0
    proc = subprocess.Popen([sys.executable, "-c", STUCK_NODE, str(grace)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        proc.send_signal(signal.SIGINT)
        code = proc.wait(EXIT_BOUND_S + grace)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise AssertionError("still running: the watchdog did not end it") from None
    err = proc.stderr.read()
    assert code == 0, err
    assert "SIGINT: shutdown still in 'destroying the node' after 1 s" in err, err
    assert "Traceback" not in err
