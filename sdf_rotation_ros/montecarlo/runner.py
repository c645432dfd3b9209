"""A batch of runs propagated into result rows (a Dask task; no ROS import).

Two propagators:

- ``simulator``: each run through ``tools/propagate.run`` (the :class:`Simulator`), the
  code ``propagate`` runs, so ``--export-run`` + ``propagate`` reproduce it bit for bit;
- ``compiled``: the whole batch through ``core.kernel`` (another module's contract:
  ``batch_model``, ``held_inputs``, ``run_batch``), when importable and when it accepts
  the batch (``ValueError`` otherwise: the batch then goes through the simulator).

Both sample the state every ``campaign.sample_steps`` physics steps from step 0 (the
publications of the simulator at that period; the kernel's ``sample_every``), and the
metrics come from those samples and the final state, so the rows of both are comparable.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import SimConfig
from ..core import quaternion as quat
from .campaign import Campaign
from .draw import RunDraw, draw_run

FINAL_COLUMNS = ("final_qx", "final_qy", "final_qz", "final_qw", "final_wx", "final_wy",
                 "final_wz")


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
    out: dict[str, float] = {"max_rate": float(np.max(np.linalg.norm(w, axis=1)))}
    if c.target_q_NB is not None:
        tq = np.asarray(c.target_q_NB)
        qn = q / np.linalg.norm(q, axis=1)[:, None]
        d = np.abs(qn @ tq)
        # |vector part of target* ⊗ q| without forming the product: sqrt(1 - d²) is
        # imprecise near 0, the product's vector part is not
        v = np.array([quat.multiply(quat.conjugate(c.target_q_NB), tuple(x))[1:]
                      for x in qn])
        err = 2.0 * np.arctan2(np.linalg.norm(v, axis=1), d)
        half = err[t_ns >= t_ns[-1] / 2]
        out.update(pointing_error_final=float(err[-1]), pointing_error_mean=float(err.mean()),
                   pointing_error_max=float(err.max()),
                   pointing_error_mean_last_half=float(half.mean()))
    if ws is not None and config.wheels:
        a = np.array([wh.unit_axis_B for wh in config.wheels])  # (W, 3)
        j = np.array([wh.spin_inertia for wh in config.wheels])
        h = (ws * j) @ a
        out["wheel_momentum_peak"] = float(np.max(np.linalg.norm(h, axis=1)))
    return out


def _final_columns(q: Sequence[float], w: Sequence[float]) -> dict[str, float]:
    x, y, z, qw = quat.to_xyzw(q)
    return dict(zip(FINAL_COLUMNS, map(float, (x, y, z, qw, w[0], w[1], w[2])), strict=True))


def _simulator_run(c: Campaign, d: RunDraw) -> RunResult:
    from ..tools.propagate import run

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
           + summary.wheel_commands_accepted,
           "commands_rejected": sum(summary.rejected.values()),
           "fault": summary.fault or "", **d.dispersed}
    return RunResult(row, _trajectory(c, t, q, w))


def _trajectory(c: Campaign, t: np.ndarray, q: np.ndarray, w: np.ndarray
                ) -> dict[str, np.ndarray] | None:
    if not c.trajectories:
        return None
    return {"t": t / 1e9, "q": q, "omega": w}


def _compiled(c: Campaign, draws: Sequence[RunDraw]) -> list[RunResult] | None:
    """The batch through the compiled kernel; None when it cannot run it."""
    try:
        from ..core import kernel  # type: ignore[attr-defined]
    except ImportError:
        return None
    if not kernel.compiled_available():
        return None
    configs = [d.config for d in draws]
    try:
        model = kernel.batch_model(configs)
        inputs = kernel.held_inputs(configs, [(d.commands, d.wheel_commands) for d in draws],
                                    c.n_steps)
        n_w = len(configs[0].wheels)
        q0 = np.array([cfg.q0_NB for cfg in configs])
        w0 = np.array([cfg.omega0_B for cfg in configs])
        s0 = np.array([[wh.initial_speed for wh in cfg.wheels] for cfg in configs]
                      ).reshape(len(configs), n_w)
        res = kernel.run_batch(model, q0, w0, s0, inputs, c.n_steps,
                               sample_every=c.sample_steps)
    except ValueError:
        return None
    steps = np.asarray(res.sample_steps)
    keep = steps < c.n_steps
    out = []
    for k, (d, cfg) in enumerate(zip(draws, configs, strict=True)):
        t = np.append(steps[keep] * cfg.step_ns, c.n_steps * cfg.step_ns)
        q = np.vstack([np.asarray(res.q_samples[k])[keep], res.q_NB[k]])
        w = np.vstack([np.asarray(res.omega_samples[k])[keep], res.omega_B[k]])
        ws = np.asarray(res.wheel_speed_samples[k])[keep] if cfg.wheels else None
        row = {"run": d.index, "propagator": "compiled", "redraws": d.redraws,
               **_final_columns(tuple(res.q_NB[k]), tuple(res.omega_B[k])),
               **_metrics(c, cfg, t, q, w, ws),
               "energy_drift": math.nan, "momentum_drift": math.nan,
               "torque_free_s": math.nan, "commands_accepted": -1, "commands_rejected": -1,
               "fault": "", **d.dispersed}
        out.append(RunResult(row, _trajectory(c, t, q, w)))
    return out


def run_batch(c: Campaign, indices: Sequence[int]) -> list[RunResult]:
    """Runs ``indices`` of campaign ``c``: a pure function of ``(c, indices)``."""
    draws = [draw_run(c, i) for i in indices]
    if c.propagator in ("auto", "compiled"):
        results = _compiled(c, draws)
        if results is not None:
            return results
    return [_simulator_run(c, d) for d in draws]
