"""The compiled backend of :mod:`.kernel` (numba; imported by ``run_batch`` only).

One loop over the runs outside, their steps inside, the events switched per run. The
per-step formulas are :mod:`.formulas`' (``gyro_step``, ``rigid_step``,
``orbit_positions``), compiled here as the single-body propagators compile them
(:mod:`.compiled`), so the paths cannot drift apart; fastmath is off (no reassociation, no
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


_f = rebind(formulas, ("orbit_positions", "gravity_gradient_torque", "gyro_rates",
                       "gyro_step", "principal_rates", "rigid_step"),
            {"math": math, "np": np}, lambda _name, fn: njit(inline="always",
                                                             fastmath=False)(fn))
_gyro_step = _f.gyro_step
_orbit_positions = _f.orbit_positions
_rigid_step = _f.rigid_step


@_jit
def run_rigid(y, ev, u, k, limit_sq, dt, n_steps, se, ys, fault):  # pragma: no cover
    """The plain rigid bodies: ``y`` (N, 7) principal-axes states, advanced in place."""
    n = y.shape[0]
    h2 = 0.5 * dt
    h6 = dt / 6.0
    for b in range(n):
        qw, qx, qy, qz = y[b, 0], y[b, 1], y[b, 2], y[b, 3]
        wx, wy, wz = y[b, 4], y[b, 5], y[b, 6]
        k1, k2, k3 = k[b, 0], k[b, 1], k[b, 2]
        lim = limit_sq[b]
        e = -1
        u1 = u2 = u3 = 0.0
        si = 0
        stopped = False
        for j in range(n_steps):
            if se > 0 and j % se == 0:
                ys[b, si, 0], ys[b, si, 1], ys[b, si, 2], ys[b, si, 3] = qw, qx, qy, qz
                ys[b, si, 4], ys[b, si, 5], ys[b, si, 6] = wx, wy, wz
                si += 1
            while ev[b, e + 1] <= j:
                e += 1
                u1, u2, u3 = u[b, e, 0], u[b, e, 1], u[b, e, 2]
            n0, n1, n2, n3, n4, n5, n6 = _rigid_step(qw, qx, qy, qz, wx, wy, wz, u1, u2, u3,
                                                     k1, k2, k3, dt, h2, h6)
            if not n4 * n4 + n5 * n5 + n6 * n6 <= lim:
                fault[b] = j
                stopped = True
                break
            qw, qx, qy, qz, wx, wy, wz = n0, n1, n2, n3, n4, n5, n6
        ns = ys.shape[1]
        while si < ns and (stopped or si * se <= n_steps):
            ys[b, si, 0], ys[b, si, 1], ys[b, si, 2], ys[b, si, 3] = qw, qx, qy, qz
            ys[b, si, 4], ys[b, si, 5], ys[b, si, 6] = wx, wy, wz
            si += 1
        y[b, 0], y[b, 1], y[b, 2], y[b, 3] = qw, qx, qy, qz
        y[b, 4], y[b, 5], y[b, 6] = wx, wy, wz


@_jit
def run_gyro(state, speeds, ev, tau, mot, mi, mk, ma, axes, wj, max_torque,
             max_speed, has_gg, gg, limit_sq, dt, n_steps, se, qs, ws, ss, fault,
             limited):  # pragma: no cover
    """Bodies with wheels and/or gravity gradient: ``state`` (N, 10) = q_NB, ω_B, h_w and
    ``speeds`` (N, W), advanced in place (GyrostatPropagator's fused step)."""
    n, nw = speeds.shape
    h2 = 0.5 * dt
    h6 = dt / 6.0
    s0 = np.empty(nw)
    commanded = np.empty(nw)
    clipped = np.empty(nw)
    u = np.empty(nw)
    acc = np.empty(nw)
    u_new = np.empty(nw)
    watch = np.empty(nw, dtype=np.bool_)
    ns = qs.shape[1]
    for b in range(n):
        im = (mi[b, 0], mi[b, 1], mi[b, 2], mi[b, 3], mi[b, 4], mi[b, 5], mi[b, 6], mi[b, 7],
              mi[b, 8])
        km = (mk[b, 0], mk[b, 1], mk[b, 2], mk[b, 3], mk[b, 4], mk[b, 5], mk[b, 6], mk[b, 7],
              mk[b, 8])
        am = (ma[b, 0], ma[b, 1], ma[b, 2], ma[b, 3], ma[b, 4], ma[b, 5], ma[b, 6], ma[b, 7],
              ma[b, 8])
        gq = has_gg[b]
        kg, gn, gu0 = gg[b, 0], gg[b, 1], gg[b, 2]
        px, py, pz, qx_, qy_, qz_ = gg[b, 3], gg[b, 4], gg[b, 5], gg[b, 6], gg[b, 7], gg[b, 8]
        lim = limit_sq[b]
        qw, qx, qy, qz = state[b, 0], state[b, 1], state[b, 2], state[b, 3]
        wx, wy, wz = state[b, 4], state[b, 5], state[b, 6]
        hx, hy, hz = state[b, 7], state[b, 8], state[b, 9]
        for i in range(nw):
            s0[i] = speeds[b, i]
            commanded[i] = 0.0
            clipped[i] = 0.0
            u[i] = 0.0
            acc[i] = 0.0
            watch[i] = False
        has_u = True
        watch_any = False
        gx = gy = gz = 0.0
        t0x = t0y = t0z = 0.0
        m = 0
        w0x, w0y, w0z = wx, wy, wz
        dwsx = dwsy = dwsz = ssx = ssy = ssz = 0.0
        e = -1
        si = 0
        stopped = False
        r1 = r2 = r4 = (0.0, 0.0, 0.0)
        for j in range(n_steps):
            if se > 0 and j % se == 0:
                qs[b, si, 0], qs[b, si, 1], qs[b, si, 2], qs[b, si, 3] = qw, qx, qy, qz
                ws[b, si, 0], ws[b, si, 1], ws[b, si, 2] = wx, wy, wz
                for i in range(nw):
                    if has_u and m > 0:
                        ss[b, si, i] = s0[i] + m * dt * acc[i] - (
                            axes[b, i, 0] * (wx - w0x) + axes[b, i, 1] * (wy - w0y)
                            + axes[b, i, 2] * (wz - w0z))
                    else:
                        ss[b, si, i] = s0[i]
                si += 1
            while ev[b, e + 1] <= j:  # set_torque / set_motor_commands of event e
                e += 1
                t0x, t0y, t0z = tau[b, e, 0], tau[b, e, 1], tau[b, e, 2]
                chg = False
                for i in range(nw):
                    if mot[b, e, i] != commanded[i]:
                        chg = True
                if chg:
                    if has_u and m > 0:  # the run committed
                        for i in range(nw):
                            s0[i] = s0[i] + m * dt * acc[i] - (
                                axes[b, i, 0] * (wx - w0x) + axes[b, i, 1] * (wy - w0y)
                                + axes[b, i, 2] * (wz - w0z))
                    watch_any = False
                    for i in range(nw):
                        c = mot[b, e, i]
                        commanded[i] = c
                        if abs(c) > max_torque[b, i]:
                            c = math.copysign(max_torque[b, i], c)
                        clipped[i] = c
                        watch[i] = c != 0.0 and max_speed[b, i] < math.inf
                        watch_any = watch_any or watch[i]
                    if watch_any:
                        has_u = False
                    else:
                        has_u = True
                        gx = gy = gz = 0.0
                        for i in range(nw):
                            u[i] = clipped[i]
                            acc[i] = clipped[i] / wj[b, i]
                            gx += u[i] * axes[b, i, 0]
                            gy += u[i] * axes[b, i, 1]
                            gz += u[i] * axes[b, i, 2]
                    m = 0
                    w0x, w0y, w0z = wx, wy, wz
                    dwsx = dwsy = dwsz = ssx = ssy = ssz = 0.0
            if not has_u or watch_any:  # the speed-limit cut, decided per step
                for i in range(nw):
                    u_new[i] = clipped[i]
                    if watch[i]:
                        if has_u:
                            s = s0[i] + m * dt * acc[i] - (
                                axes[b, i, 0] * (wx - w0x) + axes[b, i, 1] * (wy - w0y)
                                + axes[b, i, 2] * (wz - w0z))
                        else:
                            s = s0[i]
                        if abs(s) >= max_speed[b, i] and u_new[i] * s > 0.0:
                            u_new[i] = 0.0
                            limited[b, i] += 1
                differ = not has_u
                for i in range(nw):
                    if u_new[i] != u[i]:
                        differ = True
                if differ:
                    if has_u:  # materialise the run
                        for i in range(nw):
                            s0[i] = s0[i] + m * dt * acc[i] - (
                                axes[b, i, 0] * (wx - w0x) + axes[b, i, 1] * (wy - w0y)
                                + axes[b, i, 2] * (wz - w0z))
                        m = 0
                        w0x, w0y, w0z = wx, wy, wz
                        dwsx = dwsy = dwsz = ssx = ssy = ssz = 0.0
                    gx = gy = gz = 0.0
                    for i in range(nw):
                        u[i] = u_new[i]
                        acc[i] = u[i] / wj[b, i]
                        gx += u[i] * axes[b, i, 0]
                        gy += u[i] * axes[b, i, 1]
                        gz += u[i] * axes[b, i, 2]
                    has_u = True
            tb = (t0x - gx, t0y - gy, t0z - gz)
            if gq:
                r1, r2, r4 = _orbit_positions(j * dt, dt, h2, gn, gu0, px, py, pz, qx_, qy_,
                                              qz_)
            (nqw, nqx, nqy, nqz, nwx, nwy, nwz, nhx, nhy, nhz, sx_, sy_, sz_) = _gyro_step(
                qw, qx, qy, qz, wx, wy, wz, hx, hy, hz, r1, r2, r4, gq, im, km, am, tb, kg,
                (gx, gy, gz), dt, h2, h6)
            if not nwx * nwx + nwy * nwy + nwz * nwz <= lim:
                fault[b] = j
                stopped = True
                break
            dwsx += wx - w0x
            dwsy += wy - w0y
            dwsz += wz - w0z
            ssx += sx_
            ssy += sy_
            ssz += sz_
            m += 1
            inv = 1.0 / math.sqrt(nqw * nqw + nqx * nqx + nqy * nqy + nqz * nqz)
            qw, qx, qy, qz = nqw * inv, nqx * inv, nqy * inv, nqz * inv
            wx, wy, wz = nwx, nwy, nwz
            hx, hy, hz = nhx, nhy, nhz
        for i in range(nw):
            if has_u and m > 0:
                speeds[b, i] = s0[i] + m * dt * acc[i] - (
                    axes[b, i, 0] * (wx - w0x) + axes[b, i, 1] * (wy - w0y)
                    + axes[b, i, 2] * (wz - w0z))
            else:
                speeds[b, i] = s0[i]
        while si < ns and (stopped or si * se <= n_steps):
            qs[b, si, 0], qs[b, si, 1], qs[b, si, 2], qs[b, si, 3] = qw, qx, qy, qz
            ws[b, si, 0], ws[b, si, 1], ws[b, si, 2] = wx, wy, wz
            for i in range(nw):
                ss[b, si, i] = speeds[b, i]
            si += 1
        state[b, 0], state[b, 1], state[b, 2], state[b, 3] = qw, qx, qy, qz
        state[b, 4], state[b, 5], state[b, 6] = wx, wy, wz
        state[b, 7], state[b, 8], state[b, 9] = hx, hy, hz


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
