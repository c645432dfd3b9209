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
