"""PNG figures of a run's devices: gyro against truth, star-tracker residuals, wheel speeds
and momentum, and the Allan deviation of each recorded IMU.

Used by ``plot`` when its bag has device topics (``sensor_msgs/Imu``,
``geometry_msgs/PoseWithCovarianceStamped``, ``wheels/state``). Plotting takes a ROS-free
:class:`DeviceData`; :func:`load_devices` reads it from a bag. Mounts (IMU and star-tracker
orientation) and wheel spin inertias come from the node's parameter file when given;
without one, mounts are taken as the body axes and the momentum figure is left out.

Figures, named PREFIX_KIND.png: ``gyro_<I>`` (the gyro in body axes and ``omega_B`` of the
``twist`` at the same stamps, and their difference), ``star_tracker_<S>`` (the residual
rotation ``q_true⁻¹ ⊗ q_meas`` as a small-angle vector in body axes [arcsec]),
``wheels`` (speed, applied motor torque and, with spin inertias, momentum ``J Ω``) and
``allan_<I>`` (overlapping Allan deviation of each gyro axis's error against the truth:
the angle random walk is its value at τ = 1 s on the −½ slope).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .common import MAX_RATE, Q_NORM_RANGE, PlotError, legend, new_figure, save

FloatArray = NDArray[np.float64]

IMU_TYPE = "sensor_msgs/msg/Imu"
TRACKER_TYPE = "geometry_msgs/msg/PoseWithCovarianceStamped"
WHEELS_TYPE = "sensor_msgs/msg/JointState"
WHEELS_TOPIC = "/wheels/state"
ARCSEC = math.pi / 180 / 3600


@dataclass
class DeviceData:
    """A run's device outputs as arrays, times [s] from ``t0_ns``.

    ``imus[name] = (t_s, rate_M (N, 3) [rad/s], accel_M (N, 3) [m/s²])``;
    ``trackers[name] = (t_s, q_NB (N, 4), w, x, y, z)``; ``wheels = (names, t_s, speed (N, k)
    [rad/s], torque (N, k) [N m])``; ``truth = (t_s, q_NB (N, 4), omega_B (N, 3))`` from
    ``pose`` / ``twist``; mounts ``q_BM[name]`` (w, x, y, z) and ``spin_inertia[wheel]``.
    """

    t0_ns: int
    truth: tuple[FloatArray, FloatArray, FloatArray]
    imus: dict[str, tuple[FloatArray, FloatArray, FloatArray]] = field(default_factory=dict)
    trackers: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    wheels: tuple[list[str], FloatArray, FloatArray, FloatArray] | None = None
    q_BM: dict[str, Sequence[float]] = field(default_factory=dict)
    spin_inertia: dict[str, float] = field(default_factory=dict)

    @property
    def empty(self) -> bool:
        return not (self.imus or self.trackers or self.wheels)


def allan_deviation(y: FloatArray, dt: float, taus: Iterable[int] | None = None
                    ) -> tuple[FloatArray, FloatArray]:
    """Overlapping Allan deviation of rate samples ``y`` (N,) taken every ``dt`` [s]:
    ``(tau [s], adev)`` for averaging factors ``taus`` (default: log-spaced 1 … N/4)."""
    y = np.asarray(y, dtype=float)
    n = len(y)
    if taus is None:
        taus = np.unique(np.logspace(0, np.log10(max(1, n // 4)), 40).astype(int))
    theta = np.concatenate(([0.0], np.cumsum(y) * dt))  # the integrated rate (angle)
    out_t, out_a = [], []
    for factor in taus:
        m = int(factor)
        if m < 1 or 2 * m >= n:
            continue
        d = theta[2 * m:] - 2.0 * theta[m:-m] + theta[:-2 * m]
        out_t.append(m * dt)
        out_a.append(math.sqrt(np.dot(d, d) / (2.0 * (m * dt) ** 2 * len(d))))
    return np.array(out_t), np.array(out_a)


def _rotation_matrix(q: Sequence[float]) -> FloatArray:
    w, x, y, z = (float(c) for c in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def residual_B(q_true: FloatArray, q_meas: FloatArray) -> FloatArray:
    """Small-angle rotation vectors [rad, body axes] of ``q_true⁻¹ ⊗ q_meas`` (N, 4 → N, 3),
    both body → inertial, w, x, y, z; the sign of each quaternion does not matter."""
    w1, v1 = q_true[:, :1], q_true[:, 1:]
    w2, v2 = q_meas[:, :1], q_meas[:, 1:]
    w = w1 * w2 + np.sum(v1 * v2, axis=1, keepdims=True)  # conj(q1) ⊗ q2
    v = w1 * v2 - w2 * v1 - np.cross(v1, v2)
    v = np.where(w < 0, -v, v)
    return 2.0 * v


def _common(t_a: FloatArray, t_b: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Indices of the stamps both series have (exact: the node's grids coincide)."""
    ka = np.round(t_a * 1e9).astype(np.int64)
    kb = np.round(t_b * 1e9).astype(np.int64)
    _, ia, ib = np.intersect1d(ka, kb, assume_unique=False, return_indices=True)
    return ia, ib


def _names(names: Sequence[str]) -> str:
    text = "[" + ", ".join(names) + "]"
    return text if len(text) <= 80 else text[:77] + "...]"


def _imu_fault(rate: Sequence[float], accel: Sequence[float]) -> str | None:
    """Why an IMU sample cannot be drawn (non-finite, or a rate beyond ``MAX_RATE``)."""
    if not all(math.isfinite(v) for v in (*rate, *accel)):
        return "non-finite angular velocity or linear acceleration"
    if max(abs(v) for v in rate) > MAX_RATE:
        return f"angular velocity beyond ±{MAX_RATE:g} rad/s"
    return None


def _quaternion_fault(q: Sequence[float]) -> str | None:
    """Why a measured attitude cannot be drawn: non-finite, zero, or a norm outside
    ``Q_NORM_RANGE`` (a published star-tracker attitude is a unit quaternion)."""
    if not all(math.isfinite(v) for v in q):
        return "a non-finite quaternion"
    if not any(q):
        return "a zero quaternion"
    n = math.hypot(*q)
    if not Q_NORM_RANGE[0] <= n <= Q_NORM_RANGE[1]:
        return f"a quaternion of norm {n:g}, outside {Q_NORM_RANGE[0]:g} … {Q_NORM_RANGE[1]:g}"
    return None


def _check(path: str, topic: str, index: int, t: float, fault: str | None) -> None:
    """A :class:`PlotError` naming the topic and the message's index in it."""
    if fault is not None:
        raise PlotError(f"{path}: {topic} message {index} (t = {t:g} s): {fault}")


def load_devices(path: str, truth_t_ns: Sequence[int], q_NB: FloatArray,
                 omega_B: FloatArray, config: Any = None) -> DeviceData:
    """The device topics of bag ``path`` (found by type), with the truth of its pose/twist
    (stamps [ns], arrays as ``tools/plot``'s ``RunData``) and the mounts of ``config``. Every
    message is checked before anything is drawn: a :class:`PlotError` names the topic and
    the message's index in it (from 0) for a non-finite or out-of-range IMU sample, a
    star-tracker attitude that is not a quaternion, or a ``wheels/state`` whose names
    change or whose velocities and efforts are not one per name."""
    from ..bags import list_topics, read_messages

    t0 = int(truth_t_ns[0])
    truth_t = (np.asarray(truth_t_ns, dtype=np.int64) - t0) * 1e-9
    data = DeviceData(t0, (truth_t, np.asarray(q_NB), np.asarray(omega_B)))
    if config is not None:
        data.q_BM.update({s.name: s.q_BM for s in config.imus})
        data.q_BM.update({s.name: s.q_BS for s in config.star_trackers})
        data.spin_inertia.update({w.name: w.spin_inertia for w in config.wheels})
    kinds = {t: ty for t, ty in list_topics(path).items()
             if ty in (IMU_TYPE, TRACKER_TYPE) or (ty == WHEELS_TYPE and t == WHEELS_TOPIC)}
    if not kinds:
        return data
    imu: dict[str, list] = {}
    trk: dict[str, list] = {}
    wheels: list = []
    names: list[str] | None = None
    seen: dict[str, int] = {}  # messages read per topic: the index a refusal names
    sensors = [t for t, ty in kinds.items() if ty != WHEELS_TYPE]
    for rec in read_messages(path, topics=sensors) if sensors else ():
        m = rec.msg
        t = (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec - t0) * 1e-9
        k = seen[rec.topic] = seen.get(rec.topic, -1) + 1
        name = rec.topic.rsplit("/", 1)[-1]
        if rec.msgtype == IMU_TYPE:
            a, b = m.angular_velocity, m.linear_acceleration
            row = (t, a.x, a.y, a.z, b.x, b.y, b.z)
            _check(path, rec.topic, k, t, _imu_fault(row[1:4], row[4:7]))
            imu.setdefault(name, []).append(row)
        else:
            o = m.pose.pose.orientation
            row = (t, o.w, o.x, o.y, o.z)
            _check(path, rec.topic, k, t, _quaternion_fault(row[1:5]))
            trk.setdefault(name, []).append(row)
    if WHEELS_TOPIC in kinds:
        from ..bags.reader import read_joint_states

        for k, js in enumerate(read_joint_states(path, [WHEELS_TOPIC])):
            t = (js.stamp_ns - t0) * 1e-9
            now = list(js.names)
            vel, eff = js.velocity, js.effort
            if len(vel) != len(now) or len(eff) != len(now):
                _check(path, js.topic, k, t, f"{len(now)} names but {len(vel)} velocities "
                       f"and {len(eff)} efforts")
            if names is None:
                names = now
            elif now != names:
                _check(path, js.topic, k, t, f"the wheel names changed from {_names(names)} "
                       f"to {_names(now)}")
            if not all(math.isfinite(v) for v in (*vel, *eff)):
                _check(path, js.topic, k, t, "a non-finite wheel speed or effort")
            wheels.append((t, *vel, *eff))
    for name, rows in imu.items():
        a = np.array(sorted(rows))
        data.imus[name] = (a[:, 0], a[:, 1:4], a[:, 4:7])
    for name, rows in trk.items():
        a = np.array(sorted(rows))
        data.trackers[name] = (a[:, 0], a[:, 1:5])
    if wheels and names is not None:
        k = len(names)
        a = np.array(sorted(wheels))
        data.wheels = (names, a[:, 0], a[:, 1:1 + k], a[:, 1 + k:1 + 2 * k])
    return data


def plot_devices(data: DeviceData, output_dir: str | Path, prefix: str) -> list[Path]:
    """Every device figure of ``data`` into ``output_dir``; the paths written."""
    out = Path(output_dir)
    paths: list[Path] = []
    t_true, q_true, w_true = data.truth
    axes = "xyz"
    for name, (t, rate_M, _accel) in data.imus.items():
        r_bm = _rotation_matrix(data.q_BM.get(name, (1.0, 0.0, 0.0, 0.0)))
        rate_B = rate_M @ r_bm.T
        ia, ib = _common(t, t_true)
        err = rate_B[ia] - w_true[ib]
        fig, (ax1, ax2) = new_figure(2, f"{prefix}: gyro {name} against truth (body axes)")
        for i in range(3):
            ax1.plot(t, rate_B[:, i], lw=0.6, label=f"gyro ω{axes[i]}")
            ax1.plot(t_true, w_true[:, i], lw=1.2, ls="--", label=f"true ω{axes[i]}")
            ax2.plot(t[ia], err[:, i], lw=0.6, label=f"error {axes[i]}")
        ax1.set_ylabel("rate [rad/s]")
        ax2.set_ylabel("gyro − true [rad/s]")
        ax2.set_xlabel("time [s]")
        legend(ax1)
        legend(ax2)
        paths.append(save(fig, out / f"{prefix}_gyro_{name}.png"))
        if len(ia) >= 8:
            dt = float(np.median(np.diff(t[ia])))
            fig, (ax,) = new_figure(1, f"{prefix}: Allan deviation of gyro {name}'s error "
                                        f"({len(ia)} samples, {dt * 1e3:g} ms)")
            for i in range(3):
                tau, adev = allan_deviation(err[:, i], dt)
                ax.loglog(tau, adev, marker=".", label=f"axis {axes[i]}")
            ax.set_xlabel("τ [s]")
            ax.set_ylabel("Allan deviation [rad/s]")
            legend(ax)
            paths.append(save(fig, out / f"{prefix}_allan_{name}.png"))
    for name, (t, q_meas) in data.trackers.items():
        ia, ib = _common(t, t_true)
        res = residual_B(q_true[ib], q_meas[ia]) / ARCSEC
        fig, (ax,) = new_figure(1, f"{prefix}: star tracker {name} residual "
                                    "(q_true⁻¹ ⊗ q_meas, body axes)")
        for i in range(3):
            sd = float(np.std(res[:, i])) if len(res) else float("nan")
            ax.plot(t[ia], res[:, i], lw=0.6, marker=".", ms=2,
                    label=f"{axes[i]} (σ {sd:.3g}″)")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("residual [arcsec]")
        legend(ax)
        paths.append(save(fig, out / f"{prefix}_star_tracker_{name}.png"))
    if data.wheels is not None:
        names, t, speed, torque = data.wheels
        j = [data.spin_inertia.get(n) for n in names]
        rows = 3 if all(v is not None for v in j) else 2
        fig, axs = new_figure(rows, f"{prefix}: reaction wheels")
        for i, n in enumerate(names):
            axs[0].plot(t, speed[:, i], label=n)
            axs[1].plot(t, torque[:, i] * 1e3, label=n)
            if rows == 3:
                axs[2].plot(t, speed[:, i] * j[i], label=n)
        axs[0].set_ylabel("speed Ω [rad/s]")
        axs[1].set_ylabel("motor torque [mN m]")
        if rows == 3:
            axs[2].set_ylabel("momentum J Ω [N m s]")
        axs[-1].set_xlabel("time [s]")
        for ax in axs:
            legend(ax)
        paths.append(save(fig, out / f"{prefix}_wheels.png"))
    return paths
