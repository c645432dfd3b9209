"""Reaction wheels: their parameters and the motor's limits (the dynamics are the core's
:mod:`~sdf_rotation_ros.core.gyrostat`).

A wheel spins about ``axis_B`` (body frame, normalised here) with spin inertia ``J``
[kg m²] at the speed ``Omega`` [rad/s] **relative to the body**. Its motor applies ``u``
[N m] (the commanded torque after the limits below) between body and wheel; friction acts
on the wheel: ``−viscous_friction · Omega − coulomb_friction · sign(Omega)`` [N m].

Limits, applied to the held command at the start of each physics step:

- ``|u|`` above ``max_torque`` is clipped to it (counted: ``clipped``);
- at ``|Omega| ≥ max_speed``, a motor torque that would spin the wheel faster is cut to
  zero (counted: ``speed_limited``); braking is always allowed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from ..core import quaternion as quat


@dataclass(frozen=True)
class WheelSpec:
    """One reaction wheel (see the module's text for the units)."""

    name: str
    axis_B: tuple[float, float, float]
    spin_inertia: float
    max_torque: float = math.inf
    max_speed: float = math.inf
    viscous_friction: float = 0.0
    coulomb_friction: float = 0.0
    initial_speed: float = 0.0
    unit_axis_B: tuple[float, float, float] = field(init=False)

    def __post_init__(self) -> None:
        where = f"wheel {self.name!r}"
        if len(self.axis_B) != 3 or not all(math.isfinite(c) for c in self.axis_B):
            raise ValueError(f"{where}: axis must be 3 finite numbers, got {self.axis_B!r}")
        n = math.sqrt(sum(c * c for c in self.axis_B))
        if not n > 0.0 or not math.isfinite(n):
            raise ValueError(f"{where}: axis must not be zero")
        object.__setattr__(self, "unit_axis_B", tuple(c / n for c in self.axis_B))
        if not (math.isfinite(self.spin_inertia) and self.spin_inertia > 0.0):
            raise ValueError(f"{where}: spin_inertia must be a finite number > 0")
        for name in ("max_torque", "max_speed"):
            v = getattr(self, name)
            if math.isnan(v) or v <= 0.0:
                raise ValueError(f"{where}: {name} must be > 0, got {v!r}")
        for name in ("viscous_friction", "coulomb_friction"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{where}: {name} must be a finite number >= 0, got {v!r}")
        if not math.isfinite(self.initial_speed) or abs(self.initial_speed) > self.max_speed:
            raise ValueError(f"{where}: initial_speed must be finite and within max_speed")


@dataclass
class MotorLimits:
    """Applies the wheels' torque and speed limits to commanded motor torques; counts."""

    wheels: Sequence[WheelSpec]
    clipped: list[int] = field(init=False)
    speed_limited: list[int] = field(init=False)

    def __post_init__(self) -> None:
        self.clipped = [0] * len(self.wheels)
        self.speed_limited = [0] * len(self.wheels)

    def apply(self, commanded: Sequence[float], speeds: Sequence[float]) -> list[float]:
        """The motor torques [N m] acting for the next step, from the commanded ones and the
        wheel speeds [rad/s] at its start."""
        out = []
        for i, (w, cmd, s) in enumerate(zip(self.wheels, commanded, speeds, strict=True)):
            u = cmd
            if abs(u) > w.max_torque:
                u = math.copysign(w.max_torque, u)
                self.clipped[i] += 1
            if abs(s) >= w.max_speed and u * s > 0.0:
                u = 0.0
                self.speed_limited[i] += 1
            out.append(u)
        return out


def q_BW(axis_B: Sequence[float]) -> quat.Quat:
    """The wheel frame (spin axis = its +z) → body, w, x, y, z: the shortest rotation
    taking body +z onto the unit axis ``axis_B`` (for ``/tf_static``)."""
    n = math.sqrt(sum(c * c for c in axis_B))
    ax, ay, az = (c / n for c in axis_B)
    # q = (1 + z·a, z × a) normalised; z × a = (-ay, ax, 0)
    if 1.0 + az < 1e-12:  # the axis is -z: half a turn about x
        return (0.0, 1.0, 0.0, 0.0)
    return quat.normalize((1.0 + az, -ay, ax, 0.0))
