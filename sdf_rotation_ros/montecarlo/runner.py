"""A batch of runs propagated into result rows (a Dask task; no ROS import).

Two propagators:

- ``simulator``: each run through ``tools/propagate.run`` (the :class:`Simulator`), the
  code ``propagate`` runs, so ``--export-run`` + ``propagate`` reproduce it bit for bit;
- ``compiled``: the whole batch through ``core.kernel`` (``run_batch``, its arrays from
  ``batch_runs``: ``batch_model``, ``held_inputs``), its runs grouped by the kernel's path.

``auto`` is ``compiled`` with numba and ``simulator`` without; a group the kernel
refuses (``ValueError``: an euler integrator, wheel friction, a fault row in the
schedule, ...) goes through the simulator. ``compiled`` uses the kernel's numpy backend
without numba, and a run the kernel refuses is a :class:`CompiledRefused` (one line,
naming it). The kernel does not model faults: a campaign with a ``faults`` block runs
every run through the simulator under ``auto``, and is refused under ``compiled``.

Both sample the state every ``campaign.sample_steps`` physics steps from step 0 (the
publications of the simulator at that period; the kernel's ``sample_every``), and the
metrics come from those samples and the final state, so the rows of both are comparable.
The compiled rows' drift metrics are measured from the samples (between the first and
the last sample of each torque-free span); the simulator's at the spans' exact ends.
A compiled run the state envelope stops is run again to the refused step, so that its
fault names the refused rate as the Simulator's does.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..config import SimConfig
from ..core import quaternion as quat
from .campaign import Campaign, CampaignError
from .draw import RunDraw, draw_run

# The unit of each column is in its name (SI: angles in rad, rates in rad/s, times in s,
# momenta in N m s) and in the schema's field metadata (``unit``): see :func:`columns`.
FINAL_COLUMNS = ("final_qx", "final_qy", "final_qz", "final_qw", "final_wx_rad_s",
                 "final_wy_rad_s", "final_wz_rad_s")
POINTING_COLUMNS = ("pointing_error_final_rad", "pointing_error_mean_rad",
                    "pointing_error_max_rad", "pointing_error_mean_last_half_rad")
SCHEMA_VERSION = "2"  # 1: the unitless names before issue 19 (max_rate, final_wx, ...)
SCHEMA_KEY = b"sdf_rotation_ros.runs_schema"


@dataclass(frozen=True)
class Column:
    """One column of ``runs.parquet``: its name, Arrow type (``int64``, ``double`` or
    ``string``), unit (``"1"`` dimensionless, ``""`` none: an index, a count, a text) and
    whether NaN is a value it may hold (otherwise every double is finite)."""

    name: str
    kind: str
    unit: str
    nan: bool = False


def columns(c: Campaign) -> list[Column]:
    """The columns of campaign ``c``'s rows, in order: the row's own, then the dispersed
    values (:func:`.draw.dispersed_columns`). The pointing errors only with a
    ``target_orientation``, the wheel momentum only with wheels (energy drift then NaN)."""
    from .draw import dispersed_columns

    wheels = bool(c.nominal.wheels)
    out = [Column("run", "int64", ""), Column("propagator", "string", ""),
           Column("redraws", "int64", "")]
    out += [Column(n, "double", "1") for n in FINAL_COLUMNS[:4]]
    out += [Column(n, "double", "rad/s") for n in FINAL_COLUMNS[4:]]
    out.append(Column("max_rate_rad_s", "double", "rad/s"))
    if c.target_q_NB is not None:
        out += [Column(n, "double", "rad") for n in POINTING_COLUMNS]
    if wheels:
        out.append(Column("wheel_momentum_peak_Nms", "double", "N m s"))
    out += [Column("energy_drift", "double", "1", nan=wheels),
            Column("momentum_drift", "double", "1"), Column("torque_free_s", "double", "s"),
            Column("commands_accepted", "int64", ""), Column("commands_rejected", "int64", ""),
            Column("fault", "string", "")]
    return out + [Column(n, k, u) for n, k, u in dispersed_columns(c)]


def arrow_schema(c: Campaign) -> Any:
    """The ``pyarrow.Schema`` of campaign ``c``'s table: :func:`columns`, each field's
    unit in its metadata (``unit``), the schema's version in the table's
    (``sdf_rotation_ros.runs_schema``)."""
    import pyarrow as pa

    types = {"int64": pa.int64(), "double": pa.float64(), "string": pa.string()}
    return pa.schema([pa.field(col.name, types[col.kind], nullable=False,
                               metadata={"unit": col.unit}) for col in columns(c)],
                     metadata={SCHEMA_KEY: SCHEMA_VERSION.encode()})


@dataclass
class RunResult:
    """One run's row (column → value) and, when asked for, its sampled trajectory:
    ``t`` [s], ``q`` (S, 4) w-first body → inertial, ``omega`` (S, 3) [rad/s]."""

    row: dict[str, Any]
    trajectory: dict[str, np.ndarray] | None = None


class _Samples:
    """A ``propagate.Outputs`` stand-in that keeps the publications on the sample grid."""

    def __init__(self, start_ns: int, every_ns: int, wheels: bool) -> None:
        self.start_ns, self.every_ns, self.wheels = start_ns, every_ns, wheels
        self.t: list[int] = []
        self.q: list[quat.Quat] = []
        self.w: list[quat.Vec3] = []
        self.ws: list[tuple[float, ...]] = []

    def samples(self, samples: Sequence, _start_ns: int, _readings: Sequence) -> None:
        for s in samples:
            if (s.stamp_ns - self.start_ns) % self.every_ns == 0:
                self.t.append(s.stamp_ns - self.start_ns)
                self.q.append(s.q_NB)
                self.w.append(s.omega_B)
                if self.wheels:
                    self.ws.append(s.wheels.speed_rad_s)

    def wrench(self, _t_ns: int, _w: Any) -> None:
        pass


def _metrics(c: Campaign, config: SimConfig, t_ns: np.ndarray, q: np.ndarray,
             w: np.ndarray, ws: np.ndarray | None) -> dict[str, float]:
    """Metrics over the samples (final state included as the last one): max |omega_B|
    [rad/s], pointing error to the target [rad] (final, mean, max, mean over the last
    half), peak |sum J_i Omega_i a_i| of the wheels [N m s] (body frame, speeds relative
    to the body; over the samples before the end: ``ws`` has no final row)."""
    out: dict[str, float] = {"max_rate_rad_s": float(np.max(np.linalg.norm(w, axis=1)))}
    if c.target_q_NB is not None:
        tq = np.asarray(c.target_q_NB)
        qn = q / np.linalg.norm(q, axis=1)[:, None]
        d = np.abs(qn @ tq)
        # |vector part of target* ⊗ q| without forming the product: sqrt(1 - d²) is
        # imprecise near 0, the product's vector part is not
        aw, ax, ay, az = quat.conjugate(c.target_q_NB)
        bw, bx, by, bz = qn.T
        # quat.multiply's vector part, vectorised in its operation order (the same bits)
        v = np.column_stack([aw * bx + ax * bw + ay * bz - az * by,
                             aw * by - ax * bz + ay * bw + az * bx,
                             aw * bz + ax * by - ay * bx + az * bw])
        err = 2.0 * np.arctan2(np.linalg.norm(v, axis=1), d)
        half = err[t_ns >= t_ns[-1] / 2]
        out.update(zip(POINTING_COLUMNS, (float(err[-1]), float(err.mean()),
                                          float(err.max()), float(half.mean())), strict=True))
    if ws is not None and config.wheels:
        a = np.array([wh.unit_axis_B for wh in config.wheels])  # (W, 3)
        j = np.array([wh.spin_inertia for wh in config.wheels])
        h = (ws * j) @ a
        out["wheel_momentum_peak_Nms"] = float(np.max(np.linalg.norm(h, axis=1)))
    return out


def _final_columns(q: Sequence[float], w: Sequence[float]) -> dict[str, float]:
    x, y, z, qw = quat.to_xyzw(q)
    return dict(zip(FINAL_COLUMNS, map(float, (x, y, z, qw, w[0], w[1], w[2])), strict=True))


def _simulator_run(c: Campaign, d: RunDraw) -> RunResult:
    from ..offline import run

    cfg = d.config
    every_ns = c.sample_steps * cfg.step_ns
    rec = _Samples(0, every_ns, bool(cfg.wheels))
    summary = run(cfg, d.commands, c.duration_s, 0, rec, wheel_commands=d.wheel_commands)
    n_end = c.n_steps * cfg.step_ns
    keep = [k for k, t in enumerate(rec.t) if t < n_end]
    t = np.array([rec.t[k] for k in keep] + [n_end], dtype=np.int64)
    q = np.array([rec.q[k] for k in keep] + [summary.q_NB])
    w = np.array([rec.w[k] for k in keep] + [summary.omega_B])
    ws = np.array([rec.ws[k] for k in keep]) if cfg.wheels else None
    row = {"run": d.index, "propagator": "simulator", "redraws": d.redraws,
           **_final_columns(summary.q_NB, summary.omega_B),
           **_metrics(c, cfg, t, q, w, ws),
           "energy_drift": summary.energy_drift if not cfg.wheels else math.nan,
           "momentum_drift": summary.momentum_drift, "torque_free_s": summary.torque_free_s,
           "commands_accepted": summary.commands_accepted
           + summary.wheel_commands_accepted + summary.magnetorquer_commands_accepted,
           "commands_rejected": sum(summary.rejected.values()),
           "fault": summary.fault or "", **d.dispersed}
    return RunResult(row, _trajectory(c, t, q, w))


def _trajectory(c: Campaign, t: np.ndarray, q: np.ndarray, w: np.ndarray
                ) -> dict[str, np.ndarray] | None:
    if not c.trajectories:
        return None
    return {"t": t / 1e9, "q": q, "omega": w}


class CompiledRefused(CampaignError):
    """``propagator: compiled`` and the kernel cannot run a run (one line, naming why)."""


def _backend(c: Campaign) -> str | None:
    """The kernel backend for ``c``'s batches, None for the simulator: ``auto`` takes
    the compiled kernel when numba imports; ``compiled`` takes it, or its numpy backend
    without numba."""
    if c.propagator == "simulator":
        return None
    if c.faults or any(r[0] == "f" for r in c.schedule):
        if c.propagator == "compiled":
            where = "the campaign's faults block" if c.faults else "fault rows in commands"
            raise CompiledRefused(f"propagator compiled: the compiled kernel does not model "
                                  f"faults ({where}): use auto or simulator")
        return None  # auto: the simulator, by the rule of any run the kernel refuses
    try:
        from ..core import kernel
    except ImportError:
        if c.propagator == "compiled":
            raise CompiledRefused("propagator compiled: sdf_rotation_ros.core.kernel is not "
                                  "available (use auto or simulator)") from None
        return None
    if kernel.compiled_available():
        return "numba"
    return "numpy" if c.propagator == "compiled" else None


def uses_kernel(c: Campaign) -> bool:
    """Whether ``c``'s batches go through the kernel (as far as its nominal configuration
    tells: a dispersed draw the kernel refuses still falls back per batch)."""
    try:
        return _backend(c) is not None and refusal([c.nominal]) is None
    except CompiledRefused:
        return False


def refusal(configs: Sequence[SimConfig]) -> tuple[int, str] | None:
    """The first configuration the kernel refuses on its own, as (position, why), or
    None: what names the run when ``propagator: compiled`` cannot be honoured."""
    from .. import batch_runs

    for k, cfg in enumerate(configs):
        try:
            batch_runs.batch_model([cfg])
        except ValueError as exc:
            return k, re.sub(r"^run \d+: ", "", str(exc))
    return None


def _spans(c: Campaign, cfg: SimConfig, ev: np.ndarray, tau: np.ndarray
           ) -> list[tuple[int, int]]:
    """The maximal torque-free spans ``[a, b)`` [steps] of one run's held inputs (none
    with a disturbance torque: it always acts), as ``propagate.run`` delimits them."""
    if cfg.disturbance_torques:
        return []
    out: list[tuple[int, int]] = []
    n = c.n_steps
    for e in range(len(ev)):
        a = int(ev[e])
        if a >= n:
            break
        b = min(int(ev[e + 1]), n) if e + 1 < len(ev) else n
        if b <= a or np.any(tau[e] != 0.0):
            continue
        if out and out[-1][1] == a:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def _relative(value: float, start: float) -> float:
    return abs(value - start) / start if start else abs(value - start)


def _drifts(spans: list[tuple[int, int]], steps: np.ndarray, energy: np.ndarray | None,
            h: np.ndarray) -> tuple[float, float]:
    """Worst relative drift of energy and |H| (``energy`` None: of the vector ``h``,
    inertial) between the first and the last sample inside each span."""
    e_drift = h_drift = 0.0
    for a, b in spans:
        idx = np.nonzero((steps >= a) & (steps <= b))[0]
        if len(idx) < 2:
            continue
        i, j = idx[0], idx[-1]
        if energy is None:
            n0 = math.hypot(*h[i])
            d = math.hypot(*(h[j] - h[i]))
            h_drift = max(h_drift, d / n0 if n0 else d)
        else:
            e_drift = max(e_drift, _relative(float(energy[j]), float(energy[i])))
            h_drift = max(h_drift, _relative(math.hypot(*h[j]), math.hypot(*h[i])))
    return e_drift, h_drift


def _fault(cfg: SimConfig, inputs: Any, k: int, step: int, backend: str) -> str:
    """The Simulator's fault text for run ``k`` of the batch, which the kernel stopped at
    ``step``: the refused step's rate from a rerun of that run to ``step + 1`` without
    the envelope (the kernel is the Simulator's arithmetic)."""
    from .. import batch_runs
    from ..core import kernel

    free = replace(cfg, max_angular_velocity=math.inf)
    one = kernel.BatchInputs(inputs.event_step[k:k + 1], inputs.torque_B[k:k + 1],
                             inputs.motor_Nm[k:k + 1])
    r = kernel.run_batch(batch_runs.batch_model([free]), *batch_runs.initial_state([free]), one,
                         step + 1, backend=backend)
    w = math.hypot(*r.omega_B[0]) if r.fault_step[0] < 0 else math.nan
    what = (f"|omega_B| would reach {w:.6g} rad/s, above max_angular_velocity "
            f"{cfg.max_angular_velocity:g} rad/s" if math.isfinite(w)
            else "the state would become non-finite")
    return (f"{what} at t = {step * cfg.step_ns / 1e9:.9f} s: integration stopped at the "
            "last good state")


def _kernel_run(c: Campaign, draws: Sequence[RunDraw], backend: str) -> tuple[Any, Any, Any]:
    """``(model, inputs, result)`` of the batch through the kernel; ``ValueError`` when it
    refuses the batch."""
    from .. import batch_runs
    from ..core import kernel

    configs = [d.config for d in draws]
    model = batch_runs.batch_model(configs)
    inputs = batch_runs.held_inputs(configs, [(d.commands, d.wheel_commands) for d in draws],
                                c.n_steps)
    q0, w0, s0 = batch_runs.initial_state(configs)
    res = kernel.run_batch(model, q0, w0, s0, inputs, c.n_steps,
                           sample_every=c.sample_steps, backend=backend)
    return model, inputs, res


def _compiled(c: Campaign, draws: Sequence[RunDraw], backend: str, model: Any, inputs: Any,
              res: Any) -> list[RunResult]:
    """The rows of a batch the kernel ran. Drift metrics from the samples: between the
    first and the last sample of each torque-free span."""
    from ..core import kernel

    configs = [d.config for d in draws]
    steps = np.asarray(res.sample_steps)
    keep = steps < c.n_steps
    grid = np.append(steps[keep], c.n_steps)
    q_all = np.concatenate([np.asarray(res.q_samples)[:, keep], res.q_NB[:, None]], axis=1)
    w_all = np.concatenate([np.asarray(res.omega_samples)[:, keep], res.omega_B[:, None]],
                           axis=1)
    s_all = np.concatenate([np.asarray(res.wheel_speed_samples)[:, keep],
                            res.wheel_speed[:, None]], axis=1)
    h_all = kernel.momentum_N(model, q_all, w_all, s_all)  # (N, S, 3) inertial
    i_w = np.einsum("nij,nsj->nsi", model.inertia_B, w_all)
    energy = 0.5 * np.einsum("nsi,nsi->ns", w_all, i_w)
    rejected = (np.zeros(len(draws), dtype=np.int64) if inputs.rejected is None
                else np.asarray(inputs.rejected))
    out = []
    for k, (d, cfg) in enumerate(zip(draws, configs, strict=True)):
        t = grid * cfg.step_ns
        q, w = q_all[k], w_all[k]
        ws = s_all[k, :-1] if cfg.wheels else None
        spans = _spans(c, cfg, np.asarray(inputs.event_step[k]), np.asarray(inputs.torque_B[k]))
        e_drift, h_drift = _drifts(spans, grid, None if cfg.wheels else energy[k], h_all[k])
        last_ns = (c.n_steps - 1) * cfg.step_ns  # commands acting before the end are pushed
        pushed = (sum(1 for x in d.commands if x.t_ns <= last_ns)
                  + sum(1 for x in d.wheel_commands if x.t_ns <= last_ns))
        fault_step = int(res.fault_step[k])
        row = {"run": d.index, "propagator": "compiled", "redraws": d.redraws,
               **_final_columns(tuple(res.q_NB[k]), tuple(res.omega_B[k])),
               **_metrics(c, cfg, t, q, w, ws),
               "energy_drift": math.nan if cfg.wheels else e_drift, "momentum_drift": h_drift,
               "torque_free_s": sum(b - a for a, b in spans) * cfg.step_ns / 1e9,
               "commands_accepted": pushed - int(rejected[k]),
               "commands_rejected": int(rejected[k]),
               "fault": _fault(cfg, inputs, k, fault_step, backend) if fault_step >= 0
               else "", **d.dispersed}
        out.append(RunResult(row, _trajectory(c, t, q, w)))
    return out


def run_draws(c: Campaign, draws: Sequence[RunDraw]) -> list[RunResult]:
    """The rows of ``draws`` (in their order) by ``c.propagator``. The compiled path
    groups the runs the kernel runs on one path (plain rigid bodies, bodies with wheels
    or gravity gradient); a group it refuses runs through the simulator under ``auto``
    and is a :class:`CompiledRefused` under ``compiled``."""
    backend = _backend(c)
    if backend is None:
        return [_simulator_run(c, d) for d in draws]
    groups: dict[bool, list[int]] = {}
    for k, d in enumerate(draws):
        groups.setdefault(d.config.has_dynamics_devices, []).append(k)
    rows: dict[int, RunResult] = {}
    for members in groups.values():
        group = [draws[k] for k in members]
        try:
            ran = _kernel_run(c, group, backend)
        except ValueError as exc:
            if c.propagator == "compiled":
                why = refusal([d.config for d in group])
                k, text = why if why is not None else (0, str(exc))
                if why is None and (m := re.match(r"run (\d+): ", text)):
                    k, text = int(m.group(1)), text[m.end():]
                raise CompiledRefused(f"run {group[k].index}: propagator compiled: {text} "
                                      "(use auto or simulator)") from None
            results = [_simulator_run(c, d) for d in group]
        else:
            results = _compiled(c, group, backend, *ran)
        rows.update(zip(members, results, strict=True))
    return [rows[k] for k in range(len(draws))]


def run_batch(c: Campaign, indices: Sequence[int]) -> list[RunResult]:
    """Runs ``indices`` of campaign ``c``: a pure function of ``(c, indices)``."""
    return run_draws(c, [draw_run(c, i) for i in indices])
