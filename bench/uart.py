"""Device UARTs (no ROS): what the ports cost the Simulator, and the sync echo's round
trip.

1. ``config/microsat.yaml`` stepped as the node steps it (poll, 10 steps, emit) for
   ``--seconds`` of simulation time, without and with UARTs on imu, star_tracker and
   wheels (a client process reading every pty): wall time per simulated second, medians
   of ``--repeats`` runs, the run without UARTs as the baseline of the same run.
2. A client's torque command + sync request to the echo, ``--syncs`` times, the node
   idle in between (as in lockstep between step requests): p50, p99, max.

Usage: ``.venv/bin/python bench/uart.py [--quick]`` (about 30 s; ``--quick``: 2 s).
Timings on a loaded machine say little: compare the two rows of one run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sdf_rotation_ros.buses import open_buses  # noqa: E402
from sdf_rotation_ros.buses import uart_frames as uf  # noqa: E402
from sdf_rotation_ros.config import build_config, load_params_file  # noqa: E402
from sdf_rotation_ros.simulator import Simulator  # noqa: E402


def simulator(uarts: bool) -> Simulator:
    values = load_params_file(str(REPO / "config" / "microsat.yaml"))
    if uarts:
        values["uart_devices"] = ["imu", "star_tracker", "wheels"]
    sim = Simulator(build_config(values))
    sim.start(0)
    return sim


# The client, a process of its own as flight software is: reads every pty until its
# stdin closes, then prints the bytes it read.
CLIENT = """
import os, select, sys
fds = [os.open(p, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK) for p in sys.argv[1:]]
n = 0
while True:
    ready, _, _ = select.select(fds + [0], [], [])
    if 0 in ready:
        break
    for fd in ready:
        try:
            n += len(os.read(fd, 65536))
        except BlockingIOError:
            pass
for fd in fds:
    try:
        n += len(os.read(fd, 65536))
    except BlockingIOError:
        pass
print(n)
"""


def run(uarts: bool, seconds: float, run_dir: str) -> tuple[float, int]:
    """Wall seconds per simulated second; bytes the client read."""
    sim = simulator(uarts)
    buses = open_buses(sim.config, sim, lambda k, t: None, run_dir)
    reader = subprocess.Popen([sys.executable, "-c", CLIENT, *(p.path for p in buses.ports)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    time.sleep(0.3)  # its ptys open
    n = round(seconds * 100)  # publications
    t0 = time.perf_counter()
    for _ in range(n):
        buses.poll(sim.time_ns)
        out = sim.step(10)
        buses.emit(out, sim.take_readings())
    wall = time.perf_counter() - t0
    time.sleep(0.1)
    out, _ = reader.communicate("", timeout=30)
    buses.close()
    return wall / seconds, int(out or 0)


def sync_round_trips(count: int, run_dir: str) -> list[float]:
    sim = simulator(True)
    buses = open_buses(sim.config, sim, lambda k, t: None, run_dir)
    port = next(p for p in buses.ports if p.device == "wheels")
    fd = os.open(port.path, os.O_RDWR | os.O_NOCTTY)
    torque = uf.encode_frame(uf.TYPE_WHEEL_TORQUE, uf.wheel_torque_payload([1e-4] * 4,
                                                                           "little"))
    out = []
    for k in range(count):
        sync = uf.encode_frame(uf.TYPE_SYNC, struct.pack("<I", k))
        t0 = time.perf_counter()
        os.write(fd, torque + sync)
        got = b""
        while not got.endswith(sync):
            got += os.read(fd, 64)
        out.append(time.perf_counter() - t0)
        buses.poll(sim.time_ns)
    os.close(fd)
    buses.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--syncs", type=int, default=2000)
    a = ap.parse_args()
    if a.quick:
        a.seconds, a.repeats, a.syncs = 2.0, 2, 200
    with tempfile.TemporaryDirectory() as tmp:
        rows: dict[bool, list[tuple[float, int]]] = {False: [], True: []}
        for _ in range(a.repeats):  # interleaved: a load change hits both alike
            for uarts in (False, True):
                rows[uarts].append(run(uarts, a.seconds, tmp))
        base = statistics.median(w for w, _ in rows[False])
        with_u = statistics.median(w for w, _ in rows[True])
        frames_per_s = 200 + 10 + 100
        print(f"simulated {a.seconds:g} s, {a.repeats} runs each (medians):")
        print(f"  without UARTs: {base * 1e3:8.2f} ms wall per simulated s (baseline)")
        print(f"  with 3 UARTs:  {with_u * 1e3:8.2f} ms wall per simulated s "
              f"(+{(with_u - base) * 1e3:.2f} ms: {(with_u - base) / frames_per_s * 1e6:.1f} "
              f"us per frame, {frames_per_s} frames/s; client read "
              f"{rows[True][0][1]} bytes)")
        rt = sorted(sync_round_trips(a.syncs, tmp))
        q = statistics.quantiles(rt, n=100)
        print(f"command + sync -> echo, {len(rt)} round trips: p50 {q[49] * 1e6:.0f} us, "
              f"p99 {q[98] * 1e6:.0f} us, max {rt[-1] * 1e6:.0f} us")


if __name__ == "__main__":
    main()
