"""A rigid body with reaction wheels (a gyrostat) and torque sources evaluated at every
integrator stage.

State (body frame B, scalar-first ``q_NB``)::

    y = (qw, qx, qy, qz, wx, wy, wz, Omega_1 … Omega_N, theta_1 … theta_N)

``Omega_i`` [rad/s] and ``theta_i`` [rad] are wheel i's speed and angle relative to the
body. ``I_B`` [kg m²] is the whole spacecraft with its wheels locked; wheel i spins about
the unit axis ``a_i`` with spin inertia ``J_i``. Angular momentum and equations of motion
(Hughes, *Spacecraft Attitude Dynamics*, ch. 7; Markley & Crassidis, §3.3.5)::

    H_B = I_B omega_B + Σ J_i Omega_i a_i
    I_B omega_dot_B + Σ J_i Omega_dot_i a_i = tau_B − omega_B × H_B
    J_i (a_i · omega_dot_B + Omega_dot_i) = g_i = u_i − c_v,i Omega_i − c_c,i sign(Omega_i)

solved as ``omega_dot_B = I_w⁻¹ (tau_B − omega_B × H_B − Σ g_i a_i)`` with
``I_w = I_B − Σ J_i a_i a_iᵀ`` (positive definite for real wheels) and
``Omega_dot_i = g_i / J_i − a_i · omega_dot_B``. ``tau_B`` is the held torque plus every
source's ``torque_B(t, q_NB, omega_B)`` at the stage's time and state; ``u_i`` (motor
torques after the limits) are held over the step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import quaternion as quat
from .dynamics import _quaternion_rate
from .inertia import Inertia, InertiaError


class TorqueSource(Protocol):
    """A state-dependent torque: ``tau_B`` [N m, body frame, about the CoM]."""

    name: str

    def torque_B(self, t_s: float, q_NB: Sequence[float], omega_B: Sequence[float]
                 ) -> tuple[float, float, float]: ...


GeneralDerivative = Callable[[float, Sequence[float]], list[float]]


class Gyrostat:
    """Equations of motion of one body with ``wheels`` (axes ``a_i``, inertias ``J_i``)."""

    def __init__(self, inertia: Inertia, axes_B: Sequence[Sequence[float]],
                 spin_inertias: Sequence[float], viscous: Sequence[float] = (),
                 coulomb: Sequence[float] = ()) -> None:
        n = len(axes_B)
        if len(spin_inertias) != n:
            raise ValueError("one spin inertia per wheel axis")
        self.inertia = inertia
        self.n = n
        self.axes = [tuple(float(c) for c in a) for a in axes_B]
        self.J = [float(j) for j in spin_inertias]
        self.cv = [float(c) for c in viscous] or [0.0] * n
        self.cc = [float(c) for c in coulomb] or [0.0] * n
        i_w = np.array(inertia.matrix, dtype=float)
        for a, j in zip(self.axes, self.J, strict=True):
            i_w -= j * np.outer(a, a)
        if np.linalg.eigvalsh(i_w).min() <= 0.0:
            raise InertiaError("the wheels' spin inertias are too large for the body: "
                               "I_B − Σ J_i a_i a_iᵀ is not positive definite")
        self._iw_inv = tuple(tuple(float(v) for v in row) for row in np.linalg.inv(i_w))

    def momentum_B(self, omega_B: Sequence[float], speeds: Sequence[float]) -> quat.Vec3:
        """``H_B = I_B omega_B + Σ J_i Omega_i a_i`` [N m s]."""
        hx, hy, hz = self.inertia.times(omega_B)
        for a, j, s in zip(self.axes, self.J, speeds, strict=True):
            hx += j * s * a[0]
            hy += j * s * a[1]
            hz += j * s * a[2]
        return (hx, hy, hz)

    def kinetic_energy(self, omega_B: Sequence[float], speeds: Sequence[float]) -> float:
        """``½ ωᵀ I_B ω + Σ J_i Omega_i (a_i · ω) + ½ Σ J_i Omega_i²`` [J]."""
        h = self.inertia.times(omega_B)
        t = 0.5 * (h[0] * omega_B[0] + h[1] * omega_B[1] + h[2] * omega_B[2])
        for a, j, s in zip(self.axes, self.J, speeds, strict=True):
            t += j * s * (a[0] * omega_B[0] + a[1] * omega_B[1] + a[2] * omega_B[2])
            t += 0.5 * j * s * s
        return t

    def derivative(self, motor: Sequence[float], tau_held_B: Sequence[float],
                   sources: Sequence[TorqueSource] = ()) -> GeneralDerivative:
        """``f(t, y)`` with the motor torques and ``tau_held_B`` held, ``sources`` evaluated."""
        n, axes, J, cv, cc = self.n, self.axes, self.J, self.cv, self.cc
        (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = self._iw_inv
        times = self.inertia.times
        t0x, t0y, t0z = (float(c) for c in tau_held_B)

        def f(t: float, y: Sequence[float]) -> list[float]:
            qw, qx, qy, qz, wx, wy, wz = y[:7]
            speeds = y[7:7 + n]
            tx, ty, tz = t0x, t0y, t0z
            for src in sources:
                sx, sy, sz = src.torque_B(t, (qw, qx, qy, qz), (wx, wy, wz))
                tx += sx
                ty += sy
                tz += sz
            hx, hy, hz = times((wx, wy, wz))
            g = []
            for i in range(n):
                s, a = speeds[i], axes[i]
                hx += J[i] * s * a[0]
                hy += J[i] * s * a[1]
                hz += J[i] * s * a[2]
                gi = motor[i] - cv[i] * s - (math.copysign(cc[i], s) if s else 0.0)
                g.append(gi)
                tx -= gi * a[0]
                ty -= gi * a[1]
                tz -= gi * a[2]
            rx = tx - (wy * hz - wz * hy)
            ry = ty - (wz * hx - wx * hz)
            rz = tz - (wx * hy - wy * hx)
            dwx = k00 * rx + k01 * ry + k02 * rz
            dwy = k10 * rx + k11 * ry + k12 * rz
            dwz = k20 * rx + k21 * ry + k22 * rz
            out = [*_quaternion_rate(qw, qx, qy, qz, wx, wy, wz), dwx, dwy, dwz]
            out += [g[i] / J[i] - (axes[i][0] * dwx + axes[i][1] * dwy + axes[i][2] * dwz)
                    for i in range(n)]
            out += list(speeds)  # theta_dot = Omega
            return out

        return f


def rk4_step(f: GeneralDerivative, t: float, y: Sequence[float], dt: float) -> list[float]:
    """Classical RK4 over any state whose first four components are a quaternion; the
    quaternion is renormalised after the step (as :class:`~.integrators.RK4`)."""
    h2 = 0.5 * dt
    k1 = f(t, y)
    k2 = f(t + h2, [a + h2 * b for a, b in zip(y, k1, strict=True)])
    k3 = f(t + h2, [a + h2 * b for a, b in zip(y, k2, strict=True)])
    k4 = f(t + dt, [a + dt * b for a, b in zip(y, k3, strict=True)])
    h6 = dt / 6.0
    out = [a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in
           zip(y, k1, k2, k3, k4, strict=True)]
    return _normalised(out)


def euler_step(f: GeneralDerivative, t: float, y: Sequence[float], dt: float) -> list[float]:
    """The framework's explicit Euler over the same state, then ``q ← q / ‖q‖``."""
    return _normalised([a + dt * b for a, b in zip(y, f(t, y), strict=True)])


def _normalised(y: list[float]) -> list[float]:
    n = 1.0 / math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3])
    y[0] *= n
    y[1] *= n
    y[2] *= n
    y[3] *= n
    return y


GENERAL_STEPS = {"rk4": rk4_step, "euler": euler_step}


# -- the Simulator's stepping path with wheels or torque sources ---------------------------

@dataclass(frozen=True)
class CircularGravityGradient:
    """Gravity gradient on a circular orbit as plain numbers, for the fused step:
    ``tau_B = k r̂_B × (I_B r̂_B)``, ``r̂_N(t) = cos u P + sin u Q``, ``u = u0 + n t``
    (``k = 3 n²``; ``P``, ``Q`` the unit position and velocity at ``u = 0``).
    :mod:`..models.gravity_gradient` is the same torque as a model; the tests hold them
    to each other."""

    k: float
    n: float
    u0: float
    P: tuple[float, float, float]
    Q: tuple[float, float, float]

    @classmethod
    def of_orbit(cls, mu: float, radius: float, inclination: float, raan: float, u0: float
                 ) -> CircularGravityGradient:
        ci, si = math.cos(inclination), math.sin(inclination)
        co, so = math.cos(raan), math.sin(raan)
        n = math.sqrt(mu / radius) / radius
        return cls(3.0 * mu / radius ** 3, n, u0, (co, so, 0.0), (-ci * so, ci * co, si))

    def unit_position_N(self, t_s: float) -> tuple[float, float, float]:
        u = self.u0 + self.n * t_s
        cu, su = math.cos(u), math.sin(u)
        p, q = self.P, self.Q
        return (cu * p[0] + su * q[0], cu * p[1] + su * q[1], cu * p[2] + su * q[2])


@dataclass
class WheelSet:
    """The wheels as the propagator needs them (from the models' ``WheelSpec``)."""

    axes: list[tuple[float, float, float]]  # unit, body frame
    J: list[float]
    max_torque: list[float]  # inf: none
    max_speed: list[float]  # inf: none
    viscous: list[float]
    coulomb: list[float]
    initial_speed: list[float]


class GyrostatPropagator:
    """The :class:`~.propagator.Propagator` interface for a body with reaction wheels and
    torque sources: state ``(q_NB, omega_B)`` plus wheel speeds and angles, RK4 (or Euler)
    over all of it, the sources evaluated at every stage, the held external torque and the
    held motor torques (after :class:`~sdf_rotation_ros.models.reaction_wheels.MotorLimits`'
    rules, applied at the start of every step) constant over a step.

    Source time ``t_s`` = ``steps · dt``: integrated seconds since the last reset (the
    grid's epoch). Without friction and with RK4 the step is fused: the wheels enter the
    body's equation through their momentum ``h_w = Σ J_i Omega_i a_i`` only
    (``ḣ_w = Σ u_i a_i − (Σ J_i a_i a_iᵀ) ω̇``), and each wheel's speed and angle follow
    from the step's ``Δω`` and stage rates in closed form — RK4 on the full state, exactly,
    since RK4 is linear in the stage derivatives. With friction the general
    :func:`rk4_step` of :meth:`Gyrostat.derivative` runs.
    """

    def __init__(self, inertia: Inertia, q0_NB: Sequence[float], omega0_B: Sequence[float],
                 dt: float, integrator: str, max_angular_velocity: float, wheels: WheelSet,
                 gravity_gradient: CircularGravityGradient | None = None,
                 sources: Sequence[TorqueSource] = ()) -> None:
        from .integrators import get_integrator

        self.gyrostat = Gyrostat(inertia, wheels.axes, wheels.J, wheels.viscous,
                                 wheels.coulomb)
        self.wheels = wheels
        self.n = len(wheels.J)
        self.dt = float(dt)
        self.t0 = 0.0
        self._get_integrator = get_integrator
        self.integrator = get_integrator(integrator)
        self.max_angular_velocity = float(max_angular_velocity)
        self.gg = gravity_gradient
        self.sources = list(sources)
        self._q0 = quat.normalize(q0_NB)
        self._w0 = tuple(float(c) for c in omega0_B)
        self.refused_omega = math.nan
        self.clipped = [0] * self.n
        self.speed_limited = [0] * self.n
        self._friction = any(wheels.viscous) or any(wheels.coulomb)
        m = inertia.matrix
        self._I = tuple(float(v) for row in m for v in row)
        self._K = tuple(v for row in self.gyrostat._iw_inv for v in row)
        a = np.zeros((3, 3))
        for ax, j in zip(wheels.axes, wheels.J, strict=True):
            a += j * np.outer(ax, ax)
        self._A = tuple(float(v) for v in a.ravel())
        self.reset()

    # -- state -------------------------------------------------------------------------
    def reset(self) -> None:
        """Initial attitude, rate and wheel speeds, angles 0; held torques zero."""
        self.steps = 0
        self.q = self._q0
        self.w = self._w0
        self.speeds = [float(s) for s in self.wheels.initial_speed]
        self.angles = [0.0] * self.n
        self.torque_B = (0.0, 0.0, 0.0)
        self.commanded = [0.0] * self.n
        self.applied = [0.0] * self.n

    def set_state(self, q_NB: Sequence[float], omega_B: Sequence[float]) -> None:
        """New attitude and body rate; the wheels keep their speeds and angles."""
        self.q = quat.normalize(q_NB)
        self.w = tuple(float(c) for c in omega_B)

    def set_torque(self, tau_B: Sequence[float]) -> None:
        """Hold the external torque ``tau_B`` [N m, body frame] from the next step on."""
        from .wrench import as_finite_vec3

        self.torque_B = as_finite_vec3(tau_B, "torque")

    def set_motor_commands(self, commanded: Sequence[float]) -> None:
        """Commanded motor torques [N m], wheel order, held (limits apply per step)."""
        self.commanded = [float(c) for c in commanded]

    @property
    def t(self) -> float:
        return self.t0 + self.steps * self.dt

    @property
    def state(self) -> tuple[quat.Quat, quat.Vec3]:
        return self.q, self.w  # type: ignore[return-value]

    @property
    def q_NB(self) -> quat.Quat:
        return self.q  # type: ignore[return-value]

    @property
    def omega_B(self) -> quat.Vec3:
        return self.w  # type: ignore[return-value]

    def kinetic_energy(self) -> float:
        """Body and wheels [J] (:meth:`Gyrostat.kinetic_energy`)."""
        return self.gyrostat.kinetic_energy(self.w, self.speeds)

    def angular_momentum_N(self) -> quat.Vec3:
        """Total ``R_NB H_B`` [N m s], wheels included."""
        return quat.rotate_body_to_inertial(self.q, self.gyrostat.momentum_B(self.w,
                                                                             self.speeds))

    def norm_error(self) -> float:
        return quat.norm(self.q) - 1.0

    def _limits(self) -> list[float]:
        """The motor torques for the next step (clip, then the speed cut), counted."""
        wh = self.wheels
        out = []
        for i in range(self.n):
            u = self.commanded[i]
            if abs(u) > wh.max_torque[i]:
                u = math.copysign(wh.max_torque[i], u)
                self.clipped[i] += 1
            s = self.speeds[i]
            if abs(s) >= wh.max_speed[i] and u * s > 0.0:
                u = 0.0
                self.speed_limited[i] += 1
            out.append(u)
        return out

    def omega_dot_B(self) -> quat.Vec3:
        """``ω̇_B`` [rad/s²] now, with the held torques of the last step (the motor torques
        applied in it) and the sources at this time."""
        f = self.gyrostat.derivative(self.applied, self.torque_B, self._all_sources())
        d = f(self.t, [*self.q, *self.w, *self.speeds, *self.angles])
        return (d[4], d[5], d[6])

    def _all_sources(self) -> list[TorqueSource]:
        srcs = list(self.sources)
        if self.gg is not None:
            srcs.append(_GGSource(self.gg, self.gyrostat.inertia))
        return srcs

    # -- stepping ----------------------------------------------------------------------
    def step(self, n: int = 1) -> int:
        """Up to ``n`` steps; fewer only when the next would leave the state envelope."""
        if self.integrator.name == "rk4" and not self._friction and not self.sources:
            return self._step_fused(n)
        return self._step_general(n)

    def _refuse(self, w: Sequence[float]) -> None:
        self.refused_omega = math.hypot(w[0], w[1], w[2])

    def _step_general(self, n: int) -> int:
        stepper = GENERAL_STEPS[self.integrator.name]
        srcs = self._all_sources()
        limit_sq = self.max_angular_velocity * self.max_angular_velocity
        dt, nw = self.dt, self.n
        y = [*self.q, *self.w, *self.speeds, *self.angles]
        for i in range(n):
            self.speeds = y[7:7 + nw]
            u = self._limits()
            f = self.gyrostat.derivative(u, self.torque_B, srcs)
            nxt = stepper(f, self.t0 + (self.steps + i) * dt, y, dt)
            if not (nxt[4] * nxt[4] + nxt[5] * nxt[5] + nxt[6] * nxt[6] <= limit_sq
                    and math.isfinite(sum(nxt))):
                self._refuse(nxt[4:7])
                self._store(y, i)
                return i
            self.applied = u
            y = nxt
        self._store(y, n)
        return n

    def _store(self, y: Sequence[float], done: int) -> None:
        nw = self.n
        self.q = (y[0], y[1], y[2], y[3])
        self.w = (y[4], y[5], y[6])
        self.speeds = list(y[7:7 + nw])
        self.angles = list(y[7 + nw:7 + 2 * nw])
        self.steps += done

    def _step_fused(self, n: int) -> int:
        i00, i01, i02, i10, i11, i12, i20, i21, i22 = self._I
        k00, k01, k02, k10, k11, k12, k20, k21, k22 = self._K
        a00, a01, a02, a10, a11, a12, a20, a21, a22 = self._A
        t0x, t0y, t0z = self.torque_B
        gg = self.gg
        kg = gn = gu0 = px = py = pz = qx_ = qy_ = qz_ = 0.0
        r1 = r2 = r4 = None
        if gg is not None:
            kg, gn, gu0 = gg.k, gg.n, gg.u0
            px, py, pz = gg.P
            qx_, qy_, qz_ = gg.Q
        nw = self.n
        wh = self.wheels
        axes, J = wh.axes, wh.J
        inv_j = [1.0 / j for j in J]
        limit_sq = self.max_angular_velocity * self.max_angular_velocity
        dt = self.dt
        h2 = 0.5 * dt
        h6 = dt / 6.0
        dt2 = 0.5 * dt * dt
        dt6 = dt * dt / 6.0
        qw, qx, qy, qz = self.q
        wx, wy, wz = self.w
        speeds = list(self.speeds)
        angles = list(self.angles)
        hx = hy = hz = 0.0
        for i in range(nw):
            a, c = axes[i], J[i] * speeds[i]
            hx += c * a[0]
            hy += c * a[1]
            hz += c * a[2]
        # per-step motor torques: clipping is constant over the burst, the speed cut is not
        clipped_cmd = []
        for i in range(nw):
            u = self.commanded[i]
            if abs(u) > wh.max_torque[i]:
                u = math.copysign(wh.max_torque[i], u)
            clipped_cmd.append(u)
        clipping = [i for i in range(nw) if clipped_cmd[i] != self.commanded[i]]
        watch = [i for i in range(nw) if clipped_cmd[i] != 0.0 and wh.max_speed[i] < math.inf]
        def f(qw, qx, qy, qz, wx, wy, wz, hx, hy, hz, tx, ty, tz, r, gx, gy, gz):
            if r is not None:
                # r̂_B = q* ⊗ r̂_N ⊗ q (as quat.rotate_inertial_to_body)
                vx, vy, vz = r
                ux_, uy_, uz_ = -qx, -qy, -qz
                cx = 2.0 * (uy_ * vz - uz_ * vy)
                cy = 2.0 * (uz_ * vx - ux_ * vz)
                cz = 2.0 * (ux_ * vy - uy_ * vx)
                bx = vx + qw * cx + (uy_ * cz - uz_ * cy)
                by = vy + qw * cy + (uz_ * cx - ux_ * cz)
                bz = vz + qw * cz + (ux_ * cy - uy_ * cx)
                jx = i00 * bx + i01 * by + i02 * bz
                jy = i10 * bx + i11 * by + i12 * bz
                jz = i20 * bx + i21 * by + i22 * bz
                tx += kg * (by * jz - bz * jy)
                ty += kg * (bz * jx - bx * jz)
                tz += kg * (bx * jy - by * jx)
            Hx = i00 * wx + i01 * wy + i02 * wz + hx
            Hy = i10 * wx + i11 * wy + i12 * wz + hy
            Hz = i20 * wx + i21 * wy + i22 * wz + hz
            rx = tx - (wy * Hz - wz * Hy)
            ry = ty - (wz * Hx - wx * Hz)
            rz = tz - (wx * Hy - wy * Hx)
            dwx = k00 * rx + k01 * ry + k02 * rz
            dwy = k10 * rx + k11 * ry + k12 * rz
            dwz = k20 * rx + k21 * ry + k22 * rz
            ox, oy, oz = 0.5 * wx, 0.5 * wy, 0.5 * wz
            return (-qx * ox - qy * oy - qz * oz, qw * ox + qy * oz - qz * oy,
                    qw * oy - qx * oz + qz * ox, qw * oz + qx * oy - qy * ox,
                    dwx, dwy, dwz,
                    gx - (a00 * dwx + a01 * dwy + a02 * dwz),
                    gy - (a10 * dwx + a11 * dwy + a12 * dwz),
                    gz - (a20 * dwx + a21 * dwy + a22 * dwz))

        u = None
        gx = gy = gz = 0.0
        step0 = self.steps
        done = n
        for k in range(n):
            if u is None or watch:
                u_new = list(clipped_cmd)
                for i in watch:
                    s = speeds[i]
                    if abs(s) >= wh.max_speed[i] and u_new[i] * s > 0.0:
                        u_new[i] = 0.0
                        self.speed_limited[i] += 1
                if u_new != u:
                    u = u_new
                    gx = gy = gz = 0.0
                    for i in range(nw):
                        a = axes[i]
                        gx += u[i] * a[0]
                        gy += u[i] * a[1]
                        gz += u[i] * a[2]
            # external torque at the stage times t, t + dt/2, t + dt
            tx1 = tx2 = tx4 = t0x - gx
            ty1 = ty2 = ty4 = t0y - gy
            tz1 = tz2 = tz4 = t0z - gz
            if gg is not None:
                t = (step0 + k) * dt
                ua = gu0 + gn * t
                ub = ua + gn * h2
                uc = ua + gn * dt
                c1, s1 = math.cos(ua), math.sin(ua)
                c2, s2 = math.cos(ub), math.sin(ub)
                c4, s4 = math.cos(uc), math.sin(uc)
                r1 = (c1 * px + s1 * qx_, c1 * py + s1 * qy_, c1 * pz + s1 * qz_)
                r2 = (c2 * px + s2 * qx_, c2 * py + s2 * qy_, c2 * pz + s2 * qz_)
                r4 = (c4 * px + s4 * qx_, c4 * py + s4 * qy_, c4 * pz + s4 * qz_)

            a0, a1, a2, a3, a4, a5, a6, a7, a8, a9 = f(
                qw, qx, qy, qz, wx, wy, wz, hx, hy, hz, tx1, ty1, tz1, r1, gx, gy, gz)
            b0, b1, b2, b3, b4, b5, b6, b7, b8, b9 = f(
                qw + h2 * a0, qx + h2 * a1, qy + h2 * a2, qz + h2 * a3,
                wx + h2 * a4, wy + h2 * a5, wz + h2 * a6,
                hx + h2 * a7, hy + h2 * a8, hz + h2 * a9, tx2, ty2, tz2, r2, gx, gy, gz)
            c0, c1_, c2_, c3, c4_, c5, c6, c7, c8, c9 = f(
                qw + h2 * b0, qx + h2 * b1, qy + h2 * b2, qz + h2 * b3,
                wx + h2 * b4, wy + h2 * b5, wz + h2 * b6,
                hx + h2 * b7, hy + h2 * b8, hz + h2 * b9, tx2, ty2, tz2, r2, gx, gy, gz)
            d0, d1, d2, d3, d4, d5, d6, d7, d8, d9 = f(
                qw + dt * c0, qx + dt * c1_, qy + dt * c2_, qz + dt * c3,
                wx + dt * c4_, wy + dt * c5, wz + dt * c6,
                hx + dt * c7, hy + dt * c8, hz + dt * c9, tx4, ty4, tz4, r4, gx, gy, gz)
            nqw = qw + h6 * (a0 + 2.0 * (b0 + c0) + d0)
            nqx = qx + h6 * (a1 + 2.0 * (b1 + c1_) + d1)
            nqy = qy + h6 * (a2 + 2.0 * (b2 + c2_) + d2)
            nqz = qz + h6 * (a3 + 2.0 * (b3 + c3) + d3)
            dwx = h6 * (a4 + 2.0 * (b4 + c4_) + d4)
            dwy = h6 * (a5 + 2.0 * (b5 + c5) + d5)
            dwz = h6 * (a6 + 2.0 * (b6 + c6) + d6)
            nwx, nwy, nwz = wx + dwx, wy + dwy, wz + dwz
            if not nwx * nwx + nwy * nwy + nwz * nwz <= limit_sq:
                self._refuse((nwx, nwy, nwz))
                done = k
                break
            inv = 1.0 / math.sqrt(nqw * nqw + nqx * nqx + nqy * nqy + nqz * nqz)
            qw, qx, qy, qz = nqw * inv, nqx * inv, nqy * inv, nqz * inv
            wx, wy, wz = nwx, nwy, nwz
            hx += h6 * (a7 + 2.0 * (b7 + c7) + d7)
            hy += h6 * (a8 + 2.0 * (b8 + c8) + d8)
            hz += h6 * (a9 + 2.0 * (b9 + c9) + d9)
            # wheels: Omegȧ_i = u_i/J_i − a_i·ω̇ at every stage, θ̇_i = Omega_i
            sx, sy, sz = a4 + b4 + c4_, a5 + b5 + c5, a6 + b6 + c6
            for i in range(nw):
                a = axes[i]
                acc = u[i] * inv_j[i]
                s = speeds[i]
                angles[i] += dt * s + dt2 * acc - dt6 * (a[0] * sx + a[1] * sy + a[2] * sz)
                speeds[i] = s + dt * acc - (a[0] * dwx + a[1] * dwy + a[2] * dwz)
        for i in clipping:
            self.clipped[i] += done
        if u is not None and done:
            self.applied = u
        self.q = (qw, qx, qy, qz)
        self.w = (wx, wy, wz)
        self.speeds = speeds
        self.angles = angles
        self.steps += done
        return done


class _GGSource:
    """:class:`CircularGravityGradient` as a :class:`TorqueSource` (general path)."""

    name = "gravity_gradient"

    def __init__(self, gg: CircularGravityGradient, inertia: Inertia) -> None:
        self.gg, self.inertia = gg, inertia

    def torque_B(self, t_s: float, q_NB: Sequence[float], omega_B: Sequence[float]
                 ) -> tuple[float, float, float]:
        rx, ry, rz = quat.rotate_inertial_to_body(q_NB, self.gg.unit_position_N(t_s))
        ix, iy, iz = self.inertia.times((rx, ry, rz))
        k = self.gg.k
        return (k * (ry * iz - rz * iy), k * (rz * ix - rx * iz), k * (rx * iy - ry * ix))
