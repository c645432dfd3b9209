"""Fixed-step integrators over the joint state ``(q, omega_B)``, chosen by name.

Each scheme only sees a derivative ``f(y, u)`` of :mod:`.dynamics` (any function of that
shape), with the input ``u`` held over the step (zero-order hold of the torque), so adding
a scheme never touches the dynamics or the torque code. Every scheme
renormalises ``q`` at the end of its step (part of the scheme, as in the framework).
"""

from __future__ import annotations

import math
from typing import Protocol

from .dynamics import Derivative, State


class Integrator(Protocol):
    """One step of size ``dt`` [s] from ``y`` with the input ``u`` held constant."""

    name: str
    order: int

    def step(
        self, f: Derivative, y: State, u1: float, u2: float, u3: float, dt: float
    ) -> State: ...


class ExplicitEuler:
    """The framework's baseline: ω and q advanced with the derivatives at the step start."""

    name = "euler"
    order = 1

    @staticmethod
    def step(f: Derivative, y: State, u1: float, u2: float, u3: float, dt: float) -> State:
        qw, qx, qy, qz, wx, wy, wz = y
        dqw, dqx, dqy, dqz, dwx, dwy, dwz = f(qw, qx, qy, qz, wx, wy, wz, u1, u2, u3)
        qw += dt * dqw
        qx += dt * dqx
        qy += dt * dqy
        qz += dt * dqz
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        return (qw * n, qx * n, qy * n, qz * n, wx + dt * dwx, wy + dt * dwy, wz + dt * dwz)


class RK4:
    """Classical fourth-order Runge–Kutta over (q, ω), then ``q ← q / ‖q‖``."""

    name = "rk4"
    order = 4

    @staticmethod
    def step(f: Derivative, y: State, u1: float, u2: float, u3: float, dt: float) -> State:
        qw, qx, qy, qz, wx, wy, wz = y
        h2 = 0.5 * dt
        a0, a1, a2, a3, a4, a5, a6 = f(qw, qx, qy, qz, wx, wy, wz, u1, u2, u3)
        b0, b1, b2, b3, b4, b5, b6 = f(
            qw + h2 * a0, qx + h2 * a1, qy + h2 * a2, qz + h2 * a3,
            wx + h2 * a4, wy + h2 * a5, wz + h2 * a6, u1, u2, u3,
        )
        c0, c1, c2, c3, c4, c5, c6 = f(
            qw + h2 * b0, qx + h2 * b1, qy + h2 * b2, qz + h2 * b3,
            wx + h2 * b4, wy + h2 * b5, wz + h2 * b6, u1, u2, u3,
        )
        d0, d1, d2, d3, d4, d5, d6 = f(
            qw + dt * c0, qx + dt * c1, qy + dt * c2, qz + dt * c3,
            wx + dt * c4, wy + dt * c5, wz + dt * c6, u1, u2, u3,
        )
        h6 = dt / 6.0
        qw += h6 * (a0 + 2.0 * (b0 + c0) + d0)
        qx += h6 * (a1 + 2.0 * (b1 + c1) + d1)
        qy += h6 * (a2 + 2.0 * (b2 + c2) + d2)
        qz += h6 * (a3 + 2.0 * (b3 + c3) + d3)
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        return (
            qw * n, qx * n, qy * n, qz * n,
            wx + h6 * (a4 + 2.0 * (b4 + c4) + d4),
            wy + h6 * (a5 + 2.0 * (b5 + c5) + d5),
            wz + h6 * (a6 + 2.0 * (b6 + c6) + d6),
        )


INTEGRATORS: dict[str, Integrator] = {"euler": ExplicitEuler(), "rk4": RK4()}


def get_integrator(name: str) -> Integrator:
    """The integrator called ``name``; ``ValueError`` listing the known names otherwise."""
    try:
        return INTEGRATORS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(INTEGRATORS))
        raise ValueError(f"unknown integrator {name!r} (known: {known})") from None
