"""Closed-loop latency over the CCSDS/UDP bus on loopback, realtime mode.

Run from the repository root::

    .venv/bin/python bench/bus_latency.py            # 3 runs x 300 samples per configuration
    .venv/bin/python bench/bus_latency.py --quick    # smoke run: 1 run x 40 samples

For each configuration (physics 1 kHz and 100 Hz, publications at 100 Hz, the devices of
``config/microsat.yaml`` with the IMU at 100 Hz, what physics at 100 Hz allows) the
``attitude_sim`` console script runs in ``clock_mode: realtime`` with
``ccsds_udp.enabled`` (its command port chosen by the OS, read from its start-up line;
telemetry to a socket this script bound first). A sample: wait for a truth packet
(0x0891), send at once a WHEEL_TORQUE telecommand whose torque for ``rw_a`` differs from
the previous one (+1 / -1 mN m in turn), and take the wall time until the first wheels
packet (0x08B0, sent right after the truth packet of the same publication) whose applied
torque is the commanded one: latency = that arrival - the send.

Baseline, in the same run: this script in ``--role bare``, a plain Python loop on the
same publication period (absolute deadlines, ``time.sleep``) that takes every datagram
each period and answers with a wheels-like packet carrying the last torque, which is what
the node's realtime tick does without the physics, the sensors and ROS. The node acts
on a command from the first step after its receipt and publishes it at the next
publication: expect about 1-2 publication periods; the bare loop about 1.

Printed: per run p50/p99/max [ms] for node and bare, then the medians over the runs. No
verdict on a machine that others load: compare node and bare of the same run. DDS stays on
loopback in a domain of this run's own (set before the node starts); this process never
imports rclpy.
"""

from __future__ import annotations

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("NODE_TIMING_DOMAIN", str(10 + os.getpid() % 90))
os.environ["ROS_DOMAIN_ID"] = os.environ["NODE_TIMING_DOMAIN"]

import argparse
import re
import select
import signal
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
ATTITUDE_SIM = Path(sys.executable).with_name("attitude_sim")
TRUTH, WHEELS, HK = 0x0891, 0x08B0, 0x0890
HEADER = 16  # cfe7 telemetry header
WHEEL_CMD_LEN = 8 + 32  # header + four float64


def telecommand(fc: int, payload: bytes, seq: int = 0) -> bytes:
    """A cFE command to message id 0x1890 with its checksum."""
    pkt = bytearray(struct.pack(">HHHBB", 0x1890, 0xC000 | (seq & 0x3FFF),
                                8 + len(payload) - 7, fc, 0) + payload)
    x = 0xFF
    for b in pkt:
        x ^= b
    pkt[7] = x
    return bytes(pkt)


def wheel_torque(torques: tuple[float, ...], seq: int = 0) -> bytes:
    return telecommand(2, struct.pack("<4d", *torques), seq)


def msg_id(pkt: bytes) -> int:
    return (pkt[0] << 8) | pkt[1]


class BusNode:
    """``attitude_sim`` in realtime mode with the bus on: its telemetry socket (bound
    here) and command address (the OS's choice, from its log)."""

    def __init__(self, log: Path, params: list[str]) -> None:
        self.rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.rx.bind(("127.0.0.1", 0))
        self.log = log
        args = [str(ATTITUDE_SIM), "--ros-args", "--params-file", str(MICROSAT),
                "-p", "ccsds_udp.enabled:=true", "-p", "ccsds_udp.listen_port:=0",
                "-p", f"ccsds_udp.telemetry_port:={self.rx.getsockname()[1]}"]
        for p in params:
            args += ["-p", p]
        with open(log, "wb") as out:
            self.proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT)
        end = time.monotonic() + 60.0
        while True:
            m = re.search(r"telecommands on 127\.0\.0\.1:(\d+)", log.read_text(errors="replace"))
            if m:
                break
            if self.proc.poll() is not None or time.monotonic() > end:
                self.stop()
                raise RuntimeError(f"attitude_sim did not start:\n{log.read_text()}")
            time.sleep(0.05)
        self.cmd = ("127.0.0.1", int(m.group(1)))
        self.pid = self.proc.pid

    def recv(self, timeout_s: float) -> bytes | None:
        self.rx.settimeout(timeout_s)
        try:
            return self.rx.recv(70000)
        except TimeoutError:
            return None

    def drain(self) -> None:
        self.rx.setblocking(False)
        try:
            while True:
                self.rx.recv(70000)
        except BlockingIOError:
            pass

    def stop(self) -> str:
        """SIGINT, wait; kill only if it hangs. Returns a note ('' if clean)."""
        note = ""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                note = "KILLED after SIGINT timed out"
        if self.proc.returncode not in (0, None) and not note:
            note = f"exit code {self.proc.returncode}"
        self.rx.close()
        return note


def measure(rx_recv, send, samples: int, reply_id: int, torque_at: int) -> list[float]:
    """Latencies [ms]: after a truth packet, send a new torque; until the reply shows it."""
    out: list[float] = []
    sign = 1.0
    seq = 0
    while len(out) < samples:
        pkt = rx_recv(5.0)
        if pkt is None:
            raise RuntimeError("no telemetry for 5 s")
        if msg_id(pkt) != TRUTH:
            continue
        sign = -sign
        want = sign * 1e-3
        seq += 1
        t0 = time.perf_counter()
        send(wheel_torque((want, 0.0, 0.0, 0.0), seq))
        while True:
            pkt = rx_recv(5.0)
            if pkt is None:
                raise RuntimeError("no reply for 5 s")
            if msg_id(pkt) == reply_id and len(pkt) >= torque_at + 8 and \
                    struct.unpack_from("<d", pkt, torque_at)[0] == want:
                out.append((time.perf_counter() - t0) * 1e3)
                break
    return out


def run_bare(port: int, period_s: float) -> int:
    """``--role bare``: every period, take all datagrams, send a truth-like and a
    wheels-like packet with the last commanded torque (until stdin closes)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    print(s.getsockname()[1], flush=True)
    torque = 0.0
    truth = bytes(HEADER + 56)
    t_next = time.monotonic()
    stdin = sys.stdin.fileno()
    while True:
        if select.select([stdin], [], [], 0)[0] and os.read(stdin, 1) == b"":
            return 0  # the parent closed our stdin
        try:
            while True:
                data = s.recv(70000)
                if len(data) == WHEEL_CMD_LEN:
                    torque = struct.unpack_from("<d", data, 8)[0]
        except BlockingIOError:
            pass
        wheels = struct.pack(f"{HEADER}x8d", 0, 0, 0, 0, torque, 0, 0, 0)
        s.sendto(bytes((0x08, 0x91)) + truth[2:], ("127.0.0.1", port))
        s.sendto(bytes((0x08, 0xB0)) + wheels[2:], ("127.0.0.1", port))
        t_next += period_s
        time.sleep(max(0.0, t_next - time.monotonic()))


def pct(values: list[float], q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, round(q * (len(v) - 1)))]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="1 run x 40 samples")
    p.add_argument("--runs", type=int, default=None)
    p.add_argument("--samples", type=int, default=None)
    p.add_argument("--role", choices=("bare",), help=argparse.SUPPRESS)
    p.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--period", type=float, default=0.01, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.role == "bare":
        return run_bare(args.port, args.period)
    runs = args.runs or (1 if args.quick else 3)
    n = args.samples or (40 if args.quick else 300)
    print(f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}; {runs} run(s) x {n} samples; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    torque_at = HEADER + 32  # applied torque of rw_a, after the four speeds
    results: dict[str, list[tuple[float, float, float]]] = {}
    notes: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        for physics in (1000.0, 100.0):
            name = f"physics {physics:g} Hz / publish 100 Hz"
            for r in range(runs):
                node = BusNode(Path(tmp) / f"node_{physics:g}_{r}.log",
                               ["clock_mode:=realtime", f"physics_rate:={physics!r}",
                                "publish_rate:=100.0", "imus.imu.rate:=100.0"])
                try:
                    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                    lat = measure(node.recv,
                                  lambda d, tx=tx, node=node: tx.sendto(d, node.cmd),
                                  n, WHEELS, torque_at)
                    tx.close()
                finally:
                    note = node.stop()
                    if note:
                        notes.append(f"node {name} run {r}: {note}")
                row = (statistics.median(lat), pct(lat, 0.99), max(lat))
                results.setdefault(f"node  {name}", []).append(row)
                print(f"run {r} node {name}: p50 {row[0]:.2f} ms  p99 {row[1]:.2f} ms  "
                      f"max {row[2]:.2f} ms", flush=True)
        for r in range(runs):
            rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            rx.bind(("127.0.0.1", 0))
            bare = subprocess.Popen([sys.executable, __file__, "--role", "bare", "--port",
                                     str(rx.getsockname()[1]), "--period", "0.01"],
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
            port = int(bare.stdout.readline())

            def recv(timeout_s: float, rx=rx) -> bytes | None:
                rx.settimeout(timeout_s)
                try:
                    return rx.recv(70000)
                except TimeoutError:
                    return None

            try:
                lat = measure(recv,
                              lambda d, port=port, rx=rx: rx.sendto(d, ("127.0.0.1", port)),
                              n, WHEELS, torque_at)
            finally:
                bare.stdin.close()
                try:
                    bare.wait(10)
                except subprocess.TimeoutExpired:
                    bare.kill()
                    notes.append("bare: KILLED")
                rx.close()
            row = (statistics.median(lat), pct(lat, 0.99), max(lat))
            results.setdefault("bare  Python loop, period 10 ms", []).append(row)
            print(f"run {r} bare: p50 {row[0]:.2f} ms  p99 {row[1]:.2f} ms  max {row[2]:.2f} ms",
                  flush=True)
    print(f"\nmedians over {runs} run(s), closed-loop latency [ms] (send -> first packet "
          "that reflects the command)")
    print(f"{'':44s} {'p50':>8s} {'p99':>8s} {'max':>8s}")
    for name, rows in results.items():
        med = [statistics.median(c) for c in zip(*rows, strict=True)]
        print(f"{name:44s} {med[0]:8.2f} {med[1]:8.2f} {med[2]:8.2f}")
    for note in notes:
        print(f"note: {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
