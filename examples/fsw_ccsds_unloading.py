"""Flight software without ROS: fine pointing on wheels with magnetic momentum unloading,
over CCSDS/UDP.

The microsatellite of ``config/microsat.yaml`` with ``examples/microsat_unloading.yaml``
on top is held 45 deg pitched about y_L off LVLH (the gravity gradient is then a constant
torque about pitch that the wheels take). Once a second, at each truth packet (0x0891,
read otherwise only to log the true pointing error), it reads the star tracker (0x08A0),
the gyro (0x0892, the mean of the second's samples), the wheel speeds (0x08B0) and the
magnetometer (0x08C0) and sends WHEEL_TORQUE (fc 2) from ``magnetic_laws.WheelPd`` and, with
unloading, MAGNETORQUER_DIPOLE (fc 4) ``m = k (h_w × B)/|B|²``
(``magnetic_laws.unloading_dipole``, k = 1e-3 1/s). The flight software imports neither
ROS nor this package.

Lockstep (a paused master node stepped 1 s at a time by the test harness)::

    .venv/bin/python examples/fsw_ccsds_unloading.py --lockstep --duration 11354
    .venv/bin/python examples/fsw_ccsds_unloading.py --lockstep --duration 11354 --no-unloading

``--in-process`` instead of ``--lockstep``: the same lockstep against the package's
Simulator and CCSDS port in this process (no ROS, no node; a few times faster).
"""

from __future__ import annotations

import argparse
import math
import struct
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the sibling modules
import magnetic_laws as laws
from fsw_ccsds_common import (
    HK_MID,
    IMU_MID,
    MAG_MID,
    TRACKER_MID,
    TRUTH_MID,
    WHEELS_MID,
    CcsdsLink,
    add_lockstep_arguments,
    lockstep_node,
    run_lockstep,
    stepper,
)
from fsw_ccsds_pd import INERTIA, WHEEL_AXES

J, MAX_SPEED = 4.77e-5, 628.3  # config/microsat.yaml's wheels
M_MAX = (5.0, 5.0, 5.0)  # examples/microsat_unloading.yaml
# config/microsat.yaml's orbit
MU, RADIUS, INCLINATION, RAAN, U0 = 3.986004418e14, 6878137.0, 1.6999506914424771, 0.0, 0.0
PITCH = math.radians(45.0)


def q_from_matrix(m: np.ndarray) -> np.ndarray:
    """The quaternion (w, x, y, z) of the rotation matrix ``m`` (columns: the rotated axes)."""
    t = float(np.trace(m))
    if t > 0.0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


def q_NL(t: float) -> np.ndarray:
    """LVLH (z to nadir, y against the orbit normal) of the circular orbit at ``t`` [s]."""
    n = math.sqrt(MU / RADIUS ** 3)
    u = U0 + n * t
    p = np.array([math.cos(RAAN), math.sin(RAAN), 0.0])
    q = np.array([-math.cos(INCLINATION) * math.sin(RAAN),
                  math.cos(INCLINATION) * math.cos(RAAN), math.sin(INCLINATION)])
    r = math.cos(u) * p + math.sin(u) * q
    z = -r
    y = -np.cross(p, q)
    return q_from_matrix(np.column_stack([np.cross(y, z), y, z]))


Q_LR = np.array([math.cos(PITCH / 2), 0.0, math.sin(PITCH / 2), 0.0])
OMEGA_REF_B = np.array([0.0, -math.sqrt(MU / RADIUS ** 3), 0.0])  # about y_L = y_B


class UnloadingFsw:
    """Tracker + gyro + wheel speeds + field in, wheel torques and dipoles out at 1 Hz."""

    def __init__(self, link: CcsdsLink, unloading: bool = True,
                 gain: float = 1e-3) -> None:
        self.link, self.o = link, link.o
        self.pd = laws.WheelPd(INERTIA, WHEEL_AXES, [J] * 4)
        self.unloading, self.gain = unloading, gain
        self.q: np.ndarray | None = None
        self.omega: np.ndarray | None = None
        self.gyro: list[tuple[float, float, float]] = []
        self.speeds = np.zeros(4)
        self.b: np.ndarray | None = None
        self.last_truth_ns = -1
        self.commands = 0
        self.housekeeping: tuple[int, ...] | None = None
        self.errors: list[tuple[float, float]] = []  # truth: (t [s], pointing error [deg])
        self.wheel_fraction: list[float] = []  # max |Omega_i| / max_speed, per second
        self.torques: np.ndarray | None = None  # the last WHEEL_TORQUE sent [N m]

    def on_packet(self, mid: int, t_ns: int, payload: bytes) -> None:
        o = self.o
        if mid == TRACKER_MID:
            x, y, z, w, valid = struct.unpack(o + "4dB", payload[:33])
            if valid:
                self.q = np.array([w, x, y, z]) / math.sqrt(w * w + x * x + y * y + z * z)
        elif mid == IMU_MID:  # the mean over the control period (white noise / sqrt(10))
            self.gyro.append(struct.unpack(o + "3d", payload[:24]))
        elif mid == WHEELS_MID:
            self.speeds = np.array(struct.unpack(o + "4d", payload[:32]))
        elif mid == MAG_MID:
            self.b = np.array(struct.unpack(o + "3d", payload[:24]))
        elif mid == HK_MID:
            self.housekeeping = struct.unpack(o + "BBH6I", payload[:28])
        elif mid == TRUTH_MID:
            self.last_truth_ns = t_ns
            t = round(t_ns / 1e8) / 10.0  # cFE time is truncated to 2^-16 s
            x, y, z, w = struct.unpack(o + "4d", payload[:32])
            q_ref, omega_ref, alpha_ref = self.reference(t)
            self.errors.append((t, math.degrees(laws.qangle(np.array([w, x, y, z]), q_ref))))
            self.wheel_fraction.append(float(np.max(np.abs(self.speeds))) / MAX_SPEED)
            self.control(q_ref, omega_ref, alpha_ref)

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The reference at ``t`` [s]: attitude, rate [rad/s] and angular acceleration
        [rad/s²] (None: zero) in body axes; here 45 deg pitched off LVLH, fixed in it."""
        return laws.qmul(q_NL(t), Q_LR), OMEGA_REF_B, None

    def control(self, q_ref: np.ndarray, omega_ref: np.ndarray = OMEGA_REF_B,
                alpha_ref: np.ndarray | None = None) -> None:
        if self.gyro:
            self.omega = np.mean(self.gyro, axis=0)
            self.gyro.clear()
        if self.q is None or self.omega is None:
            return
        u = self.pd.motor_torques(self.q, self.omega, q_ref, omega_ref, self.speeds,
                                  None if alpha_ref is None else -INERTIA @ alpha_ref)
        self.torques = u
        self.link.send_wheel_torque(u)
        if self.unloading and self.b is not None:
            self.link.send_dipoles(laws.unloading_dipole(
                self.pd.wheel_momentum_B(self.speeds), self.b, self.gain, M_MAX))
        self.commands += 1


def report(fsw: UnloadingFsw) -> None:
    e = np.array([x for t, x in fsw.errors if t > 60.0])
    print(f"unloading {'on' if fsw.unloading else 'off'}: pointing error after 60 s at most "
          f"{e.max():.4f} deg; max wheel {100 * max(fsw.wheel_fraction):.1f} % of max_speed; "
          f"{fsw.commands} control periods")


def lockstep_main(args) -> int:
    with lockstep_node(["config/microsat.yaml", "examples/microsat_unloading.yaml"],
                       args.sim_log,
                       in_process=args.in_process) as (link, harness):
        fsw = UnloadingFsw(link, unloading=not args.no_unloading)
        run_lockstep(fsw, stepper(harness, 1_000_000_000), round(args.duration))
        report(fsw)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=11354.0, help="[s] simulation time")
    parser.add_argument("--no-unloading", action="store_true", help="wheels only")
    add_lockstep_arguments(parser)
    args = parser.parse_args()
    if not (args.lockstep or args.in_process):
        parser.error("one of --lockstep, --in-process is required")
    return lockstep_main(args)


if __name__ == "__main__":
    sys.exit(main())
