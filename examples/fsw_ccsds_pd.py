"""Flight software that does not speak ROS: a PD attitude controller over CCSDS/UDP.

It talks to ``attitude_sim`` only through the simulated CCSDS bus (cFS conventions, the
interface control document in docs/reference/icd.md): it reads the IMU
(message id 0x0892) and the star tracker (0x08A0), estimates the attitude, and sends
WHEEL_TORQUE telecommands (0x1890, function code 2) to slew the microsatellite of
``config/microsat.yaml`` by 30 deg about body z from its first tracker attitude, then
hold it. The truth packet (0x0891) is read only to log the true pointing error. The
flight-software part imports neither ROS nor this package: numpy and the sibling example
modules ``fsw_ccsds_common`` (the bus client, both ways of running) and ``magnetic_laws``
(the quaternions).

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
import struct
import sys
from collections import deque
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the sibling modules
from fsw_ccsds_common import (
    CFE_TICK_NS,
    HK_MID,
    IMU_MID,
    TRACKER_MID,
    TRUTH_MID,
    CcsdsLink,
    add_lockstep_arguments,
    lockstep_node,
    parse_address,
    run_free,
    run_lockstep,
    stepper,
)
from magnetic_laws import qangle, qconj, qmul

# config/microsat.yaml: inertia [kg m^2], the four wheel axes (body frame)
INERTIA = np.array([[4.20, -0.05, 0.03], [-0.05, 3.90, 0.02], [0.03, 0.02, 2.80]])
WHEEL_AXES = np.array([[0.816496476964, 0.0, 0.577350416216],
                       [0.0, 0.816496476964, 0.577350416216],
                       [-0.816496476964, 0.0, 0.577350416216],
                       [0.0, -0.816496476964, 0.577350416216]]).T  # 3 x 4


# -- quaternions, scalar first (w, x, y, z), body -> inertial (magnetic_laws.qmul, ...) -
def qexp(v: np.ndarray) -> np.ndarray:
    """The rotation by the rotation vector ``v`` [rad]."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        q = np.array([1.0, 0.5 * v[0], 0.5 * v[1], 0.5 * v[2]])
    else:
        q = np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * v / angle))
    return q / np.linalg.norm(q)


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
    with lockstep_node(["config/microsat.yaml"], args.sim_log,
                       [f"publish_rate:={args.control_rate}"],
                       in_process=args.in_process) as (link, harness):
        ctl = PdController(link, control_rate_hz=args.control_rate)
        run_lockstep(ctl, stepper(harness, ctl.period_ns),
                     round(args.duration * 1e9 / ctl.period_ns))
        report(ctl)
        if args.plot:
            plot(ctl, args.plot)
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
    add_lockstep_arguments(parser)
    parser.add_argument("--plot", metavar="FILE",
                        help="write the pointing-error plot (PNG) here (directories made)")
    args = parser.parse_args()
    if args.lockstep or args.in_process:
        return lockstep_main(args)

    link = CcsdsLink(parse_address(args.listen), parse_address(args.command), args.header,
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
