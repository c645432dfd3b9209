"""Flight software without ROS: fault detection, isolation and recovery (FDIR) on the
momentum-unloading microsat, over CCSDS/UDP in lockstep, with faults injected by the test
conductor.

The flight software is ``fsw_ccsds_unloading.UnloadingFsw`` (the microsat of
``config/microsat.yaml`` + ``examples/microsat_unloading.yaml`` held pitched off LVLH by
``magnetic_laws.WheelPd`` from the star tracker 0x08A0, the gyro 0x0892 and the wheel
speeds 0x08B0, magnetorquer unloading; 10 Hz physics, 1 Hz control) with two monitors:

- **wheel**: per wheel, at each wheel packet (0x08B0), the residual between the measured
  speed change over the control period and the one the command that acted over it
  predicts, ``r_i = ΔΩ_i − u_i Δt / J``; ``|r_i| > 2 rad/s`` (a 0.1 mN m torque error held
  for 1 s, 5 % of ``max_torque``) in 3 successive periods: the wheel is failed. It is
  isolated (no more torque commanded to it) and the allocation becomes the 3x3 inverse of
  the remaining three axes (any three of the pyramid span 3-D), the failed wheel's row
  zero.
- **gyro**: at each control period, the mean of the period's gyro samples against the
  rate from successive star-tracker attitudes, ``ω = 2 vec(q_prev* ⊗ q) / Δt`` (body
  axes); the moving mean of the difference over 10 periods more than 1e-4 rad/s on any
  axis (before a fault it stays below 4.7e-5 rad/s: the tracker's noise about its
  boresight) in 3 successive periods: the gyro is failed and the PD takes the
  tracker-difference rate instead.

The scenario (:data:`FAULTS`, sent by the test conductor :func:`conducted` as SET_FAULT
telecommands, message id 0x1891, right after the step that reaches the fault's time, so
the fault acts from the next physics step; the flight software's own link, as a ground
test set would): the wheels carry a momentum bias in the pyramid's null space (rw_a, rw_c at
+100 rad/s, rw_b, rw_d at −100: no net momentum), so that a seizure dumps momentum into
the body; rw_b seizes at 120 s (it stops in 5 s, then stays locked); the gyro sticks at
200 s. A stuck gyro reads the truth as long as the rate stays what it was, so the
reference changes after it: a planned re-pointing from 45 deg to 40 deg pitch off LVLH,
a cosine-shaped profile from 230 s to 330 s (peak pitch rate 0.079 deg/s, with the
reference's acceleration as feedforward).

Measured (450 s, docs/guide/examples_fdir.md): the seizure detected at 123 s, pointing
below 0.1 deg again from 150 s (0.35 deg peak); the gyro detected at 206 s (it froze on a
sample 2.2e-4 rad/s off the truth), at most 0.062 deg after it. Without the monitors
(``--no-fdir``) the seizure peaks at 0.82 deg and the stuck gyro loses the pointing (2.3 deg).

Against a paused master node stepped in lockstep (``--lockstep``), or in-process lockstep
(the package's Simulator and CCSDS port in this process, no ROS; the same telemetry bytes)::

    .venv/bin/python examples/fsw_ccsds_fdir.py --lockstep --duration 450
    .venv/bin/python examples/fsw_ccsds_fdir.py --in-process --duration 450
    .venv/bin/python examples/fsw_ccsds_fdir.py --in-process --no-fdir
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the sibling modules
import magnetic_laws as laws
from fsw_ccsds_common import (
    TRACKER_MID,
    TRUTH_MID,
    WHEELS_MID,
    CcsdsLink,
    add_lockstep_arguments,
    lockstep_node,
    run_lockstep,
    stepper,
)
from fsw_ccsds_pd import WHEEL_AXES
from fsw_ccsds_unloading import MU, RADIUS, UnloadingFsw, q_NL

PARAMS_FILES = ["config/microsat.yaml", "examples/microsat_unloading.yaml"]
WHEEL_NAMES = ("rw_a", "rw_b", "rw_c", "rw_d")
BIAS_SPEEDS = (100.0, -100.0, 100.0, -100.0)  # [rad/s] (1, -1, 1, -1) is the null space
PARAMS = [f"wheels.{n}.initial_speed:={s}" for n, s in zip(WHEEL_NAMES, BIAS_SPEEDS,
                                                             strict=True)]
SEIZE_T, SEIZE_S, SEIZED_WHEEL = 120.0, 5.0, 1  # rw_b seizes at 120 s, stops in 5 s
STUCK_T = 200.0  # the gyro sticks
REPOINT_T, REPOINT_S = 230.0, 100.0  # the re-pointing: start [s], length [s]
PITCH_FROM, PITCH_TO = math.radians(45.0), math.radians(40.0)
N_ORBIT = math.sqrt(MU / RADIUS ** 3)
J = 4.77e-5
WHEEL_THRESHOLD, GYRO_THRESHOLD, PERSISTENCE = 2.0, 1e-4, 3  # [rad/s], [rad/s], periods
GYRO_WINDOW = 10  # periods: the gyro residual's moving mean


def pitch(t: float) -> tuple[float, float, float]:
    """The reference pitch off LVLH about y_L [rad], its rate and acceleration at ``t``."""
    s = (t - REPOINT_T) / REPOINT_S
    d = PITCH_TO - PITCH_FROM
    if s <= 0.0:
        return PITCH_FROM, 0.0, 0.0
    if s >= 1.0:
        return PITCH_TO, 0.0, 0.0
    return (PITCH_FROM + d * (1.0 - math.cos(math.pi * s)) / 2.0,
            d * math.pi / (2.0 * REPOINT_S) * math.sin(math.pi * s),
            d * math.pi ** 2 / (2.0 * REPOINT_S ** 2) * math.cos(math.pi * s))


def allocation(failed: int | None) -> np.ndarray:
    """The allocation (n x 3, ``u = −alloc τ``): the pseudo-inverse of the wheel axes, or
    with wheel ``failed`` out the 3x3 inverse of the other axes, its row zero."""
    if failed is None:
        return np.linalg.pinv(WHEEL_AXES)
    keep = [i for i in range(WHEEL_AXES.shape[1]) if i != failed]
    alloc = np.zeros((WHEEL_AXES.shape[1], 3))
    alloc[keep] = np.linalg.inv(WHEEL_AXES[:, keep])
    return alloc


class FdirFsw(UnloadingFsw):
    """UnloadingFsw with the re-pointing reference and, with ``fdir``, the wheel and gyro
    monitors (see the module docstring) and their recovery."""

    def __init__(self, link: CcsdsLink, fdir: bool = True) -> None:
        super().__init__(link)
        self.fdir = fdir
        self.acting: np.ndarray | None = None  # the command over the period just ended
        self.last_speeds: tuple[float, np.ndarray] | None = None
        self.tracker: tuple[float, np.ndarray] | None = None  # last valid (t, q)
        self.tracker_rate: np.ndarray | None = None  # over the last period [rad/s]
        self.wheel_count = np.zeros(4, int)
        self.gyro_count = 0
        self.failed_wheel: int | None = None
        self.gyro_failed = False
        self.detections: dict[str, float] = {}  # "wheel" / "gyro" -> t [s]
        self.wheel_residuals: list[tuple[float, np.ndarray]] = []
        self.gyro_residuals: list[tuple[float, np.ndarray]] = []
        self.sent: list[tuple[float, np.ndarray]] = []  # (t, WHEEL_TORQUE values)
        self.rate_source: list[tuple[float, str]] = []  # (t, "gyro" or "tracker")

    def on_packet(self, mid: int, t_ns: int, payload: bytes) -> None:
        t = round(t_ns / 1e8) / 10.0  # cFE time is truncated to 2^-16 s
        if mid == TRUTH_MID:
            self.acting = self.torques  # sent last period: what acted up to now
        super().on_packet(mid, t_ns, payload)
        if mid == TRACKER_MID and self.q is not None:
            if self.tracker is not None and self.tracker[1] is not self.q:
                dq = laws.qmul(laws.qconj(self.tracker[1]), self.q)
                dt = t - self.tracker[0]
                self.tracker_rate = 2.0 * dq[1:] * math.copysign(1.0, dq[0]) / dt
            self.tracker = (t, self.q)
        elif mid == WHEELS_MID:
            self.check_wheels(t)

    def check_wheels(self, t: float) -> None:
        """The wheel residuals over the period that ended at ``t``."""
        prev, self.last_speeds = self.last_speeds, (t, self.speeds.copy())
        if (not self.fdir or prev is None or self.acting is None or prev[0] < 1.0
                or self.failed_wheel is not None):
            return  # (the command of 0 s acts from 1 s: run_lockstep answers after a step)
        dt = t - prev[0]
        r = (self.speeds - prev[1]) - self.acting * dt / J
        self.wheel_residuals.append((t, r))
        self.wheel_count = np.where(np.abs(r) > WHEEL_THRESHOLD, self.wheel_count + 1, 0)
        if np.any(self.wheel_count >= PERSISTENCE):
            self.failed_wheel = int(np.argmax(self.wheel_count))
            self.detections["wheel"] = t
            self.pd.A_pinv = allocation(self.failed_wheel)  # from the next command on

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        theta, rate, acc = pitch(t)
        q_lr = np.array([math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0])
        return (laws.qmul(q_NL(t), q_lr), np.array([0.0, -N_ORBIT + rate, 0.0]),
                np.array([0.0, acc, 0.0]))

    def control(self, q_ref: np.ndarray, omega_ref: np.ndarray,
                alpha_ref: np.ndarray | None = None) -> None:
        t = self.last_truth_ns * 1e-9
        if self.fdir and self.gyro and self.tracker_rate is not None and not self.gyro_failed:
            self.gyro_residuals.append((round(t, 1), np.mean(self.gyro, axis=0)
                                        - self.tracker_rate))
            r = np.mean([g for _, g in self.gyro_residuals[-GYRO_WINDOW:]], axis=0)
            self.gyro_count = self.gyro_count + 1 if np.max(np.abs(r)) > GYRO_THRESHOLD else 0
            if self.gyro_count >= PERSISTENCE:
                self.gyro_failed = True
                self.detections["gyro"] = round(t, 1)
        if self.gyro_failed:  # star tracker only: the rate of the tracker differences
            self.gyro.clear()
            self.omega = self.tracker_rate
        self.rate_source.append((round(t, 1), "tracker" if self.gyro_failed else "gyro"))
        super().control(q_ref, omega_ref, alpha_ref)
        if self.torques is not None:
            self.sent.append((round(t, 1), self.torques))


# SET_FAULT's device index (docs/reference/icd.md: faults.device_order of the microsat:
# 0 imu.gyro, 1 imu.accel, 2 star_tracker, 3 magnetometer, 4-9 the sun cells, 10-13 rw_a to
# rw_d) and mode codes (2 stuck, 8 seized)
GYRO_INDEX, WHEEL_INDEX = 0, 10
STUCK_CODE, SEIZED_CODE = 2, 8
FAULTS = ((SEIZE_T, WHEEL_INDEX + SEIZED_WHEEL, SEIZED_CODE, (SEIZE_S,)),
          (STUCK_T, GYRO_INDEX, STUCK_CODE, ()))
"""The test conductor's faults: (time [s], device index, mode code, value)."""


def conducted(link: CcsdsLink, step: Callable[[], int],
              faults: Sequence[tuple[float, int, int, Sequence[float]]] = FAULTS
              ) -> Callable[[], int]:
    """``step`` with the test conductor beside it: after the step that reaches a fault's
    time it sends the fault's SET_FAULT, which the simulator takes before the next step
    (its fault acts from that step, the first at or after the fault's time)."""
    pending = sorted(faults)

    def step_and_inject() -> int:
        t_ns = step()
        while pending and round(pending[0][0] * 1e9) <= t_ns:
            _, index, code, value = pending.pop(0)
            link.send_set_fault(index, code, value)
        return t_ns

    return step_and_inject


class Tap:
    """The link's socket with every datagram it receives kept in ``datagrams``."""

    def __init__(self, sock: Any) -> None:
        self.sock, self.datagrams = sock, []

    def recv(self, n: int) -> bytes:
        data = self.sock.recv(n)
        self.datagrams.append(data)
        return data

    def __getattr__(self, name: str) -> Any:
        return getattr(self.sock, name)


def run(duration_s: float, fdir: bool = True, record: bool = False,
        params: Sequence[str] = (), in_process: bool = True,
        sim_log: str = os.devnull) -> tuple[FdirFsw, Any]:
    """The scenario for ``duration_s`` in-process or against a node it starts (``params``:
    more ``name:=value`` on top): the flight software and the tap of its link's datagrams
    (None without ``record``). In-process, ``sim_warnings`` and ``sim_faults`` (device ->
    mode at the end) are the Simulator's; against a node, None."""
    with lockstep_node(PARAMS_FILES, sim_log, [*PARAMS, *params],
                       in_process=in_process) as (link, sim):
        fsw, tap = run_on(link, sim, duration_s, fdir, record)
        fsw.sim_warnings = list(sim.warnings) if in_process else None
        fsw.sim_faults = ({d: f.mode for d, f in sim.sim.faults.items()} if in_process
                          else None)
    return fsw, tap


def run_on(link: CcsdsLink, sim: Any, duration_s: float, fdir: bool = True,
           record: bool = False) -> tuple[FdirFsw, Any]:
    """The scenario on ``link`` with ``sim`` stepping the simulator (a node's harness or
    the in-process ``BusLockstep``): the flight software and the tap of the datagrams."""
    tap = None
    if record:
        link.sock = tap = Tap(link.sock)
    fsw = FdirFsw(link, fdir=fdir)
    run_lockstep(fsw, conducted(link, stepper(sim, 1_000_000_000)), round(duration_s))
    return fsw, tap


def recovered_from(fsw: FdirFsw, after_s: float, bound_deg: float = 0.1) -> float | None:
    """The first time after ``after_s`` from which the pointing error stays below
    ``bound_deg`` to the end (None: it does not)."""
    t = np.array([e[0] for e in fsw.errors])
    err = np.array([e[1] for e in fsw.errors])
    bad = np.nonzero((t > after_s) & (err >= bound_deg))[0]
    if len(bad) == 0:
        return after_s
    return float(t[bad[-1] + 1]) if bad[-1] + 1 < len(t) else None


def report(fsw: FdirFsw) -> None:
    t = np.array([e[0] for e in fsw.errors])
    err = np.array([e[1] for e in fsw.errors])
    det = fsw.detections
    print(f"FDIR {'on' if fsw.fdir else 'off'}: rw_b seized at {SEIZE_T:.0f} s, gyro stuck "
          f"at {STUCK_T:.0f} s, re-pointing {REPOINT_T:.0f}-{REPOINT_T + REPOINT_S:.0f} s")
    for name in ("wheel", "gyro"):
        print(f"  {name} fault detected at {det[name]:.1f} s" if name in det
              else f"  {name} fault not detected")
    def most(mask: np.ndarray) -> str:  # (a run too short to reach the window: "-")
        return f"{err[mask].max():.4f} deg" if mask.any() else "- (not reached)"

    rec = recovered_from(fsw, SEIZE_T)
    print(f"  pointing error: before {SEIZE_T:.0f} s at most {most((t > 60) & (t < SEIZE_T))};"
          f" after the seizure at most {most(t >= SEIZE_T)}; below 0.1 deg "
          + (f"from {rec:.0f} s to the end" if rec is not None else "not to the end")
          + f"; after {STUCK_T:.0f} s at most {most(t >= STUCK_T)}")


def plot(fsw: FdirFsw, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([e[0] for e in fsw.errors])
    err = np.array([e[1] for e in fsw.errors])
    fig, ax = plt.subplots(figsize=(7.5, 3.6), dpi=90)
    ax.semilogy(t, np.maximum(err, 1e-4), lw=0.8, color="k", label="pointing error")
    ax.axhline(0.1, color="0.5", ls=":", lw=0.8)
    ax.axvspan(REPOINT_T, REPOINT_T + REPOINT_S, color="0.9", label="re-pointing 45→40 deg")
    for x, text in ((SEIZE_T, "rw_b seized"), (STUCK_T, "gyro stuck")):
        ax.axvline(x, color="tab:red", ls="--", lw=0.9, label=f"{text} ({x:.0f} s)")
    for name, colour in (("wheel", "tab:green"), ("gyro", "tab:blue")):
        if name in fsw.detections:
            x = fsw.detections[name]
            ax.axvline(x, color=colour, lw=0.9, label=f"{name} fault detected ({x:.0f} s)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("pointing error [deg]")
    ax.set_title(f"microsat FDIR over CCSDS ({'FDIR on' if fsw.fdir else 'FDIR off'})")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=450.0, help="[s] simulation time")
    parser.add_argument("--no-fdir", action="store_true",
                        help="the monitors off: no isolation, no gyro fallback")
    parser.add_argument("--plot", metavar="FILE", help="pointing error against time (PNG)")
    add_lockstep_arguments(parser)
    args = parser.parse_args()
    if args.lockstep == args.in_process:
        parser.error("one of --lockstep (a node) or --in-process")
    fsw, _ = run(args.duration, fdir=not args.no_fdir, in_process=args.in_process,
                 sim_log=args.sim_log)
    report(fsw)
    if args.plot:
        plot(fsw, args.plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
