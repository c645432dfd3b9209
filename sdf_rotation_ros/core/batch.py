"""Many independent rigid bodies propagated at once with numpy (no ROS import).

Same equations and schemes as :mod:`.dynamics` / :mod:`.integrators`, vectorised over N
bodies and written in each body frame B with the full tensor (no principal axes):

    omega_dot_B = I_B⁻¹ (tau_B − omega_B × I_B omega_B),    q_dot = ½ q_NB ⊗ (0, omega_B)

Arrays: ``q_NB`` (N, 4) scalar first (w, x, y, z), body → inertial; ``omega_B`` (N, 3)
[rad/s]; ``tau_B`` (N, 3) [N m, body frame, about the CoM]; ``I_B`` (N, 3, 3) [kg m²].
The torque is held over each step (zero-order hold) and ``q`` is renormalised at the end
of every step, as in the single-body :class:`~.propagator.Propagator`. Worth it for many
bodies: numpy's per-call overhead is paid once per step for the whole batch.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .inertia import Inertia, InertiaError

FloatArray = NDArray[np.float64]
# (q_NB, omega_B) -> (q_dot, omega_dot_B), all (N, 4) / (N, 3).
BatchDerivative = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]


def quaternion_rate(q_NB: FloatArray, omega_B: FloatArray) -> FloatArray:
    """``½ q_NB ⊗ (0, omega_B)`` row by row: (N, 4) from (N, 4) and (N, 3) [rad/s]."""
    qw, qx, qy, qz = q_NB[:, 0], q_NB[:, 1], q_NB[:, 2], q_NB[:, 3]
    hx, hy, hz = 0.5 * omega_B[:, 0], 0.5 * omega_B[:, 1], 0.5 * omega_B[:, 2]
    out = np.empty_like(q_NB)
    out[:, 0] = -qx * hx - qy * hy - qz * hz
    out[:, 1] = qw * hx + qy * hz - qz * hy
    out[:, 2] = qw * hy - qx * hz + qz * hx
    out[:, 3] = qw * hz + qx * hy - qy * hx
    return out


def validate_inertia(inertia_B: ArrayLike, n: int | None = None) -> FloatArray:
    """Checked (N, 3, 3) inertia tensors [kg m²]; a (3, 3) is shared by all ``n`` bodies.

    Each tensor goes through :meth:`.inertia.Inertia.from_matrix` (finite, symmetric,
    positive definite, triangle inequality): one rule for single bodies and batches.
    """
    m = np.array(inertia_B, dtype=float)
    shared = m.shape == (3, 3) and n is not None
    if shared:
        m = np.broadcast_to(m, (n, 3, 3)).copy()
    if m.ndim != 3 or m.shape[1:] != (3, 3) or (n is not None and m.shape[0] != n):
        want = f"({n}, 3, 3)" if n is not None else "(N, 3, 3)"
        raise InertiaError(f"inertia must have shape {want} or (3, 3), got {m.shape}")
    for i in range(1 if shared else m.shape[0]):
        try:
            m[i] = Inertia.from_matrix(m[i]).matrix
        except InertiaError as exc:
            raise InertiaError(f"inertia of body {i}: {exc}") from None
    if shared:
        m[:] = m[0]
    return m


def make_batch_derivative(
    inertia_B: FloatArray, inertia_inv_B: FloatArray, tau_B: FloatArray
) -> BatchDerivative:
    """Euler's equation and kinematics for all bodies, with ``tau_B`` (N, 3) [N m] held."""

    def f(q_NB: FloatArray, omega_B: FloatArray) -> tuple[FloatArray, FloatArray]:
        h_B = np.einsum("nij,nj->ni", inertia_B, omega_B)
        g_B = tau_B - np.cross(omega_B, h_B)
        return quaternion_rate(q_NB, omega_B), np.einsum("nij,nj->ni", inertia_inv_B, g_B)

    return f


def _normalized(q: FloatArray) -> FloatArray:
    return q / np.sqrt(np.einsum("ni,ni->n", q, q))[:, None]


def euler_step(
    f: BatchDerivative, q_NB: FloatArray, omega_B: FloatArray, dt: float
) -> tuple[FloatArray, FloatArray]:
    """Explicit Euler: derivatives at the step start, then ``q ← q / ‖q‖``."""
    dq, dw = f(q_NB, omega_B)
    return _normalized(q_NB + dt * dq), omega_B + dt * dw


def rk4_step(
    f: BatchDerivative, q_NB: FloatArray, omega_B: FloatArray, dt: float
) -> tuple[FloatArray, FloatArray]:
    """Classical RK4 over (q, ω), then ``q ← q / ‖q‖``."""
    h2 = 0.5 * dt
    aq, aw = f(q_NB, omega_B)
    bq, bw = f(q_NB + h2 * aq, omega_B + h2 * aw)
    cq, cw = f(q_NB + h2 * bq, omega_B + h2 * bw)
    dq, dw = f(q_NB + dt * cq, omega_B + dt * cw)
    h6 = dt / 6.0
    q = q_NB + h6 * (aq + 2.0 * (bq + cq) + dq)
    return _normalized(q), omega_B + h6 * (aw + 2.0 * (bw + cw) + dw)


BATCH_INTEGRATORS = {"euler": euler_step, "rk4": rk4_step}


class BatchPropagator:
    """Propagates N independent bodies: ``q_NB`` (N, 4) and ``omega_B`` (N, 3) [rad/s].

    ``inertia_B`` is (N, 3, 3) [kg m², body frame, about each CoM], or one (3, 3) for
    all. Time is ``t0 + steps · dt`` [s]; the torques ``tau_B`` (N, 3) [N m, body frame]
    are held until replaced (zero at the start).
    """

    def __init__(
        self,
        inertia_B: ArrayLike,
        q0_NB: ArrayLike,
        omega0_B: ArrayLike,
        dt: float = 0.01,
        integrator: str = "rk4",
        t0: float = 0.0,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        try:
            self._advance = BATCH_INTEGRATORS[integrator]
        except (KeyError, TypeError):
            known = ", ".join(sorted(BATCH_INTEGRATORS))
            raise ValueError(f"unknown integrator {integrator!r} (known: {known})") from None
        self.integrator = integrator
        q0 = np.array(q0_NB, dtype=float)
        if q0.ndim != 2 or q0.shape[1] != 4:
            raise ValueError(f"q0_NB must have shape (N, 4), got {q0.shape}")
        self.n = q0.shape[0]
        norm = np.linalg.norm(q0, axis=1)
        if not (np.all(np.isfinite(norm)) and np.all(norm >= 1e-12)):
            raise ValueError("every q0_NB must be finite with a non-zero norm")
        self._q0 = q0 / norm[:, None]
        self._w0 = self._vec3(omega0_B, "omega0_B")
        self.inertia_B = validate_inertia(inertia_B, self.n)
        self.inertia_inv_B = np.linalg.inv(self.inertia_B)
        self.dt = float(dt)
        self.t0 = float(t0)
        self.reset()

    def _vec3(self, v: ArrayLike, what: str) -> FloatArray:
        a = np.array(v, dtype=float)
        if a.shape == (3,):
            a = np.broadcast_to(a, (self.n, 3)).copy()
        if a.shape != (self.n, 3):
            raise ValueError(f"{what} must have shape ({self.n}, 3) or (3,), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{what} is not finite")
        return a

    def reset(self) -> None:
        """Back to the initial states at ``t0``; the held torques go to zero."""
        self.steps = 0
        self._q = self._q0.copy()
        self._w = self._w0.copy()
        self.set_torque(np.zeros((self.n, 3)))

    def set_torque(self, tau_B: ArrayLike) -> None:
        """Hold ``tau_B`` (N, 3) or (3,) [N m, body frame] from the next step on."""
        self.torque_B = self._vec3(tau_B, "torque")
        self._f = make_batch_derivative(self.inertia_B, self.inertia_inv_B, self.torque_B)

    def step(self, n: int = 1) -> None:
        """Advance every body ``n`` steps of ``dt`` with the held torques."""
        f, advance, dt = self._f, self._advance, self.dt
        q, w = self._q, self._w
        for _ in range(n):
            q, w = advance(f, q, w, dt)
        self._q, self._w = q, w
        self.steps += n

    @property
    def t(self) -> float:
        """Simulation time [s]."""
        return self.t0 + self.steps * self.dt

    @property
    def q_NB(self) -> FloatArray:
        """Attitudes (N, 4), body → inertial, scalar first (a copy)."""
        return self._q.copy()

    @property
    def omega_B(self) -> FloatArray:
        """Body rates relative to inertial (N, 3), body frame [rad/s] (a copy)."""
        return self._w.copy()
