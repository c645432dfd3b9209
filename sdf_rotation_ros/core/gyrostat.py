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
        self.angles = [0.0] * self.n  # (both setters: no pending run)
        self.torque_B = (0.0, 0.0, 0.0)
        self.commanded = [0.0] * self.n
        self.applied = [0.0] * self.n
        self._hw: tuple[float, float, float] | None = None  # Σ J_i Omega_i a_i, carried
        self._plan: tuple | None = None

    def set_state(self, q_NB: Sequence[float], omega_B: Sequence[float]) -> None:
        """New attitude and body rate; the wheels keep their speeds and angles."""
        self._commit()  # the pending run's Δω is measured against the old rate
        self.q = quat.normalize(q_NB)
        self.w = tuple(float(c) for c in omega_B)

    def set_torque(self, tau_B: Sequence[float]) -> None:
        """Hold the external torque ``tau_B`` [N m, body frame] from the next step on."""
        from .wrench import as_finite_vec3

        self.torque_B = as_finite_vec3(tau_B, "torque")

    def set_motor_commands(self, commanded: Sequence[float]) -> None:
        """Commanded motor torques [N m], wheel order, held (limits apply per step)."""
        self._commit()  # the pending run had the old motor torques
        self.commanded = [float(c) for c in commanded]
        self._plan = None

    @property
    def t(self) -> float:
        return self.t0 + self.steps * self.dt

    # The fused path keeps the wheels as a base state plus a pending run of steps with
    # constant motor torques (the sums its closed form needs). The run ends only at events
    # of simulation time (new motor torques, a speed-limit cut, a set state, the general
    # path), never where a caller's request of steps ends: the wheels' bits do not depend
    # on how a run was cut into requests. Reading them evaluates the run without ending it.
    @property
    def speeds(self) -> list[float]:
        """Wheel speeds Omega_i [rad/s, relative to the body] now."""
        run = self._pending
        if run is None:
            return list(self._speeds0)
        m, (w0x, w0y, w0z), _, _, _, acc, _ = run
        wx, wy, wz = self.w
        dt = self.dt
        return [s0 + m * dt * acc[i] - (a[0] * (wx - w0x) + a[1] * (wy - w0y)
                                        + a[2] * (wz - w0z))
                for i, (s0, a) in enumerate(zip(self._speeds0, self.wheels.axes,
                                                strict=True))]

    @speeds.setter
    def speeds(self, value: Sequence[float]) -> None:
        self._speeds0 = [float(v) for v in value]
        self._pending = None

    @property
    def angles(self) -> list[float]:
        """Wheel angles theta_i [rad, relative to the body] now."""
        if self._pending is None:
            return list(self._angles0)
        out = list(self._angles0)
        self._run_into(self._speeds0, out, self._pending)
        return out

    @angles.setter
    def angles(self, value: Sequence[float]) -> None:
        self._angles0 = [float(v) for v in value]
        self._pending = None

    def _commit(self) -> None:
        """End the pending run: its wheels become the base state."""
        run = self._pending
        if run is not None:
            speeds, angles = self.speeds, self.angles
            self._speeds0, self._angles0, self._pending = speeds, angles, None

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
        speeds = self.speeds
        for i in range(self.n):
            u = self.commanded[i]
            if abs(u) > wh.max_torque[i]:
                u = math.copysign(wh.max_torque[i], u)
                self.clipped[i] += 1
            s = speeds[i]
            if abs(s) >= wh.max_speed[i] and u * s > 0.0:
                u = 0.0
                self.speed_limited[i] += 1
            out.append(u)
        return out

    def omega_dot_B(self, _w: Sequence[float] | None = None) -> quat.Vec3:
        """``ω̇_B`` [rad/s²] now (``_w``, the state's rate, is ignored), with the held
        torques of the last step (the motor torques applied in it) and the sources at this
        time (the equations of :meth:`Gyrostat.derivative`, in plain floats)."""
        q, w = self.q, self.w
        wx, wy, wz = w
        tx, ty, tz = self.torque_B
        for src in self.sources:
            sx, sy, sz = src.torque_B(self.t, q, w)
            tx, ty, tz = tx + sx, ty + sy, tz + sz
        i00, i01, i02, i10, i11, i12, i20, i21, i22 = self._I
        gg = self.gg
        if gg is not None:  # as _GGSource, written out
            vx, vy, vz = gg.unit_position_N(self.t)
            sw, sx, sy, sz = q
            cx = 2.0 * (sz * vy - sy * vz)
            cy = 2.0 * (sx * vz - sz * vx)
            cz = 2.0 * (sy * vx - sx * vy)
            bx = vx + sw * cx + (sz * cy - sy * cz)
            by = vy + sw * cy + (sx * cz - sz * cx)
            bz = vz + sw * cz + (sy * cx - sx * cy)
            jx = i00 * bx + i01 * by + i02 * bz
            jy = i10 * bx + i11 * by + i12 * bz
            jz = i20 * bx + i21 * by + i22 * bz
            k = gg.k
            tx += k * (by * jz - bz * jy)
            ty += k * (bz * jx - bx * jz)
            tz += k * (bx * jy - by * jx)
        hx = i00 * wx + i01 * wy + i02 * wz
        hy = i10 * wx + i11 * wy + i12 * wz
        hz = i20 * wx + i21 * wy + i22 * wz
        wh = self.wheels
        speeds = self.speeds
        for i, a in enumerate(wh.axes):
            s = speeds[i]
            c = wh.J[i] * s
            hx, hy, hz = hx + c * a[0], hy + c * a[1], hz + c * a[2]
            g = self.applied[i] - wh.viscous[i] * s - (math.copysign(wh.coulomb[i], s)
                                                        if s else 0.0)
            tx, ty, tz = tx - g * a[0], ty - g * a[1], tz - g * a[2]
        rx = tx - (wy * hz - wz * hy)
        ry = ty - (wz * hx - wx * hz)
        rz = tz - (wx * hy - wy * hx)
        k00, k01, k02, k10, k11, k12, k20, k21, k22 = self._K
        return (k00 * rx + k01 * ry + k02 * rz, k10 * rx + k11 * ry + k12 * rz,
                k20 * rx + k21 * ry + k22 * rz)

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
        self._commit()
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
        self._hw = None
        self.q = (y[0], y[1], y[2], y[3])
        self.w = (y[4], y[5], y[6])
        self.speeds = list(y[7:7 + nw])
        self.angles = list(y[7 + nw:7 + 2 * nw])
        self.steps += done

    def _step_fused(self, n: int) -> int:  # the hot loop
        """RK4 steps, no friction: stages written out in plain floats (generated, see the
        class text); the wheels' speeds and angles in closed form per run of steps with
        constant motor torques (from the sums of the stage rates)."""
        i00, i01, i02, i10, i11, i12, i20, i21, i22 = self._I
        k00, k01, k02, k10, k11, k12, k20, k21, k22 = self._K
        a00, a01, a02, a10, a11, a12, a20, a21, a22 = self._A
        t0x, t0y, t0z = self.torque_B
        gg = self.gg
        kg = gn = gu0 = px = py = pz = qx_ = qy_ = qz_ = 0.0
        if gg is not None:
            kg, gn, gu0 = gg.k, gg.n, gg.u0
            px, py, pz = gg.P
            qx_, qy_, qz_ = gg.Q
        nw = self.n
        wh = self.wheels
        axes, J = wh.axes, wh.J
        max_speed = wh.max_speed
        limit_sq = self.max_angular_velocity * self.max_angular_velocity
        dt = self.dt
        h2 = 0.5 * dt
        h6 = dt / 6.0
        qw, qx, qy, qz = self.q
        wx, wy, wz = self.w
        speeds = self._speeds0  # the base state; the pending run on top (see speeds)
        hw = self._hw
        if hw is None:
            hw = self.gyrostat.momentum_B((0.0, 0.0, 0.0), self.speeds)
        hx, hy, hz = hw
        plan = self._plan
        if plan is None:
            plan = self._plan = self._make_plan()
        clipping, watch, clipped_cmd, u, acc, (gx, gy, gz) = plan
        if watch:
            u = None  # decided per step
        # the wheels since the last materialisation (m steps with the motor torques u):
        # Omega_i = S0_i + m dt u_i/J_i − a_i·(ω − ω0); angles from the sums below
        run = self._pending
        if run is not None:  # the run the last request left goes on
            (m, (w0x, w0y, w0z), (dwsx, dwsy, dwsz), (ssx, ssy, ssz), u, acc,
             (gx, gy, gz)) = run
        else:
            m = 0
            w0x, w0y, w0z = wx, wy, wz
            dwsx = dwsy = dwsz = 0.0  # Σ (ω_k − ω0) at the steps' starts
            ssx = ssy = ssz = 0.0  # Σ (ω̇1 + ω̇2 + ω̇3) of the steps' stages
        tbx, tby, tbz = t0x - gx, t0y - gy, t0z - gz

        step0 = self.steps
        done = n
        for k in range(n):
            if u is None or watch:
                u_new = list(clipped_cmd)
                for i in watch:
                    a = axes[i]
                    s = (speeds[i] + m * dt * acc[i] - (a[0] * (wx - w0x) + a[1] * (wy - w0y)
                                                         + a[2] * (wz - w0z))
                         if u is not None else speeds[i])
                    if abs(s) >= max_speed[i] and u_new[i] * s > 0.0:
                        u_new[i] = 0.0
                        self.speed_limited[i] += 1
                if u_new != u:
                    if u is not None:
                        self._materialise(acc, m, (dwsx, dwsy, dwsz), (ssx, ssy, ssz),
                                          (wx - w0x, wy - w0y, wz - w0z))
                        m = 0
                        w0x, w0y, w0z = wx, wy, wz
                        dwsx = dwsy = dwsz = ssx = ssy = ssz = 0.0
                    u = u_new
                    acc = [u[i] / J[i] for i in range(nw)]
                    gx = gy = gz = 0.0
                    for i in range(nw):
                        a = axes[i]
                        gx += u[i] * a[0]
                        gy += u[i] * a[1]
                        gz += u[i] * a[2]
                    tbx, tby, tbz = t0x - gx, t0y - gy, t0z - gz
            if gg is not None:
                t = (step0 + k) * dt
                ua = gu0 + gn * t
                ub = ua + gn * h2
                uc = ua + gn * dt
                cu1, su1 = math.cos(ua), math.sin(ua)
                cu2, su2 = math.cos(ub), math.sin(ub)
                cu4, su4 = math.cos(uc), math.sin(uc)
                r1x, r1y, r1z = cu1 * px + su1 * qx_, cu1 * py + su1 * qy_, cu1 * pz + su1 * qz_
                r2x, r2y, r2z = cu2 * px + su2 * qx_, cu2 * py + su2 * qy_, cu2 * pz + su2 * qz_
                r4x, r4y, r4z = cu4 * px + su4 * qx_, cu4 * py + su4 * qy_, cu4 * pz + su4 * qz_
            if gg is not None:
                sw, sx, sy, sz = qw, qx, qy, qz
                vx, vy, vz = wx, wy, wz
                ex, ey, ez = hx, hy, hz
                cx = 2.0 * (sz * r1y - sy * r1z)
                cy = 2.0 * (sx * r1z - sz * r1x)
                cz = 2.0 * (sy * r1x - sx * r1y)
                bx = r1x + sw * cx + (sz * cy - sy * cz)
                by = r1y + sw * cy + (sx * cz - sz * cx)
                bz = r1z + sw * cz + (sy * cx - sx * cy)
                jx = i00 * bx + i01 * by + i02 * bz
                jy = i10 * bx + i11 * by + i12 * bz
                jz = i20 * bx + i21 * by + i22 * bz
                tx = tbx + kg * (by * jz - bz * jy)
                ty = tby + kg * (bz * jx - bx * jz)
                tz = tbz + kg * (bx * jy - by * jx)
                Hx = i00 * vx + i01 * vy + i02 * vz + ex
                Hy = i10 * vx + i11 * vy + i12 * vz + ey
                Hz = i20 * vx + i21 * vy + i22 * vz + ez
                rx = tx - (vy * Hz - vz * Hy)
                ry = ty - (vz * Hx - vx * Hz)
                rz = tz - (vx * Hy - vy * Hx)
                a4 = k00 * rx + k01 * ry + k02 * rz
                a5 = k10 * rx + k11 * ry + k12 * rz
                a6 = k20 * rx + k21 * ry + k22 * rz
                ox, oy, oz = 0.5 * vx, 0.5 * vy, 0.5 * vz
                a0 = -sx * ox - sy * oy - sz * oz
                a1 = sw * ox + sy * oz - sz * oy
                a2 = sw * oy - sx * oz + sz * ox
                a3 = sw * oz + sx * oy - sy * ox
                a7 = gx - (a00 * a4 + a01 * a5 + a02 * a6)
                a8 = gy - (a10 * a4 + a11 * a5 + a12 * a6)
                a9 = gz - (a20 * a4 + a21 * a5 + a22 * a6)
                sw, sx, sy, sz = qw + h2 * a0, qx + h2 * a1, qy + h2 * a2, qz + h2 * a3
                vx, vy, vz = wx + h2 * a4, wy + h2 * a5, wz + h2 * a6
                ex, ey, ez = hx + h2 * a7, hy + h2 * a8, hz + h2 * a9
                cx = 2.0 * (sz * r2y - sy * r2z)
                cy = 2.0 * (sx * r2z - sz * r2x)
                cz = 2.0 * (sy * r2x - sx * r2y)
                bx = r2x + sw * cx + (sz * cy - sy * cz)
                by = r2y + sw * cy + (sx * cz - sz * cx)
                bz = r2z + sw * cz + (sy * cx - sx * cy)
                jx = i00 * bx + i01 * by + i02 * bz
                jy = i10 * bx + i11 * by + i12 * bz
                jz = i20 * bx + i21 * by + i22 * bz
                tx = tbx + kg * (by * jz - bz * jy)
                ty = tby + kg * (bz * jx - bx * jz)
                tz = tbz + kg * (bx * jy - by * jx)
                Hx = i00 * vx + i01 * vy + i02 * vz + ex
                Hy = i10 * vx + i11 * vy + i12 * vz + ey
                Hz = i20 * vx + i21 * vy + i22 * vz + ez
                rx = tx - (vy * Hz - vz * Hy)
                ry = ty - (vz * Hx - vx * Hz)
                rz = tz - (vx * Hy - vy * Hx)
                b4 = k00 * rx + k01 * ry + k02 * rz
                b5 = k10 * rx + k11 * ry + k12 * rz
                b6 = k20 * rx + k21 * ry + k22 * rz
                ox, oy, oz = 0.5 * vx, 0.5 * vy, 0.5 * vz
                b0 = -sx * ox - sy * oy - sz * oz
                b1 = sw * ox + sy * oz - sz * oy
                b2 = sw * oy - sx * oz + sz * ox
                b3 = sw * oz + sx * oy - sy * ox
                b7 = gx - (a00 * b4 + a01 * b5 + a02 * b6)
                b8 = gy - (a10 * b4 + a11 * b5 + a12 * b6)
                b9 = gz - (a20 * b4 + a21 * b5 + a22 * b6)
                sw, sx, sy, sz = qw + h2 * b0, qx + h2 * b1, qy + h2 * b2, qz + h2 * b3
                vx, vy, vz = wx + h2 * b4, wy + h2 * b5, wz + h2 * b6
                ex, ey, ez = hx + h2 * b7, hy + h2 * b8, hz + h2 * b9
                cx = 2.0 * (sz * r2y - sy * r2z)
                cy = 2.0 * (sx * r2z - sz * r2x)
                cz = 2.0 * (sy * r2x - sx * r2y)
                bx = r2x + sw * cx + (sz * cy - sy * cz)
                by = r2y + sw * cy + (sx * cz - sz * cx)
                bz = r2z + sw * cz + (sy * cx - sx * cy)
                jx = i00 * bx + i01 * by + i02 * bz
                jy = i10 * bx + i11 * by + i12 * bz
                jz = i20 * bx + i21 * by + i22 * bz
                tx = tbx + kg * (by * jz - bz * jy)
                ty = tby + kg * (bz * jx - bx * jz)
                tz = tbz + kg * (bx * jy - by * jx)
                Hx = i00 * vx + i01 * vy + i02 * vz + ex
                Hy = i10 * vx + i11 * vy + i12 * vz + ey
                Hz = i20 * vx + i21 * vy + i22 * vz + ez
                rx = tx - (vy * Hz - vz * Hy)
                ry = ty - (vz * Hx - vx * Hz)
                rz = tz - (vx * Hy - vy * Hx)
                c4 = k00 * rx + k01 * ry + k02 * rz
                c5 = k10 * rx + k11 * ry + k12 * rz
                c6 = k20 * rx + k21 * ry + k22 * rz
                ox, oy, oz = 0.5 * vx, 0.5 * vy, 0.5 * vz
                c0 = -sx * ox - sy * oy - sz * oz
                c1 = sw * ox + sy * oz - sz * oy
                c2 = sw * oy - sx * oz + sz * ox
                c3 = sw * oz + sx * oy - sy * ox
                c7 = gx - (a00 * c4 + a01 * c5 + a02 * c6)
                c8 = gy - (a10 * c4 + a11 * c5 + a12 * c6)
                c9 = gz - (a20 * c4 + a21 * c5 + a22 * c6)
                sw, sx, sy, sz = qw + dt * c0, qx + dt * c1, qy + dt * c2, qz + dt * c3
                vx, vy, vz = wx + dt * c4, wy + dt * c5, wz + dt * c6
                ex, ey, ez = hx + dt * c7, hy + dt * c8, hz + dt * c9
                cx = 2.0 * (sz * r4y - sy * r4z)
                cy = 2.0 * (sx * r4z - sz * r4x)
                cz = 2.0 * (sy * r4x - sx * r4y)
                bx = r4x + sw * cx + (sz * cy - sy * cz)
                by = r4y + sw * cy + (sx * cz - sz * cx)
                bz = r4z + sw * cz + (sy * cx - sx * cy)
                jx = i00 * bx + i01 * by + i02 * bz
                jy = i10 * bx + i11 * by + i12 * bz
                jz = i20 * bx + i21 * by + i22 * bz
                tx = tbx + kg * (by * jz - bz * jy)
                ty = tby + kg * (bz * jx - bx * jz)
                tz = tbz + kg * (bx * jy - by * jx)
                Hx = i00 * vx + i01 * vy + i02 * vz + ex
                Hy = i10 * vx + i11 * vy + i12 * vz + ey
                Hz = i20 * vx + i21 * vy + i22 * vz + ez
                rx = tx - (vy * Hz - vz * Hy)
                ry = ty - (vz * Hx - vx * Hz)
                rz = tz - (vx * Hy - vy * Hx)
                d4 = k00 * rx + k01 * ry + k02 * rz
                d5 = k10 * rx + k11 * ry + k12 * rz
                d6 = k20 * rx + k21 * ry + k22 * rz
                ox, oy, oz = 0.5 * vx, 0.5 * vy, 0.5 * vz
                d0 = -sx * ox - sy * oy - sz * oz
                d1 = sw * ox + sy * oz - sz * oy
                d2 = sw * oy - sx * oz + sz * ox
                d3 = sw * oz + sx * oy - sy * ox
                d7 = gx - (a00 * d4 + a01 * d5 + a02 * d6)
                d8 = gy - (a10 * d4 + a11 * d5 + a12 * d6)
                d9 = gz - (a20 * d4 + a21 * d5 + a22 * d6)
            else:
                sw, sx, sy, sz = qw, qx, qy, qz
                vx, vy, vz = wx, wy, wz
                ex, ey, ez = hx, hy, hz
                tx, ty, tz = tbx, tby, tbz
                Hx = i00 * vx + i01 * vy + i02 * vz + ex
                Hy = i10 * vx + i11 * vy + i12 * vz + ey
                Hz = i20 * vx + i21 * vy + i22 * vz + ez
                rx = tx - (vy * Hz - vz * Hy)
                ry = ty - (vz * Hx - vx * Hz)
                rz = tz - (vx * Hy - vy * Hx)
                a4 = k00 * rx + k01 * ry + k02 * rz
                a5 = k10 * rx + k11 * ry + k12 * rz
                a6 = k20 * rx + k21 * ry + k22 * rz
                ox, oy, oz = 0.5 * vx, 0.5 * vy, 0.5 * vz
                a0 = -sx * ox - sy * oy - sz * oz
                a1 = sw * ox + sy * oz - sz * oy
                a2 = sw * oy - sx * oz + sz * ox
                a3 = sw * oz + sx * oy - sy * ox
                a7 = gx - (a00 * a4 + a01 * a5 + a02 * a6)
                a8 = gy - (a10 * a4 + a11 * a5 + a12 * a6)
                a9 = gz - (a20 * a4 + a21 * a5 + a22 * a6)
                sw, sx, sy, sz = qw + h2 * a0, qx + h2 * a1, qy + h2 * a2, qz + h2 * a3
                vx, vy, vz = wx + h2 * a4, wy + h2 * a5, wz + h2 * a6
                ex, ey, ez = hx + h2 * a7, hy + h2 * a8, hz + h2 * a9
                tx, ty, tz = tbx, tby, tbz
                Hx = i00 * vx + i01 * vy + i02 * vz + ex
                Hy = i10 * vx + i11 * vy + i12 * vz + ey
                Hz = i20 * vx + i21 * vy + i22 * vz + ez
                rx = tx - (vy * Hz - vz * Hy)
                ry = ty - (vz * Hx - vx * Hz)
                rz = tz - (vx * Hy - vy * Hx)
                b4 = k00 * rx + k01 * ry + k02 * rz
                b5 = k10 * rx + k11 * ry + k12 * rz
                b6 = k20 * rx + k21 * ry + k22 * rz
                ox, oy, oz = 0.5 * vx, 0.5 * vy, 0.5 * vz
                b0 = -sx * ox - sy * oy - sz * oz
                b1 = sw * ox + sy * oz - sz * oy
                b2 = sw * oy - sx * oz + sz * ox
                b3 = sw * oz + sx * oy - sy * ox
                b7 = gx - (a00 * b4 + a01 * b5 + a02 * b6)
                b8 = gy - (a10 * b4 + a11 * b5 + a12 * b6)
                b9 = gz - (a20 * b4 + a21 * b5 + a22 * b6)
                sw, sx, sy, sz = qw + h2 * b0, qx + h2 * b1, qy + h2 * b2, qz + h2 * b3
                vx, vy, vz = wx + h2 * b4, wy + h2 * b5, wz + h2 * b6
                ex, ey, ez = hx + h2 * b7, hy + h2 * b8, hz + h2 * b9
                tx, ty, tz = tbx, tby, tbz
                Hx = i00 * vx + i01 * vy + i02 * vz + ex
                Hy = i10 * vx + i11 * vy + i12 * vz + ey
                Hz = i20 * vx + i21 * vy + i22 * vz + ez
                rx = tx - (vy * Hz - vz * Hy)
                ry = ty - (vz * Hx - vx * Hz)
                rz = tz - (vx * Hy - vy * Hx)
                c4 = k00 * rx + k01 * ry + k02 * rz
                c5 = k10 * rx + k11 * ry + k12 * rz
                c6 = k20 * rx + k21 * ry + k22 * rz
                ox, oy, oz = 0.5 * vx, 0.5 * vy, 0.5 * vz
                c0 = -sx * ox - sy * oy - sz * oz
                c1 = sw * ox + sy * oz - sz * oy
                c2 = sw * oy - sx * oz + sz * ox
                c3 = sw * oz + sx * oy - sy * ox
                c7 = gx - (a00 * c4 + a01 * c5 + a02 * c6)
                c8 = gy - (a10 * c4 + a11 * c5 + a12 * c6)
                c9 = gz - (a20 * c4 + a21 * c5 + a22 * c6)
                sw, sx, sy, sz = qw + dt * c0, qx + dt * c1, qy + dt * c2, qz + dt * c3
                vx, vy, vz = wx + dt * c4, wy + dt * c5, wz + dt * c6
                ex, ey, ez = hx + dt * c7, hy + dt * c8, hz + dt * c9
                tx, ty, tz = tbx, tby, tbz
                Hx = i00 * vx + i01 * vy + i02 * vz + ex
                Hy = i10 * vx + i11 * vy + i12 * vz + ey
                Hz = i20 * vx + i21 * vy + i22 * vz + ez
                rx = tx - (vy * Hz - vz * Hy)
                ry = ty - (vz * Hx - vx * Hz)
                rz = tz - (vx * Hy - vy * Hx)
                d4 = k00 * rx + k01 * ry + k02 * rz
                d5 = k10 * rx + k11 * ry + k12 * rz
                d6 = k20 * rx + k21 * ry + k22 * rz
                ox, oy, oz = 0.5 * vx, 0.5 * vy, 0.5 * vz
                d0 = -sx * ox - sy * oy - sz * oz
                d1 = sw * ox + sy * oz - sz * oy
                d2 = sw * oy - sx * oz + sz * ox
                d3 = sw * oz + sx * oy - sy * ox
                d7 = gx - (a00 * d4 + a01 * d5 + a02 * d6)
                d8 = gy - (a10 * d4 + a11 * d5 + a12 * d6)
                d9 = gz - (a20 * d4 + a21 * d5 + a22 * d6)
            nqw = qw + h6 * (a0 + 2.0 * (b0 + c0) + d0)
            nqx = qx + h6 * (a1 + 2.0 * (b1 + c1) + d1)
            nqy = qy + h6 * (a2 + 2.0 * (b2 + c2) + d2)
            nqz = qz + h6 * (a3 + 2.0 * (b3 + c3) + d3)
            nwx = wx + h6 * (a4 + 2.0 * (b4 + c4) + d4)
            nwy = wy + h6 * (a5 + 2.0 * (b5 + c5) + d5)
            nwz = wz + h6 * (a6 + 2.0 * (b6 + c6) + d6)
            if not nwx * nwx + nwy * nwy + nwz * nwz <= limit_sq:
                self._refuse((nwx, nwy, nwz))
                done = k
                break
            dwsx += wx - w0x
            dwsy += wy - w0y
            dwsz += wz - w0z
            ssx += a4 + b4 + c4
            ssy += a5 + b5 + c5
            ssz += a6 + b6 + c6
            m += 1
            inv = 1.0 / math.sqrt(nqw * nqw + nqx * nqx + nqy * nqy + nqz * nqz)
            qw, qx, qy, qz = nqw * inv, nqx * inv, nqy * inv, nqz * inv
            wx, wy, wz = nwx, nwy, nwz
            hx += h6 * (a7 + 2.0 * (b7 + c7) + d7)
            hy += h6 * (a8 + 2.0 * (b8 + c8) + d8)
            hz += h6 * (a9 + 2.0 * (b9 + c9) + d9)
        self._pending = ((m, (w0x, w0y, w0z), (dwsx, dwsy, dwsz), (ssx, ssy, ssz), u, acc,
                          (gx, gy, gz)) if u is not None and m else None)
        for i in clipping:
            self.clipped[i] += done
        if u is not None and done:
            self.applied = u
        self.q = (qw, qx, qy, qz)
        self.w = (wx, wy, wz)
        self._hw = (hx, hy, hz)
        self.steps += done
        return done

    def _make_plan(self) -> tuple:
        """What the held commands give for every fused step: the wheels clipped, those to
        watch for the speed limit, and (without a watch) the motor torques, ``u_i / J_i``
        and ``Σ u_i a_i``."""
        wh = self.wheels
        clipped = [math.copysign(wh.max_torque[i], c) if abs(c) > wh.max_torque[i] else c
                   for i, c in enumerate(self.commanded)]
        clipping = [i for i, c in enumerate(self.commanded) if clipped[i] != c]
        watch = [i for i in range(self.n) if clipped[i] != 0.0 and wh.max_speed[i] < math.inf]
        acc = [c / j for c, j in zip(clipped, wh.J, strict=True)]
        g = [0.0, 0.0, 0.0]
        for c, a in zip(clipped, wh.axes, strict=True):
            g = [g[0] + c * a[0], g[1] + c * a[1], g[2] + c * a[2]]
        return clipping, watch, clipped, clipped, acc, tuple(g)

    def _run_into(self, speeds0: Sequence[float], angles: list[float], run: tuple) -> None:
        """``angles`` (the base angles) moved on by the pending ``run`` (as
        :meth:`_materialise` does, without ending it)."""
        m, _, dws, ss, _, acc, _ = run
        dt = self.dt
        dt2, dt6 = 0.5 * dt * dt, dt * dt / 6.0
        for i, a in enumerate(self.wheels.axes):
            s0 = speeds0[i]
            angles[i] += (dt * (m * s0 + dt * acc[i] * (m * (m - 1) // 2)
                                - (a[0] * dws[0] + a[1] * dws[1] + a[2] * dws[2]))
                          + m * dt2 * acc[i] - dt6 * (a[0] * ss[0] + a[1] * ss[1] + a[2] * ss[2]))

    def _materialise(self, acc: Sequence[float], m: int, dws: Sequence[float],
                     ss: Sequence[float], dw: Sequence[float]) -> None:
        """The wheels after ``m`` fused steps with constant motor accelerations ``acc``
        (``u_i / J_i``): ``dws`` = Σ (ω_k − ω0) over the steps' starts, ``ss`` = Σ of the
        first three stage ``ω̇`` of each step, ``dw`` = ω_m − ω0."""
        dt = self.dt
        dt2, dt6 = 0.5 * dt * dt, dt * dt / 6.0
        speeds, angles = self._speeds0, self._angles0
        for i, a in enumerate(self.wheels.axes):
            s0 = speeds[i]
            angles[i] += (dt * (m * s0 + dt * acc[i] * (m * (m - 1) // 2)
                                - (a[0] * dws[0] + a[1] * dws[1] + a[2] * dws[2]))
                          + m * dt2 * acc[i] - dt6 * (a[0] * ss[0] + a[1] * ss[1] + a[2] * ss[2]))
            speeds[i] = s0 + m * dt * acc[i] - (a[0] * dw[0] + a[1] * dw[1] + a[2] * dw[2])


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
