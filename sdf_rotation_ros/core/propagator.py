"""Propagator: time, attitude and rate of one rigid body, stepped with a held torque."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from . import quaternion as quat
from .compiled import steppers
from .dynamics import RigidBody
from .inertia import Inertia
from .integrators import RK4, Integrator, get_integrator
from .wrench import ZERO, as_finite_vec3


class Propagator:
    """Propagates ``q_NB`` (body → inertial, scalar first) and ``omega_B`` [rad/s].

    Time is ``t0 + steps · dt`` (an integer count, so it never accumulates rounding).
    The net torque ``tau_B`` [N m, body frame, about the CoM] is held until replaced.
    ``max_angular_velocity`` [rad/s] is the state envelope: a step whose result would have
    ``‖omega_B‖`` above it, or not finite, is not taken (see :meth:`step`).
    After a reset or :meth:`set_state`, :attr:`state` is the state as given, bit for bit,
    until a step moves it (the integration state lives in principal axes, and the round trip
    back to the body frame would change the last bits, e.g. the identity to a 2.8e-17 x).
    """

    def __init__(
        self,
        inertia: Inertia,
        q0_NB: Sequence[float] = quat.IDENTITY,
        omega0_B: Sequence[float] = ZERO,
        dt: float = 0.01,
        integrator: str | Integrator = "rk4",
        t0: float = 0.0,
        max_angular_velocity: float = math.inf,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        self.body = RigidBody(inertia)
        self.dt = float(dt)
        self.t0 = float(t0)
        self.integrator = get_integrator(integrator) if isinstance(integrator, str) else integrator
        self._q0 = quat.normalize(q0_NB)
        self._w0 = as_finite_vec3(omega0_B, "initial angular velocity")
        self.max_angular_velocity = float(max_angular_velocity)
        self.refused_omega = math.nan  # ‖omega_B‖ of the last step refused by the envelope
        self._rigid_steps = steppers().rigid_steps
        self._rigid_runs = steppers().rigid_runs
        self.reset()

    def reset(self) -> None:
        """Back to the initial state at ``t0``; the held torque goes to zero."""
        self.steps = 0
        self._set(self._q0, self._w0)
        self.set_torque(ZERO)

    def set_state(self, q_NB: Sequence[float], omega_B: Sequence[float]) -> None:
        """Replace attitude (w, x, y, z, normalised) and ``omega_B`` [rad/s]; time goes on."""
        q = quat.normalize(q_NB)
        w = as_finite_vec3(omega_B, "angular velocity")
        self._set(q, w)

    def _set(self, q_NB: quat.Quat, omega_B: quat.Vec3) -> None:
        self._y = self._y_set = self.body.to_internal(q_NB, omega_B)
        self._as_set: tuple[quat.Quat, quat.Vec3] | None = (q_NB, omega_B)

    def set_torque(self, tau_B: Sequence[float]) -> None:
        """Hold ``tau_B`` [N m, body frame] from the next step on; refuses non-finite values."""
        self.torque_B = as_finite_vec3(tau_B, "torque")
        self._u = self.body.input_from_torque(self.torque_B)

    def step(self, n: int = 1) -> int:
        """Advance up to ``n`` steps of ``dt`` with the held torque; returns the steps taken.

        Fewer than ``n`` only when the next step would leave the envelope (``‖omega_B‖`` above
        ``max_angular_velocity`` or not finite): the state stays at the last good step and
        :attr:`refused_omega` says what the refused step would have given.
        """
        u1, u2, u3 = self._u
        dt = self.dt
        y = self._y
        limit_sq = self.max_angular_velocity * self.max_angular_velocity
        if self.integrator.name == "rk4" and type(self.integrator) is RK4:
            # the compiled loop (core/formulas.py): RK4 on the principal derivative
            k1, k2, k3 = self.body.euler_coefficients
            done, y, refused = self._rigid_steps(int(n), y, float(u1), float(u2),
                                                 float(u3), k1, k2, k3, dt,
                                                 float(limit_sq))
            self._y = y
            self.steps += done
            if done < n:
                self.refused_omega = math.hypot(refused[0], refused[1], refused[2])
            self._moved()
            return done
        f = self.body.derivative
        advance = self.integrator.step
        for i in range(n):
            nxt = advance(f, y, u1, u2, u3, dt)
            # the principal-axes rate has the body rate's norm; NaN fails the comparison too
            if not nxt[4] * nxt[4] + nxt[5] * nxt[5] + nxt[6] * nxt[6] <= limit_sq:
                self.refused_omega = math.hypot(nxt[4], nxt[5], nxt[6])
                self._y = y
                self.steps += i
                self._moved()
                return i
            y = nxt
        self._y = y
        self.steps += n
        self._moved()
        return n

    def step_runs(self, m: int, every: int) -> tuple[int, list[tuple[quat.Quat, quat.Vec3]]]:
        """``m`` runs of ``every`` steps in one compiled call (RK4 only: with another
        integrator, :meth:`step` run by run): the steps taken and ``(q_NB, omega_B)`` after
        each run taken whole; the same bits as :meth:`step` run by run. A refused step ends
        it as in :meth:`step` (the state at the last good step)."""
        if not (self.integrator.name == "rk4" and type(self.integrator) is RK4):
            done, states = 0, []
            for _ in range(m):
                k = self.step(every)
                done += k
                if k < every:
                    break
                states.append(self.state)
            return done, states
        u1, u2, u3 = self._u
        k1, k2, k3 = self.body.euler_coefficients
        rows = np.empty((m, 7))
        as_set, y_set = self._as_set, self._y_set  # a run that left the state as given
        limit_sq = self.max_angular_velocity * self.max_angular_velocity
        done, y, refused = self._rigid_runs(int(m), int(every), self._y, float(u1),
                                            float(u2), float(u3), k1, k2, k3, self.dt,
                                            float(limit_sq), rows)
        self._y = y
        self.steps += done
        if done < m * every:
            self.refused_omega = math.hypot(refused[0], refused[1], refused[2])
        self._moved()
        rows = rows[:done // every]
        # from_internal's arithmetic on the columns: numpy's elementwise operations round
        # each as Python's float operations do, in the same order, so the bits are the same
        q_cols, w_cols = self.body.from_internal(tuple(rows.T))
        qs = zip(*(c.tolist() for c in q_cols), strict=True)
        ws = zip(*(c.tolist() for c in w_cols), strict=True)
        states = list(zip(qs, ws, strict=True))
        if as_set is not None:  # rows still at the state as given (at rest) are that state
            for i in np.flatnonzero((rows == np.array(y_set)).all(axis=1)).tolist():
                states[i] = as_set
        return done, states

    def _moved(self) -> None:
        # steps that left the integration state as it was (at rest) leave the given state
        if self._as_set is not None and self._y != self._y_set:
            self._as_set = None

    @property
    def t(self) -> float:
        """Simulation time [s]."""
        return self.t0 + self.steps * self.dt

    @property
    def state(self) -> tuple[quat.Quat, quat.Vec3]:
        """``(q_NB, omega_B)``: attitude (w, x, y, z) and body rate [rad/s]."""
        if self._as_set is not None:
            return self._as_set
        return self.body.from_internal(self._y)

    @property
    def q_NB(self) -> quat.Quat:
        """Attitude, body → inertial, scalar first (w, x, y, z)."""
        return self.state[0]

    @property
    def omega_B(self) -> quat.Vec3:
        """Angular velocity of the body relative to inertial, body frame [rad/s]."""
        return self.state[1]

    def kinetic_energy(self) -> float:
        """``½ ωᵀ I ω`` [J]."""
        w = self.omega_B
        h = self.body.inertia.times(w)
        return 0.5 * (h[0] * w[0] + h[1] * w[1] + h[2] * w[2])

    def angular_momentum_N(self) -> quat.Vec3:
        """Inertial angular momentum ``q ⊗ (I ω) ⊗ q*`` [N m s]."""
        q, w = self.state
        return quat.rotate_body_to_inertial(q, self.body.inertia.times(w))

    def norm_error(self) -> float:
        """``‖q‖ − 1`` of the integration state, after the last step."""
        return quat.norm(self._y[:4]) - 1.0
