"""PNG figures of a run's magnetics and Sun devices (issue 22): the magnetometers against
the field's truth, the field along the orbit, the sun sensors against the truth with the
eclipse bands, the magnetorquer dipoles, and the wheel momentum against the unloading.

Used by ``plot`` when its bag has the topics (``sensor_msgs/MagneticField``,
``sensor_msgs/Illuminance``, ``geometry_msgs/Vector3Stamped``, ``magnetorquers/state``).
Drawing takes a ROS-free :class:`MagneticsData`; :func:`load_magnetics` reads it from a
bag. Each figure has a data function returning its series (:func:`magnetometer_series`,
:func:`field_along_orbit`, :func:`sun_sensor_series`, :func:`eclipse_bands`,
:func:`dipole_series`, :func:`momentum_series`) and a drawing function.

The truth comes from the run's own parameters: the node's parameter file gives the
epoch, the orbit, the field model and the Sun model, and the environment is the
Simulator's own (:func:`~sdf_rotation_ros.simulator.build_environment`, the same code
path, nothing re-implemented here). The field and the Sun are evaluated at the
environment's time ``t_s = (stamp − grid start)`` [s], the grid start being the bag's
first ``pose`` stamp unless given (``plot --grid-start``: a recording that began after the
run did); it assumes no reset in the bag. The attitude at a sensor stamp is the
``pose``'s, exact where the stamps coincide (the node's sensor grids divide the physics
grid; a sensor at most as fast as ``publish_rate`` on a dividing grid always does),
normalised linear interpolation between the neighbouring poses otherwise.

- magnetometer truth: ``b_S = R_SB R_BN B_N`` [T, sensor axes] (the mount
  ``magnetometers.<name>.orientation``); the residual ``measured − truth`` is the noise,
  bias, scale, misalignment, quantisation and the magnetorquer coupling.
- coarse sun sensor truth: the noise-free cell (``models/sun_sensor.py`` with zero
  noise) with ``sun_B = R_BN sun_N`` and the environment's illuminated fraction; fine:
  the unit Sun vector ``s_S = R_SB sun_B``.
- eclipse bands: umbra (illumination 0) and penumbra (0 < illumination < 1) of the
  environment, edges found on a grid of at most 1 s and bisected to 1 µs.
- wheel momentum: ``J_i Ω_i`` per wheel and ``|h_w| = |Σ J_i Ω_i a_i|`` [N m s, body],
  with the net dipole ``|Σ m_i a_i|`` [A m²] on a second axis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .common import (
    MAX_DIPOLE,
    MAX_FIELD,
    MAX_SUN_OUTPUT,
    PlotError,
    legend,
    new_figure,
    save,
)

FloatArray = NDArray[np.float64]

MAGNETIC_TYPE = "sensor_msgs/msg/MagneticField"
ILLUMINANCE_TYPE = "sensor_msgs/msg/Illuminance"
VECTOR_TYPE = "geometry_msgs/msg/Vector3Stamped"
TORQUERS_TOPIC = "/magnetorquers/state"
BAND_GRID_S = 1.0  # the coarsest grid eclipse edges are looked for on [s]
BAND_TOLERANCE_S = 1e-6  # eclipse edges bisected to this [s]
UMBRA, PENUMBRA = "umbra", "penumbra"


@dataclass
class MagneticsData:
    """A run's magnetics and Sun device outputs, times [s] from ``t0_ns`` (the first pose).

    ``truth = (t_s, q_NB (N, 4) w, x, y, z)`` from ``pose``; ``magnetometers[name] =
    (t_s, b_S (N, 3) [T])``; ``coarse[name] = (t_s, output (N,))``; ``fine[name] =
    (t_s, vector_S (N, 3))``; ``torquers = (names, t_s, dipole (N, k) [A m²])``;
    ``config``: the run's SimConfig (mounts, environment, wheels) or None;
    ``grid_start_s``: the time [s, same origin] of the run's first physics step.
    """

    t0_ns: int
    truth: tuple[FloatArray, FloatArray]
    magnetometers: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    coarse: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    fine: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    torquers: tuple[list[str], FloatArray, FloatArray] | None = None
    config: Any = None
    grid_start_s: float = 0.0

    @property
    def empty(self) -> bool:
        return not (self.magnetometers or self.coarse or self.fine or self.torquers)

    def env_time(self, t_s: FloatArray) -> FloatArray:
        """The environment's time [s] (integrated since the grid start) of times ``t_s``."""
        return np.asarray(t_s, dtype=float) - self.grid_start_s


def _check(path: str, topic: str, index: int, t: float, fault: str | None) -> None:
    if fault is not None:
        raise PlotError(f"{path}: {topic} message {index} (t = {t:g} s): {fault}")


def _vector_fault(v: Sequence[float], limit: float, what: str, unit: str) -> str | None:
    if not all(math.isfinite(x) for x in v):
        return f"a non-finite {what}"
    if max(abs(x) for x in v) > limit:
        return f"{what} beyond ±{limit:g} {unit}"
    return None


def _listed(names: set[str]) -> str:
    text = ", ".join(sorted(names)) or "none"
    return text if len(text) <= 80 else text[:77] + "..."


def load_magnetics(path: str, truth_t_ns: Sequence[int], q_NB: FloatArray,
                   config: Any = None, grid_start_ns: int | None = None) -> MagneticsData:
    """The magnetometer, sun sensor and ``magnetorquers/state`` topics of bag ``path``
    (found by type; with ``config`` only the topics of its magnetometers and sun sensors,
    by name and type; the torquers named in the bag must be its own), with the truth
    attitude of its ``pose`` (stamps [ns], q_NB w, x, y, z).
    Every message is checked before anything is drawn: a :class:`PlotError` names the topic
    and the message's index (from 0) for a non-finite or out-of-range value, or a
    ``magnetorquers/state`` whose names change or whose efforts are not one per name."""
    from ..bags import list_topics, read_messages

    t0 = int(truth_t_ns[0])
    truth_t = (np.asarray(truth_t_ns, dtype=np.int64) - t0) * 1e-9
    start = 0.0 if grid_start_ns is None else (grid_start_ns - t0) * 1e-9
    data = MagneticsData(t0, (truth_t, np.asarray(q_NB, dtype=float)), config=config,
                         grid_start_s=start)
    topics = list_topics(path)
    if config is None:  # every topic of the types; a Vector3Stamped is taken as a fine sensor
        kinds = {t: ty for t, ty in topics.items()
                 if ty in (MAGNETIC_TYPE, ILLUMINANCE_TYPE, VECTOR_TYPE)}
    else:  # the configured devices' topics, by name and type
        want = {s.name: MAGNETIC_TYPE for s in config.magnetometers}
        want.update({s.name: ILLUMINANCE_TYPE if s.type == "coarse" else VECTOR_TYPE
                     for s in config.sun_sensors})
        kinds = {t: ty for t, ty in topics.items() if want.get(t.rsplit("/", 1)[-1]) == ty}
    rows: dict[str, list] = {}
    seen: dict[str, int] = {}
    for rec in read_messages(path, topics=list(kinds)) if kinds else ():
        m = rec.msg
        t = (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec - t0) * 1e-9
        k = seen[rec.topic] = seen.get(rec.topic, -1) + 1
        if rec.msgtype == MAGNETIC_TYPE:
            b = m.magnetic_field
            v = (b.x, b.y, b.z)
            _check(path, rec.topic, k, t, _vector_fault(v, MAX_FIELD, "magnetic field", "T"))
        elif rec.msgtype == ILLUMINANCE_TYPE:
            v = (m.illuminance,)
            _check(path, rec.topic, k, t,
                   _vector_fault(v, MAX_SUN_OUTPUT, "sun sensor output", ""))
        else:
            v = (m.vector.x, m.vector.y, m.vector.z)
            _check(path, rec.topic, k, t, _vector_fault(v, 2.0, "sun vector component", ""))
        rows.setdefault(rec.topic, []).append((t, *v))
    for topic, r in rows.items():
        a = np.array(sorted(r))
        name = topic.rsplit("/", 1)[-1]
        target = {MAGNETIC_TYPE: data.magnetometers, ILLUMINANCE_TYPE: data.coarse,
                  VECTOR_TYPE: data.fine}[kinds[topic]]
        target[name] = (a[:, 0], a[:, 1:] if a.shape[1] > 2 else a[:, 1])
    if topics.get(TORQUERS_TOPIC) == "sensor_msgs/msg/JointState":
        from ..bags.reader import read_joint_states

        names: list[str] | None = None
        dip: list = []
        for k, js in enumerate(read_joint_states(path, [TORQUERS_TOPIC])):
            t = (js.stamp_ns - t0) * 1e-9
            now = list(js.names)
            if len(js.effort) != len(now):
                _check(path, js.topic, k, t, f"{len(now)} names but {len(js.effort)} efforts")
            if names is None:
                names = now
            elif now != names:
                _check(path, js.topic, k, t, f"the magnetorquer names changed from {names} "
                       f"to {now}")
            _check(path, js.topic, k, t, _vector_fault(js.effort, MAX_DIPOLE, "dipole", "A m²"))
            dip.append((t, *js.effort))
        if names and config is not None:
            known = set(config.magnetorquer_names)
            for n in names:
                if n not in known:
                    raise PlotError(f"{path}: {TORQUERS_TOPIC}: magnetorquer {n!r} is not "
                                    f"in the parameter file ({_listed(known)})")
        if dip and names:
            a = np.array(sorted(dip))
            data.torquers = (names, a[:, 0], a[:, 1:])
    return data


# ------------------------------------------------------------------------- the truth


def environment_of(config: Any) -> Any:
    """The Simulator's :class:`~sdf_rotation_ros.environment.Environment` of ``config``
    (None when the run has none: no field model, no sun sensor, fixed Sun)."""
    from ..simulator import build_environment

    return build_environment(config)


def attitude_at(truth: tuple[FloatArray, FloatArray], t_s: FloatArray) -> FloatArray:
    """q_NB (n, 4) at times ``t_s`` from the truth series: the pose's own where a stamp
    coincides (to 1 ns), else normalised linear interpolation between its neighbours
    (sign-aligned), held beyond the ends."""
    t_true, q_true = truth
    t = np.asarray(t_s, dtype=float)
    kt = np.round(t_true * 1e9).astype(np.int64)
    k = np.round(t * 1e9).astype(np.int64)
    hi = np.clip(np.searchsorted(kt, k), 1, len(kt) - 1) if len(kt) > 1 else np.zeros(
        len(k), dtype=int)
    if len(kt) == 1:
        return np.tile(q_true[0], (len(t), 1))
    lo = hi - 1
    span = (kt[hi] - kt[lo]).astype(float)
    f = np.clip((k - kt[lo]) / np.where(span > 0, span, 1.0), 0.0, 1.0)[:, None]
    qa, qb = q_true[lo], q_true[hi]
    qb = np.where(np.sum(qa * qb, axis=1, keepdims=True) < 0.0, -qb, qb)
    q = (1.0 - f) * qa + f * qb
    exact = k == kt[hi]
    q[exact] = q_true[hi[exact]]
    exact_lo = k == kt[lo]
    q[exact_lo] = q_true[lo[exact_lo]]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _to_body(q_NB: FloatArray, v_N: FloatArray) -> FloatArray:
    from ..models.devices import rotate_rows_N_to_B

    return rotate_rows_N_to_B(q_NB, v_N)


def _mount(q_BS: Sequence[float], v_B: FloatArray) -> FloatArray:
    """``R_SB v_B`` per row for the mount ``q_BS`` (sensor → body, w, x, y, z)."""
    return _to_body(np.tile(np.asarray(q_BS, dtype=float), (len(v_B), 1)), v_B)


def _spec(specs: Sequence[Any], name: str, what: str) -> Any:
    for s in specs:
        if s.name == name:
            return s
    raise PlotError(f"{what} {name!r} of the bag is not in the parameter file")


@dataclass(frozen=True)
class MagnetometerSeries:
    """One magnetometer: times [s], measured and true field [T, sensor axes], residual."""

    t_s: FloatArray
    measured_S: FloatArray
    truth_S: FloatArray
    residual_S: FloatArray


def magnetometer_series(data: MagneticsData, env: Any, name: str) -> MagnetometerSeries:
    """The magnetometer ``name`` against ``R_SB R_BN B_N`` at its stamps (see the module)."""
    t, b_meas = data.magnetometers[name]
    spec = _spec(data.config.magnetometers, name, "magnetometer")
    b_N = env.b_N(data.env_time(t))
    truth = _mount(spec.q_BS, _to_body(attitude_at(data.truth, t), b_N))
    return MagnetometerSeries(t, b_meas, truth, b_meas - truth)


@dataclass(frozen=True)
class FieldSeries:
    """The field along the orbit on the pose grid: times [s], B_N (N, 3) [T], |B| [T],
    and the orbit fraction ``t_env / period`` (None without an orbit period)."""

    t_s: FloatArray
    b_N: FloatArray
    b_norm: FloatArray
    period_s: float | None


def field_along_orbit(data: MagneticsData, env: Any) -> FieldSeries:
    """B_N and |B| at the spacecraft at every pose stamp (the environment's field)."""
    t = data.truth[0]
    b_N = env.b_N(data.env_time(t))
    orbit = getattr(data.config, "any_orbit", None)
    period = float(orbit.period) if orbit is not None else None
    return FieldSeries(t, b_N, np.linalg.norm(b_N, axis=1), period)


@dataclass(frozen=True)
class SunSensorSeries:
    """One sun sensor: times [s], kind, measured and true output (coarse (N,)) or unit
    vector (fine (N, 3), sensor axes)."""

    t_s: FloatArray
    kind: str
    measured: FloatArray
    truth: FloatArray


def sun_sensor_series(data: MagneticsData, env: Any, name: str) -> SunSensorSeries:
    """The sun sensor ``name`` against the truth at its stamps (see the module)."""
    from ..models.sun_sensor import SunSensor

    spec = _spec(data.config.sun_sensors, name, "sun sensor")
    kind = spec.type
    t, measured = (data.coarse if kind == "coarse" else data.fine)[name]
    te = data.env_time(t)
    sun_B = _to_body(attitude_at(data.truth, t), env.sun_N(te))
    if kind == "coarse":
        cell = SunSensor(replace(spec, noise=0.0))
        lit = env.illumination(te)
        truth = np.array([cell.sample(s, f).output for s, f in
                          zip(sun_B.tolist(), lit.tolist(), strict=True)], dtype=float)
    else:
        s_S = _mount(spec.q_BS, sun_B)
        truth = s_S / np.linalg.norm(s_S, axis=1, keepdims=True)
    return SunSensorSeries(t, kind, measured, truth)


@dataclass(frozen=True)
class EclipseBand:
    """One shadow interval [s, plot times]: ``kind`` umbra or penumbra."""

    kind: str
    t_start: float
    t_end: float


def _shadow_class(env: Any, t_env: FloatArray) -> NDArray[np.int_]:
    lit = env.illumination(t_env)
    return np.where(lit <= 0.0, 0, np.where(lit < 1.0, 1, 2))


def eclipse_bands(data: MagneticsData, env: Any) -> list[EclipseBand]:
    """Umbra and penumbra intervals of the environment over the pose times (edges on a
    grid of at most ``BAND_GRID_S`` and bisected to ``BAND_TOLERANCE_S``)."""
    t_true = data.truth[0]
    t_a, t_b = float(t_true[0]), float(t_true[-1])
    n = max(2, math.ceil((t_b - t_a) / BAND_GRID_S) + 1)
    t = np.unique(np.concatenate([np.linspace(t_a, t_b, n), t_true]))
    cls = _shadow_class(env, data.env_time(t))
    cut = np.flatnonzero(cls[1:] != cls[:-1])
    lo, hi = t[cut].copy(), t[cut + 1].copy()
    left = cls[cut]
    while len(lo) and np.max(hi - lo) > BAND_TOLERANCE_S:
        mid = 0.5 * (lo + hi)
        same = _shadow_class(env, data.env_time(mid)) == left
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    edges = np.concatenate([[t_a], 0.5 * (lo + hi), [t_b]])
    kinds = np.concatenate([cls[cut], [cls[-1]]]) if len(cut) else cls[:1]
    out = []
    for i, c in enumerate(kinds):
        if c < 2:
            out.append(EclipseBand(UMBRA if c == 0 else PENUMBRA, float(edges[i]),
                                   float(edges[i + 1])))
    return out


def dipole_series(data: MagneticsData) -> tuple[list[str], FloatArray, FloatArray,
                                                FloatArray | None]:
    """``(names, t_s, dipole (N, k) [A m²], |Σ m_i a_i| (N,) or None without the axes)``
    from ``magnetorquers/state`` (the applied, clipped dipoles)."""
    names, t, dip = data.torquers
    net = None
    if data.config is not None:
        axes = np.array([_spec(data.config.magnetorquers, n, "magnetorquer").unit_axis_B
                         for n in names])
        net = np.linalg.norm(dip @ axes, axis=1)
    return names, t, dip, net


@dataclass(frozen=True)
class MomentumSeries:
    """Wheel momentum [N m s]: per wheel ``J Ω`` (N, k) and ``|h_w|`` (N,) at the wheel
    times, and the net magnetorquer dipole |m_B| [A m²] at the torquer times."""

    names: list[str]
    t_s: FloatArray
    h_each: FloatArray
    h_norm: FloatArray
    dipole_t_s: FloatArray | None
    dipole_norm: FloatArray | None


def momentum_series(wheels: tuple[list[str], FloatArray, FloatArray, FloatArray],
                    data: MagneticsData) -> MomentumSeries:
    """From ``wheels = (names, t_s, speed (N, k) [rad/s], torque)`` (devices' wheels) and
    the wheel axes and spin inertias of the run's parameters."""
    names, t, speed, _ = wheels
    specs = [_spec(data.config.wheels, n, "wheel") for n in names]
    j = np.array([s.spin_inertia for s in specs])
    axes = np.array([s.unit_axis_B for s in specs])
    h_each = speed * j
    h_norm = np.linalg.norm(h_each @ axes, axis=1)
    t_m = m = None
    if data.torquers is not None:
        _, t_m, _, m = dipole_series(data)
    return MomentumSeries(list(names), t, h_each, h_norm, t_m, m)


# -------------------------------------------------------------------------- drawing


def _shade(ax: Any, bands: Sequence[EclipseBand], label: bool) -> None:
    done = set()
    for b in bands:
        colour, alpha = ("0.35", 0.35) if b.kind == UMBRA else ("0.6", 0.2)
        text = b.kind if label and b.kind not in done else None
        done.add(b.kind)
        ax.axvspan(b.t_start, b.t_end, color=colour, alpha=alpha, lw=0, label=text)


def _orbit_axis(ax: Any, period: float | None, grid_start: float) -> None:
    if period:
        top = ax.secondary_xaxis("top", functions=(
            lambda t: (t - grid_start) / period, lambda f: f * period + grid_start))
        top.set_xlabel("orbit fraction (t / orbital period)", fontsize=9)


@dataclass
class MagneticsFigures:
    """Every series the magnetics figures draw, computed (and checked) before any is
    drawn: see :func:`magnetics_figures`."""

    field_model: str = ""
    magnetometers: list[MagnetometerSeries] = field(default_factory=list)
    magnetometer_names: list[str] = field(default_factory=list)
    field_series: FieldSeries | None = None
    measured_norms: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    coarse: dict[str, SunSensorSeries] = field(default_factory=dict)
    fine: dict[str, SunSensorSeries] = field(default_factory=dict)
    bands: list[EclipseBand] = field(default_factory=list)
    illumination: tuple[FloatArray, FloatArray] | None = None
    dipoles: tuple[list[str], FloatArray, FloatArray, FloatArray | None] | None = None
    momentum: MomentumSeries | None = None
    grid_start_s: float = 0.0


def magnetics_figures(data: MagneticsData, wheels: tuple | None = None) -> MagneticsFigures:
    """The series of every magnetics figure of ``data``. The truth needs ``data.config``
    (and its environment); without it only the dipoles are there. ``wheels``: the devices'
    wheel series (``(names, t_s, speed, torque)``), for the unloading figure (with
    magnetorquers). A name the parameter file lacks, or an environment that cannot be
    evaluated at the bag's times (a TLE's SGP4 failure), is a :class:`PlotError`."""
    figs = MagneticsFigures(grid_start_s=data.grid_start_s)
    try:
        env = environment_of(data.config) if data.config is not None else None
    except ValueError as exc:
        raise PlotError(f"the run's environment: {str(exc).splitlines()[0]}") from None
    try:
        if env is not None and env.has_field and data.magnetometers:
            figs.field_model = env.field_model
            for name in data.magnetometers:
                figs.magnetometers.append(magnetometer_series(data, env, name))
                figs.magnetometer_names.append(name)
            figs.field_series = field_along_orbit(data, env)
            figs.measured_norms = {n: (t, np.linalg.norm(b, axis=1))
                                   for n, (t, b) in data.magnetometers.items()}
        if env is not None and (data.coarse or data.fine):
            figs.coarse = {n: sun_sensor_series(data, env, n) for n in data.coarse}
            figs.fine = {n: sun_sensor_series(data, env, n) for n in data.fine}
            figs.bands = eclipse_bands(data, env)
            t = data.truth[0]
            figs.illumination = (t, env.illumination(data.env_time(t)))
    except (ValueError, RuntimeError) as exc:
        raise PlotError(f"the run's environment at the bag's times: "
                        f"{str(exc).splitlines()[0]}") from None
    if data.torquers is not None:
        figs.dipoles = dipole_series(data)
        if wheels is not None and data.config is not None and data.config.wheels:
            figs.momentum = momentum_series(wheels, data)
    return figs


def plot_magnetics(data: MagneticsData, output_dir: str | Path, prefix: str,
                   wheels: tuple | None = None) -> list[Path]:
    """Every magnetics figure of ``data`` into ``output_dir`` (:func:`magnetics_figures`,
    then :func:`draw_magnetics`); the paths written."""
    return draw_magnetics(magnetics_figures(data, wheels), output_dir, prefix)


def draw_magnetics(figs: MagneticsFigures, output_dir: str | Path, prefix: str
                   ) -> list[Path]:
    """Draw the computed series ``figs`` into ``output_dir``; the paths written."""
    out = Path(output_dir)
    paths: list[Path] = []
    axes = "xyz"
    for name, s in zip(figs.magnetometer_names, figs.magnetometers, strict=True):
        fig, (a1, a2) = new_figure(2, f"{prefix}: magnetometer {name} against the "
                                      "field's truth (sensor axes)")
        for i in range(3):
            line = a1.plot(s.t_s, s.measured_S[:, i] * 1e6, lw=0, marker=".", ms=3,
                           label=f"measured B{axes[i]}")[0]
            a1.plot(s.t_s, s.truth_S[:, i] * 1e6, lw=1.0, ls="--", color=line.get_color(),
                    label=f"true B{axes[i]}")
            a2.plot(s.t_s, s.residual_S[:, i] * 1e9, lw=0.6, label=f"residual {axes[i]}")
        a1.set_ylabel("B_S [µT]")
        a1.set_title("truth R_SB R_BN B_N from the run's epoch, orbit and field model",
                     fontsize=10)
        a2.set_ylabel("measured − true [nT]")
        a2.set_xlabel("time [s]")
        legend(a1)
        legend(a2)
        paths.append(save(fig, out / f"{prefix}_magnetometer_{name}.png"))
    if figs.field_series is not None:
        f = figs.field_series
        fig, (a1, a2) = new_figure(2, f"{prefix}: geomagnetic field along the orbit "
                                      f"({figs.field_model})")
        a1.plot(f.t_s, f.b_norm * 1e6, "k", label="|B| model")
        for name, (t, norm) in figs.measured_norms.items():
            a1.plot(t, norm * 1e6, ls="none", marker=".", ms=2, label=f"|B| {name}")
        for i in range(3):
            a2.plot(f.t_s, f.b_N[:, i] * 1e6, label=f"B_N{axes[i]}")
        a1.set_ylabel("|B| [µT]")
        a2.set_ylabel("B_N [µT, inertial]")
        a2.set_xlabel("time [s]")
        _orbit_axis(a1, f.period_s, figs.grid_start_s)
        legend(a1)
        legend(a2)
        paths.append(save(fig, out / f"{prefix}_magnetic_field.png"))
    if figs.illumination is not None:
        bands = figs.bands
        rows = (1 if figs.coarse else 0) + len(figs.fine) + 1
        fig, axs = new_figure(rows, f"{prefix}: sun sensors against the truth "
                                    f"(shaded: umbra, penumbra)")
        r = 0
        if figs.coarse:
            for name, s in figs.coarse.items():
                line = axs[r].plot(s.t_s, s.measured, lw=0, marker=".", ms=3,
                                   label=f"{name}")[0]
                axs[r].plot(s.t_s, s.truth, lw=1.0, ls="--", color=line.get_color(),
                            label=f"{name} true")
            axs[r].set_ylabel("coarse output [-]")
            _shade(axs[r], bands, True)
            legend(axs[r])
            r += 1
        for name, s in figs.fine.items():
            for i in range(3):
                line = axs[r].plot(s.t_s, s.measured[:, i], lw=0, marker=".", ms=3,
                                   label=f"{name} s{axes[i]}")[0]
                axs[r].plot(s.t_s, s.truth[:, i], lw=1.0, ls="--", color=line.get_color(),
                            label=f"true s{axes[i]}")
            axs[r].set_ylabel(f"{name} s_S [-]")
            axs[r].set_ylim(-1.08, 1.08)
            _shade(axs[r], bands, True)
            legend(axs[r])
            r += 1
        t, lit = figs.illumination
        axs[r].plot(t, lit, "k", label="illuminated fraction")
        _shade(axs[r], bands, False)
        axs[r].set_ylabel("illumination [-]")
        axs[r].set_ylim(-0.05, 1.05)
        axs[r].set_xlabel("time [s]")
        legend(axs[r])
        paths.append(save(fig, out / f"{prefix}_sun_sensors.png"))
    if figs.dipoles is not None:
        names, t, dip, net = figs.dipoles
        fig, (ax,) = new_figure(1, f"{prefix}: magnetorquer dipoles (applied)")
        t_edges = np.append(t, t[-1] + (t[-1] - t[-2] if len(t) > 1 else 1.0))
        for i, n in enumerate(names):
            ax.stairs(dip[:, i], t_edges, baseline=None, lw=1.5, label=n)
        if net is not None:
            ax.plot(t, net, "k:", label="|Σ m_i a_i|")
        ax.set_ylabel("dipole [A m²]")
        ax.set_xlabel("time [s]")
        legend(ax)
        paths.append(save(fig, out / f"{prefix}_magnetorquers.png"))
    if figs.momentum is not None:
        m = figs.momentum
        fig, (ax,) = new_figure(1, f"{prefix}: wheel momentum against the magnetorquer "
                                   "unloading")
        for i, n in enumerate(m.names):
            ax.plot(m.t_s, m.h_each[:, i], lw=0.8, label=f"J Ω {n}")
        ax.plot(m.t_s, m.h_norm, "k", lw=1.5, label="|h_w|")
        ax.set_ylabel("wheel momentum [N m s]")
        ax.set_xlabel("time [s]")
        handles, labels = ax.get_legend_handles_labels()
        if m.dipole_norm is not None:
            ax2 = ax.twinx()
            line = ax2.plot(m.dipole_t_s, m.dipole_norm, color="tab:red", lw=0.8, ls="--",
                            label="|m_B| (right)")
            ax2.set_ylabel("net dipole |m_B| [A m²]", color="tab:red")
            handles += line
            labels.append(line[0].get_label())
        ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.08, 1.0),
                  fontsize=9, frameon=False)
        paths.append(save(fig, out / f"{prefix}_momentum_unloading.png"))
    return paths
