"""The compiled backend of :mod:`.kernel` (numba; imported by ``run_batch`` only).

One loop over the runs outside, their steps inside, the events switched per run. Each
run steps through :mod:`.formulas`' single-body loops (``gyro_steps``, ``rigid_steps``,
with ``wheel_plan`` and ``wheels_now`` at events and samples), compiled here as the
single-body propagators compile them (:mod:`.compiled`): one source for the arithmetic
and the wheels' bookkeeping, so the paths cannot drift apart; fastmath is off (no reassociation, no
fused multiply-add), so the bits follow the source's operation order.

``cache=True`` keeps the machine code on disk (:func:`.compiled.cache_dir_ready`: the
package's ``__pycache__``, or the user's private cache directory when the install is
read-only); where no cache location is writable the functions compile at each import
instead. numba's cache watches this file only, not the formulas it inlines from
:mod:`.formulas`: :func:`_refresh_cache` drops the cached code when they changed.
"""

from __future__ import annotations

import math
import os

import numpy as np
from numba import njit

from . import formulas
from .compiled import cache_dir_ready, rebind, source_digest

cache_dir_ready()


def _jit(fn):
    try:
        return njit(cache=True, fastmath=False)(fn)
    except RuntimeError:  # "cannot cache function …: no locator available" (read-only)
        return njit(cache=False, fastmath=False)(fn)


_f = rebind(formulas, ("orbit_positions", "to_body", "gravity_gradient_torque",
                       "magnetic_torque", "gyro_rates", "gyro_step", "wheel_materialise",
                       "principal_rates", "rigid_step", "wheel_plan", "wheels_now",
                       "rigid_steps", "gyro_steps"),
            {"math": math, "np": np},
            lambda name, fn: njit(inline="never" if name.endswith("_steps") else "always",
                                  fastmath=False)(fn))
_gyro_steps = _f.gyro_steps
_rigid_steps = _f.rigid_steps
_wheel_plan = _f.wheel_plan
_wheels_now = _f.wheels_now


@_jit
def run_rigid(y, ev, u, k, limit_sq, dt, n_steps, se, ys, fault):  # pragma: no cover
    """The plain rigid bodies: ``y`` (N, 7) principal-axes states, advanced in place, each
    run in stretches between its events and samples (``formulas.rigid_steps``, as
    :class:`~.propagator.Propagator` steps)."""
    n = y.shape[0]
    ns = ys.shape[1]
    for b in range(n):
        st = (y[b, 0], y[b, 1], y[b, 2], y[b, 3], y[b, 4], y[b, 5], y[b, 6])
        k1, k2, k3 = k[b, 0], k[b, 1], k[b, 2]
        lim = limit_sq[b]
        e = -1
        u1 = u2 = u3 = 0.0
        si = 0
        j = 0
        stopped = False
        while j < n_steps:
            if se > 0 and j % se == 0:
                for c in range(7):
                    ys[b, si, c] = st[c]
                si += 1
            while ev[b, e + 1] <= j:
                e += 1
                u1, u2, u3 = u[b, e, 0], u[b, e, 1], u[b, e, 2]
            nxt = min(n_steps, ev[b, e + 1])
            if se > 0:
                nxt = min(nxt, (j // se + 1) * se)
            done, st, _ = _rigid_steps(nxt - j, st, u1, u2, u3, k1, k2, k3, dt, lim)
            if done < nxt - j:
                fault[b] = j + done
                stopped = True
                break
            j = nxt
        while si < ns and (stopped or si * se <= n_steps):
            for c in range(7):
                ys[b, si, c] = st[c]
            si += 1
        for c in range(7):
            y[b, c] = st[c]


@_jit
def run_gyro(state, speeds, ev, tau, mot, mi, mk, ma, axes, wj, max_torque,
             max_speed, has_gg, gg, limit_sq, dt, n_steps, se, qs, ws, ss, fault,
             limited):  # pragma: no cover
    """Bodies with wheels and/or gravity gradient: ``state`` (N, 10) = q_NB, ω_B, h_w and
    ``speeds`` (N, W), advanced in place, each run in stretches between its events and
    samples (``formulas.gyro_steps``, as :class:`~.gyrostat.GyrostatPropagator` steps:
    the held motor commands planned by ``formulas.wheel_plan`` when they change)."""
    n, nw = speeds.shape
    ns = qs.shape[1]
    y = np.empty(formulas.Y_LEN)
    run = np.zeros(formulas.RUN_LEN)
    ri = np.zeros(2, dtype=np.int64)
    wh = np.zeros((formulas.WH_ROWS, nw))
    iw = np.zeros((2, nw), dtype=np.int64)
    p = np.zeros(formulas.P_LEN)
    now = np.empty((2, nw))
    cmd = np.empty(nw)
    bn = np.zeros((0, formulas.BN_COLS))  # no magnetorquers in the batch (p[44] = 0)
    rn = np.zeros((0, formulas.RN_COLS))  # circular orbits only (p[36] = 0 or 1)
    for b in range(n):
        for c in range(10):
            y[c] = state[b, c]
        run[:] = 0.0
        run[12] = dt
        ri[0] = 0
        ri[1] = 1
        wh[:, :] = 0.0
        iw[:, :] = 0
        for i in range(nw):
            wh[0, i] = speeds[b, i]
            wh[5, i] = wj[b, i]
            wh[6, i] = max_speed[b, i]
            wh[7, i] = axes[b, i, 0]
            wh[8, i] = axes[b, i, 1]
            wh[9, i] = axes[b, i, 2]
            cmd[i] = 0.0
        for c in range(9):
            p[c] = mi[b, c]
            p[9 + c] = mk[b, c]
            p[18 + c] = ma[b, c]
            p[27 + c] = gg[b, c]
        p[36] = 1.0 if has_gg[b] else 0.0
        p[37] = p[38] = p[39] = 0.0
        p[40] = dt
        lim = limit_sq[b]
        e = -1
        si = 0
        j = 0
        stopped = False
        while j < n_steps:
            if se > 0 and j % se == 0:
                _wheels_now(y, run, ri, wh, now)
                qs[b, si, 0], qs[b, si, 1], qs[b, si, 2], qs[b, si, 3] = y[0], y[1], y[2], y[3]
                ws[b, si, 0], ws[b, si, 1], ws[b, si, 2] = y[4], y[5], y[6]
                for i in range(nw):
                    ss[b, si, i] = now[0, i]
                si += 1
            while ev[b, e + 1] <= j:  # set_torque / set_motor_commands of event e
                e += 1
                p[37], p[38], p[39] = tau[b, e, 0], tau[b, e, 1], tau[b, e, 2]
                chg = False
                for i in range(nw):
                    if mot[b, e, i] != cmd[i]:
                        chg = True
                if chg:
                    if ri[0] != 0:  # the run committed
                        _wheels_now(y, run, ri, wh, now)
                        for i in range(nw):
                            wh[0, i] = now[0, i]
                            wh[1, i] = now[1, i]
                        ri[0] = 0
                    for i in range(nw):
                        cmd[i] = mot[b, e, i]
                    _wheel_plan(cmd, max_torque[b], wh, iw, run, ri)
            nxt = min(n_steps, ev[b, e + 1])
            if se > 0:
                nxt = min(nxt, (j // se + 1) * se)
            done, _, _, _ = _gyro_steps(nxt - j, j, lim, y, run, ri, wh, iw, p, bn, rn)
            if done < nxt - j:
                fault[b] = j + done
                stopped = True
                break
            j = nxt
        _wheels_now(y, run, ri, wh, now)
        for i in range(nw):
            speeds[b, i] = now[0, i]
            limited[b, i] = iw[1, i]
        while si < ns and (stopped or si * se <= n_steps):
            qs[b, si, 0], qs[b, si, 1], qs[b, si, 2], qs[b, si, 3] = y[0], y[1], y[2], y[3]
            ws[b, si, 0], ws[b, si, 1], ws[b, si, 2] = y[4], y[5], y[6]
            for i in range(nw):
                ss[b, si, i] = speeds[b, i]
            si += 1
        for c in range(10):
            state[b, c] = y[c]


def _refresh_cache(*dispatchers) -> None:
    """Empty the dispatchers' cache indices when the formulas' source differs from the one
    their code was compiled from (a stamp file beside the cache; numba internals, so
    any failure leaves the cache as it is)."""
    digest = source_digest()
    for d in dispatchers:
        try:
            cache = d._cache
            stamp = os.path.join(cache._cache_path, f"kernel_numba.{d.__name__}.src")
            try:
                with open(stamp, encoding="ascii") as fh:
                    same = fh.read() == digest
            except OSError:
                same = False
            if not same:
                cache.flush()
                with open(stamp, "w", encoding="ascii") as fh:
                    fh.write(digest)
        except (AttributeError, OSError):
            pass


_refresh_cache(run_rigid, run_gyro)
