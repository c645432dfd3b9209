"""A circular Keplerian orbit: position in the inertial frame and the LVLH frame.

Inputs (constant): radius ``R`` [m], gravitational parameter ``mu`` [m^3/s^2], inclination
``i``, right ascension of the ascending node ``raan`` (Ω) and argument of latitude ``u0``
at ``t = 0`` [rad]. Output: ``r_N(t)`` [m] with the argument of latitude ``u = u0 + n t``,
``n = sqrt(mu / R^3)``::

    r_N = R (cos u cos Ω − sin u cos i sin Ω,  cos u sin Ω + sin u cos i cos Ω,  sin u sin i)

LVLH (local vertical, local horizontal) frame L: ``z_L`` to nadir (``−r̂``), ``y_L`` against
the orbit normal (``−ĥ``, ``h = r × v``), ``x_L = y_L × z_L`` (along the velocity on a
circular orbit). L turns about ``y_L`` at ``−n``: ``omega_LN_L = (0, −n, 0)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import quaternion as quat

EARTH_MU = 3.986004418e14  # m^3/s^2 (WGS 84 / IERS)


@dataclass(frozen=True)
class CircularOrbit:
    """Circular orbit of radius ``radius`` [m] about a body of parameter ``mu`` [m^3/s^2]."""

    radius: float
    mu: float = EARTH_MU
    inclination: float = 0.0
    raan: float = 0.0
    u0: float = 0.0

    def __post_init__(self) -> None:
        for name in ("radius", "mu"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"orbit {name} must be a finite number > 0, got {v!r}")
        for name in ("inclination", "raan", "u0"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"orbit {name} must be finite")
        if not math.isfinite(self.mean_motion) or self.mean_motion == 0.0:
            raise ValueError(f"orbit mean motion sqrt(mu / R^3) is not usable: "
                             f"mu = {self.mu!r}, R = {self.radius!r}")

    @property
    def mean_motion(self) -> float:
        """``n = sqrt(mu / R^3)`` [rad/s]."""
        return math.sqrt(self.mu / self.radius) / self.radius

    @property
    def period(self) -> float:
        """Orbital period ``2π / n`` [s]."""
        return 2.0 * math.pi / self.mean_motion

    def argument_of_latitude(self, t_s: float) -> float:
        """``u(t) = u0 + n t`` [rad]."""
        return self.u0 + self.mean_motion * t_s

    def _axes(self, t_s: float) -> tuple[quat.Vec3, quat.Vec3, quat.Vec3]:
        """Unit radial, along-track and orbit-normal vectors, inertial frame."""
        u = self.argument_of_latitude(t_s)
        cu, su = math.cos(u), math.sin(u)
        ci, si = math.cos(self.inclination), math.sin(self.inclination)
        co, so = math.cos(self.raan), math.sin(self.raan)
        r_hat = (cu * co - su * ci * so, cu * so + su * ci * co, su * si)
        v_hat = (-su * co - cu * ci * so, -su * so + cu * ci * co, cu * si)
        h_hat = (si * so, -si * co, ci)
        return r_hat, v_hat, h_hat

    def position_N(self, t_s: float) -> quat.Vec3:
        """Position ``r_N(t)`` [m], inertial frame."""
        r_hat = self._axes(t_s)[0]
        return (self.radius * r_hat[0], self.radius * r_hat[1], self.radius * r_hat[2])

    def positions_N(self, t_s: np.ndarray) -> np.ndarray:
        """Positions ``r_N`` (n, 3) [m] at an array of times ``t_s`` [s] (vectorised
        ``position_N``; equal to it to rounding)."""
        u = self.u0 + self.mean_motion * np.atleast_1d(np.asarray(t_s, float))
        cu, su = np.cos(u), np.sin(u)
        ci, si = math.cos(self.inclination), math.sin(self.inclination)
        co, so = math.cos(self.raan), math.sin(self.raan)
        return self.radius * np.stack([cu * co - su * ci * so, cu * so + su * ci * co, su * si],
                                      axis=1)

    def unit_position_N(self, t_s: float) -> quat.Vec3:
        """``r̂_N(t)``: unit vector from the central body to the spacecraft, inertial."""
        return self._axes(t_s)[0]

    def q_NL(self, t_s: float) -> quat.Quat:
        """Attitude of LVLH relative to inertial (w, x, y, z; ``v_N = q_NL ⊗ v_L ⊗ q_NL*``)."""
        r_hat, v_hat, h_hat = self._axes(t_s)
        x_l, y_l, z_l = v_hat, tuple(-c for c in h_hat), tuple(-c for c in r_hat)
        # rows of R_NL: its columns are the L axes in N
        m = tuple((x_l[k], y_l[k], z_l[k]) for k in range(3))
        return quat.from_rotation_matrix(m)

    def omega_LN_L(self) -> quat.Vec3:
        """Angular velocity of LVLH relative to inertial, LVLH axes [rad/s]."""
        return (0.0, -self.mean_motion, 0.0)


def q_LB(orbit: CircularOrbit, t_s: float, q_NB: quat.Quat) -> quat.Quat:
    """Attitude of the body relative to LVLH: ``q_LB = q_NL* ⊗ q_NB`` (w, x, y, z)."""
    return quat.multiply(quat.conjugate(orbit.q_NL(t_s)), q_NB)
