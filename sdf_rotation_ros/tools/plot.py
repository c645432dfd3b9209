"""PNG figures of a simulated run: attitude, body rates, torque, energy and |H| drift.

    plot INPUT [--output DIR] [--prefix NAME] [--params-file PARAMS.yaml | --scenario S.json]

INPUT is a scenario-runner CSV (``t,qw,qx,qy,qz,wx,wy,wz``, see :mod:`.scenario`) or a
bag recorded from the node (``pose``, ``twist``, optionally ``net_wrench``). The inertia for kinetic
energy and |H| comes from the node's parameter file or from the scenario; a scenario also
gives its constant torque. Figures are drawn headless (matplotlib's Agg canvas, no
pyplot, no display). Plotting takes a ROS-free :class:`RunData`; loaders are separate.

Figures written to DIR (default: the current directory), named PREFIX_KIND.png:
``attitude`` (q_NB components, and roll/pitch/yaw as a view derived from q), ``rates``
(omega_B), ``torque`` (tau_B, when the input has it) and ``invariants`` (relative change
of kinetic energy, |H| and the inertial vector H_N, when the inertia is known); from a bag
with device topics also the device figures of :mod:`sdf_rotation_ros.figures.devices`
(gyro against truth, star-tracker residuals, wheels, Allan deviation) and the magnetics
figures of :mod:`sdf_rotation_ros.figures.magnetics` (magnetometers against the field's
truth, the field along the orbit, sun sensors against the truth with the eclipse bands,
magnetorquer dipoles, wheel momentum against the unloading). A campaign's
``runs.parquet`` (or ``--campaign DIR``) gives the campaign's figures
(:func:`campaign_main`).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..figures.common import (
    MAX_RATE,
    MAX_TIME,
    MAX_TORQUE,
    Q_NORM_RANGE,
    PlotError,
    legend,
    new_figure,
    save,
)

FloatArray = NDArray[np.float64]

CSV_COLUMNS = ("t", "qw", "qx", "qy", "qz", "wx", "wy", "wz")
POSE_TOPIC = "/pose"
TWIST_TOPIC = "/twist"
WRENCH_TOPIC = "/net_wrench"


@dataclass(frozen=True)
class RunData:
    """One run as arrays, no ROS types.

    ``t_s`` (N,) [s], non-decreasing; ``q_NB`` (N, 4) body → inertial, scalar first
    (w, x, y, z); ``omega_B`` (N, 3) [rad/s, body frame]. Optional: the commanded torque
    ``torque_B`` (M, 3) [N m, body frame, about the CoM] held from each ``torque_t_s``
    (M,) [s] on (zero-order hold), and the inertia ``inertia_B`` (3, 3) [kg m², body
    frame, about the CoM] for energy and angular momentum.
    """

    t_s: FloatArray
    q_NB: FloatArray
    omega_B: FloatArray
    torque_t_s: FloatArray | None = None
    torque_B: FloatArray | None = None
    inertia_B: FloatArray | None = None
    label: str = ""
    t0_ns: int | None = None  # a bag's first stamp [ns], what t_s counts from

    def __post_init__(self) -> None:
        n = self.t_s.shape[0] if self.t_s.ndim == 1 else -1
        if n < 1 or self.q_NB.shape != (n, 4) or self.omega_B.shape != (n, 3):
            raise PlotError(
                f"run data shapes do not match: t {self.t_s.shape}, q_NB {self.q_NB.shape}, "
                f"omega_B {self.omega_B.shape}"
            )
        if (self.torque_t_s is None) != (self.torque_B is None):
            raise PlotError("torque needs both its times and its values")
        if self.torque_B is not None and self.torque_B.shape != (len(self.torque_t_s), 3):
            raise PlotError(f"torque_B must be ({len(self.torque_t_s)}, 3)")
        if self.inertia_B is not None and self.inertia_B.shape != (3, 3):
            raise PlotError(f"inertia_B must be 3x3, got {self.inertia_B.shape}")
        if (bad := first_unplottable(self.t_s, self.q_NB, self.omega_B)) is not None:
            k, why = bad
            raise PlotError(f"sample {k} (t = {self.t_s[k]:g} s): {why}")
        if self.torque_B is not None and (bad := first_bad_torque(self.torque_B)) is not None:
            raise PlotError(f"torque sample {bad[0]}: {bad[1]}")


def _vector(v: FloatArray) -> str:
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


def first_unplottable(t_s: FloatArray, q_NB: FloatArray, omega_B: FloatArray
                      ) -> tuple[int, str] | None:
    """Index and reason of the first sample that cannot be drawn, or None: a time beyond
    ``MAX_TIME`` [s], a quaternion whose norm is outside ``Q_NORM_RANGE`` (zero included),
    or a body rate beyond ``MAX_RATE`` [rad/s] on an axis; NaN counts as out of range."""
    with np.errstate(over="ignore", invalid="ignore"):
        q_norm = np.linalg.norm(q_NB, axis=1)
        ok_t = np.abs(t_s) <= MAX_TIME
        ok_q = (q_norm >= Q_NORM_RANGE[0]) & (q_norm <= Q_NORM_RANGE[1])
        ok_w = np.all(np.abs(omega_B) <= MAX_RATE, axis=1)
    bad = np.flatnonzero(~(ok_t & ok_q & ok_w))
    if not bad.size:
        return None
    k = int(bad[0])
    if not ok_t[k]:
        return k, f"time {t_s[k]:g} s is beyond ±{MAX_TIME:g} s"
    if not ok_q[k]:
        if not np.any(q_NB[k]):
            return k, "the quaternion is zero"
        return k, (f"the quaternion {_vector(q_NB[k])} cannot be normalised (|q| outside "
                   f"{Q_NORM_RANGE[0]:g} … {Q_NORM_RANGE[1]:g})")
    return k, f"body rate ω_B = {_vector(omega_B[k])} rad/s is beyond ±{MAX_RATE:g} rad/s"


def first_bad_torque(torque_B: FloatArray) -> tuple[int, str] | None:
    """Index and reason of the first torque [N m] beyond ``MAX_TORQUE`` on an axis (or NaN)."""
    with np.errstate(invalid="ignore"):
        bad = np.flatnonzero(~np.all(np.abs(torque_B) <= MAX_TORQUE, axis=1))
    if not bad.size:
        return None
    k = int(bad[0])
    return k, f"torque τ_B = {_vector(torque_B[k])} N m is beyond ±{MAX_TORQUE:g} N m"


# ------------------------------------------------------------------------ conversions


def euler_zyx(q_NB: ArrayLike) -> FloatArray:
    """Roll, pitch, yaw [rad] (ZYX, body → inertial: ``R_NB = Rz(yaw) Ry(pitch) Rx(roll)``).

    ``q_NB`` is (4,) or (N, 4), scalar first; returns (3,) or (N, 3). Pitch is in
    [−π/2, π/2], roll and yaw in [−π, π]. Near gimbal lock (|pitch| → π/2) only yaw ∓ roll
    is defined: within cos(pitch) < 1e-7 roll is set to 0, and everywhere yaw is solved
    given roll and pitch, so the three angles always reproduce the attitude (no NaN).
    """
    q = np.asarray(q_NB, dtype=float)
    single = q.ndim == 1
    q = np.atleast_2d(q)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    # R_NB entries (rows, v_N = R v_B) that the angles need
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r01 = 2.0 * (x * y - w * z)
    r02 = 2.0 * (x * z + w * y)
    r10 = 2.0 * (x * y + w * z)
    r11 = 1.0 - 2.0 * (x * x + z * z)
    r12 = 2.0 * (y * z - w * x)
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    cos_pitch = np.hypot(r00, r10)
    pitch = np.arctan2(-r20, cos_pitch)  # atan2 keeps precision near ±π/2 where asin does not
    roll = np.where(cos_pitch > 1e-7, np.arctan2(r21, r22), 0.0)
    # Column 1 of R Rx(roll)ᵀ = Rz(yaw) Ry(pitch) is (−sin yaw, cos yaw, 0): yaw from it
    # fits the roll taken, so near the lock the error of roll goes into yaw, not the view.
    c, s = np.cos(roll), np.sin(roll)
    yaw = np.arctan2(r02 * s - r01 * c, r11 * c - r12 * s)
    out = np.stack([roll, pitch, yaw], axis=1)
    return out[0] if single else out


@dataclass(frozen=True)
class Invariants:
    """Relative changes (N,) of energy, |H| and H_N, and the reference they are scaled by."""

    energy: FloatArray
    h_norm: FloatArray
    h_inertial: FloatArray
    scale: str  # "initial": X(0); "max": the largest value (a run from rest); "none"


def invariants(run: RunData) -> Invariants:
    """Relative change from the first sample of ``½ ωᵀIω``, ``|H|`` and the vector ``H_N``.

    ``energy``, ``h_norm`` are ``(X(t) − X(0)) / X_ref``; ``h_inertial`` is
    ``‖H_N(t) − H_N(0)‖ / |H|_ref`` with ``H_N = R_NB I_B ω_B`` [N m s]. The reference is
    the first sample, ``X(0)``, or for a run that starts at rest the largest value over the
    run (``scale`` says which: ``"initial"``, ``"max"``, or ``"none"`` if nothing moves).
    Zero, to the integrator's accuracy, for a torque-free run; a torque changes them.
    """
    if run.inertia_B is None:
        raise PlotError("energy and |H| need the inertia (--params-file or --scenario)")
    h_B = run.omega_B @ run.inertia_B.T
    energy = 0.5 * np.einsum("ni,ni->n", run.omega_B, h_B)
    h_norm = np.linalg.norm(h_B, axis=1)
    h_N = _rotate_body_to_inertial(run.q_NB, h_B)
    if energy[0] > 0.0 and h_norm[0] > 0.0:
        scale, e_ref, h_ref = "initial", energy[0], h_norm[0]
    elif np.max(energy) > 0.0 and np.max(h_norm) > 0.0:
        scale, e_ref, h_ref = "max", np.max(energy), np.max(h_norm)
    else:
        scale, e_ref, h_ref = "none", 1.0, 1.0  # at rest throughout: every change is 0
    return Invariants(
        energy=(energy - energy[0]) / e_ref,
        h_norm=(h_norm - h_norm[0]) / h_ref,
        h_inertial=np.linalg.norm(h_N - h_N[0], axis=1) / h_ref,
        scale=scale,
    )


def sign_continuous(q_NB: FloatArray) -> FloatArray:
    """A copy of the (N, 4) series with ``q → −q`` wherever that removes a jump.

    ``q`` and ``−q`` are one attitude; a publisher may switch between them. Same rule as
    the scenario runner: each sample takes the sign closer to the previous one.
    """
    q = np.array(q_NB, dtype=float)
    flips = np.einsum("ni,ni->n", q[1:], q[:-1]) < 0.0
    q[1:] *= np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)[:, None]
    return q


def _rotate_body_to_inertial(q_NB: FloatArray, v_B: FloatArray) -> FloatArray:
    """``q ⊗ (0, v) ⊗ q*`` row by row (unit scalar-first q)."""
    q = q_NB / np.linalg.norm(q_NB, axis=1, keepdims=True)
    w, u = q[:, :1], q[:, 1:]
    t = 2.0 * np.cross(u, v_B)
    return v_B + w * t + np.cross(u, t)


# ---------------------------------------------------------------------------- loaders


def load_csv(
    path: str, inertia_B: FloatArray | None = None,
    torque: tuple[FloatArray, FloatArray] | None = None,
) -> RunData:
    """Read a scenario-runner CSV (``t,qw,qx,qy,qz,wx,wy,wz``) into :class:`RunData`."""
    try:
        with open(path, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
    except OSError as exc:
        raise PlotError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise PlotError(f"{path}: not a text CSV file") from None
    if not lines or tuple(c.strip() for c in lines[0].split(",")) != CSV_COLUMNS:
        got = lines[0][:80] if lines else "an empty file"
        raise PlotError(f"{path}: line 1: expected the header {','.join(CSV_COLUMNS)}, got {got!r}")
    rows: list[list[float]] = []
    numbers: list[int] = []  # the line of each row
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        try:
            row = [float(c) for c in cells]
        except ValueError:
            raise PlotError(f"{path}: line {number}: not a row of numbers: {line[:80]!r}") from None
        if len(row) != len(CSV_COLUMNS):
            raise PlotError(
                f"{path}: line {number}: expected {len(CSV_COLUMNS)} values, got {len(row)}"
            )
        if not all(math.isfinite(v) for v in row):
            raise PlotError(f"{path}: line {number}: not finite: {line[:80]!r}")
        if rows and row[0] < rows[-1][0]:
            raise PlotError(f"{path}: line {number}: time goes backwards ({row[0]!r} s)")
        rows.append(row)
        numbers.append(number)
    if not rows:
        raise PlotError(f"{path}: no data rows after the header")
    data = np.array(rows)
    if (bad := first_unplottable(data[:, 0], data[:, 1:5], data[:, 5:8])) is not None:
        raise PlotError(f"{path}: line {numbers[bad[0]]}: {bad[1]}")
    t_tau, tau = torque if torque is not None else (None, None)
    return RunData(
        t_s=data[:, 0], q_NB=data[:, 1:5], omega_B=data[:, 5:8],
        torque_t_s=t_tau, torque_B=tau, inertia_B=inertia_B, label=Path(path).name,
    )


def _absolute(topic: str) -> str:
    """``pose`` → ``/pose``: bags store absolute names."""
    return topic if topic.startswith("/") else "/" + topic


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def load_bag(
    path: str,
    inertia_B: FloatArray | None = None,
    pose_topic: str = POSE_TOPIC,
    twist_topic: str = TWIST_TOPIC,
    wrench_topic: str = WRENCH_TOPIC,
    reader: Callable[..., Iterable[Any]] | None = None,
) -> RunData:
    """A bag of the node's ``pose`` / ``twist`` (and ``net_wrench``) as :class:`RunData`.

    Uses ``sdf_rotation_ros.bags.read_messages(path, topics)``, which yields records with
    ``topic``, ``msgtype``, ``log_time_ns`` and ``msg`` (attribute access). Pose and twist
    are paired by their header stamp (the node gives a state's pose and twist the same
    stamp); times are stamps relative to the first pair [s]. ``pose.orientation`` is
    x, y, z, w (ROS order) and becomes scalar first here. The wrench topic is optional (no
    torque figure without it); topic names may be relative (``pose`` is ``/pose``). A state
    or torque that cannot be drawn (:func:`first_unplottable`) is a PlotError naming its time.
    ``reader`` replaces ``read_messages`` (tests; it is then asked for all three topics).
    """
    pose_topic, twist_topic, wrench_topic = map(_absolute, (pose_topic, twist_topic, wrench_topic))
    topics = [pose_topic, twist_topic, wrench_topic]
    if reader is None:
        try:
            from ..bags import BagError, list_topics
            from ..bags import read_messages as reader
        except ImportError as exc:
            raise PlotError(f"{path}: reading bags needs sdf_rotation_ros.bags: {exc}") from None
        try:  # the torque is optional: ask for net_wrench only if the bag has it
            if wrench_topic not in list_topics(path):
                topics.remove(wrench_topic)
        except BagError as exc:
            raise PlotError(str(exc)) from None
    poses: dict[int, tuple[float, ...]] = {}
    twists: dict[int, tuple[float, ...]] = {}
    torques: list[tuple[int, tuple[float, ...]]] = []
    try:
        for rec in reader(path, topics=topics):
            m = rec.msg
            if rec.topic == pose_topic:
                o = m.pose.orientation
                poses[_stamp_ns(m)] = (o.w, o.x, o.y, o.z)
            elif rec.topic == twist_topic:
                a = m.twist.angular
                twists[_stamp_ns(m)] = (a.x, a.y, a.z)
            elif rec.topic == wrench_topic:
                tq = m.wrench.torque
                torques.append((_stamp_ns(m), (tq.x, tq.y, tq.z)))
    except PlotError:
        raise
    except Exception as exc:  # whatever the bag reader raises becomes one line
        text = str(exc) if str(path) in str(exc) else f"{path}: cannot read the bag: {exc}"
        raise PlotError(text.splitlines()[0] if text else f"{path}: {type(exc).__name__}") from None
    stamps = sorted(set(poses) & set(twists))
    if not stamps:
        raise PlotError(
            f"{path}: no {pose_topic} and {twist_topic} messages with matching stamps "
            f"({len(poses)} poses, {len(twists)} twists)"
        )
    t0 = stamps[0]
    q_NB = np.array([poses[s] for s in stamps], dtype=float)
    t_s = np.array([(s - t0) * 1e-9 for s in stamps])
    omega_B = np.array([twists[s] for s in stamps], dtype=float)
    if (bad := first_unplottable(t_s, q_NB, omega_B)) is not None:
        raise PlotError(f"{path}: t = {t_s[bad[0]]:g} s: {bad[1]}")
    t_tau = tau = None
    if torques:
        torques.sort(key=lambda r: r[0])
        t_tau = np.array([(s - t0) * 1e-9 for s, _ in torques])
        tau = np.array([v for _, v in torques], dtype=float)
        if (bad := first_bad_torque(tau)) is not None:
            raise PlotError(f"{path}: {wrench_topic} at t = {t_tau[bad[0]]:g} s: {bad[1]}")
    return RunData(
        t_s=t_s,
        q_NB=q_NB,
        omega_B=omega_B,
        torque_t_s=t_tau, torque_B=tau, inertia_B=inertia_B, label=Path(path).name,
        t0_ns=t0,
    )


# --------------------------------------------------------------------------- figures


def _broken_at_wraps(t: FloatArray, angle_deg: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(t, angle)`` with a NaN point where the angle wraps (a jump over 180°).

    Only for drawing: the line breaks at ±180° instead of crossing the whole axis.
    """
    idx = np.nonzero(np.abs(np.diff(angle_deg)) > 180.0)[0] + 1
    t_mid = 0.5 * (t[idx - 1] + t[idx])
    return np.insert(t.astype(float), idx, t_mid), np.insert(angle_deg, idx, np.nan)


def plot_run(run: RunData, output_dir: str | Path, prefix: str) -> list[Path]:
    """Write the PNG figures of ``run`` into ``output_dir``; return their paths."""
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = f" — {run.label}" if run.label else ""
    t = run.t_s
    written: list[Path] = []

    fig, (ax_q, ax_e) = new_figure(2, f"Attitude q_NB (body → inertial){name}")
    q_shown = sign_continuous(run.q_NB)
    for k, comp in ((1, "x"), (2, "y"), (3, "z")):
        ax_q.plot(t, q_shown[:, k], label=f"q{comp}")
    ax_q.plot(t, q_shown[:, 0], "k--", label="qw (scalar)")
    ax_q.set_ylabel("quaternion component [-]")
    ax_q.set_ylim(-1.08, 1.08)
    ax_q.set_title("quaternion q_NB (x, y, z, w): the state as integrated, sign-continuous "
                   "(q and −q are one attitude)", fontsize=10)
    angles = np.degrees(euler_zyx(run.q_NB))
    for k, label in enumerate(("roll (x)", "pitch (y)", "yaw (z)")):
        ax_e.plot(*_broken_at_wraps(t, angles[:, k]), label=label)
    ax_e.set_ylabel("angle [deg]")
    ax_e.set_ylim(-185, 185)
    ax_e.set_yticks(range(-180, 181, 90))
    ax_e.set_title("roll / pitch / yaw (ZYX, body → inertial): a view derived from q, "
                   "not state; ill-defined near pitch = ±90°", fontsize=10)
    legend(ax_q)
    legend(ax_e)
    ax_e.set_xlabel("t [s]")
    written.append(save(fig, out / f"{prefix}_attitude.png"))

    fig, (ax_w,) = new_figure(1, f"Body rates ω_B{name}")
    for k, comp in enumerate("xyz"):
        ax_w.plot(t, run.omega_B[:, k], label=f"ω_{comp}")
    ax_w.plot(t, np.linalg.norm(run.omega_B, axis=1), "k:", label="|ω|")
    ax_w.set_ylabel("ω_B [rad/s]")
    ax_w.set_xlabel("t [s]")
    ax_w.set_title("angular velocity of the body relative to inertial, body axes", fontsize=10)
    legend(ax_w)
    written.append(save(fig, out / f"{prefix}_rates.png"))

    if run.torque_B is not None and len(run.torque_B):
        fig, (ax_t,) = new_figure(1, f"Commanded net torque τ_B{name}")
        t_tau = np.append(run.torque_t_s, max(float(t[-1]), float(run.torque_t_s[-1])))
        for k, comp in enumerate("xyz"):
            ax_t.stairs(run.torque_B[:, k], t_tau, baseline=None, linewidth=2, label=f"τ_{comp}")
        ax_t.set_ylabel("τ_B [N m]")
        ax_t.set_xlabel("t [s]")
        ax_t.set_title("net torque about the centre of mass, body axes, held between "
                       "commands", fontsize=10)
        legend(ax_t)
        written.append(save(fig, out / f"{prefix}_torque.png"))

    if run.inertia_B is not None:
        inv = invariants(run)
        torqued = run.torque_B is not None and bool(np.any(run.torque_B != 0.0))
        fig, (ax_s, ax_v) = new_figure(
            2, f"Kinetic energy and angular momentum, change from t = {t[0]:g} s{name}"
        )
        e_ref, h_ref = ("E₀", "|H₀|") if inv.scale == "initial" else ("max E", "max |H|")
        ax_s.plot(t, inv.energy, label=f"(E − E₀) / {e_ref}\nE = ½ ωᵀIω")
        ax_s.plot(t, inv.h_norm, "--", label=f"(|H| − |H₀|) / {h_ref}\nH = I ω")
        ax_s.set_ylabel("relative change [-]")
        ax_s.set_title(
            "torque applied: the changes include the torque's work and impulse"
            if torqued else "torque free: any change is integration drift",
            fontsize=10,
        )
        ax_v.plot(t, inv.h_inertial, color="tab:green", label=f"‖H_N − H_N₀‖ / {h_ref}")
        ax_v.set_ylabel("relative change [-]")
        ax_v.set_title("inertial angular momentum vector H_N = R_NB I ω_B (direction included)",
                       fontsize=10)
        ax_v.set_xlabel("t [s]")
        for ax in (ax_s, ax_v):
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3), useMathText=True)
            legend(ax)
        written.append(save(fig, out / f"{prefix}_invariants.png"))
    return written


# ---------------------------------------------------------------------- command line


def _inertia_from(args: argparse.Namespace) -> tuple[FloatArray | None, Any]:
    """Inertia [kg m²] and the scenario (or None) named on the command line."""
    if args.scenario:
        from .scenario import Scenario, ScenarioError

        try:
            scenario = Scenario.load(args.scenario)
        except ScenarioError as exc:
            raise PlotError(str(exc)) from None
        return np.array(scenario.inertia.matrix), scenario
    if args.params_file:
        from ..config import ConfigError, build_config, load_params_file

        try:
            config = build_config(load_params_file(args.params_file, args.node_name))
        except ConfigError as exc:
            raise PlotError(f"{args.params_file}: {exc}") from None
        return np.array(config.inertia.matrix), None
    return None, None


def load_input(args: argparse.Namespace) -> RunData:
    """The run named by the command line: a CSV, or otherwise a bag."""
    inertia_B, scenario = _inertia_from(args)
    path = Path(args.input)
    if not path.exists():
        raise PlotError(f"{path}: no such file or directory")
    if path.suffix.lower() == ".csv":
        torque = None
        if scenario is not None and any(scenario.torque):  # held over the whole run
            torque = (np.array([0.0]), np.array([scenario.torque], dtype=float))
        return load_csv(str(path), inertia_B, torque)
    return load_bag(str(path), inertia_B, args.pose_topic, args.twist_topic, args.wrench_topic)


def _run_config(args: argparse.Namespace) -> Any:
    """The SimConfig of ``--params-file`` (already validated by load_input), or None."""
    if not args.params_file:
        return None
    from ..config import build_config, load_params_file

    return build_config(load_params_file(args.params_file, args.node_name))


def _run_stamps(run: RunData) -> list[int]:
    """The stamps [ns] of the run's samples."""
    return [run.t0_ns + round(t * 1e9) for t in run.t_s]


def _bag_part(args: argparse.Namespace, what: str, load: Callable[[], Any]) -> Any:
    """``load()``'s data of the bag's ``what`` topics, or None when it is empty; whatever
    the bag reader raises becomes one PlotError line."""
    try:
        data = load()
    except PlotError:
        raise
    except Exception as exc:  # whatever the bag reader raises becomes one line
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise PlotError(f"{args.input}: cannot read its {what} topics: {text}") from None
    return None if data.empty else data


def _device_data(args: argparse.Namespace, run: RunData) -> Any:
    """The devices (:mod:`sdf_rotation_ros.figures.devices`) of a bag run, read and
    checked, or None when its bag has none."""
    from ..figures.devices import load_devices

    config, stamps = _run_config(args), _run_stamps(run)
    return _bag_part(args, "device",
                     lambda: load_devices(args.input, stamps, run.q_NB, run.omega_B, config))


def _magnetics_data(args: argparse.Namespace, run: RunData) -> Any:
    """The magnetometers, sun sensors and magnetorquers
    (:mod:`sdf_rotation_ros.figures.magnetics`) of a bag run, read and checked, or None
    when its bag has none. The truth (field, Sun, eclipse) needs ``--params-file``."""
    from ..figures.magnetics import load_magnetics

    config, stamps = _run_config(args), _run_stamps(run)
    start = None if args.grid_start is None else round(args.grid_start * 1e9)
    return _bag_part(args, "magnetics",
                     lambda: load_magnetics(args.input, stamps, run.q_NB, config, start))


def wants_campaign(argv: Sequence[str]) -> bool:
    """Whether ``plot``'s arguments name a campaign (a .parquet input or --campaign)."""
    return any(a == "--campaign" or a.startswith("--campaign=") or a.endswith(".parquet")
               for a in argv)


def campaign_main(argv: Sequence[str] | None = None) -> int:
    """``plot`` of a Monte Carlo campaign's table (:mod:`sdf_rotation_ros.montecarlo.figures`:
    the pointing-error histogram and a metric's scatter, each axis in its column's unit);
    exit code, 2 with one ``error: …`` line for bad input."""
    from ..montecarlo.figures import CampaignPlotError, draw

    parser = argparse.ArgumentParser(prog="plot", description="Figures of a Monte Carlo "
                                     "campaign: pointing-error histogram, metric scatter.")
    parser.add_argument("input", nargs="?", help="runs.parquet")
    parser.add_argument("--campaign", help="a montecarlo output directory")
    parser.add_argument("--output", default=".", help="directory for the PNGs (default: .)")
    parser.add_argument("--prefix", default="campaign", help="file name prefix")
    parser.add_argument("--metric", help="the scatter's y column (default "
                        "pointing_error_max_rad, or max_rate_rad_s without a target)")
    parser.add_argument("--against", help="the scatter's x column (default: the "
                        "dispersed column most correlated with the metric)")
    args = parser.parse_args(argv)
    try:
        source = args.campaign or args.input
        if not source:
            raise CampaignPlotError("give runs.parquet or --campaign DIR")
        paths = draw(source, args.output, args.prefix, args.metric, args.against)
    except CampaignPlotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: cannot write to {args.output}: {exc.strerror}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point; returns the exit code (2 for bad input)."""
    if wants_campaign(sys.argv[1:] if argv is None else argv):  # montecarlo's runs.parquet
        return campaign_main(argv)
    parser = argparse.ArgumentParser(
        prog="plot",
        description="PNG figures of a run: attitude, body rates, torque, energy and |H| drift.",
    )
    parser.add_argument("input", help="scenario-runner CSV (t,qw,qx,qy,qz,wx,wy,wz) or a bag")
    parser.add_argument("--output", default=".", help="directory for the PNGs (default: .)")
    parser.add_argument("--prefix", help="file name prefix (default: the input's stem)")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--params-file", help="the node's ROS 2 parameter YAML (inertia)")
    source.add_argument("--scenario", help="the scenario JSON of a CSV run (inertia, torque)")
    parser.add_argument("--node-name", default="attitude_sim",
                        help="node section of --params-file (default: attitude_sim)")
    parser.add_argument("--pose-topic", default=POSE_TOPIC)
    parser.add_argument("--twist-topic", default=TWIST_TOPIC)
    parser.add_argument("--wrench-topic", default=WRENCH_TOPIC)
    parser.add_argument("--grid-start", type=float, metavar="S",
                        help="simulation time [s] of the run's first physics step, the "
                        "origin of the field and Sun truth (default: the bag's first pose "
                        "stamp)")
    args = parser.parse_args(argv)
    if args.grid_start is not None and not (math.isfinite(args.grid_start)
                                            and abs(args.grid_start) <= MAX_TIME):
        print(f"error: --grid-start must be finite, within ±{MAX_TIME:g} s", file=sys.stderr)
        return 2
    try:
        run = load_input(args)
        # a bag: its devices too, if it has any; every input is read and checked before
        # the first figure is written, so a refused input leaves no figure behind
        devices = _device_data(args, run) if run.t0_ns is not None else None
        magnetics = _magnetics_data(args, run) if run.t0_ns is not None else None
        if magnetics is not None:  # computed (and checked) before anything is drawn
            from ..figures.magnetics import magnetics_figures

            magnetics = magnetics_figures(
                magnetics, devices.wheels if devices is not None else None)
        prefix = args.prefix or Path(args.input).stem
        paths = plot_run(run, args.output, prefix)
        if devices is not None:
            from ..figures.devices import plot_devices

            paths += plot_devices(devices, args.output, prefix)
        if magnetics is not None:
            from ..figures.magnetics import draw_magnetics

            paths += draw_magnetics(magnetics, args.output, prefix)
    except PlotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: cannot write to {args.output}: {exc.strerror}", file=sys.stderr)
        return 2
    if run.inertia_B is None:
        print("note: no --params-file or --scenario: no energy / |H| figure", file=sys.stderr)
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
