"""Sun sensors: a coarse photocell or a fine two-axis sensor, on a mount in the body.

Inputs per sample: the direction of the Sun ``sun_B`` in body axes (any length; zero: no
Sun, counted as dark) and the illuminated fraction ``illumination`` in [0, 1] (1: full
Sun, 0: umbra, between: penumbra) at the sample's simulation time. The sensor frame S is
mounted by ``q_BS`` (sensor → body); its +z axis is the cell's normal or the sensor's
boresight. ``s_S = R_SB sun_B / |sun_B|`` and ``cos θ = s_S,z``. Earth albedo is left out.

- ``coarse``: ``output = max(0, scale · cos θ · illumination + noise · η1)`` inside the
  field of view (``θ <= field_of_view``, the half-angle [rad], and ``cos θ > 0``),
  ``max(0, noise · η1)`` outside it: the output is in the unit of ``scale`` (1: the
  cell's current at normal incidence in full Sun, normalised). Always valid.
- ``fine``: the measured unit vector ``s_S,meas = R_tilt Rot(δθ) z`` with
  ``δθ = (noise · η1, noise · η2, 0)`` [rad, 1σ per axis]: a small rotation about the two
  axes normal to the true direction, namely the sensor's x and y axes carried onto
  ``s_S`` by ``R_tilt``, the shortest rotation taking +z_S onto ``s_S``
  (:func:`~.reaction_wheels.q_BW`); on the boresight they are the sensor's x and y.
  Valid only with the true Sun inside the field of view (else reason ``"fov"``) and not
  in umbra, ``illumination == 0`` (else ``"umbra"``; penumbra is valid). The reasons
  are checked in that order and counted (``SunSensor.invalid``).

Two standard normals per sample from the sensor's own stream (``seed``), drawn whatever
the type and whether the sample is valid or not: the noise depends on the seed and the
sample index only. :meth:`SunSensor.reset` starts it again.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

from ..core import quaternion as quat
from .noise import make_rng
from .reaction_wheels import q_BW

SUN_SENSOR_TYPES = ("coarse", "fine")
REASONS = ("fov", "umbra")


@dataclass(frozen=True)
class SunSensorSpec:
    """One sun sensor: name (its topic and frame), type, rate [Hz], mount, field of view
    [rad, half-angle], scale (coarse), noise (coarse: the output's unit; fine: rad), seed."""

    name: str
    type: str
    rate: float
    q_BS: quat.Quat = (1.0, 0.0, 0.0, 0.0)  # sensor → body, w, x, y, z
    field_of_view: float = math.pi / 2.0
    scale: float = 1.0
    noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        where = f"sun sensor {self.name!r}"
        if self.type not in SUN_SENSOR_TYPES:
            raise ValueError(f"{where}: type must be coarse or fine, got {self.type!r}")
        for name in ("rate", "field_of_view", "scale", "noise"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{where}: {name} must be a finite number >= 0, got {v!r}")
        if self.rate <= 0.0:
            raise ValueError(f"{where}: rate must be > 0 Hz")
        if not 0.0 < self.field_of_view <= math.pi:
            raise ValueError(f"{where}: field_of_view must be within (0, pi]")


@dataclass(frozen=True)
class SunSensorSample:
    """Coarse: ``output`` (``vector_S`` None, always valid). Fine: ``vector_S`` (unit,
    sensor axes) when valid, else None with ``reason`` (``output`` None)."""

    output: float | None
    vector_S: quat.Vec3 | None
    valid: bool
    reason: str | None


@dataclass(frozen=True)
class SunSensorReading:
    """One published sample at ``stamp_ns`` (simulation time); ``kind`` coarse or fine.
    Coarse: ``vector_S`` is zero; fine: ``output`` is 0, ``reason`` '' when valid."""

    name: str
    stamp_ns: int
    kind: str
    output: float
    vector_S: quat.Vec3
    valid: bool
    reason: str


class SunSensor:
    """Samples of one :class:`SunSensorSpec`."""

    def __init__(self, spec: SunSensorSpec) -> None:
        self.spec = spec
        self.q_BS = quat.normalize(spec.q_BS)
        self._cos_fov = math.cos(spec.field_of_view)
        self.reset()

    def reset(self) -> None:
        """Back to sample 0: the stream from the seed; the invalid counts cleared."""
        self._rng = make_rng(self.spec.seed)
        self.invalid: Counter[str] = Counter()
        self.samples = 0

    def sun_S(self, sun_B: Sequence[float]) -> quat.Vec3 | None:
        """The unit Sun direction in sensor axes, or None for a zero (or non-finite) one."""
        s = quat.rotate_inertial_to_body(self.q_BS, sun_B)  # R_SB sun_B
        n = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
        if not (n > 0.0 and math.isfinite(n)):
            return None
        return (s[0] / n, s[1] / n, s[2] / n)

    def in_fov(self, s_S: quat.Vec3) -> bool:
        """Whether the unit direction ``s_S`` is within the field of view of +z_S."""
        return s_S[2] >= self._cos_fov

    def sample(self, sun_B: Sequence[float], illumination: float,
               noise_scale: float = 1.0) -> SunSensorSample:
        """The next sample for the true Sun direction ``sun_B`` (body axes) and the
        illuminated fraction in [0, 1]; ``noise_scale`` (a ``noise`` fault) multiplies
        the noise sigma."""
        spec = self.spec
        eta = self._rng.standard_normal(2)
        self.samples += 1
        e1, e2 = float(eta[0]), float(eta[1])
        if noise_scale != 1.0:
            e1, e2 = e1 * noise_scale, e2 * noise_scale
        s = self.sun_S(sun_B)
        lit = min(max(float(illumination), 0.0), 1.0) if s is not None else 0.0
        inside = s is not None and self.in_fov(s)
        if spec.type == "coarse":
            signal = spec.scale * s[2] * lit if inside and s[2] > 0.0 else 0.0
            return SunSensorSample(max(0.0, signal + spec.noise * e1), None, True, None)
        reason = "fov" if s is not None and not inside else "umbra" if lit == 0.0 else None
        if reason is not None:
            self.invalid[reason] += 1
            return SunSensorSample(None, None, False, reason)
        return SunSensorSample(None, self.perturbed(s, spec.noise * e1, spec.noise * e2),
                               True, None)

    @staticmethod
    def perturbed(s_S: quat.Vec3, dx: float, dy: float) -> quat.Vec3:
        """``s_S`` turned by the small angles ``dx``, ``dy`` [rad] about the two axes normal
        to it (the sensor's x and y carried onto ``s_S``); a unit vector."""
        a = math.hypot(dx, dy)
        if a == 0.0:
            return s_S
        # Rot(δθ) z for δθ = (dx, dy, 0): z cos a + (δθ / a × z) sin a
        k = math.sin(a) / a
        v = (dy * k, -dx * k, math.cos(a))
        out = quat.rotate_body_to_inertial(q_BW(s_S), v)
        n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2)
        return (out[0] / n, out[1] / n, out[2] / n)
