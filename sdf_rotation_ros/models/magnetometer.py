"""A 3-axis magnetometer on a mount in the body: an IMU-like channel of :mod:`.noise`.

Inputs per sample: the true geomagnetic field ``b_B`` [T] in body axes at the sample's
simulation time, and the dipoles ``m`` [A m²] of the spacecraft's ``k`` magnetorquers
(in ``magnetorquer_names`` order). The sensor frame S is mounted by ``q_BS`` (sensor →
body). The truth the sensor sees, in sensor axes [T]::

    b_S,true = R_SB b_B + C m

with ``C`` the ``3 × k`` ``torquer_coupling`` [T per A m²] (sensor axes: the field each
torquer puts on the sensor per unit dipole). The measurement is that of
:class:`~.noise.Channel`, in the **same order as the IMU's gyro and accelerometer**::

    b_S = Q_res( sat_range( (1 + s) ⊙ ((I + [δ×]) b_S,true) + b_c + b_gm,k + n_k ) )

misalignment first, then the scale factor, then the constant and Gauss–Markov biases and
the white noise (standard deviation ``noise`` [T] per axis and sample), then saturation
at ``±range`` and quantisation to ``resolution`` (0: none). There is no bias random walk.
The channel's white-noise parameter is a density; here ``white = noise · sqrt(dt)`` so
that the per-sample standard deviation is ``noise`` (to an ulp or two).

The draws are the channel's nine standard normals per sample (white, the unused random
walk, Gauss–Markov) from the magnetometer's own stream (``seed``), in a fixed order: the
noise depends on the seed and the sample index only, and ``n`` samples in one call equal
``n`` calls of one, bit for bit. :meth:`Magnetometer.reset` starts it again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..core import quaternion as quat
from .noise import DRAWS_PER_SAMPLE, Channel, ChannelSpec, as_rows, make_rng, rows_times


@dataclass(frozen=True)
class MagnetometerSpec:
    """One magnetometer: name (its topic and frame), rate [Hz], mount, errors [T], seed."""

    name: str
    rate: float
    q_BS: quat.Quat = (1.0, 0.0, 0.0, 0.0)  # sensor → body, w, x, y, z
    noise: float = 0.0  # [T], 1σ per axis and sample, white
    constant_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [T], sensor axes
    bias_sigma: float = 0.0  # [T], Gauss–Markov
    bias_correlation_time: float = 0.0  # [s]
    scale_factor: tuple[float, float, float] = (0.0, 0.0, 0.0)  # ratio, 0 = exact
    misalignment: tuple[float, float, float] = (0.0, 0.0, 0.0)  # small angles [rad]
    range: float = 0.0  # [T] per axis; 0 = none
    resolution: float = 0.0  # [T]; 0 = none
    torquer_coupling: tuple[tuple[float, ...], ...] = ((), (), ())  # 3 × k [T/(A m²)]
    seed: int = 0

    def __post_init__(self) -> None:
        where = f"magnetometer {self.name!r}"
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f"{where}: rate must be > 0 Hz, got {self.rate!r}")
        if not (math.isfinite(self.noise) and self.noise >= 0.0):
            raise ValueError(f"{where}: noise must be a finite number >= 0, got "
                             f"{self.noise!r}")
        c = self.torquer_coupling
        if (len(c) != 3 or len({len(r) for r in c}) != 1
                or not all(math.isfinite(x) for r in c for x in r)):
            raise ValueError(f"{where}: torquer_coupling must be 3 rows of one length of "
                             f"finite numbers, got {c!r}")
        try:
            self.channel()
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None

    @property
    def torquers(self) -> int:
        """The number of magnetorquers the coupling is for (its columns)."""
        return len(self.torquer_coupling[0])

    def channel(self) -> ChannelSpec:
        """The :class:`~.noise.ChannelSpec` of this sensor at its sample interval."""
        return ChannelSpec(
            white=self.noise * math.sqrt(1.0 / self.rate), bias_sigma=self.bias_sigma,
            bias_correlation_time=self.bias_correlation_time,
            constant_bias=self.constant_bias, scale_factor=self.scale_factor,
            misalignment=self.misalignment, range=self.range, resolution=self.resolution)

    def covariance(self) -> tuple[tuple[float, float, float], ...]:
        """3×3 covariance [T²] of one sample about the truth, sensor axes, for
        ``sensor_msgs/MagneticField``: ``noise² + bias_sigma² + resolution² / 12`` on the
        diagonal (``ChannelSpec.variance``, as the IMU's; ``noise² I`` with only noise)."""
        v = self.noise ** 2 + self.bias_sigma ** 2 + self.resolution ** 2 / 12.0
        return ((v, 0.0, 0.0), (0.0, v, 0.0), (0.0, 0.0, v))


@dataclass(frozen=True)
class MagnetometerReading:
    """One measured field ``b_S`` [T], sensor axes, at ``stamp_ns`` (simulation time)."""

    name: str
    stamp_ns: int
    b_S: quat.Vec3


class Magnetometer:
    """Samples of one :class:`MagnetometerSpec`."""

    def __init__(self, spec: MagnetometerSpec) -> None:
        self.spec = spec
        self.dt = 1.0 / spec.rate
        # R_BS (v_B = R_BS v_S), so a row v_S = v_B @ R_BS
        self._r_bs = np.array(quat.to_rotation_matrix(quat.normalize(spec.q_BS)))
        self._coupling_T = np.array(spec.torquer_coupling, dtype=float).reshape(3, -1).T
        self._coupled = bool(np.any(self._coupling_T))
        self.reset()

    def reset(self) -> None:
        """Back to sample 0: the stream from the seed, the bias drawn anew."""
        self._rng = make_rng(self.spec.seed)
        self.channel = Channel(self.spec.channel(), self.dt, self._rng)
        self.samples = 0

    def covariance(self) -> tuple[tuple[float, float, float], ...]:
        """See :meth:`MagnetometerSpec.covariance`."""
        return self.spec.covariance()

    def truth_S(self, b_B: Sequence[float] | np.ndarray,
                dipoles: Sequence[float] | np.ndarray | None = None) -> np.ndarray:
        """Error-free field [T] at the sensor, sensor axes, ``(n, 3)``: ``R_SB b_B + C m``."""
        b = rows_times(as_rows(b_B), self._r_bs)
        if self._coupled and dipoles is not None:
            m = np.asarray(dipoles, dtype=float)
            m = m.reshape(1, -1) if m.ndim == 1 else m
            if m.shape != (len(b), self.spec.torquers):
                raise ValueError(f"magnetometer {self.spec.name!r}: dipoles must be "
                                 f"({len(b)}, {self.spec.torquers}), got {m.shape}")
            b = b + rows_times(m, self._coupling_T)
        return b

    def sample(self, b_B: Sequence[float] | np.ndarray,
               dipoles: Sequence[float] | np.ndarray | None = None,
               noise_scale: np.ndarray | None = None) -> np.ndarray:
        """Measured field [T], sensor axes, of the next sample(s): one row per row of
        ``b_B`` (a 3-vector gives one) with the torquer dipoles [A m²] of each row
        (``(n, k)``; None: all zero). ``noise_scale`` (``(n,)``, a ``noise`` fault)
        multiplies every noise sigma of a sample (its draws)."""
        truth = self.truth_S(b_B, dipoles)
        draws = self._rng.standard_normal((len(truth), DRAWS_PER_SAMPLE))
        if noise_scale is not None:
            draws = draws * noise_scale[:, None]
        self.samples += len(truth)
        return self.channel.measure(truth, draws)
