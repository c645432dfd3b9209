"""Flight software that does not speak ROS: a PD attitude controller over CCSDS/UDP.

It talks to ``attitude_sim`` only through the simulated CCSDS bus (cFS conventions, the
interface control document in docs/reference/icd.md): it reads the IMU
(message id 0x0892) and the star tracker (0x08A0), estimates the attitude, and sends
WHEEL_TORQUE telecommands (0x1890, function code 2) to slew the microsatellite of
``config/microsat.yaml`` by 30 deg about body z from its first tracker attitude, then
hold it. The truth packet (0x0891) is read only to log the true pointing error. The
flight-software part imports neither ROS nor this package: numpy, ``socket``, ``struct``.

Free-running, against a node that plays (realtime, or master with ``start_paused:
false``) with the bus on, started either way::

    scripts/run_sim.sh --params-file config/microsat.yaml -p ccsds_udp.enabled:=true
    # or: ros2 run sdf_rotation_ros attitude_sim --ros-args \\
    #         --params-file config/microsat.yaml -p ccsds_udp.enabled:=true
    .venv/bin/python examples/fsw_ccsds_pd.py --duration 200    # python3 with a ROS install

In lockstep (``--lockstep``): a driver (the package's test harness, the only part that
imports ROS, loaded for that mode alone) starts a paused master node and steps it one
control period at a time; after each step the controller takes every telemetry packet of
it and answers before the next step, so the run is deterministic::

    .venv/bin/python examples/fsw_ccsds_pd.py --lockstep --duration 200 \\
        --plot sdf_figures/fsw_ccsds_pointing.png

Control law (as ``examples/attitude_controller.py``): the latest tracker attitude
propagated with the later gyro samples; ``e = 2 vec(q_target* ⊗ q)``, ``omega_ref =
-sat(kp/kd e, max_rate)``, ``tau = -I kd (omega - omega_ref)``; wheel motor torques
``u = -A⁺ tau`` (A: the wheel axes as columns), scaled down so none exceeds 2 mN m.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import struct
import sys
import time
from collections import deque
from collections.abc import Callable

import numpy as np

CMD_MID = 0x1890
CFE_TICK_NS = 15_259  # 2^-16 s, the cFE subsecond, rounded up [ns]
FC_WHEEL_TORQUE = 2
HK_MID, TRUTH_MID, IMU_MID, TRACKER_MID, WHEELS_MID = 0x0890, 0x0891, 0x0892, 0x08A0, 0x08B0

# config/microsat.yaml: inertia [kg m^2], the four wheel axes (body frame)
INERTIA = np.array([[4.20, -0.05, 0.03], [-0.05, 3.90, 0.02], [0.03, 0.02, 2.80]])
WHEEL_AXES = np.array([[0.816496476964, 0.0, 0.577350416216],
                       [0.0, 0.816496476964, 0.577350416216],
                       [-0.816496476964, 0.0, 0.577350416216],
                       [0.0, -0.816496476964, 0.577350416216]]).T  # 3 x 4


# -- quaternions, scalar first (w, x, y, z), body -> inertial ----------------------------
def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def qconj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def qexp(v: np.ndarray) -> np.ndarray:
    """The rotation by the rotation vector ``v`` [rad]."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        q = np.array([1.0, 0.5 * v[0], 0.5 * v[1], 0.5 * v[2]])
    else:
        q = np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * v / angle))
    return q / np.linalg.norm(q)


def qangle(a: np.ndarray, b: np.ndarray) -> float:
    """Rotation angle [rad] between two attitudes (q and -q the same)."""
    d = qmul(qconj(a), b)
    return 2.0 * math.atan2(float(np.linalg.norm(d[1:])), abs(float(d[0])))


# -- the bus (ICD) ---------------------------------------------------------------------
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
        self.seq = 0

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

    def send_wheel_torque(self, torques: np.ndarray) -> None:
        """A WHEEL_TORQUE telecommand: one float64 [N m] per wheel, checksum per cFE."""
        payload = struct.pack(f"{self.o}{len(torques)}d", *(float(u) for u in torques))
        pkt = bytearray(struct.pack(">HHHBB", CMD_MID, 0xC000 | self.seq,
                                    8 + len(payload) - 7, FC_WHEEL_TORQUE, 0) + payload)
        x = 0xFF
        for b in pkt:
            x ^= b
        pkt[7] = x
        self.seq = (self.seq + 1) & 0x3FFF
        self.sock.sendto(bytes(pkt), self.command_address)

    def close(self) -> None:
        self.sock.close()


# -- the controller --------------------------------------------------------------------
class PdController:
    """Tracker + gyro estimate, rate-limited quaternion PD, least-norm wheel split."""

    def __init__(self, link: CcsdsLink, control_rate_hz: float = 20.0,
                 target_angle_deg: float = 30.0, bandwidth: float = 0.12,
                 damping: float = 0.9, max_rate: float = 0.01,
                 max_wheel_torque: float = 0.002) -> None:
        self.link = link
        self.o = link.o
        self.turn = qexp(np.array([0.0, 0.0, math.radians(target_angle_deg)]))  # body z
        self.kp, self.kd = bandwidth ** 2, 2.0 * damping * bandwidth
        self.max_rate, self.max_wheel_torque = max_rate, max_wheel_torque
        self.period_ns = round(1e9 / control_rate_hz)
        self.A_pinv = np.linalg.pinv(WHEEL_AXES)
        self.trackers: deque[tuple[int, np.ndarray]] = deque(maxlen=4)
        self.gyro: deque[tuple[int, np.ndarray]] = deque(maxlen=400)
        self.q_target: np.ndarray | None = None
        self.next_control_ns: int | None = None
        self.commands = 0
        self.last_truth_ns = -1
        self.housekeeping: tuple[int, ...] | None = None  # the node's latest 0x0890
        self.errors: list[tuple[float, float]] = []     # true (truth packet): (t [s], deg)
        self.estimated: list[tuple[float, float]] = []  # at each control instant

    def on_packet(self, mid: int, t_ns: int, payload: bytes) -> None:
        o = self.o
        if mid == TRACKER_MID:
            x, y, z, w, valid = struct.unpack(o + "4dB", payload[:33])
            if valid:
                q = np.array([w, x, y, z])
                self.trackers.append((t_ns, q / np.linalg.norm(q)))
                if self.q_target is None:
                    self.q_target = qmul(self.trackers[-1][1], self.turn)
        elif mid == IMU_MID:
            rate = np.array(struct.unpack(o + "3d", payload[:24]))  # mount = body here
            self.gyro.append((t_ns, rate))
            if self.next_control_ns is None:
                self.next_control_ns = t_ns
            # cFE time is truncated to 2^-16 s
            if t_ns > self.next_control_ns - CFE_TICK_NS:
                self.next_control_ns += self.period_ns
                self.control(t_ns)
        elif mid == HK_MID:
            self.housekeeping = struct.unpack(o + "BBH6I", payload[:28])
        elif mid == TRUTH_MID:
            self.last_truth_ns = t_ns
            if self.q_target is not None:
                x, y, z, w = struct.unpack(o + "4d", payload[:32])
                self.errors.append((t_ns * 1e-9, math.degrees(
                    qangle(np.array([w, x, y, z]), self.q_target))))

    def estimate(self, t_ns: int) -> tuple[np.ndarray, np.ndarray] | None:
        fixes = [f for f in self.trackers if f[0] < t_ns]
        if not fixes or not self.gyro:
            return None
        t, q = fixes[-1]
        for stamp, omega in self.gyro:
            if t < stamp <= t_ns:
                q = qmul(q, qexp(omega * ((stamp - t) * 1e-9)))
                t = stamp
        recent = [w for s, w in self.gyro if t_ns - self.period_ns < s <= t_ns]
        return q / np.linalg.norm(q), np.mean(recent, axis=0)

    def control(self, t_ns: int) -> None:
        est = self.estimate(t_ns)
        if est is None or self.q_target is None:
            return
        q, omega = est
        q_err = qmul(qconj(self.q_target), q)
        e = 2.0 * q_err[1:] * (1.0 if q_err[0] >= 0.0 else -1.0)
        omega_ref = -(self.kp / self.kd) * e
        speed = float(np.linalg.norm(omega_ref))
        if speed > self.max_rate:
            omega_ref *= self.max_rate / speed
        tau = -INERTIA @ (self.kd * (omega - omega_ref))
        u = -self.A_pinv @ tau
        peak = float(np.max(np.abs(u)))
        if peak > self.max_wheel_torque:
            u *= self.max_wheel_torque / peak
        self.estimated.append((t_ns * 1e-9, math.degrees(qangle(q, self.q_target))))
        self.link.send_wheel_torque(u)
        self.commands += 1


def run_free(ctl: PdController, duration_s: float) -> None:
    """Answer telemetry as it comes until ``duration_s`` of simulation time passed."""
    t_end = None
    while True:
        got = ctl.link.receive(5.0)
        if got is None:
            raise RuntimeError("no telemetry for 5 s: is ccsds_udp.enabled on, and "
                               f"ccsds_udp.telemetry_port {ctl.link.port}?")
        ctl.on_packet(*got)
        t_end = t_end or got[1] + round(duration_s * 1e9)
        if got[1] >= t_end:
            return


def run_lockstep(ctl: PdController, step: Callable[[], int], steps: int,
                 timeout_s: float = 20.0) -> None:
    """``steps`` calls of ``step`` (steps the node, returns the simulation time reached:
    a publication time, the truth packet's); after each, take every packet up to that
    truth packet (the node sent them before its step response), and the commands they
    cause go out before the next step."""
    for _ in range(steps):
        t1 = step()
        deadline = time.monotonic() + timeout_s
        while ctl.last_truth_ns <= t1 - CFE_TICK_NS:  # cFE time is truncated
            got = ctl.link.receive(max(0.0, deadline - time.monotonic()))
            if got is None:
                raise RuntimeError(f"no truth packet of {t1 * 1e-9:.3f} s in {timeout_s} s")
            ctl.on_packet(*got)


def settling(errors: list[tuple[float, float]], bound_deg: float) -> float:
    """First time [s] after which the error stays below ``bound_deg``; inf when the last
    sample is not below it (not settled)."""
    if errors[-1][1] >= bound_deg:
        return math.inf
    t_settle = errors[0][0]
    for t, e in errors:
        if e >= bound_deg:
            t_settle = t
    return t_settle


def plot(ctl: PdController, path: str) -> None:
    """The true and estimated pointing errors [deg] against time, to ``path`` (PNG)."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t0 = ctl.errors[0][0]
    t, e = np.array(ctl.errors).T
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.semilogy(t - t0, e, label="true (truth packet 0x0891)")
    te, ee = np.array(ctl.estimated).T
    ax.semilogy(te - t0, ee, lw=0.6, alpha=0.7, label="estimated (IMU + star tracker)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("pointing error [deg]")
    ax.set_title("30 deg slew over CCSDS/UDP: a PD controller without ROS, microsat.yaml")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def report(ctl: PdController) -> None:
    t0 = ctl.errors[0][0]
    for bound in (1.0, 0.1, 0.05):
        t = settling(ctl.errors, bound)
        print(f"below {bound:g} deg from t = {t - t0:.1f} s" if math.isfinite(t)
              else f"not below {bound:g} deg at the end")
    tail = [e for t, e in ctl.errors if t - t0 > ctl.errors[-1][0] - t0 - 30.0]
    print(f"last 30 s: max {max(tail):.4f} deg; {ctl.commands} commands")




def lockstep_main(args) -> int:
    """Start a paused master node with the bus on free ports, step it with the harness."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "42")
    import signal
    import subprocess
    from pathlib import Path

    import rclpy

    from sdf_rotation_ros.ros.harness import Harness, attitude_sim_executable

    link = CcsdsLink(("127.0.0.1", 0), ("127.0.0.1", 0))
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))  # a free port for the node's telecommands
    cmd_port = probe.getsockname()[1]
    probe.close()
    link.command_address = ("127.0.0.1", cmd_port)
    repo = Path(__file__).resolve().parents[1]
    node = subprocess.Popen(
        [attitude_sim_executable(), "--ros-args",
         "--params-file", str(repo / "config" / "microsat.yaml"),
         "-p", "clock_mode:=master", "-p", "start_paused:=true",
         "-p", f"publish_rate:={args.control_rate}", "-p", "ccsds_udp.enabled:=true",
         "-p", f"ccsds_udp.listen_port:={cmd_port}",
         "-p", f"ccsds_udp.telemetry_port:={link.port}"],
        stdout=open(args.sim_log, "w"), stderr=subprocess.STDOUT)
    rclpy.init()
    try:
        ctl = PdController(link, control_rate_hz=args.control_rate)
        with Harness("/attitude_sim", states=False) as harness:
            chunk = ctl.period_ns // harness.step_ns

            def step() -> int:
                harness.step(chunk)
                return harness.time_ns

            run_lockstep(ctl, step, round(args.duration * 1e9 / ctl.period_ns))
        report(ctl)
        if args.plot:
            plot(ctl, args.plot)
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(10)
        rclpy.try_shutdown()
        link.close()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--listen", default="127.0.0.1:47001",
                        help="telemetry in (the node's ccsds_udp.telemetry_address:port)")
    parser.add_argument("--command", default="127.0.0.1:47000",
                        help="telecommands to (the node's ccsds_udp.listen_address:port)")
    parser.add_argument("--header", choices=("cfe7", "cfe6"), default="cfe7")
    parser.add_argument("--byte-order", choices=("little", "big"), default="little")
    parser.add_argument("--control-rate", type=float, default=20.0, help="[Hz]")
    parser.add_argument("--duration", type=float, default=200.0, help="[s] simulation time")
    parser.add_argument("--lockstep", action="store_true",
                        help="start a paused master node and step it in lockstep")
    parser.add_argument("--sim-log", default=os.devnull, help="with --lockstep: node output")
    parser.add_argument("--plot", metavar="FILE",
                        help="write the pointing-error plot (PNG) here (directories made)")
    args = parser.parse_args()
    if args.lockstep:
        return lockstep_main(args)

    def address(text: str) -> tuple[str, int]:
        host, _, port = text.rpartition(":")
        return host, int(port)

    link = CcsdsLink(address(args.listen), address(args.command), args.header,
                     args.byte_order)
    try:
        ctl = PdController(link, control_rate_hz=args.control_rate)
        run_free(ctl, args.duration)
        report(ctl)
        if args.plot:
            plot(ctl, args.plot)
    finally:
        link.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
