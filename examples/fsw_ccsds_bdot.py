"""Flight software without ROS: B-dot detumbling of a 3U cubesat over CCSDS/UDP.

It talks to ``attitude_sim`` only through the simulated CCSDS bus (docs/reference/icd.md):
it reads the magnetometer (message id 0x08C0) and sends MAGNETORQUER_DIPOLE telecommands
(0x1890, function code 4) once per second, at each truth packet (0x0891, published at
1 Hz; read otherwise only to log the true body rate). The law is
``examples/magnetic_laws.BdotDetumbler``: the node holds each dipole for
``command_timeout`` = 0.8 s and then drops it to zero (the duty cycle), the field is
read from the sample 0.9 s into each second (torquers off: no torquer coupling in it),
``Ḃ`` from successive such samples, ``m_i = −m_max sign(Ḃ_i)``. With ``--sun``, once
the gyro (0x0892) reads below 0.5 °/s on every axis, ``magnetic_laws.SunAcquisition``
takes over: spin-stabilised pointing of +X at the Sun from the six coarse sun sensors
(0x08D0) and the gyro, read at the same off-window instant. Parameters:
``examples/cubesat_3u_magnetics.yaml``. The flight-software part imports neither ROS
nor this package: numpy, ``struct`` and the sibling example modules ``magnetic_laws`` and
``fsw_ccsds_common`` (the bus client, both ways of running).

Free-running, against a node that plays with the bus on::

    ros2 run sdf_rotation_ros attitude_sim --ros-args \\
        --params-file examples/cubesat_3u_magnetics.yaml -p ccsds_udp.enabled:=true
    .venv/bin/python examples/fsw_ccsds_bdot.py --duration 6000

In lockstep (``--lockstep``: a paused master node stepped one second at a time by the
package's test harness, loaded for that mode alone, as ``examples/fsw_ccsds_pd.py``)::

    .venv/bin/python examples/fsw_ccsds_bdot.py --lockstep --duration 6800 \\
        --plot sdf_figures/fsw_ccsds_bdot.png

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
    CSS_MID,
    HK_MID,
    IMU_MID,
    MAG_MID,
    TRUTH_MID,
    CcsdsLink,
    add_lockstep_arguments,
    lockstep_node,
    parse_address,
    run_free,
    run_lockstep,
    stepper,
)

M_MAX = (0.2, 0.2, 0.2)  # [A m²], examples/cubesat_3u_magnetics.yaml
INERTIA = np.diag([0.04186666666666667, 0.04186666666666667, 0.006666666666666667])
PERIOD_NS, SAMPLE_PHASE_NS = 1_000_000_000, 900_000_000


def _phase(t_ns: int) -> int:
    """The time within the second [ns], to the nearest 0.1 s (cFE time is truncated)."""
    return (round(t_ns / 1e8) * 100_000_000) % PERIOD_NS


class BdotFsw:
    """The packets in, the B-dot law, a dipole command at every truth packet. With
    ``sun`` the Sun acquisition follows once the gyro reads below ``detumbled`` [rad/s]
    on every axis (the gyro 0x0892 and the coarse sun sensors 0x08D0 then read at the
    same 0.9 s instant as the magnetometer)."""

    def __init__(self, link: CcsdsLink, sun: bool = False,
                 detumbled: float = math.radians(0.5)) -> None:
        self.link, self.o = link, link.o
        self.law = laws.BdotDetumbler(M_MAX, 1.0, 0.8)
        self.sun_law = laws.SunAcquisition(INERTIA, M_MAX, math.radians(2.0), 1e-3, 5e-3)
        self.sun, self.detumbled = sun, detumbled
        self.mode = "detumble"
        self.b: np.ndarray | None = None
        self.gyro: np.ndarray | None = None
        self.css: np.ndarray | None = None
        self.command = np.zeros(3)
        self.last_truth_ns = -1
        self.commands = 0
        self.samples_used = 0
        self.housekeeping: tuple[int, ...] | None = None
        self.rates: list[tuple[float, np.ndarray]] = []  # truth: (t [s], omega_B [rad/s])
        self.attitudes: list[np.ndarray] = []  # truth q_NB (w, x, y, z), with rates
        self.modes: list[str] = []

    def on_packet(self, mid: int, t_ns: int, payload: bytes) -> None:
        o = self.o
        off_window = _phase(t_ns) == SAMPLE_PHASE_NS  # torquers off since 0.8 s
        if mid == MAG_MID and off_window:
            self.b = np.array(struct.unpack(o + "3d", payload[:24]))
            self.samples_used += 1
            if self.mode == "detumble":
                self.law.measure(round(t_ns / 1e8) / 10.0, self.b)
        elif mid == IMU_MID and off_window:
            self.gyro = np.array(struct.unpack(o + "3d", payload[:24]))  # mount = body
        elif mid == CSS_MID and off_window:
            self.css = np.array(struct.unpack(o + "6d", payload[:48]))
        elif mid == TRUTH_MID:
            self.last_truth_ns = t_ns
            x, y, z, w, *omega = struct.unpack(o + "7d", payload[:56])
            self.rates.append((t_ns * 1e-9, np.array(omega)))
            self.attitudes.append(np.array([w, x, y, z]))
            self.modes.append(self.mode)
            self.control()
            self.link.send_dipoles(self.command)  # held 0.8 s by command_timeout
            self.commands += 1
        elif mid == HK_MID:
            self.housekeeping = struct.unpack(o + "BBH6I", payload[:28])

    def control(self) -> None:
        """The dipole for the next second from the latest off-window samples."""
        if self.mode == "detumble":
            self.command = self.law.command
            if (self.sun and self.gyro is not None
                    and float(np.max(np.abs(self.gyro))) < self.detumbled):
                self.mode = "sun"
        if self.mode == "sun" and self.b is not None and self.gyro is not None:
            sun_B = laws.coarse_sun_vector(self.css) if self.css is not None else None
            self.command = self.sun_law.dipole(self.gyro, sun_B, self.b)


def detumble_time(rates: list[tuple[float, np.ndarray]], bound: float) -> float:
    """First time [s] from the first packet after which every axis stays below
    ``bound`` [rad/s]; inf if the last one is not."""
    t = np.array([r[0] for r in rates])
    ok = np.array([float(np.max(np.abs(w))) < bound for _, w in rates])
    if not ok[-1]:
        return math.inf
    bad = np.nonzero(~ok)[0]
    return float((t[bad[-1] + 1] if bad.size else t[0]) - t[0])


def report(fsw: BdotFsw, period_s: float = 5676.978) -> None:
    t_det = detumble_time(fsw.rates, math.radians(0.5))
    print(f"below 0.5 deg/s per axis from {t_det:.0f} s = {t_det / period_s:.2f} orbits; "
          f"final rates {np.round(np.degrees(fsw.rates[-1][1]), 3)} deg/s; "
          f"{fsw.commands} commands")


def plot(fsw: BdotFsw, path: str, period_s: float = 5676.978) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([r[0] for r in fsw.rates])
    w = np.degrees(np.array([r[1] for r in fsw.rates]))
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, name in enumerate("xyz"):
        ax.plot((t - t[0]) / period_s, w[:, i], lw=0.8, label=f"ω_{name} (truth 0x0891)")
    for s in (-0.5, 0.5):
        ax.axhline(s, color="k", ls=":", lw=0.8)
    ax.set_xlabel("time [orbits]")
    ax.set_ylabel("body rate [°/s]")
    ax.set_title("B-dot over CCSDS/UDP without ROS: 3U cubesat, 3 × 0.2 A m², IGRF")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def lockstep_main(args) -> int:
    """A paused master node with the bus on free ports, stepped 1 s at a time."""
    with lockstep_node(["examples/cubesat_3u_magnetics.yaml"], args.sim_log,
                       in_process=args.in_process) as (link, harness):
        fsw = BdotFsw(link, sun=args.sun)
        run_lockstep(fsw, stepper(harness, PERIOD_NS), round(args.duration))
        report(fsw)
        if args.plot:
            plot(fsw, args.plot)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--listen", default="127.0.0.1:47001",
                        help="telemetry in (the node's ccsds_udp.telemetry_address:port)")
    parser.add_argument("--command", default="127.0.0.1:47000",
                        help="telecommands to (the node's ccsds_udp.listen_address:port)")
    parser.add_argument("--duration", type=float, default=6800.0, help="[s] simulation time")
    parser.add_argument("--sun", action="store_true",
                        help="after the detumble, the magnetic Sun acquisition of +X")
    add_lockstep_arguments(parser)
    parser.add_argument("--plot", metavar="FILE", help="write the body-rate plot (PNG) here")
    args = parser.parse_args()
    if args.lockstep or args.in_process:
        return lockstep_main(args)

    link = CcsdsLink(parse_address(args.listen), parse_address(args.command))
    try:
        fsw = BdotFsw(link, sun=args.sun)
        run_free(fsw, args.duration)
        report(fsw)
        if args.plot:
            plot(fsw, args.plot)
    finally:
        link.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
