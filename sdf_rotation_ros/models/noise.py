"""Seeded error models of a 3-axis inertial sensor channel (gyro or accelerometer).

Per sample ``k`` at the sample interval ``dt`` [s], in the sensor's mount axes::

    measured = Q_res( sat_range( (1 + s) ⊙ (M · truth) + b_c + b_gm,k + b_rw,k + n_k ) )

- ``n_k``: white noise, standard deviation ``white / sqrt(dt)``; ``white`` is the angle
  (gyro, rad/√s) or velocity (accelerometer, m/s/√s) random walk: the Allan deviation's
  −½ slope, ``sigma(tau) = white / sqrt(tau)``.
- ``b_rw``: a random walk of the bias, ``b_rw,k+1 = b_rw,k + random_walk · sqrt(dt) · η``;
  ``random_walk`` is the rate (rad/s/√s) or acceleration (m/s²/√s) random walk: the +½
  slope, ``sigma(tau) = random_walk · sqrt(tau / 3)``. Starts at 0.
- ``b_gm``: first-order Gauss–Markov bias, standard deviation ``bias_sigma``, correlation
  time ``bias_correlation_time`` ``T``: ``b_k+1 = a b_k + bias_sigma sqrt(1 − a²) η``,
  ``a = exp(−dt / T)``; drawn from its stationary distribution at ``k = 0``.
- ``b_c``: constant bias; ``s``: scale-factor errors (ratio, 0 = exact); ``M = I + [δ×]``:
  misalignment by the small angles ``δ`` [rad].
- ``sat_range``: each axis clipped to ``±range`` (0: no limit); ``Q_res``: rounded to a
  multiple of ``resolution`` (0: none).

The draws come from one :class:`numpy.random.Generator` per sensor, nine standard normals
per sample and channel in a fixed order whatever is enabled, so the noise depends on the
seed and the sample index only; :meth:`Channel.errors` of ``n`` samples equals ``n`` calls
of one, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

DRAWS_PER_SAMPLE = 9  # white, random walk, Gauss–Markov; three axes each


@dataclass(frozen=True)
class ChannelSpec:
    """Error parameters of one 3-axis channel (units of the channel: rad/s or m/s²)."""

    white: float = 0.0  # per √s of the channel's unit·s: ARW [rad/√s] or VRW [m/s/√s]
    random_walk: float = 0.0  # RRW [rad/s/√s] or acceleration random walk [m/s²/√s]
    bias_sigma: float = 0.0
    bias_correlation_time: float = 0.0  # [s]; 0 with bias_sigma > 0 is refused
    constant_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale_factor: tuple[float, float, float] = (0.0, 0.0, 0.0)
    misalignment: tuple[float, float, float] = (0.0, 0.0, 0.0)  # small angles [rad]
    range: float = 0.0  # saturation, per axis; 0 = none
    resolution: float = 0.0  # quantisation step; 0 = none

    def __post_init__(self) -> None:
        for name in ("white", "random_walk", "bias_sigma", "bias_correlation_time", "range",
                     "resolution"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        for name in ("constant_bias", "scale_factor", "misalignment"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise ValueError(f"{name} must be 3 finite numbers, got {v!r}")
        if self.bias_sigma > 0.0 and self.bias_correlation_time <= 0.0:
            raise ValueError("bias_correlation_time must be > 0 when bias_sigma is > 0")
        if any(abs(s) >= 1.0 for s in self.scale_factor):
            raise ValueError(f"scale_factor errors must be within (-1, 1), got "
                             f"{self.scale_factor!r}")

    def variance(self, dt: float) -> float:
        """Per-axis variance of one sample's error about the truth, without the random walk
        (unbounded) and the constant terms: ``white² / dt + bias_sigma² + resolution² / 12``."""
        return self.white ** 2 / dt + self.bias_sigma ** 2 + self.resolution ** 2 / 12.0


class Channel:
    """The error model of one channel sampled every ``dt`` [s], drawing from ``rng``."""

    def __init__(self, spec: ChannelSpec, dt: float, rng: np.random.Generator) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"sample interval must be > 0, got {dt!r}")
        self.spec, self.dt, self.rng = spec, dt, rng
        self._white = spec.white / math.sqrt(dt)
        self._rw_step = spec.random_walk * math.sqrt(dt)
        tc = spec.bias_correlation_time
        self._a = math.exp(-dt / tc) if spec.bias_sigma > 0.0 else 0.0
        self._gm_step = spec.bias_sigma * math.sqrt(-math.expm1(-2.0 * dt / tc)) if tc else 0.0
        dx, dy, dz = spec.misalignment
        sx, sy, sz = (1.0 + s for s in spec.scale_factor)
        # (1 + s) ⊙ (I + [δ×]) v, with [δ×] v = δ × v
        self._matrix = np.array([[sx, -sx * dz, sx * dy],
                                 [sy * dz, sy, -sy * dx],
                                 [-sz * dy, sz * dx, sz]])
        self._ideal = not (any(spec.scale_factor) or any(spec.misalignment))
        self._bias_c = np.array(spec.constant_bias, dtype=float)
        self._rw = np.zeros(3)
        self._gm: np.ndarray | None = None  # drawn at the first sample
        self.saturated = 0  # samples with an axis clipped to the range

    def errors(self, draws: np.ndarray) -> np.ndarray:
        """Additive errors of ``len(draws)`` samples from their ``(n, 9)`` standard normals."""
        out = self._white * draws[:, 0:3]
        if self._rw_step:
            steps = np.concatenate([self._rw[None, :], self._rw_step * draws[:, 3:6]])
            walk = np.cumsum(steps, axis=0)  # sequential sums: as one sample at a time
            out += walk[:-1]
            self._rw = walk[-1]
        if self._a and len(draws):
            # the recursion in plain floats (numpy per row costs ~10x): the same IEEE
            # operations, so the same bits
            a, step, sigma = self._a, self._gm_step, self.spec.bias_sigma
            rows = draws[:, 6:9].tolist()
            gm = []
            if self._gm is None:
                bx, by, bz = (sigma * v for v in rows[0])
                gm.append((bx, by, bz))
                rows = rows[1:]
            else:
                bx, by, bz = self._gm.tolist()
            for dx, dy, dz in rows:
                bx, by, bz = a * bx + step * dx, a * by + step * dy, a * bz + step * dz
                gm.append((bx, by, bz))
            self._gm = np.array((bx, by, bz))
            out += np.array(gm)
        return out + self._bias_c

    def measure(self, truth: np.ndarray, draws: np.ndarray) -> np.ndarray:
        """Measured values of ``truth`` (``(n, 3)``, mount axes) with the draws of each."""
        value = truth if self._ideal else rows_times(truth, self._matrix.T)
        value = value + self.errors(draws)
        lim = self.spec.range
        if lim:
            clipped = np.abs(value) > lim
            self.saturated += int(clipped.any(axis=1).sum())
            value = np.clip(value, -lim, lim)
        res = self.spec.resolution
        if res:
            value = np.round(value / res) * res
        return value


def rows_times(a: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``a @ m`` for rows ``a`` ``(n, j)`` as column sums in a fixed order: the same bits
    whatever ``n`` (a BLAS product of ``(n, 3)`` rounds differently from one of ``(1, 3)``,
    so a batch of samples differed from one sample at a time in the last bit)."""
    out = a[:, 0:1] * m[0]
    for j in range(1, m.shape[0]):
        out = out + a[:, j:j + 1] * m[j]
    return out


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` along the last axis (rows ``(n, 3)`` or one ``(3,)``, broadcast): the bits
    of ``np.cross`` (each component ``a_i b_j − a_j b_i``, two products and a difference,
    each rounded), without its axis handling, which dominates for the few rows of a batch
    (22 against 8 µs for 2 rows)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def make_rng(seed: int) -> np.random.Generator:
    """The sensor's own stream: PCG64 from ``SeedSequence(seed)``."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(int(seed))))


def as_rows(v: Sequence[float] | np.ndarray) -> np.ndarray:
    """A 3-vector or an ``(n, 3)`` array as ``(n, 3)`` floats."""
    a = np.asarray(v, dtype=float)
    return a.reshape(1, 3) if a.ndim == 1 else a
