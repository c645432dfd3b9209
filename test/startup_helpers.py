"""Run ``attitude_sim`` (its launcher, as a user does) in many configurations at once.

conftest.py has put DDS on loopback and chosen this run's ROS_DOMAIN_ID; every process
started here inherits both (an ``env`` entry may override one, to test it).
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from ros_helpers import ATTITUDE_SIM

PARALLEL = 4  # processes at once: the machine has 2 shared cores
START_UP_BOUND_S = 30.0  # generous: a loaded machine takes seconds to import rclpy


@dataclass
class Case:
    """One way to start the node: arguments after the executable, environment changes,
    files to write first (name -> text or bytes, under the case's directory)."""

    name: str
    args: list[str]
    env: dict[str, str] = field(default_factory=dict)
    files: dict[str, str | bytes] = field(default_factory=dict)
    # for a node that must start: the text to wait for on stderr, then SIGINT
    stop_after: str | None = None


@dataclass
class Result:
    case: Case
    code: int | None  # None: still running after START_UP_BOUND_S (then killed)
    stdout: str
    stderr: str

    @property
    def lines(self) -> list[str]:
        return [line for line in self.stderr.splitlines() if line.strip()]


def _run(case: Case, root: Path) -> Result:
    where = root / case.name
    where.mkdir(parents=True, exist_ok=True)
    for name, text in case.files.items():
        path = where / name
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
    env = {**os.environ, **case.env}
    out_path, err_path = where / "stdout", where / "stderr"
    with open(out_path, "wb") as out, open(err_path, "wb") as err:
        proc = subprocess.Popen([str(ATTITUDE_SIM), *case.args], cwd=where, env=env,
                                stdout=out, stderr=err)
    code: int | None = None
    end = time.monotonic() + START_UP_BOUND_S
    while time.monotonic() < end and proc.poll() is None:
        if case.stop_after and case.stop_after in err_path.read_text(errors="replace"):
            proc.send_signal(signal.SIGINT)
            break
        time.sleep(0.05)
    try:
        code = proc.wait(max(end - time.monotonic(), 10.0))
    except subprocess.TimeoutExpired:  # started although it should not have, or hangs
        proc.kill()
        proc.wait()
    return Result(case, code, out_path.read_text(errors="replace"),
                  err_path.read_text(errors="replace"))


def run_all(cases: list[Case], root: Path) -> dict[str, Result]:
    """Run every case to its end (each must end by itself), :data:`PARALLEL` at a time."""
    with ThreadPoolExecutor(PARALLEL) as pool:
        return {r.case.name: r for r in pool.map(lambda c: _run(c, root), cases)}


def start(args: list[str], log: Path, env: dict[str, str] | None = None) -> subprocess.Popen:
    """The node in the background, stdout and stderr to ``log``."""
    with open(log, "wb") as out:
        return subprocess.Popen([str(ATTITUDE_SIM), *args], stdout=out, stderr=subprocess.STDOUT,
                                env={**os.environ, **(env or {})})


def wait_for_line(proc: subprocess.Popen, log: Path, text: str, timeout: float = 60.0) -> str:
    """Wait (bounded) until ``text`` appears in ``log``; fails early if the process ended."""
    end = time.monotonic() + timeout
    while True:
        out = log.read_text(errors="replace")
        if text in out:
            return out
        if proc.poll() is not None:
            raise AssertionError(f"attitude_sim exited {proc.returncode} before {text!r}:\n{out}")
        if time.monotonic() > end:
            raise AssertionError(f"no {text!r} after {timeout} s:\n{out}")
        time.sleep(0.05)


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
    """Send ``sig`` and wait; returns the exit code. Fails (after killing) if it must kill."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise AssertionError(f"attitude_sim ignored signal {sig} for {timeout} s") from None
    return proc.returncode
