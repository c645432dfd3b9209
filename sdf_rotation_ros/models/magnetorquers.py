"""Magnetorquers: their parameters, the net dipole and the dipole limit (the torque
``tau_B = m_B × B_B`` is the core's, at every integrator stage).

A torquer ``i`` makes a dipole ``m_i`` [A m²] (signed) along its unit axis ``a_i`` (body
frame, normalised here; a zero axis is refused). The spacecraft's net dipole is
``m_B = Σ m_i a_i`` [A m²]. A commanded dipole beyond ``±max_dipole`` is clipped to it and
counted (:class:`DipoleLimits`), as a wheel's motor torque is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from ..core import quaternion as quat


@dataclass(frozen=True)
class MagnetorquerSpec:
    """One magnetorquer: name, axis (body frame, any length but zero), max_dipole [A m²]."""

    name: str
    axis_B: tuple[float, float, float]
    max_dipole: float
    unit_axis_B: tuple[float, float, float] = field(init=False)

    def __post_init__(self) -> None:
        where = f"magnetorquer {self.name!r}"
        if len(self.axis_B) != 3 or not all(math.isfinite(c) for c in self.axis_B):
            raise ValueError(f"{where}: axis must be 3 finite numbers, got {self.axis_B!r}")
        n = math.sqrt(sum(c * c for c in self.axis_B))
        if not (n > 0.0 and math.isfinite(n)):
            raise ValueError(f"{where}: axis must not be zero")
        object.__setattr__(self, "unit_axis_B", tuple(c / n for c in self.axis_B))
        if not (math.isfinite(self.max_dipole) and self.max_dipole > 0.0):
            raise ValueError(f"{where}: max_dipole must be a finite number > 0, got "
                             f"{self.max_dipole!r}")


def net_dipole_B(specs: Sequence[MagnetorquerSpec], dipoles: Sequence[float]) -> quat.Vec3:
    """The net dipole ``Σ m_i a_i`` [A m²], body frame, of the torquers' dipoles [A m²]."""
    x = y = z = 0.0
    for s, m in zip(specs, dipoles, strict=True):
        ax, ay, az = s.unit_axis_B
        x, y, z = x + m * ax, y + m * ay, z + m * az
    return (x, y, z)


@dataclass
class DipoleLimits:
    """Clips commanded dipoles to each torquer's ``±max_dipole``; counts the clips."""

    torquers: Sequence[MagnetorquerSpec]
    clipped: list[int] = field(init=False)

    def __post_init__(self) -> None:
        self.clipped = [0] * len(self.torquers)

    def apply(self, commanded: Sequence[float]) -> list[float]:
        """The dipoles [A m²] acting for the next step, from the commanded ones."""
        out = []
        for i, (s, cmd) in enumerate(zip(self.torquers, commanded, strict=True)):
            m = cmd
            if abs(m) > s.max_dipole:
                m = math.copysign(s.max_dipole, m)
                self.clipped[i] += 1
            out.append(m)
        return out
