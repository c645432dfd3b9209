"""The per-step physics, written once (issue 20): plain scalar arithmetic that numba
compiles (:mod:`.compiled`, fastmath off) and that runs interpreted as it stands.

Used by every path that steps a body:

- the single-body propagators (:class:`~.propagator.Propagator`'s RK4,
  :class:`~.gyrostat.GyrostatPropagator`'s fused RK4) through :func:`rigid_steps` and
  :func:`gyro_steps`, which advance one body ``n`` steps between two events (commands,
  sensor samples, publications) in one compiled call;
- the batch kernel of Monte Carlo campaigns (:mod:`.kernel`): its numba backend
  (:mod:`.kernel_numba`) compiles :func:`gyro_step`, :func:`rigid_step` and
  :func:`orbit_positions`; its numpy backend runs the same functions on (N,) arrays (the
  arithmetic is written for scalars and arrays alike; ``cos``, ``sin`` and ``sqrt`` are
  this module's names, bound to :mod:`math` here and to numpy there).

The operation order is the one the hand-written single-body code had, so the bits are
unchanged (and fastmath stays off: no reassociation, no fused multiply-add).

Frames and units: quaternions scalar first ``q_NB`` (w, x, y, z), body → inertial (for
the rigid body ``q_NP``, principal axes → inertial); rates [rad/s] in the body (principal)
frame; torques [N m] body frame about the CoM; ``h_w = Σ J_i Omega_i a_i`` [N m s] the
wheels' momentum, body frame; ``dt`` [s]; orbit positions unit vectors, inertial.
"""

from __future__ import annotations

from math import copysign, cos, inf, sin, sqrt

import numpy as np

# -- gravity gradient of a circular orbit --------------------------------------------------


def orbit_positions(t, dt, h2, gn, gu0, px, py, pz, qx, qy, qz):
    """Unit orbit positions (inertial) at a step's three stage times ``t``, ``t + dt/2``,
    ``t + dt`` [s]: ``r̂_N = cos u P + sin u Q``, ``u = u0 + n t``
    (:meth:`.gyrostat.CircularGravityGradient.unit_position_N`)."""
    ua = gu0 + gn * t
    ub = ua + gn * h2
    uc = ua + gn * dt
    cu1, su1 = cos(ua), sin(ua)
    cu2, su2 = cos(ub), sin(ub)
    cu4, su4 = cos(uc), sin(uc)
    return ((cu1 * px + su1 * qx, cu1 * py + su1 * qy, cu1 * pz + su1 * qz),
            (cu2 * px + su2 * qx, cu2 * py + su2 * qy, cu2 * pz + su2 * qz),
            (cu4 * px + su4 * qx, cu4 * py + su4 * qy, cu4 * pz + su4 * qz))


def to_body(sw, sx, sy, sz, rx, ry, rz):
    """``R_BN r = q_NB* ⊗ r ⊗ q_NB``: an inertial vector ``r`` in body axes (``s`` =
    q_NB, unit; any unit, the vector's own)."""
    cx = 2.0 * (sz * ry - sy * rz)
    cy = 2.0 * (sx * rz - sz * rx)
    cz = 2.0 * (sy * rx - sx * ry)
    return (rx + sw * cx + (sz * cy - sy * cz), ry + sw * cy + (sx * cz - sz * cx),
            rz + sw * cz + (sy * cx - sx * cy))


def gravity_gradient_torque(sw, sx, sy, sz, rx, ry, rz, mi, kg):
    """``k r̂_B × (I_B r̂_B)`` [N m, body frame], ``r̂_B = q_NB* ⊗ r̂_N ⊗ q_NB`` from the
    unit orbit position ``r`` (inertial); ``mi`` = ``I_B`` row-major, ``kg`` = 3 n²."""
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = mi
    bx, by, bz = to_body(sw, sx, sy, sz, rx, ry, rz)
    jx = i00 * bx + i01 * by + i02 * bz
    jy = i10 * bx + i11 * by + i12 * bz
    jz = i20 * bx + i21 * by + i22 * bz
    return kg * (by * jz - bz * jy), kg * (bz * jx - bx * jz), kg * (bx * jy - by * jx)


# -- the magnetorquers' torque --------------------------------------------------------------


def magnetic_torque(sw, sx, sy, sz, bx, by, bz, mx, my, mz):
    """``m_B × B_B`` [N m, body frame]: the magnetorquers' net dipole ``m_B`` [A m², body
    frame] in the field ``B_B = q_NB* ⊗ B_N ⊗ q_NB`` [T] (``b`` = B_N, inertial)."""
    cx, cy, cz = to_body(sw, sx, sy, sz, bx, by, bz)
    return my * cz - mz * cy, mz * cx - mx * cz, mx * cy - my * cx


# -- the gyrostat (body + wheels through h_w), body frame, full tensor ----------------------


def gyro_rates(sw, sx, sy, sz, vx, vy, vz, ex, ey, ez, rx, ry, rz, gg, mi, mk, ma,
               tbx, tby, tbz, kg, gx, gy, gz, mg, m, b):
    """Stage derivatives of the fused gyrostat step: ``q̇`` (4), ``ω̇_B`` (3), ``ḣ_w`` (3).

    State ``s`` (q_NB), ``v`` (ω_B), ``e`` (h_w); ``r`` the stage's unit orbit position
    (used when ``gg``); ``mi`` = I_B, ``mk`` = (I_B − Σ J a aᵀ)⁻¹, ``ma`` = Σ J a aᵀ
    (row-major); ``tb`` = held torque − Σ u_i a_i; ``g`` = Σ u_i a_i [N m]; when ``mg``
    the magnetorquers' ``m × B_B`` (:func:`magnetic_torque`: ``m`` the held dipole [A m²,
    body], ``b`` = B_N [T], inertial, rotated with this stage's own q) is added last."""
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = mi
    k00, k01, k02, k10, k11, k12, k20, k21, k22 = mk
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = ma
    if gg:
        ux, uy, uz = gravity_gradient_torque(sw, sx, sy, sz, rx, ry, rz, mi, kg)
        tx = tbx + ux
        ty = tby + uy
        tz = tbz + uz
    else:
        tx, ty, tz = tbx, tby, tbz
    if mg:  # (m, b as tuples: CPython passes a call of more than 30 arguments as *args,
        # which numba cannot inline)
        ux, uy, uz = magnetic_torque(sw, sx, sy, sz, b[0], b[1], b[2], m[0], m[1], m[2])
        tx = tx + ux
        ty = ty + uy
        tz = tz + uz
    Hx = i00 * vx + i01 * vy + i02 * vz + ex
    Hy = i10 * vx + i11 * vy + i12 * vz + ey
    Hz = i20 * vx + i21 * vy + i22 * vz + ez
    qx_ = tx - (vy * Hz - vz * Hy)
    qy_ = ty - (vz * Hx - vx * Hz)
    qz_ = tz - (vx * Hy - vy * Hx)
    d4 = k00 * qx_ + k01 * qy_ + k02 * qz_
    d5 = k10 * qx_ + k11 * qy_ + k12 * qz_
    d6 = k20 * qx_ + k21 * qy_ + k22 * qz_
    ox, oy, oz = 0.5 * vx, 0.5 * vy, 0.5 * vz
    d0 = -sx * ox - sy * oy - sz * oz
    d1 = sw * ox + sy * oz - sz * oy
    d2 = sw * oy - sx * oz + sz * ox
    d3 = sw * oz + sx * oy - sy * ox
    d7 = gx - (a00 * d4 + a01 * d5 + a02 * d6)
    d8 = gy - (a10 * d4 + a11 * d5 + a12 * d6)
    d9 = gz - (a20 * d4 + a21 * d5 + a22 * d6)
    return d0, d1, d2, d3, d4, d5, d6, d7, d8, d9


def gyro_step(qw, qx, qy, qz, wx, wy, wz, hx, hy, hz, r1, r2, r4, gg, mi, mk, ma,
              tb, kg, g, dt, h2, h6, mg, m, b):
    """One fused RK4 step (see :func:`gyro_rates`): the new q (not yet normalised), ω,
    ``h_w`` and Σ of the first three stages' ω̇ (the wheels' closed form needs it).
    ``b`` (B_N [T]) is held over the step: the caller's value at the step's midpoint; each
    stage rotates it with its own q (``mg``: the magnetorquers are on, dipole ``m``)."""
    tbx, tby, tbz = tb
    gx, gy, gz = g
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9 = gyro_rates(
        qw, qx, qy, qz, wx, wy, wz, hx, hy, hz, r1[0], r1[1], r1[2], gg, mi, mk, ma,
        tbx, tby, tbz, kg, gx, gy, gz, mg, m, b)
    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9 = gyro_rates(
        qw + h2 * a0, qx + h2 * a1, qy + h2 * a2, qz + h2 * a3,
        wx + h2 * a4, wy + h2 * a5, wz + h2 * a6, hx + h2 * a7, hy + h2 * a8, hz + h2 * a9,
        r2[0], r2[1], r2[2], gg, mi, mk, ma, tbx, tby, tbz, kg, gx, gy, gz,
        mg, m, b)
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9 = gyro_rates(
        qw + h2 * b0, qx + h2 * b1, qy + h2 * b2, qz + h2 * b3,
        wx + h2 * b4, wy + h2 * b5, wz + h2 * b6, hx + h2 * b7, hy + h2 * b8, hz + h2 * b9,
        r2[0], r2[1], r2[2], gg, mi, mk, ma, tbx, tby, tbz, kg, gx, gy, gz,
        mg, m, b)
    d0, d1, d2, d3, d4, d5, d6, d7, d8, d9 = gyro_rates(
        qw + dt * c0, qx + dt * c1, qy + dt * c2, qz + dt * c3,
        wx + dt * c4, wy + dt * c5, wz + dt * c6, hx + dt * c7, hy + dt * c8, hz + dt * c9,
        r4[0], r4[1], r4[2], gg, mi, mk, ma, tbx, tby, tbz, kg, gx, gy, gz,
        mg, m, b)
    return (qw + h6 * (a0 + 2.0 * (b0 + c0) + d0), qx + h6 * (a1 + 2.0 * (b1 + c1) + d1),
            qy + h6 * (a2 + 2.0 * (b2 + c2) + d2), qz + h6 * (a3 + 2.0 * (b3 + c3) + d3),
            wx + h6 * (a4 + 2.0 * (b4 + c4) + d4), wy + h6 * (a5 + 2.0 * (b5 + c5) + d5),
            wz + h6 * (a6 + 2.0 * (b6 + c6) + d6),
            hx + h6 * (a7 + 2.0 * (b7 + c7) + d7), hy + h6 * (a8 + 2.0 * (b8 + c8) + d8),
            hz + h6 * (a9 + 2.0 * (b9 + c9) + d9),
            a4 + b4 + c4, a5 + b5 + c5, a6 + b6 + c6)


def wheel_materialise(speeds, angles, ax, ay, az, acc, m, dwsx, dwsy, dwsz, ssx, ssy, ssz,
                      dwx, dwy, dwz, dt):
    """The wheels after ``m`` fused steps with constant motor accelerations ``acc``
    (``u_i / J_i`` [rad/s²]), in place on the base ``speeds`` [rad/s] and ``angles``
    [rad]: ``dws`` = Σ (ω_k − ω0) over the steps' starts, ``ss`` = Σ of the first three
    stage ``ω̇`` of each step, ``dw`` = ω_m − ω0 (RK4 on the wheels, exactly: it is linear
    in the stage derivatives). ``a`` = the spin axes' components, body frame."""
    dt2 = 0.5 * dt * dt
    dt6 = dt * dt / 6.0
    for i in range(speeds.shape[0]):
        s0 = speeds[i]
        angles[i] += (dt * (m * s0 + dt * acc[i] * (m * (m - 1) // 2)
                            - (ax[i] * dwsx + ay[i] * dwsy + az[i] * dwsz))
                      + m * dt2 * acc[i] - dt6 * (ax[i] * ssx + ay[i] * ssy + az[i] * ssz))
        speeds[i] = s0 + m * dt * acc[i] - (ax[i] * dwx + ay[i] * dwy + az[i] * dwz)


def wheel_plan(cmd, max_torque, wh, iw, run, ri):
    """New held motor commands ``cmd`` [N m] (made with no pending run): clipped to
    ``max_torque`` (the clipped torques in ``wh[4]``), the wheels to watch for the speed
    limit (``iw[0]``: pushing, with a limit), and, without a watch, the motor torques
    ``u`` (``wh[2]``), ``u_i / J_i`` (``wh[3]``) and ``Σ u_i a_i`` (``run[9:12]``, body
    frame) of every step; with a watch ``u`` is decided per step (``ri[1]`` = 0)."""
    nw = wh.shape[1]
    watch_any = False
    for i in range(nw):
        c = cmd[i]
        if abs(c) > max_torque[i]:
            c = copysign(max_torque[i], c)
        wh[4, i] = c
        wh[2, i] = c
        wh[3, i] = c / wh[5, i]
        w = c != 0.0 and wh[6, i] < inf
        iw[0, i] = 1 if w else 0
        if w:
            watch_any = True
    gx = gy = gz = 0.0
    for i in range(nw):
        gx += wh[2, i] * wh[7, i]
        gy += wh[2, i] * wh[8, i]
        gz += wh[2, i] * wh[9, i]
    run[9], run[10], run[11] = gx, gy, gz
    ri[1] = 0 if watch_any else 1


def wheels_now(y, run, ri, wh, out):
    """The wheels' speeds [rad/s] and angles [rad] now into ``out`` (2, W): the base state
    with the pending run evaluated (:func:`wheel_materialise`), the run not ended (the
    arrays of :func:`gyro_steps`; ``run[12]`` = dt)."""
    nw = wh.shape[1]
    for i in range(nw):
        out[0, i] = wh[0, i]
        out[1, i] = wh[1, i]
    m = ri[0]
    if m != 0:
        wheel_materialise(out[0], out[1], wh[7], wh[8], wh[9], wh[3], m, run[3], run[4],
                          run[5], run[6], run[7], run[8], y[4] - run[0], y[5] - run[1],
                          y[6] - run[2], run[12])


def gyro_omega_dot(tx, ty, tz, t, y, run, ri, wh, p, fr):
    """``ω̇_B`` [rad/s²] of the gyrostat now: ``I_w⁻¹ (tau − ω × H − Σ g_i a_i)`` with
    ``tau`` = (tx, ty, tz) (held torque + the other sources, body frame) plus the gravity
    gradient at time ``t`` [s] when on, ``H = I_B ω + Σ J_i Omega_i a_i`` and
    ``g_i = u_i − c_v,i Omega_i − c_c,i sign Omega_i`` (``fr`` = applied motor torques,
    viscous and Coulomb coefficients per wheel; the other arrays as :func:`gyro_steps`)."""
    nw = wh.shape[1]
    sp = np.empty((2, nw))
    wheels_now(y, run, ri, wh, sp)
    sw, sx, sy, sz, wx, wy, wz = y[0], y[1], y[2], y[3], y[4], y[5], y[6]
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = (p[0], p[1], p[2], p[3], p[4], p[5],
                                                   p[6], p[7], p[8])
    if p[36] == 1.0:  # (an orbit given by positions, p[36] = 2: the caller adds it)
        u = p[29] + p[28] * t
        cu, su = cos(u), sin(u)
        vx = cu * p[30] + su * p[33]
        vy = cu * p[31] + su * p[34]
        vz = cu * p[32] + su * p[35]
        ux, uy, uz = gravity_gradient_torque(sw, sx, sy, sz, vx, vy, vz,
                                             (i00, i01, i02, i10, i11, i12, i20, i21, i22),
                                             p[27])
        tx += ux
        ty += uy
        tz += uz
    hx = i00 * wx + i01 * wy + i02 * wz
    hy = i10 * wx + i11 * wy + i12 * wz
    hz = i20 * wx + i21 * wy + i22 * wz
    for i in range(nw):
        s = sp[0, i]
        c = wh[5, i] * s
        ax, ay, az = wh[7, i], wh[8, i], wh[9, i]
        hx, hy, hz = hx + c * ax, hy + c * ay, hz + c * az
        g = fr[0, i] - fr[1, i] * s - (copysign(fr[2, i], s) if s else 0.0)
        tx, ty, tz = tx - g * ax, ty - g * ay, tz - g * az
    rx = tx - (wy * hz - wz * hy)
    ry = ty - (wz * hx - wx * hz)
    rz = tz - (wx * hy - wy * hx)
    return (p[9] * rx + p[10] * ry + p[11] * rz, p[12] * rx + p[13] * ry + p[14] * rz,
            p[15] * rx + p[16] * ry + p[17] * rz)


# Layout of gyro_steps' arrays (the single-body gyrostat's state between calls).
Y_LEN = 10  # y: qw qx qy qz (q_NB), wx wy wz (ω_B), hx hy hz (h_w)
RUN_LEN = 13  # run: ω0 (3), Σ(ω_k − ω0) (3), Σ stage ω̇ (3), g = Σ u_i a_i (3), dt
WH_ROWS = 10  # wh (rows × W): speeds0, angles0, u, acc, clipped, J, max_speed, ax, ay, az
P_LEN = 45  # p: I_B (9), (I_B − Σ J a aᵀ)⁻¹ (9), Σ J a aᵀ (9), kg, n, u0, P (3), Q (3),
#             gravity gradient (0 off, 1 circular: the closed form from kg n u0 P Q,
#             2 any orbit: from rn, kg = 1), held torque (3), dt, [41:44] the
#             magnetorquers' held net dipole m_B [A m²], [44] magnetorquers on (1/0)
BN_COLS = 3  # bn (rows × 3): B_N [T] at each step's midpoint t + dt/2, one row a step
RN_COLS = 9  # rn (rows × 9): s = r̂_N √(3 μ / r³) [1/s] at a step's t, t + dt/2, t + dt


def gyro_steps(n, step0, limit_sq, y, run, ri, wh, iw, p, bn, rn):
    """Up to ``n`` fused RK4 steps of one gyrostat from step index ``step0`` (the gravity
    gradient's stage times ``(step0 + k) · dt``), in place on its arrays (layout above;
    ``ri`` = [m (steps of the pending run), u known (1/0)], ``iw`` = [watch (1/0),
    speed-limited counts] per wheel). Returns ``(done, ωx, ωy, ωz)``: the steps taken and,
    when fewer than ``n``, the rate the refused step would have reached.

    With the magnetorquers on (``p[44]``), step ``k`` holds ``bn[k]`` (B_N [T] at its
    midpoint ``(step0 + k) · dt + dt/2``; at least ``n`` rows) and every stage adds
    ``m_B × B_B`` with its own q; off, ``bn`` is not read (a (0, 3) array will do).
    With the gravity gradient of an orbit given by positions (``p[36]`` = 2), step ``k``'s
    stages take ``rn[k]`` (the scaled positions at its three stage times, see ``RN_COLS``:
    ``s × I s`` = 3 μ/r³ r̂ × I r̂ exactly with ``kg`` = 1); otherwise ``rn`` is not read.
    The attitude (fast) stays fourth order; only the inertial field (turning at w ≈ 2 n
    ≈ 2.3e-3 rad/s, up to ~13× that for IGRF degree 13) is held: a second-order term,
    ``(w dt)²/24`` ≈ 2.2e-13 relative at dt = 1 ms, plus ``w ω dt²/12`` ≈ 1e-10 with the
    body turning at ω = 30 °/s (docs/explanation/physics.md, the magnetorquers' torque).

    Per step: the motor torques of the held commands (already clipped) are cut where a
    watched wheel stands at its speed limit pushing beyond it (decided at the step's
    start); the wheels are a base state plus a pending run of steps with constant motor
    torques, evaluated in closed form when the torques change (:func:`wheel_materialise`).
    A step whose ``‖ω‖²`` is not ``<= limit_sq`` (NaN included) is not taken."""
    nw = wh.shape[1]
    mi = (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8])
    mk = (p[9], p[10], p[11], p[12], p[13], p[14], p[15], p[16], p[17])
    ma = (p[18], p[19], p[20], p[21], p[22], p[23], p[24], p[25], p[26])
    kg, gn, gu0 = p[27], p[28], p[29]
    px, py, pz, qx_, qy_, qz_ = p[30], p[31], p[32], p[33], p[34], p[35]
    gg = p[36] != 0.0
    gga = p[36] == 2.0
    if gga and rn.shape[0] < n:
        raise ValueError("gyro_steps: rn has fewer rows than steps")
    t0x, t0y, t0z = p[37], p[38], p[39]
    dt = p[40]
    mgn = (p[41], p[42], p[43])
    mg = p[44] != 0.0
    if mg and bn.shape[0] < n:
        raise ValueError("gyro_steps: bn has fewer rows than steps")
    h2 = 0.5 * dt
    h6 = dt / 6.0
    speeds, angles, u, acc, clipped = wh[0], wh[1], wh[2], wh[3], wh[4]
    wj, max_speed, ax, ay, az = wh[5], wh[6], wh[7], wh[8], wh[9]
    watch, limited = iw[0], iw[1]
    u_new = np.empty(nw)
    qw, qx, qy, qz, wx, wy, wz, hx, hy, hz = (y[0], y[1], y[2], y[3], y[4], y[5], y[6],
                                              y[7], y[8], y[9])
    m = ri[0]
    has_u = ri[1] != 0
    watch_any = False
    for i in range(nw):
        if watch[i] != 0:
            watch_any = True
    gx, gy, gz = run[9], run[10], run[11]
    if m == 0:  # no pending run: it starts here (with a watch, u is decided again)
        w0x, w0y, w0z = wx, wy, wz
        dwsx = dwsy = dwsz = 0.0  # Σ (ω_k − ω0) at the steps' starts
        ssx = ssy = ssz = 0.0  # Σ (ω̇1 + ω̇2 + ω̇3) of the steps' stages
        if watch_any:
            has_u = False
    else:
        w0x, w0y, w0z = run[0], run[1], run[2]
        dwsx, dwsy, dwsz = run[3], run[4], run[5]
        ssx, ssy, ssz = run[6], run[7], run[8]
    tbx, tby, tbz = t0x - gx, t0y - gy, t0z - gz
    zero = (0.0, 0.0, 0.0)
    done = n
    rfx = rfy = rfz = 0.0
    for k in range(n):
        if not has_u or watch_any:  # the speed-limit cut, decided per step
            differ = not has_u
            for i in range(nw):
                un = clipped[i]
                if watch[i] != 0:
                    if has_u:
                        s = speeds[i] + m * dt * acc[i] - (ax[i] * (wx - w0x)
                                                           + ay[i] * (wy - w0y)
                                                           + az[i] * (wz - w0z))
                    else:
                        s = speeds[i]
                    if abs(s) >= max_speed[i] and un * s > 0.0:
                        un = 0.0
                        limited[i] += 1
                u_new[i] = un
                if un != u[i]:
                    differ = True
            if differ:
                if has_u:  # the run ends: its wheels become the base state
                    wheel_materialise(speeds, angles, ax, ay, az, acc, m, dwsx, dwsy, dwsz,
                                      ssx, ssy, ssz, wx - w0x, wy - w0y, wz - w0z, dt)
                    m = 0
                    w0x, w0y, w0z = wx, wy, wz
                    dwsx = dwsy = dwsz = ssx = ssy = ssz = 0.0
                for i in range(nw):
                    u[i] = u_new[i]
                    acc[i] = u[i] / wj[i]
                gx = gy = gz = 0.0
                for i in range(nw):
                    gx += u[i] * ax[i]
                    gy += u[i] * ay[i]
                    gz += u[i] * az[i]
                tbx, tby, tbz = t0x - gx, t0y - gy, t0z - gz
                has_u = True
        if gga:
            r1 = (rn[k, 0], rn[k, 1], rn[k, 2])
            r2 = (rn[k, 3], rn[k, 4], rn[k, 5])
            r4 = (rn[k, 6], rn[k, 7], rn[k, 8])
        elif gg:
            r1, r2, r4 = orbit_positions((step0 + k) * dt, dt, h2, gn, gu0, px, py, pz,
                                         qx_, qy_, qz_)
        else:
            r1 = r2 = r4 = zero
        if mg:
            bk = (bn[k, 0], bn[k, 1], bn[k, 2])
        else:
            bk = zero
        (nqw, nqx, nqy, nqz, nwx, nwy, nwz, nhx, nhy, nhz, sx_, sy_, sz_) = gyro_step(
            qw, qx, qy, qz, wx, wy, wz, hx, hy, hz, r1, r2, r4, gg, mi, mk, ma,
            (tbx, tby, tbz), kg, (gx, gy, gz), dt, h2, h6, mg, mgn, bk)
        if not nwx * nwx + nwy * nwy + nwz * nwz <= limit_sq:
            rfx, rfy, rfz = nwx, nwy, nwz
            done = k
            break
        dwsx += wx - w0x
        dwsy += wy - w0y
        dwsz += wz - w0z
        ssx += sx_
        ssy += sy_
        ssz += sz_
        m += 1
        inv = 1.0 / sqrt(nqw * nqw + nqx * nqx + nqy * nqy + nqz * nqz)
        qw, qx, qy, qz = nqw * inv, nqx * inv, nqy * inv, nqz * inv
        wx, wy, wz = nwx, nwy, nwz
        hx, hy, hz = nhx, nhy, nhz
    y[0], y[1], y[2], y[3], y[4], y[5], y[6] = qw, qx, qy, qz, wx, wy, wz
    y[7], y[8], y[9] = hx, hy, hz
    run[0], run[1], run[2] = w0x, w0y, w0z
    run[3], run[4], run[5] = dwsx, dwsy, dwsz
    run[6], run[7], run[8] = ssx, ssy, ssz
    run[9], run[10], run[11] = gx, gy, gz
    ri[0] = m
    ri[1] = 1 if has_u else 0
    return done, rfx, rfy, rfz


# -- the plain rigid body, principal axes P -------------------------------------------------


def principal_rates(qw, qx, qy, qz, wx, wy, wz, u1, u2, u3, k1, k2, k3):
    """:func:`~.dynamics.make_principal_derivative`'s ``f``: ``q̇_NP`` and
    ``ω̇1 = u1 + k1 ω2 ω3`` (cyclic; ``k1 = (I2 − I3)/I1``, ``u = I_P⁻¹ tau_P``)."""
    hx = 0.5 * wx
    hy = 0.5 * wy
    hz = 0.5 * wz
    return (-qx * hx - qy * hy - qz * hz, qw * hx + qy * hz - qz * hy,
            qw * hy - qx * hz + qz * hx, qw * hz + qx * hy - qy * hx,
            u1 + k1 * wy * wz, u2 + k2 * wz * wx, u3 + k3 * wx * wy)


def rigid_step(qw, qx, qy, qz, wx, wy, wz, u1, u2, u3, k1, k2, k3, dt, h2, h6):
    """:class:`~.integrators.RK4` over the principal-axes state, q renormalised."""
    a0, a1, a2, a3, a4, a5, a6 = principal_rates(qw, qx, qy, qz, wx, wy, wz,
                                                 u1, u2, u3, k1, k2, k3)
    b0, b1, b2, b3, b4, b5, b6 = principal_rates(
        qw + h2 * a0, qx + h2 * a1, qy + h2 * a2, qz + h2 * a3,
        wx + h2 * a4, wy + h2 * a5, wz + h2 * a6, u1, u2, u3, k1, k2, k3)
    c0, c1, c2, c3, c4, c5, c6 = principal_rates(
        qw + h2 * b0, qx + h2 * b1, qy + h2 * b2, qz + h2 * b3,
        wx + h2 * b4, wy + h2 * b5, wz + h2 * b6, u1, u2, u3, k1, k2, k3)
    d0, d1, d2, d3, d4, d5, d6 = principal_rates(
        qw + dt * c0, qx + dt * c1, qy + dt * c2, qz + dt * c3,
        wx + dt * c4, wy + dt * c5, wz + dt * c6, u1, u2, u3, k1, k2, k3)
    qw = qw + h6 * (a0 + 2.0 * (b0 + c0) + d0)
    qx = qx + h6 * (a1 + 2.0 * (b1 + c1) + d1)
    qy = qy + h6 * (a2 + 2.0 * (b2 + c2) + d2)
    qz = qz + h6 * (a3 + 2.0 * (b3 + c3) + d3)
    n = 1.0 / sqrt(qw * qw + qx * qx + qy * qy + qz * qz)  # correctly rounded
    return (qw * n, qx * n, qy * n, qz * n, wx + h6 * (a4 + 2.0 * (b4 + c4) + d4),
            wy + h6 * (a5 + 2.0 * (b5 + c5) + d5), wz + h6 * (a6 + 2.0 * (b6 + c6) + d6))


def rigid_steps(n, y, u1, u2, u3, k1, k2, k3, dt, limit_sq):
    """Up to ``n`` RK4 steps of the rigid body from ``y`` = (q_NP, ω_P) with the held
    input ``u`` [rad/s²]. Returns ``(done, y, ω)``: the steps taken, the state after them
    and the rate a refused step would have reached (``‖ω‖²`` not ``<= limit_sq``)."""
    h2 = 0.5 * dt
    h6 = dt / 6.0
    qw, qx, qy, qz, wx, wy, wz = y
    for i in range(n):
        n0, n1, n2, n3, n4, n5, n6 = rigid_step(qw, qx, qy, qz, wx, wy, wz, u1, u2, u3,
                                                k1, k2, k3, dt, h2, h6)
        if not n4 * n4 + n5 * n5 + n6 * n6 <= limit_sq:
            return i, (qw, qx, qy, qz, wx, wy, wz), (n4, n5, n6)
        qw, qx, qy, qz, wx, wy, wz = n0, n1, n2, n3, n4, n5, n6
    return n, (qw, qx, qy, qz, wx, wy, wz), (0.0, 0.0, 0.0)


def rigid_runs(m, every, y, u1, u2, u3, k1, k2, k3, dt, limit_sq, out):
    """:func:`rigid_steps` over ``m`` runs of ``every`` steps, the state after run i in
    ``out[i]`` (m × 7). Returns what :func:`rigid_steps` returns for all ``m · every``
    steps; after a refused step the rows from its run on are left as they were."""
    done = 0
    for i in range(m):
        k, y, w = rigid_steps(every, y, u1, u2, u3, k1, k2, k3, dt, limit_sq)
        done += k
        if k < every:
            return done, y, w
        for c in range(7):
            out[i, c] = y[c]
    return done, y, (0.0, 0.0, 0.0)
