"""An IMU: a 3-axis gyro and a 3-axis accelerometer on a mount in the body.

Inputs per sample: ``omega_B`` [rad/s], ``omega_dot_B`` [rad/s²] and the net force ``F_B``
[N] (body frame, the CoM's), at the sample's simulation time. Outputs, in the **mount
axes** M (``q_BM``: mount → body):

- rate ``R_MB omega_B`` with the gyro's errors (:mod:`.noise`) [rad/s];
- specific force at the IMU's position ``r_B`` [m]:
  ``R_MB (F_B / m + omega_dot_B × r_B + omega_B × (omega_B × r_B))`` [m/s²] with the
  accelerometer's errors; with ``mass`` 0 (unknown) only the rotational terms. Gravity is
  not sensed (free fall), so in orbit an accelerometer reads the non-gravitational force.

The noise stream is the IMU's own (``seed``): the gyro's nine draws, then the
accelerometer's, per sample. :meth:`Imu.reset` starts it again from the seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core import quaternion as quat
from .noise import DRAWS_PER_SAMPLE, Channel, ChannelSpec, as_rows, cross_rows, make_rng, rows_times


@dataclass(frozen=True)
class ImuSpec:
    """One IMU: name (its frame and topic), sample rate [Hz], mount, position, seed, errors."""

    name: str
    rate: float
    q_BM: quat.Quat = (1.0, 0.0, 0.0, 0.0)  # mount → body, w, x, y, z
    r_B: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m] from the CoM
    seed: int = 0
    gyro: ChannelSpec = field(default_factory=ChannelSpec)
    accel: ChannelSpec = field(default_factory=ChannelSpec)

    def rate_covariance(self) -> tuple[tuple[float, float, float], ...]:
        """3×3 covariance [(rad/s)²] of one rate sample about the truth, mount axes:
        ``ChannelSpec.variance`` at the sample interval on the diagonal (the unbounded
        random walk and the constant errors are not in it). For ``sensor_msgs/Imu``."""
        return _diagonal(self.gyro.variance(1.0 / self.rate))

    def accel_covariance(self) -> tuple[tuple[float, float, float], ...]:
        """3×3 covariance [(m/s²)²] of one specific-force sample, as :meth:`rate_covariance`."""
        return _diagonal(self.accel.variance(1.0 / self.rate))


def _diagonal(v: float) -> tuple[tuple[float, float, float], ...]:
    return ((v, 0.0, 0.0), (0.0, v, 0.0), (0.0, 0.0, v))


class Imu:
    """Samples of one :class:`ImuSpec` for a body of ``mass`` [kg] (0: unknown)."""

    def __init__(self, spec: ImuSpec, mass: float = 0.0) -> None:
        if not (math.isfinite(spec.rate) and spec.rate > 0.0):
            raise ValueError(f"IMU {spec.name!r}: rate must be > 0 Hz, got {spec.rate!r}")
        if not (math.isfinite(mass) and mass >= 0.0):
            raise ValueError(f"mass must be a finite number >= 0, got {mass!r}")
        self.spec = spec
        self.dt = 1.0 / spec.rate
        self.inv_mass = 1.0 / mass if mass > 0.0 else 0.0
        # R_BM (v_B = R_BM v_M), so a row v_M = v_B @ R_BM
        self._r_bm = np.array(quat.to_rotation_matrix(quat.normalize(spec.q_BM)))
        self._r_B = np.array(spec.r_B, dtype=float)
        self.reset()

    def rate_covariance(self) -> tuple[tuple[float, float, float], ...]:
        """See :meth:`ImuSpec.rate_covariance`."""
        return self.spec.rate_covariance()

    def accel_covariance(self) -> tuple[tuple[float, float, float], ...]:
        """See :meth:`ImuSpec.accel_covariance`."""
        return self.spec.accel_covariance()

    def reset(self) -> None:
        """Back to sample 0: the stream from the seed, the biases drawn anew."""
        rng = make_rng(self.spec.seed)
        self._rng = rng
        self.gyro = Channel(self.spec.gyro, self.dt, rng)
        self.accel = Channel(self.spec.accel, self.dt, rng)
        self.samples = 0

    def truth_M(self, omega_B: Sequence[float] | np.ndarray,
                omega_dot_B: Sequence[float] | np.ndarray,
                force_B: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Error-free rate [rad/s] and specific force [m/s²] in mount axes, ``(n, 3)`` each."""
        w, wd, f = as_rows(omega_B), as_rows(omega_dot_B), as_rows(force_B)
        r = self._r_B
        a_B = f * self.inv_mass + cross_rows(wd, r) + cross_rows(w, cross_rows(w, r))
        return rows_times(w, self._r_bm), rows_times(a_B, self._r_bm)

    def sample(self, omega_B: Sequence[float] | np.ndarray,
               omega_dot_B: Sequence[float] | np.ndarray,
               force_B: Sequence[float] | np.ndarray,
               noise_scale: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Measured rate [rad/s] and specific force [m/s²], mount axes, of the next sample(s):
        one row per row of the inputs (3-vectors give one sample). ``noise_scale``
        (``(n, 2)``: gyro, accelerometer; a ``noise`` fault) multiplies every noise sigma
        of a sample's channel (its draws: white noise, random walk and Gauss–Markov steps)."""
        rate, acc = self.truth_M(omega_B, omega_dot_B, force_B)
        n = len(rate)
        draws = self._rng.standard_normal((n, 2, DRAWS_PER_SAMPLE))
        if noise_scale is not None:
            draws = draws * noise_scale[:, :, None]
        self.samples += n
        return self.gyro.measure(rate, draws[:, 0]), self.accel.measure(acc, draws[:, 1])
