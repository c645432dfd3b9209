"""Torque generation: force application points and the superposition of wrenches.

A point ``P`` sits at ``r_B`` [m] from the centre of mass (body frame) with a mount
orientation ``q_BP`` (point frame → body, scalar first). A wrench ``(F_p, tau_p)`` given
in the point's frame acts on the body as

    F_B = R_BP F_p,    tau_B = R_BP tau_p + r_B × F_B    (about the centre of mass)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from . import quaternion as quat
from .checks import finite_numbers

Vec3 = quat.Vec3
ZERO: Vec3 = (0.0, 0.0, 0.0)


class WrenchError(ValueError):
    """A force, torque or point definition that cannot be used (wrong size, not finite)."""


def as_finite_vec3(v: Sequence[float], what: str) -> Vec3:
    """``v`` as a 3-tuple of finite floats, or :class:`WrenchError` naming ``what``."""
    return finite_numbers(v, 3, what, WrenchError)  # type: ignore[return-value]


def cross(a: Sequence[float], b: Sequence[float]) -> Vec3:
    """``a × b``."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@dataclass(frozen=True)
class Wrench:
    """Force ``F_B`` [N] and torque ``tau_B`` [N m] about the centre of mass, body frame."""

    force_B: Vec3 = ZERO
    torque_B: Vec3 = ZERO


@dataclass(frozen=True)
class ApplicationPoint:
    """A named point where forces act: ``r_B`` [m, body frame], mount ``q_BP`` (w,x,y,z)."""

    name: str
    r_B: Vec3
    q_BP: quat.Quat = quat.IDENTITY
    _rotates: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "r_B", as_finite_vec3(self.r_B, f"position of {self.name!r}"))
        try:
            q = quat.normalize(self.q_BP)
        except quat.QuaternionError as exc:
            raise WrenchError(f"orientation of {self.name!r}: {exc}") from None
        object.__setattr__(self, "q_BP", q)
        object.__setattr__(self, "_rotates", q != quat.IDENTITY)

    def to_body(self, force_p: Sequence[float], torque_p: Sequence[float] = ZERO) -> Wrench:
        """The wrench given in this point's frame, as body-frame force and torque about the CoM."""
        f = as_finite_vec3(force_p, f"force at {self.name!r}")
        t = as_finite_vec3(torque_p, f"torque at {self.name!r}")
        if self._rotates:
            f = quat.rotate_body_to_inertial(self.q_BP, f)  # point frame → body frame
            t = quat.rotate_body_to_inertial(self.q_BP, t)
        m = cross(self.r_B, f)
        return Wrench(f, (t[0] + m[0], t[1] + m[1], t[2] + m[2]))


CENTRE_OF_MASS = ApplicationPoint("centre_of_mass", ZERO)


def net_wrench(wrenches: Iterable[Wrench]) -> Wrench:
    """Superposition: the sum of body-frame forces and of torques about the CoM."""
    fx = fy = fz = tx = ty = tz = 0.0
    for w in wrenches:
        fx += w.force_B[0]
        fy += w.force_B[1]
        fz += w.force_B[2]
        tx += w.torque_B[0]
        ty += w.torque_B[1]
        tz += w.torque_B[2]
    return Wrench((fx, fy, fz), (tx, ty, tz))
