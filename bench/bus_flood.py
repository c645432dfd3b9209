"""Datagram flood on the CCSDS/UDP bus: what the node takes while it holds its rate.

Run from the repository root::

    .venv/bin/python bench/bus_flood.py            # 5 s windows, about 1 min in all
    .venv/bin/python bench/bus_flood.py --quick    # smoke run: 2 s windows, 3 levels

The ``attitude_sim`` console script runs realtime with ``config/microsat.yaml`` (physics
1 kHz, publications 100 Hz, IMU 200 Hz, tracker 10 Hz) and the bus on (command port from
the OS, telemetry to a socket bound here). Phases, one after the other, each
``--duration`` s after a 1 s settling time:

1. ``quiet``: no datagrams: the baseline publication rate, measured in the same run.
2. ``garbage R`` for each level R (datagrams/s offered; ``max``: as fast as one sender
   process can): a flooder process (``--role flooder``) sends, in turn, an empty
   datagram, 64 random bytes, a telecommand with a bad checksum and one of the wrong
   length.
3. ``valid R``: the same with valid NOOP telecommands (each one checked and counted).

Per phase: the truth packets (one per publication) received, in % of nominal (100 /s);
the datagrams/s the node took (its housekeeping counter over the window; the rest of what
was offered is dropped by the kernel when the socket buffer is full, the node takes at
most ``MAX_DATAGRAMS_PER_POLL`` per tick); the node's RSS at the start and end of the
window and its CPU share. Last, per kind, the highest level at which publication stays
>= 99 % and RSS grows by <= 1 MiB (flat). A loaded machine (2 cores shared) lowers every
figure: compare with the quiet phase of the same run. This process never imports rclpy.
"""

from __future__ import annotations

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("NODE_TIMING_DOMAIN", str(10 + os.getpid() % 90))
os.environ["ROS_DOMAIN_ID"] = os.environ["NODE_TIMING_DOMAIN"]

import argparse
import random
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bus_latency import HK, TRUTH, BusNode, msg_id, telecommand

HEADER = 16
LEVELS = (2_000, 10_000, 50_000, 0)  # datagrams/s offered; 0: as fast as possible
QUICK_LEVELS = (5_000, 0)


def proc_rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_flooder(port: int, kind: str, rate: float, seconds: float) -> int:
    """``--role flooder``: send ``kind`` datagrams at ``rate`` /s (0: flat out) for
    ``seconds``; print the count sent."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = random.Random(7)
    if kind == "valid":
        pool = [telecommand(0, b"", seq) for seq in range(64)]
    else:
        bad_sum = bytearray(telecommand(0, b""))
        bad_sum[7] ^= 0x5A
        pool = [b"", bytes(rng.getrandbits(8) for _ in range(64)), bytes(bad_sum),
                telecommand(2, bytes(8))]
    addr = ("127.0.0.1", port)
    sent = 0
    t0 = time.monotonic()
    end = t0 + seconds
    batch = 50
    while True:
        now = time.monotonic()
        if now >= end:
            break
        if rate > 0 and sent >= (now - t0) * rate:
            time.sleep(min(0.001, end - now))
            continue
        for _ in range(batch):
            try:
                s.sendto(pool[sent % len(pool)], addr)
            except OSError:  # ENOBUFS under load: the datagram is lost, go on
                pass
            sent += 1
    print(sent, flush=True)
    return 0


class Telemetry(threading.Thread):
    """Counts truth packets and keeps housekeeping (time, datagrams, commands)."""

    def __init__(self, node: BusNode) -> None:
        super().__init__(daemon=True)
        self.node = node
        self.truth = 0
        self.hk: list[tuple[float, int, int]] = []  # (sim time [s], datagrams, command errors)
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            pkt = self.node.recv(0.2)
            if pkt is None:
                continue
            mid = msg_id(pkt)
            if mid == TRUTH:
                self.truth += 1
            elif mid == HK:
                sec, sub = struct.unpack_from(">IH", pkt, 6)
                _cmd, err, _, datagrams = struct.unpack_from("<BBHI", pkt, HEADER)
                self.hk.append((sec + sub / 65536, datagrams, err))


def phase(node: BusNode, tm: Telemetry, name: str, kind: str | None, rate: float,
          seconds: float) -> dict:
    flooder = None
    if kind is not None:
        flooder = subprocess.Popen([sys.executable, __file__, "--role", "flooder", "--port",
                                    str(node.cmd[1]), "--kind", kind, "--rate", str(rate),
                                    "--seconds", str(seconds + 1.5)],
                                   stdout=subprocess.PIPE, text=True)
    time.sleep(1.0)  # settle: the socket buffer fills, the node reaches its pace
    rss0, cpu0, truth0, hk0 = proc_rss_kib(node.pid), proc_cpu_s(node.pid), tm.truth, len(tm.hk)
    t0 = time.monotonic()
    time.sleep(seconds)
    dt = time.monotonic() - t0
    rss1, cpu1, truth1 = proc_rss_kib(node.pid), proc_cpu_s(node.pid), tm.truth
    hk = tm.hk[hk0:]
    sent = 0
    if flooder is not None:
        out, _ = flooder.communicate(timeout=30)
        sent = int(out.strip() or 0)
    taken = 0.0
    if len(hk) >= 2:
        taken = (hk[-1][1] - hk[0][1]) / (hk[-1][0] - hk[0][0])
    return {"name": name, "kind": kind, "rate": rate, "pub_pct": 100.0 * (truth1 - truth0)
            / (100.0 * dt), "taken": taken, "offered": sent / (seconds + 1.5),
            "rss0": rss0, "rss1": rss1, "cpu_pct": 100.0 * (cpu1 - cpu0) / dt}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--duration", type=float, default=None, help="[s] per phase")
    p.add_argument("--role", choices=("flooder",), help=argparse.SUPPRESS)
    p.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--kind", default="garbage", help=argparse.SUPPRESS)
    p.add_argument("--rate", type=float, default=0.0, help=argparse.SUPPRESS)
    p.add_argument("--seconds", type=float, default=1.0, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.role == "flooder":
        return run_flooder(args.port, args.kind, args.rate, args.seconds)
    seconds = args.duration or (2.0 if args.quick else 5.0)
    levels = QUICK_LEVELS if args.quick else LEVELS
    print(f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}; {seconds:g} s windows; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        node = BusNode(Path(tmp) / "node.log", ["clock_mode:=realtime"])
        tm = Telemetry(node)
        tm.start()
        try:
            rows.append(phase(node, tm, "quiet", None, 0.0, seconds))
            for kind in ("garbage", "valid"):
                for rate in levels:
                    label = f"{kind} {'max' if rate == 0 else f'{rate:g}/s'}"
                    rows.append(phase(node, tm, label, kind, rate, seconds))
                    r = rows[-1]
                    print(f"  {label}: publication {r['pub_pct']:.1f} %, taken "
                          f"{r['taken']:.0f}/s", flush=True)
        finally:
            tm.stop.set()
            tm.join()
            note = node.stop()
            log = (Path(tmp) / "node.log").read_text(errors="replace")
    print(f"\n{'phase':18s} {'offered/s':>10s} {'taken/s':>9s} {'publ. %':>8s} "
          f"{'RSS start':>10s} {'RSS end':>9s} {'CPU %':>6s}")
    for r in rows:
        print(f"{r['name']:18s} {r['offered']:10.0f} {r['taken']:9.0f} {r['pub_pct']:8.1f} "
              f"{r['rss0'] / 1024:8.1f}M {r['rss1'] / 1024:8.1f}M {r['cpu_pct']:6.1f}")
    print(f"RSS over the run: {rows[0]['rss0'] / 1024:.1f} -> {rows[-1]['rss1'] / 1024:.1f} MiB")
    for kind in ("garbage", "valid"):
        ok = [r for r in rows if r["kind"] == kind and r["pub_pct"] >= 99.0
              and r["rss1"] - r["rss0"] <= 1024]
        best = max(ok, key=lambda r: r["taken"], default=None)
        if best is None:
            print(f"{kind}: no level held publication >= 99 % with flat RSS")
        else:
            print(f"{kind}: the node took {best['taken']:.0f} datagrams/s ({best['name']}) "
                  f"holding publication at {best['pub_pct']:.1f} % with flat RSS")
    if note:
        print(f"note: node {note}")
    if "Traceback" in log:
        print("note: Traceback in the node's log:\n" + log[-2000:])
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
