"""The CCSDS/UDP client shared by the example flight software without ROS
(``fsw_ccsds_pd.py``, ``fsw_ccsds_bdot.py``, ``fsw_ccsds_unloading.py``): the cFE packets of
the simulated bus (the interface control document in docs/reference/icd.md), the socket,
and the two ways of running against ``attitude_sim``:

- free-running (:func:`run_free`): answer telemetry as it comes, against a node that plays;
- lockstep (:func:`lockstep_node`, :func:`run_lockstep`): a paused master node, started on
  free ports and stepped by the package's test harness (the only part that imports ROS,
  loaded for that mode alone); after each step the flight software takes every telemetry
  packet of it and answers before the next step, so the run is deterministic;
- lockstep in this process (``in_process``): the package's Simulator and its CCSDS port
  (``sdf_rotation_ros.buses.lockstep``, no ROS) instead of the node: the same packets,
  the same rule for telecommands, no node and no DDS (a few times faster).

numpy, ``socket``, ``struct`` only: no ROS, no import of this package outside lockstep.
"""

from __future__ import annotations

import os
import socket
import struct
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Protocol

import numpy as np

CMD_MID = 0x1890
FAULT_MID, FC_SET_FAULT = 0x1891, 1  # the test conductor's telecommand (not the FSW's)
CFE_TICK_NS = 15_259  # 2^-16 s, the cFE subsecond, rounded up [ns]
FC_WHEEL_TORQUE, FC_MAGNETORQUER_DIPOLE = 2, 4
HK_MID, TRUTH_MID, IMU_MID, TRACKER_MID, WHEELS_MID = 0x0890, 0x0891, 0x0892, 0x08A0, 0x08B0
MAG_MID, CSS_MID = 0x08C0, 0x08D0
REPO = Path(__file__).resolve().parents[1]


class CcsdsLink:
    """Telemetry in on ``listen`` (the node's ``ccsds_udp.telemetry_address/port``),
    telecommands out to ``command`` (its ``listen_address/port``); cFE headers."""

    def __init__(self, listen: tuple[str, int], command: tuple[str, int],
                 header: str = "cfe7", byte_order: str = "little") -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.sock.bind(listen)
        self.port = self.sock.getsockname()[1]
        self.command_address = command
        self.tm_header = 16 if header == "cfe7" else 12
        self.o = "<" if byte_order == "little" else ">"
        self.seq: dict[int, int] = {}  # message id -> next sequence count (per APID)

    def receive(self, timeout_s: float | None) -> tuple[int, int, bytes] | None:
        """One telemetry packet: (message id, time [ns], payload); None on time-out."""
        self.sock.settimeout(timeout_s)
        try:
            data = self.sock.recv(65536)
        except (TimeoutError, BlockingIOError):
            return None
        if len(data) < self.tm_header:
            return None
        mid, _, _, seconds, sub = struct.unpack(">HHHIH", data[:12])
        return mid, seconds * 1_000_000_000 + (sub * 1_000_000_000 >> 16), data[self.tm_header:]

    def send_command(self, function_code: int, values: np.ndarray) -> None:
        """A telecommand of function code ``function_code`` whose payload is one float64
        per value, checksum per cFE."""
        payload = struct.pack(f"{self.o}{len(values)}d", *(float(v) for v in values))
        self._send_telecommand(CMD_MID, function_code, payload)

    def send_set_fault(self, device_index: int, mode_code: int,
                       values: Sequence[float] = ()) -> None:
        """The test conductor's SET_FAULT (``0x1891`` fc 1): uint16 device index, uint8
        mode code, 5 spare bytes, float64 value[4] (zero-padded); the ICD's numbering."""
        padded = [float(v) for v in values] + [0.0] * (4 - len(values))
        payload = struct.pack(f"{self.o}HB5x4d", device_index, mode_code, *padded)
        self._send_telecommand(FAULT_MID, FC_SET_FAULT, payload)

    def _send_telecommand(self, mid: int, function_code: int, payload: bytes) -> None:
        count = self.seq.get(mid, 0)
        self.seq[mid] = (count + 1) & 0x3FFF
        pkt = bytearray(struct.pack(">HHHBB", mid, 0xC000 | count,
                                    8 + len(payload) - 7, function_code, 0) + payload)
        x = 0xFF
        for b in pkt:
            x ^= b
        pkt[7] = x
        self.sock.sendto(bytes(pkt), self.command_address)

    def send_wheel_torque(self, torques: np.ndarray) -> None:
        """A WHEEL_TORQUE telecommand: one float64 [N m] per wheel."""
        self.send_command(FC_WHEEL_TORQUE, torques)

    def send_dipoles(self, dipoles: np.ndarray) -> None:
        """A MAGNETORQUER_DIPOLE telecommand: one float64 [A m²] per torquer
        (``magnetorquer_names`` order)."""
        self.send_command(FC_MAGNETORQUER_DIPOLE, dipoles)

    def close(self) -> None:
        self.sock.close()


class FlightSoftware(Protocol):
    """What the runners need of a flight software: its link, the time [ns] of the last
    truth packet it took, and its packet handler."""

    link: CcsdsLink
    last_truth_ns: int

    def on_packet(self, mid: int, t_ns: int, payload: bytes) -> None: ...


def run_free(fsw: FlightSoftware, duration_s: float) -> None:
    """Answer telemetry as it comes until ``duration_s`` of simulation time passed."""
    t_end = None
    while True:
        got = fsw.link.receive(5.0)
        if got is None:
            raise RuntimeError("no telemetry for 5 s: is ccsds_udp.enabled on, and "
                               f"ccsds_udp.telemetry_port {fsw.link.port}?")
        fsw.on_packet(*got)
        t_end = t_end or got[1] + round(duration_s * 1e9)
        if got[1] >= t_end:
            return


def run_lockstep(fsw: FlightSoftware, step: Callable[[], int], steps: int,
                 timeout_s: float = 20.0) -> None:
    """``steps`` calls of ``step`` (steps the node, returns the simulation time reached:
    a publication time, the truth packet's); after each, take every packet up to that
    truth packet (the node sent them before its step response), and the commands they
    cause go out before the next step."""
    for _ in range(steps):
        t1 = step()
        deadline = time.monotonic() + timeout_s
        while fsw.last_truth_ns <= t1 - CFE_TICK_NS:  # cFE time is truncated
            got = fsw.link.receive(max(0.0, deadline - time.monotonic()))
            if got is None:
                raise RuntimeError(f"no truth packet of {t1 * 1e-9:.3f} s in {timeout_s} s")
            fsw.on_packet(*got)


def stepper(harness: Any, period_ns: int) -> Callable[[], int]:
    """A ``step`` for :func:`run_lockstep`: the harness steps the node ``period_ns`` and
    returns the simulation time [ns] reached."""
    chunk = period_ns // harness.step_ns

    def step() -> int:
        harness.step(chunk)
        return harness.time_ns

    return step


@contextmanager
def lockstep_node(params_files: Sequence[str], sim_log: str, params: Sequence[str] = (),
                  in_process: bool = False) -> Iterator[tuple[CcsdsLink, Any]]:
    """A paused master node (``params_files``, relative to the repository, then the
    ``name:=value`` ``params``) with the bus on free ports, its output to ``sim_log``:
    yields the link to it and the harness that steps it; stops both at the end. With
    ``in_process``, the Simulator and its bus in this process instead (no ROS, no node,
    ``sim_log`` unused): yields the link and the ``BusLockstep`` that steps it."""
    if in_process:
        with _in_process(params_files, params) as pair:
            yield pair
        return
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "42")
    import signal
    import subprocess

    import rclpy

    from sdf_rotation_ros.ros.harness import Harness, attitude_sim_executable

    link = CcsdsLink(("127.0.0.1", 0), ("127.0.0.1", 0))
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))  # a free port for the node's telecommands
    cmd_port = probe.getsockname()[1]
    probe.close()
    link.command_address = ("127.0.0.1", cmd_port)
    files = [a for f in params_files for a in ("--params-file", str(REPO / f))]
    node = subprocess.Popen(
        [attitude_sim_executable(), "--ros-args", *files,
         "-p", "clock_mode:=master", "-p", "start_paused:=true",
         *(a for p in params for a in ("-p", p)), "-p", "ccsds_udp.enabled:=true",
         "-p", f"ccsds_udp.listen_port:={cmd_port}",
         "-p", f"ccsds_udp.telemetry_port:={link.port}"],
        stdout=open(sim_log, "w"), stderr=subprocess.STDOUT)
    try:  # the node is stopped whatever fails from here on
        rclpy.init()
        with Harness("/attitude_sim", states=False) as harness:
            yield link, harness
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(10)
        rclpy.try_shutdown()
        link.close()


@contextmanager
def _in_process(params_files: Sequence[str], params: Sequence[str]
                ) -> Iterator[tuple[CcsdsLink, Any]]:
    from sdf_rotation_ros.buses.lockstep import BusLockstep
    from sdf_rotation_ros.config import parse_assignments

    link = CcsdsLink(("127.0.0.1", 0), ("127.0.0.1", 0))
    overrides = parse_assignments(params)
    overrides.update({"ccsds_udp.enabled": True, "ccsds_udp.listen_address": "127.0.0.1",
                      "ccsds_udp.listen_port": 0, "ccsds_udp.telemetry_port": link.port})
    try:
        with BusLockstep.from_files([str(REPO / f) for f in params_files],
                                    overrides) as sim:
            link.command_address = ("127.0.0.1", sim.port("ccsds_udp").listen_port)
            yield link, sim
    finally:
        link.close()


def add_lockstep_arguments(parser: Any) -> None:
    """``--lockstep``, ``--in-process`` and ``--sim-log`` on an example's argparse parser."""
    parser.add_argument("--lockstep", action="store_true",
                        help="start a paused master node and step it in lockstep")
    parser.add_argument("--in-process", action="store_true",
                        help="lockstep without ROS: the simulator and its bus in this process")
    parser.add_argument("--sim-log", default=os.devnull, help="with --lockstep: node output")


def parse_address(text: str) -> tuple[str, int]:
    """``host:port`` as (host, port)."""
    host, _, port = text.rpartition(":")
    return host, int(port)
