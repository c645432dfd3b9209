"""Gravity-gradient torque on a rigid body in a circular orbit.

Input: time [s since the orbit's epoch], ``q_NB`` (w, x, y, z; body → inertial). Output:
``tau_B = 3 mu / R^3 · r̂_B × (I_B r̂_B)`` [N m], about the CoM, body frame, with
``r̂_B = R_BN r̂_N(t)`` the unit position of the spacecraft seen in body axes (Hughes,
*Spacecraft Attitude Dynamics*, ch. 8; Wertz, *Spacecraft Attitude Determination and
Control*, §17.2). Evaluated at every integrator stage: it depends on the attitude.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..core import quaternion as quat
from ..core.inertia import Inertia
from .orbit import CircularOrbit


class GravityGradient:
    """The gravity-gradient torque of one body on ``orbit`` (an effector)."""

    name = "gravity_gradient"

    def __init__(self, orbit: CircularOrbit, inertia: Inertia) -> None:
        self.orbit = orbit
        self._k = 3.0 * orbit.mu / orbit.radius ** 3  # 3 n^2 [1/s^2]
        self.inertia = inertia

    def torque_B(self, t_s: float, q_NB: Sequence[float], omega_B: Sequence[float]
                 ) -> quat.Vec3:
        """``tau_B`` [N m] at ``t_s`` [s] for attitude ``q_NB`` (the rate does not enter)."""
        rx, ry, rz = quat.rotate_inertial_to_body(q_NB, self.orbit.unit_position_N(t_s))
        ix, iy, iz = self.inertia.times((rx, ry, rz))
        k = self._k
        return (k * (ry * iz - rz * iy), k * (rz * ix - rx * iz), k * (rx * iy - ry * ix))
