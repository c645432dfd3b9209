"""Rigid-body rotational dynamics: Euler's equation and quaternion kinematics.

    omega_dot_B = I_B⁻¹ (tau_B − omega_B × I_B omega_B),    q_dot = ½ q ⊗ (0, omega_B)

:func:`make_body_derivative` is that equation as written, in the body frame with the full
tensor. :class:`RigidBody` integrates the same equation in the body's principal axes P
(``I_B = R_BP diag(I_P) R_BPᵀ``), where the gyroscopic term costs three products instead
of thirty: a constant linear change of variables, which Euler and RK4 commute with, so
the schemes are unchanged. With a diagonal ``I_B``, P is B and nothing is transformed.

Integration state ``y = (qw, qx, qy, qz, wx, wy, wz)`` of ``q_NP`` (P → inertial N,
scalar first) and ``omega_P`` [rad/s]; input ``u = I_P⁻¹ tau_P`` [rad/s²], held over a step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from . import quaternion as quat
from .inertia import Inertia

State = tuple[float, float, float, float, float, float, float]
# f(qw, qx, qy, qz, wx, wy, wz, u1, u2, u3) -> d/dt of the 7 state components.
Derivative = Callable[
    [float, float, float, float, float, float, float, float, float, float], State
]


def make_body_derivative(inertia: Inertia) -> Derivative:
    """The equations as written: state ``(q_NB, omega_B)``, input ``tau_B`` [N m]."""
    (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = inertia.matrix
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = inertia.inverse

    def f(
        qw: float, qx: float, qy: float, qz: float,
        wx: float, wy: float, wz: float,
        tx: float, ty: float, tz: float,
    ) -> State:
        hx = i00 * wx + i01 * wy + i02 * wz
        hy = i10 * wx + i11 * wy + i12 * wz
        hz = i20 * wx + i21 * wy + i22 * wz
        gx = tx - (wy * hz - wz * hy)
        gy = ty - (wz * hx - wx * hz)
        gz = tz - (wx * hy - wy * hx)
        return (
            *_quaternion_rate(qw, qx, qy, qz, wx, wy, wz),
            j00 * gx + j01 * gy + j02 * gz,
            j10 * gx + j11 * gy + j12 * gz,
            j20 * gx + j21 * gy + j22 * gz,
        )

    return f


def make_principal_derivative(i1: float, i2: float, i3: float) -> Derivative:
    """Euler's equation in principal axes: ``ω̇1 = u1 + (I2 − I3)/I1 ω2 ω3`` and cyclic."""
    k1 = (i2 - i3) / i1
    k2 = (i3 - i1) / i2
    k3 = (i1 - i2) / i3

    def f(
        qw: float, qx: float, qy: float, qz: float,
        wx: float, wy: float, wz: float,
        u1: float, u2: float, u3: float,
    ) -> State:
        # The hot path: _quaternion_rate written out, a call per stage costs ~8 % of a step.
        hx = 0.5 * wx
        hy = 0.5 * wy
        hz = 0.5 * wz
        return (
            -qx * hx - qy * hy - qz * hz,
            qw * hx + qy * hz - qz * hy,
            qw * hy - qx * hz + qz * hx,
            qw * hz + qx * hy - qy * hx,
            u1 + k1 * wy * wz,
            u2 + k2 * wz * wx,
            u3 + k3 * wx * wy,
        )

    return f


def _quaternion_rate(
    qw: float, qx: float, qy: float, qz: float, wx: float, wy: float, wz: float
) -> tuple[float, float, float, float]:
    hx = 0.5 * wx
    hy = 0.5 * wy
    hz = 0.5 * wz
    return (
        -qx * hx - qy * hy - qz * hz,
        qw * hx + qy * hz - qz * hy,
        qw * hy - qx * hz + qz * hx,
        qw * hz + qx * hy - qy * hx,
    )


class RigidBody:
    """One rigid body's dynamics in its principal axes, with the body-frame conversions."""

    def __init__(self, inertia: Inertia) -> None:
        self.inertia = inertia
        if inertia.is_diagonal:
            m = inertia.matrix
            self.q_BP: quat.Quat | None = None
            moments = (m[0][0], m[1][1], m[2][2])
        else:
            eig, vec = np.linalg.eigh(np.array(inertia.matrix))
            if np.linalg.det(vec) < 0.0:
                vec[:, 2] = -vec[:, 2]  # a proper rotation, not a reflection
            self.q_BP = quat.from_rotation_matrix(vec.tolist())
            moments = tuple(float(e) for e in eig)
        self.moments_P: tuple[float, float, float] = moments  # type: ignore[assignment]
        self.derivative: Derivative = make_principal_derivative(*moments)
        i1, i2, i3 = (float(v) for v in moments)
        # make_principal_derivative's k (the compiled loop of core/formulas.py takes them)
        self.euler_coefficients = ((i2 - i3) / i1, (i3 - i1) / i2, (i1 - i2) / i3)

    def to_internal(self, q_NB: Sequence[float], omega_B: Sequence[float]) -> State:
        """``(q_NB, omega_B)`` → integration state ``(q_NP, omega_P)``."""
        if self.q_BP is None:
            return (*quat.as_quat(q_NB), float(omega_B[0]), float(omega_B[1]), float(omega_B[2]))
        q_NP = quat.multiply(q_NB, self.q_BP)
        return (*q_NP, *quat.rotate_inertial_to_body(self.q_BP, omega_B))

    def from_internal(self, y: State) -> tuple[quat.Quat, quat.Vec3]:
        """Integration state → ``(q_NB, omega_B)``."""
        if self.q_BP is None:
            return (y[0], y[1], y[2], y[3]), (y[4], y[5], y[6])
        q_NB = quat.multiply(y[:4], quat.conjugate(self.q_BP))
        return q_NB, quat.rotate_body_to_inertial(self.q_BP, y[4:])

    def input_from_torque(self, tau_B: Sequence[float]) -> tuple[float, float, float]:
        """``u = I_P⁻¹ tau_P`` [rad/s²] from the net torque ``tau_B`` [N m, body frame]."""
        tau_P = tau_B if self.q_BP is None else quat.rotate_inertial_to_body(self.q_BP, tau_B)
        i1, i2, i3 = self.moments_P
        return (tau_P[0] / i1, tau_P[1] / i2, tau_P[2] / i3)
