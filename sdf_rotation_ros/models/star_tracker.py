"""A star tracker: the measured attitude with noise about the sensor axes, or no solution.

Inputs per sample: ``q_NB`` (w, x, y, z; body → inertial) and ``omega_B`` [rad/s] at the
sample's simulation time. The sensor frame S is mounted by ``q_BS`` (sensor → body); its
+z axis is the boresight. Output: the measured ``q_NB`` (w, x, y, z) and whether it is
valid, with the reason when not:

- noise: ``q_NS,meas = q_NS ⊗ exp(½ δθ_S)`` with ``δθ_S = (σ_c η1, σ_c η2, σ_a η3)`` [rad]
  about the sensor axes (``σ_c`` cross-boresight, ``σ_a`` about the boresight), then
  ``q_NB,meas = q_NS,meas ⊗ q_BS*``;
- ``rate``: ``|omega_B|`` above ``max_rate`` [rad/s] (0: no limit) smears the stars;
- ``sun``: the boresight within ``sun_exclusion_angle`` [rad] of ``sun_direction_N`` (an
  inertial unit vector; zero: no Sun) blinds it; the Simulator passes the ephemeris
  Sun's direction from the spacecraft per sample when ``sun.model`` is ``ephemeris``;
- ``earth``: the boresight within ``earth_exclusion_angle`` [rad] of the Earth's limb,
  i.e. its angle to the Earth's centre below the Earth's angular radius plus that angle
  (the Earth direction and angular radius given per sample; 0 or none given: off).

The reasons are checked in that order.

Three standard normals per sample from the tracker's own stream (``seed``), drawn whether
the sample is valid or not: the noise depends on the seed and the sample index only.
:meth:`StarTracker.covariance_N` gives the rotation covariance about the inertial axes
(the ROS convention for ``PoseWithCovariance``): ``R_NS diag(σ_c², σ_c², σ_a²) R_NSᵀ``.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..core import quaternion as quat
from .noise import make_rng

REASONS = ("rate", "sun", "earth")


@dataclass(frozen=True)
class StarTrackerSpec:
    """One tracker: name (its topic), rate [Hz], mount, noise [rad, 1σ], limits, seed."""

    name: str
    rate: float
    q_BS: quat.Quat = (1.0, 0.0, 0.0, 0.0)  # sensor → body, w, x, y, z
    cross_boresight_noise: float = 0.0
    about_boresight_noise: float = 0.0
    max_rate: float = 0.0  # [rad/s]; 0 = no limit
    sun_exclusion_angle: float = 0.0  # [rad]
    seed: int = 0
    # [rad] from the Earth's limb (issue 22; 0 = off): validated here, applied once the
    # environment gives the Earth's direction (wave 2)
    earth_exclusion_angle: float = 0.0

    def __post_init__(self) -> None:
        for name in ("rate", "cross_boresight_noise", "about_boresight_noise", "max_rate",
                     "sun_exclusion_angle", "earth_exclusion_angle"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"star tracker {self.name!r}: {name} must be a finite "
                                 f"number >= 0, got {v!r}")
        if self.rate <= 0.0:
            raise ValueError(f"star tracker {self.name!r}: rate must be > 0 Hz")
        for name in ("sun_exclusion_angle", "earth_exclusion_angle"):
            if getattr(self, name) > math.pi:
                raise ValueError(f"star tracker {self.name!r}: {name} above pi")


@dataclass(frozen=True)
class StarTrackerSample:
    """``q_NB`` measured (w, x, y, z), or None when ``reason`` says why there is none."""

    q_NB: quat.Quat | None
    reason: str | None


class StarTracker:
    """Samples of one :class:`StarTrackerSpec`; ``sun_direction_N`` zero means no Sun."""

    def __init__(self, spec: StarTrackerSpec,
                 sun_direction_N: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.spec = spec
        self.q_BS = quat.normalize(spec.q_BS)
        s = np.array(sun_direction_N, dtype=float)
        n = float(np.linalg.norm(s))
        if not math.isfinite(n):
            raise ValueError(f"sun_direction must be finite, got {list(sun_direction_N)}")
        self.sun_N = tuple(s / n) if n > 0.0 else None
        self._cos_exclusion = math.cos(spec.sun_exclusion_angle)
        self.reset()

    def reset(self) -> None:
        """Back to sample 0: the stream from the seed; the invalid counts cleared."""
        self._rng = make_rng(self.spec.seed)
        self.invalid: Counter[str] = Counter()
        self.samples = 0

    def boresight_N(self, q_NB: Sequence[float]) -> quat.Vec3:
        """The sensor's +z axis in inertial axes."""
        return quat.rotate_body_to_inertial(quat.multiply(q_NB, self.q_BS), (0.0, 0.0, 1.0))

    def sample(self, q_NB: Sequence[float], omega_B: Sequence[float],
               sun_N: Sequence[float] | None = None,
               earth: tuple[Sequence[float], float] | None = None,
               noise_scale: float = 1.0) -> StarTrackerSample:
        """The next sample for the true ``q_NB`` and ``omega_B``; ``sun_N`` (unit,
        inertial) replaces the fixed Sun direction for this sample, ``earth`` = (unit
        direction to the Earth's centre, inertial; its angular radius [rad]);
        ``noise_scale`` (a ``noise`` fault) multiplies both noise sigmas."""
        spec = self.spec
        eta = self._rng.standard_normal(3)
        if noise_scale != 1.0:
            eta = eta * noise_scale
        self.samples += 1
        reason = None
        w = math.sqrt(sum(c * c for c in omega_B))
        sun = self.sun_N if sun_N is None else sun_N
        if spec.max_rate and w > spec.max_rate:
            reason = "rate"
        if reason is None and sun is not None and spec.sun_exclusion_angle > 0.0:
            b = self.boresight_N(q_NB)
            cos_sun = b[0] * sun[0] + b[1] * sun[1] + b[2] * sun[2]
            if cos_sun > self._cos_exclusion:  # within the cone
                reason = "sun"
        if reason is None and earth is not None and spec.earth_exclusion_angle > 0.0:
            b = self.boresight_N(q_NB)
            e, radius = earth
            cos_e = b[0] * e[0] + b[1] * e[1] + b[2] * e[2]
            if math.acos(max(-1.0, min(1.0, cos_e))) < radius + spec.earth_exclusion_angle:
                reason = "earth"
        if reason is not None:
            self.invalid[reason] += 1
            return StarTrackerSample(None, reason)
        sc, sa = spec.cross_boresight_noise, spec.about_boresight_noise
        dtheta = (sc * float(eta[0]), sc * float(eta[1]), sa * float(eta[2]))
        q_NS = quat.multiply(q_NB, self.q_BS)
        angle = math.sqrt(sum(c * c for c in dtheta))
        dq = quat.from_axis_angle(dtheta, angle) if angle > 0.0 else (1.0, 0.0, 0.0, 0.0)
        q_meas = quat.multiply(quat.multiply(q_NS, dq), quat.conjugate(self.q_BS))
        return StarTrackerSample(quat.normalize(q_meas), None)

    def covariance_N(self, q_NB: Sequence[float]) -> np.ndarray:
        """3×3 rotation covariance [rad²] about the inertial axes at the attitude ``q_NB``."""
        r_ns = np.array(quat.to_rotation_matrix(quat.multiply(q_NB, self.q_BS)))
        c = self.spec.cross_boresight_noise ** 2
        d = np.diag([c, c, self.spec.about_boresight_noise ** 2])
        return r_ns @ d @ r_ns.T
