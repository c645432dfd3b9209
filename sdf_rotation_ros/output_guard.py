"""The last-line guard on every output (issue 19), with no ROS import: a sample or sensor
reading holding a non-finite number goes nowhere. The node's output sink
(``ros/outputs.py``) and the in-process lockstep (``buses/lockstep.py``) both filter what
the Simulator returns through :func:`finite_outputs` before anything is published or sent
on a bus."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .simulator import Sample

_READING_FIELDS = ("rate_M", "accel_M", "q_NB", "covariance_N", "b_S", "output", "vector_S")
_SAMPLE_FIELDS = ("q_NB", "omega_B", "q_LB")
_WHEEL_FIELDS = ("angle_rad", "speed_rad_s", "torque_Nm")
_TORQUER_FIELDS = ("dipole_Am2",)


def _finite_value(v: Any) -> bool:
    """``v`` holds no non-finite number: a number, or (nested) tuples, lists or arrays of
    them; None holds none. Flat ones are checked at C speed (``map``)."""
    if v is None:
        return True
    if isinstance(v, (int, float)):
        return math.isfinite(v)
    try:
        return all(map(math.isfinite, v))
    except TypeError:  # nested: a covariance of rows
        return all(_finite_value(x) for x in v)


def _finite(obj: Any, fields: tuple[str, ...]) -> bool:
    return all(_finite_value(getattr(obj, f, None)) for f in fields)


def finite_outputs(samples: list[Sample], readings: list) -> tuple[list, list, int, int]:
    """``samples`` and ``readings`` without those holding a non-finite number (state,
    LVLH attitude, wheel state, magnetorquer dipoles; a reading's rate, specific force,
    attitude, covariance, magnetic field, sun sensor output and vector), and how many of
    each were dropped."""
    keep_s = [s for s in samples
              if _finite(s, _SAMPLE_FIELDS)
              and _finite(getattr(s, "wheels", None) or (), _WHEEL_FIELDS)
              and _finite(getattr(s, "magnetorquers", None) or (), _TORQUER_FIELDS)]
    keep_r = [r for r in readings if _finite(r, _READING_FIELDS)]
    return keep_s, keep_r, len(samples) - len(keep_s), len(readings) - len(keep_r)
