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

from . import formulas
from . import quaternion as quat
from .dynamics import _quaternion_rate
from .inertia import Inertia, InertiaError


class TorqueSource(Protocol):
    """A state-dependent torque: ``tau_B`` [N m, body frame, about the CoM]."""

    name: str

    def torque_B(self, t_s: float, q_NB: Sequence[float], omega_B: Sequence[float]
                 ) -> tuple[float, float, float]: ...


GeneralDerivative = Callable[[float, Sequence[float]], list[float]]
FieldSource = Callable[[np.ndarray], np.ndarray]
"""``B_N`` [T] (n, 3), inertial, at the spacecraft at simulation times (n,) [s]; each
row must depend on its own time only (the values may not depend on the array's length)."""
FIELD_CHUNK = 4096  # steps per field_N call (bounds the B_N array: 96 kB)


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


@dataclass(frozen=True)
class OrbitGravityGradient:
    """Gravity gradient on any orbit given by its positions (a TLE's, an eccentric one):
    ``tau_B = 3 μ/r³ r̂_B × (I_B r̂_B)`` at every stage's time, from ``positions_N``
    (times [s] (n,) → r_N [m] (n, 3), inertial; each row depends on its own time only),
    evaluated once per chunk of steps at their stage times t, t + dt/2, t + dt.
    ``mu`` [m³/s²]. A circular orbit keeps :class:`CircularGravityGradient`'s closed form."""

    mu: float
    positions_N: Callable[[np.ndarray], np.ndarray]

    def scaled_N(self, t_s: np.ndarray) -> np.ndarray:
        """``s = r̂_N √(3 μ / r³)`` [1/s] (n, 3) at times ``t_s``: ``s × (I s)`` is the
        torque's ``3 μ/r³ r̂ × I r̂`` (formulas.gravity_gradient_torque with ``kg`` = 1)."""
        t_s = np.asarray(t_s, dtype=np.float64)
        r = np.asarray(self.positions_N(t_s), dtype=np.float64)
        if r.shape != (t_s.shape[0], 3):
            raise ValueError(f"orbit positions_N: expected ({t_s.shape[0]}, 3) metres, "
                             f"got shape {r.shape}")
        rr = np.sqrt(np.einsum("ij,ij->i", r, r))
        return r * (np.sqrt(3.0 * self.mu / rr ** 3) / rr)[:, None]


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
    grid's epoch). Without friction and with RK4 the step is fused
    (:func:`.formulas.gyro_steps`, compiled; a call runs every step between two events):
    the wheels enter the body's equation through their momentum ``h_w = Σ J_i Omega_i a_i``
    only (``ḣ_w = Σ u_i a_i − (Σ J_i a_i a_iᵀ) ω̇``), and each wheel's speed and angle follow
    from the step's ``Δω`` and stage rates in closed form — RK4 on the full state, exactly,
    since RK4 is linear in the stage derivatives. With friction the general
    :func:`rk4_step` of :meth:`Gyrostat.derivative` runs.

    Magnetorquers: ``field_N`` (:data:`FieldSource`, B_N [T] at times [s]) and
    :meth:`set_dipole`; each step holds B_N at its midpoint and every stage adds
    ``m_B × B_B`` with its own q (on both paths).
    """

    def __init__(self, inertia: Inertia, q0_NB: Sequence[float], omega0_B: Sequence[float],
                 dt: float, integrator: str, max_angular_velocity: float, wheels: WheelSet,
                 gravity_gradient: CircularGravityGradient | OrbitGravityGradient
                 | None = None,
                 sources: Sequence[TorqueSource] = (),
                 field_N: FieldSource | None = None) -> None:
        from .compiled import steppers
        from .integrators import get_integrator

        self.gyrostat = Gyrostat(inertia, wheels.axes, wheels.J, wheels.viscous,
                                 wheels.coulomb)
        self.wheels = wheels
        self.n = nw = len(wheels.J)
        self.dt = float(dt)
        self.t0 = 0.0
        self._get_integrator = get_integrator
        self.integrator = get_integrator(integrator)
        self.max_angular_velocity = float(max_angular_velocity)
        self.gg = gravity_gradient
        self.sources = list(sources)
        self.field_N = field_N
        self._bn_off = np.zeros((0, formulas.BN_COLS))  # gyro_steps' bn, magnetorquers off
        self._rn_off = np.zeros((0, formulas.RN_COLS))  # rn, no orbit given by positions
        self._orbit = gravity_gradient if isinstance(gravity_gradient,
                                                     OrbitGravityGradient) else None
        self._q0 = quat.normalize(q0_NB)
        self._w0 = tuple(float(c) for c in omega0_B)
        self.refused_omega = math.nan
        self.clipped = [0] * nw
        self._friction = any(wheels.viscous) or any(wheels.coulomb)
        # wheel faults (issue 23): the configured limits, and the seized wheels' phase
        self._max_torque_cfg = [float(v) for v in wheels.max_torque]
        self._coulomb_cfg = [float(v) for v in wheels.coulomb]
        self._seized: dict[int, str] = {}  # wheel -> "stopping" or "locked"
        self._stop_step: dict[int, float] = {}  # a stopping wheel's speed change a step
        self._I_inv = inertia.inverse
        m = inertia.matrix
        self._I = tuple(float(v) for row in m for v in row)
        self._K = tuple(v for row in self.gyrostat._iw_inv for v in row)
        a = np.zeros((3, 3))
        for ax, j in zip(wheels.axes, wheels.J, strict=True):
            a += j * np.outer(ax, ax)
        self._A = tuple(float(v) for v in a.ravel())
        # the fused step's state, in formulas.gyro_steps' layout
        impl = steppers()
        self._gyro_steps = impl.gyro_steps
        self._wheels_now = impl.wheels_now
        self._wheel_plan = impl.wheel_plan
        self._cmd = np.zeros(nw)
        self._max_torque = np.array(wheels.max_torque, dtype=float).reshape(nw)
        self._gyro_omega_dot = impl.gyro_omega_dot
        self._y = np.zeros(formulas.Y_LEN)
        self._run = np.zeros(formulas.RUN_LEN)
        self._run[12] = self.dt
        self._fr = np.zeros((3, nw))  # applied motor torques, viscous, Coulomb friction
        self._fr[1] = wheels.viscous
        self._fr[2] = wheels.coulomb
        self._now = np.zeros((2, nw))  # wheels_now's output
        self._ri = np.zeros(2, dtype=np.int64)
        self._wh = np.zeros((formulas.WH_ROWS, nw))
        self._wh[5] = wheels.J
        self._wh[6] = wheels.max_speed
        for r in range(3):
            self._wh[7 + r] = [ax[r] for ax in wheels.axes]
        self._iw = np.zeros((2, nw), dtype=np.int64)
        p = np.zeros(formulas.P_LEN)
        p[0:9], p[9:18], p[18:27] = self._I, self._K, self._A
        if self._orbit is not None:
            p[27] = 1.0  # kg: the scaled positions carry 3 μ/r³
            p[36] = 2.0
        elif gravity_gradient is not None:
            gg = gravity_gradient
            p[27:30] = gg.k, gg.n, gg.u0
            p[30:33], p[33:36] = gg.P, gg.Q
            p[36] = 1.0
        p[40] = self.dt
        self._p = p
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
        self._p[37:40] = 0.0
        self.dipole_B = (0.0, 0.0, 0.0)
        self._p[41:45] = 0.0
        self.commanded = [0.0] * self.n
        self.applied = [0.0] * self.n
        self._hw_valid = False  # h_w = Σ J_i Omega_i a_i, carried in _y[7:10]
        self._plan: list[int] | None = None

    @property
    def q(self) -> quat.Quat:
        """Attitude ``q_NB`` (w, x, y, z)."""
        return tuple(self._y[0:4].tolist())  # type: ignore[return-value]

    @q.setter
    def q(self, value: Sequence[float]) -> None:
        self._y[0:4] = value

    @property
    def w(self) -> quat.Vec3:
        """Body rate ``omega_B`` [rad/s]."""
        return tuple(self._y[4:7].tolist())  # type: ignore[return-value]

    @w.setter
    def w(self, value: Sequence[float]) -> None:
        self._y[4:7] = value

    @property
    def applied(self) -> list[float]:
        """Motor torques [N m] applied in the last step (after the limits)."""
        return self._fr[0].tolist()

    @applied.setter
    def applied(self, value: Sequence[float]) -> None:
        self._fr[0] = value

    @property
    def speed_limited(self) -> list[int]:
        """Steps whose motor torque the speed limit cut, per wheel."""
        return self._iw[1].tolist()

    def set_state(self, q_NB: Sequence[float], omega_B: Sequence[float]) -> None:
        """New attitude and body rate; the wheels keep their speeds and angles."""
        self._commit()  # the pending run's Δω is measured against the old rate
        self.q = quat.normalize(q_NB)
        self.w = tuple(float(c) for c in omega_B)

    def set_torque(self, tau_B: Sequence[float]) -> None:
        """Hold the external torque ``tau_B`` [N m, body frame] from the next step on."""
        from .wrench import as_finite_vec3

        self.torque_B = as_finite_vec3(tau_B, "torque")
        self._p[37:40] = self.torque_B

    def set_dipole(self, m_B: Sequence[float]) -> None:
        """Hold the magnetorquers' net dipole ``m_B = Σ m_i a_i`` [A m², body frame] from
        the next step on: every stage then adds ``m_B × B_B``, ``B_B`` = ``field_N`` at
        the step's midpoint rotated with the stage's q (zero: the path is off, no field
        evaluated). A nonzero dipole without a ``field_N`` is refused (ValueError).
        Holding B_N (it turns at ~2 n ≈ 2.3e-3 rad/s) over a 1 ms step costs ~2e-13 of
        the torque's effect, ~1e-10 with the body at 30 °/s (:func:`.formulas.gyro_steps`)."""
        from .wrench import as_finite_vec3

        m = as_finite_vec3(m_B, "dipole")
        on = m != (0.0, 0.0, 0.0)
        if on and self.field_N is None:
            raise ValueError("dipole: the magnetorquers need a magnetic field (field_N)")
        self.dipole_B = m
        self._p[41:44] = m
        self._p[44] = 1.0 if on else 0.0

    @property
    def magnetic_on(self) -> bool:
        """A nonzero dipole is held (the steps evaluate ``field_N``)."""
        return bool(self._p[44] != 0.0)

    def field_midpoints_N(self, step0: int, n: int) -> np.ndarray:
        """``B_N`` [T] (n, 3), C-contiguous, at the midpoints ``t0 + (step0 + k) dt + dt/2``
        of steps ``step0 … step0 + n − 1`` (one vectorised ``field_N`` call); the times
        depend on the step index only, so the values do not depend on how the steps were
        cut into calls. A wrong shape is a ValueError."""
        assert self.field_N is not None
        dt = self.dt
        times = self.t0 + (np.arange(step0, step0 + n, dtype=np.float64) * dt + 0.5 * dt)
        b = np.ascontiguousarray(self.field_N(times), dtype=np.float64)
        if b.shape != (n, 3):
            raise ValueError(f"field_N: expected ({n}, 3) teslas, got shape {b.shape}")
        return b

    def set_motor_commands(self, commanded: Sequence[float]) -> None:
        """Commanded motor torques [N m], wheel order, held (limits apply per step)."""
        self._commit()  # the pending run had the old motor torques
        self.commanded = [float(c) for c in commanded]
        self._plan = None

    def set_wheel_fault(self, i: int, mode: str, value: Sequence[float] = ()) -> None:
        """Wheel ``i``'s fault from the next step: ``derated`` (``max_torque`` becomes
        ``value[0]`` [N m]), ``seized`` (a bearing seizure: a friction torque of constant
        magnitude ``J |Omega| / value[0]`` stops the wheel in ``value[0]`` s; at the step
        it reaches or passes zero the wheel locks to the body: its remaining momentum
        ``J Omega a`` goes into the body rate, ``omega += I⁻¹ J Omega a``, and it stays at
        zero, each step's drift moved into the body the same way, so the total angular
        momentum is unchanged), anything else (``none``): the configured limits. The motor
        command side (off, stuck, no motor torque while seized) is the caller's."""
        self._commit()
        self._plan = None
        self._seized.pop(i, None)
        max_torque, coulomb = self._max_torque_cfg[i], self._coulomb_cfg[i]
        if mode == "derated":
            max_torque = float(value[0])
        elif mode == "seized":
            speed = self.speeds[i]
            if speed == 0.0:
                self._seized[i] = "locked"
            else:
                self._seized[i] = "stopping"
                coulomb += self.wheels.J[i] * abs(speed) / float(value[0])
                self._stop_step[i] = abs(speed) / float(value[0]) * self.dt
        self.wheels.max_torque[i] = max_torque
        self._max_torque[i] = max_torque
        self.gyrostat.cc[i] = coulomb
        self._fr[2][i] = coulomb
        self._friction = (any(self.gyrostat.cv) or any(self.gyrostat.cc)
                          or bool(self._seized))

    def _seize(self, y: Sequence[float], nxt: list[float]) -> None:
        """After a step (``y`` to ``nxt``): a stopping wheel that reached or passed zero
        locks; a locked wheel's speed goes into the body rate (momentum kept)."""
        for i, phase in self._seized.items():
            s0, s1 = y[7 + i], nxt[7 + i]
            if phase == "stopping":
                # stopped: at or through zero, or within a step's deceleration of it (RK4
                # stages straddling zero see the friction turn and stall short of it)
                if not (s0 == 0.0 or (s0 > 0.0) != (s1 > 0.0)
                        or abs(s1) <= self._stop_step[i]):
                    continue
                self._seized[i] = "locked"
                self.gyrostat.cc[i] = self._coulomb_cfg[i]
                self._fr[2][i] = self._coulomb_cfg[i]
            if s1 != 0.0:
                j, a = self.wheels.J[i], self.wheels.axes[i]
                dh = (j * s1 * a[0], j * s1 * a[1], j * s1 * a[2])
                for r in range(3):
                    row = self._I_inv[r]
                    nxt[4 + r] += row[0] * dh[0] + row[1] * dh[1] + row[2] * dh[2]
                nxt[7 + i] = 0.0

    @property
    def seized(self) -> dict[int, str]:
        """Seized wheels: index -> ``stopping`` or ``locked``."""
        return dict(self._seized)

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
        if self._ri[0] == 0:
            return self._wh[0].tolist()
        self._wheels_now(self._y, self._run, self._ri, self._wh, self._now)
        return self._now[0].tolist()

    @speeds.setter
    def speeds(self, value: Sequence[float]) -> None:
        self._wh[0] = [float(v) for v in value]
        self._ri[0] = 0

    @property
    def angles(self) -> list[float]:
        """Wheel angles theta_i [rad, relative to the body] now."""
        if self._ri[0] == 0:
            return self._wh[1].tolist()
        self._wheels_now(self._y, self._run, self._ri, self._wh, self._now)
        return self._now[1].tolist()

    @angles.setter
    def angles(self, value: Sequence[float]) -> None:
        self._wh[1] = [float(v) for v in value]
        self._ri[0] = 0

    def _commit(self) -> None:
        """End the pending run: its wheels become the base state."""
        if self._ri[0] != 0:
            self._wheels_now(self._y, self._run, self._ri, self._wh, self._now)
            self._wh[0:2] = self._now
            self._ri[0] = 0

    @property
    def state(self) -> tuple[quat.Quat, quat.Vec3]:
        y = self._y.tolist()
        return (y[0], y[1], y[2], y[3]), (y[4], y[5], y[6])

    @property
    def q_NB(self) -> quat.Quat:
        return self.q

    @property
    def omega_B(self) -> quat.Vec3:
        return self.w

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
                self._iw[1, i] += 1
            out.append(u)
        return out

    def omega_dot_B(self, _w: Sequence[float] | None = None) -> quat.Vec3:
        """``ω̇_B`` [rad/s²] now (``_w``, the state's rate, is ignored), with the held
        torques of the last step (the motor torques applied in it) and the sources at this
        time (the equations of :meth:`Gyrostat.derivative`: :func:`.formulas.gyro_omega_dot`)."""
        tx, ty, tz = self.torque_B
        if self.sources:
            q, w = self.state
            for src in self.sources:
                sx, sy, sz = src.torque_B(self.t, q, w)
                tx, ty, tz = tx + sx, ty + sy, tz + sz
        if self._orbit is not None:  # (gyro_omega_dot has the circular closed form only)
            q = self.q
            rx, ry, rz = self._orbit.scaled_N(np.array([self.t]))[0].tolist()
            sx, sy, sz = formulas.gravity_gradient_torque(q[0], q[1], q[2], q[3], rx, ry, rz,
                                                          self._I, 1.0)
            tx, ty, tz = tx + sx, ty + sy, tz + sz
        if self.magnetic_on:  # the field now (not a step's held midpoint value)
            b = np.asarray(self.field_N(np.array([self.t])), dtype=np.float64)  # type: ignore[misc]
            bx, by, bz = b.reshape(3).tolist()
            q = self.q
            mx, my, mz = self.dipole_B
            sx, sy, sz = formulas.magnetic_torque(q[0], q[1], q[2], q[3], bx, by, bz,
                                                  mx, my, mz)
            tx, ty, tz = tx + sx, ty + sy, tz + sz
        dx, dy, dz = self._gyro_omega_dot(tx, ty, tz, self.t, self._y, self._run, self._ri,
                                          self._wh, self._p, self._fr)
        return (float(dx), float(dy), float(dz))  # (floats also when interpreted)

    def _all_sources(self) -> list[TorqueSource]:
        srcs = list(self.sources)
        if self._orbit is not None:
            srcs.append(_OrbitGGSource(self._orbit, self._I))
        elif self.gg is not None:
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
        mag = None
        if self.magnetic_on:  # B_N held over each step at its midpoint, as the fused step
            mag = _HeldFieldSource(self.dipole_B)
            srcs.append(mag)
        limit_sq = self.max_angular_velocity * self.max_angular_velocity
        dt, nw = self.dt, self.n
        self._commit()
        y = [*self.q, *self.w, *self.speeds, *self.angles]
        bn = self._bn_off
        for i in range(n):
            if mag is not None:
                if i % FIELD_CHUNK == 0:
                    bn = self.field_midpoints_N(self.steps + i, min(n - i, FIELD_CHUNK))
                mag.b_N = bn[i % FIELD_CHUNK].tolist()
            self.speeds = y[7:7 + nw]
            u = self._limits()
            f = self.gyrostat.derivative(u, self.torque_B, srcs)
            nxt = stepper(f, self.t0 + (self.steps + i) * dt, y, dt)
            if not (nxt[4] * nxt[4] + nxt[5] * nxt[5] + nxt[6] * nxt[6] <= limit_sq
                    and math.isfinite(sum(nxt))):
                self._refuse(nxt[4:7])
                self._store(y, i)
                return i
            if self._seized:
                self._seize(y, nxt)
            self.applied = u
            y = nxt
        self._store(y, n)
        return n

    def _store(self, y: Sequence[float], done: int) -> None:
        nw = self.n
        self._hw_valid = False
        self.q = (y[0], y[1], y[2], y[3])
        self.w = (y[4], y[5], y[6])
        self.speeds = list(y[7:7 + nw])
        self.angles = list(y[7 + nw:7 + 2 * nw])
        self.steps += done

    def _step_fused(self, n: int) -> int:  # the hot loop
        """RK4 steps, no friction, in one call of the compiled
        :func:`.formulas.gyro_steps`; the held commands' plan made here when they change."""
        if not self._hw_valid:
            self._y[7:10] = self.gyrostat.momentum_B((0.0, 0.0, 0.0), self.speeds)
            self._hw_valid = True
        clipping = self._plan
        if clipping is None:
            clipping = self._plan = self._make_plan()
        limit = self.max_angular_velocity
        mag, orb = self.magnetic_on, self._orbit is not None
        if not (mag or orb):
            return self._fused_call(int(n), float(limit * limit), self._bn_off,
                                    self._rn_off, clipping)
        total = 0
        while total < n:  # the field / the orbit for a chunk, one vectorised call each
            c = min(int(n) - total, FIELD_CHUNK)
            bn = self.field_midpoints_N(self.steps, c) if mag else self._bn_off
            rn = self.orbit_stages_N(self.steps, c) if orb else self._rn_off
            done = self._fused_call(c, float(limit * limit), bn, rn, clipping)
            total += done
            if done < c:
                break
        return total

    def orbit_stages_N(self, step0: int, n: int) -> np.ndarray:
        """The orbit's scaled positions (:meth:`OrbitGravityGradient.scaled_N`) at the
        stage times of steps ``step0 … step0 + n − 1`` as ``gyro_steps``' ``rn`` (n, 9):
        ``t_k = t0 + k dt``, ``t_k + dt/2``, ``t_(k+1)`` (2n + 1 positions, one call)."""
        assert self._orbit is not None
        dt = self.dt
        k = np.arange(step0, step0 + n + 1, dtype=np.float64)
        times = np.empty(2 * n + 1)
        times[0::2] = self.t0 + k * dt
        times[1::2] = self.t0 + (k[:-1] * dt + 0.5 * dt)
        s = self._orbit.scaled_N(times)
        rn = np.empty((n, formulas.RN_COLS))
        rn[:, 0:3] = s[0:-1:2]
        rn[:, 3:6] = s[1::2]
        rn[:, 6:9] = s[2::2]
        return rn

    def _fused_call(self, n: int, limit_sq: float, bn: np.ndarray, rn: np.ndarray,
                    clipping: list[int]) -> int:
        done, rx, ry, rz = self._gyro_steps(n, self.steps, limit_sq, self._y, self._run,
                                            self._ri, self._wh, self._iw, self._p, bn, rn)
        for i in clipping:
            self.clipped[i] += done
        if done and self._ri[1]:
            self._fr[0] = self._wh[2]
        self.steps += done
        if done < n:
            self._refuse((rx, ry, rz))
        return done

    def _make_plan(self) -> list[int]:
        """The held commands' plan for every fused step (:func:`.formulas.wheel_plan`:
        clipped, watched, and without a watch the motor torques); returns the wheels whose
        command is clipped. Made with no pending run (a new command ends it)."""
        self._cmd[:] = self.commanded
        self._wheel_plan(self._cmd, self._max_torque, self._wh, self._iw, self._run,
                         self._ri)
        clipped = self._wh[4].tolist()
        return [i for i, c in enumerate(self.commanded) if clipped[i] != c]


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


class _HeldFieldSource:
    """The magnetorquers' ``m_B × B_B`` for the general path: ``b_N`` (B_N [T]) set per
    step (its midpoint value), rotated with each stage's q (:func:`.formulas.magnetic_torque`)."""

    name = "magnetorquers"

    def __init__(self, m_B: Sequence[float]) -> None:
        self.m = tuple(float(c) for c in m_B)
        self.b_N = [0.0, 0.0, 0.0]

    def torque_B(self, t_s: float, q_NB: Sequence[float], omega_B: Sequence[float]
                 ) -> tuple[float, float, float]:
        bx, by, bz = self.b_N
        mx, my, mz = self.m
        return formulas.magnetic_torque(q_NB[0], q_NB[1], q_NB[2], q_NB[3], bx, by, bz,
                                        mx, my, mz)


class _OrbitGGSource:
    """:class:`OrbitGravityGradient` as a :class:`TorqueSource` (general path: the
    position at each stage's own time, one call a stage)."""

    name = "gravity_gradient"

    def __init__(self, orbit: OrbitGravityGradient, mi: tuple[float, ...]) -> None:
        self.orbit, self.mi = orbit, mi

    def torque_B(self, t_s: float, q_NB: Sequence[float], omega_B: Sequence[float]
                 ) -> tuple[float, float, float]:
        rx, ry, rz = self.orbit.scaled_N(np.array([t_s]))[0].tolist()
        return formulas.gravity_gradient_torque(q_NB[0], q_NB[1], q_NB[2], q_NB[3],
                                                rx, ry, rz, self.mi, 1.0)
