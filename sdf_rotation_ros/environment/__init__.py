"""The spacecraft's environment (ROS-free, vectorised over simulation times ``t_s`` [s]).

Time and frames (``epoch``, ``earth``), an orbit from a TLE (``tle``), the geomagnetic
field (``magnetic``), the Sun and Earth's shadow (``sun``), gathered by ``Environment``.
N = Earth-centred inertial with GCRS axes; E = Earth-fixed by the Earth Rotation Angle.
"""

from __future__ import annotations

import numpy as np

from .earth import EARTH_RADIUS_M
from .epoch import DEFAULT_EPOCH, Epoch, parse_epoch
from .knots import KnotInterpolator
from .magnetic import FIELD_MODELS, DipoleField, FieldOnOrbit, IgrfField
from .sun import SUN_MODELS, illumination, sun_position_N

__all__ = [
    "DEFAULT_EPOCH",
    "EARTH_RADIUS_M",
    "FIELD_MODELS",
    "SUN_MODELS",
    "Environment",
    "Epoch",
    "parse_epoch",
]


SUN_KNOT_S = 600.0


class Environment:
    """Field, Sun, shadow and Earth direction at the spacecraft of ``orbit`` (or None).

    ``orbit`` needs ``positions_N(t)`` (models.orbit.CircularOrbit, tle.TleOrbit). The
    ``dipole``/``igrf`` field and the ``ephemeris`` Sun's illumination need an orbit; the
    ``fixed`` Sun is the unit ``sun_direction_N`` always, with illumination 1. The last
    times' Sun and orbit positions are kept (``sun_N``, ``illumination`` and ``earth_N``
    at the same instants evaluate them once).
    """

    def __init__(self, epoch: Epoch, orbit, field_model: str = "none",
                 sun_model: str = "fixed", sun_direction_N=(1.0, 0.0, 0.0)) -> None:
        if field_model not in FIELD_MODELS:
            raise ValueError(f"magnetic_field.model: expected one of {FIELD_MODELS}, "
                             f"got {field_model!r}")
        if sun_model not in SUN_MODELS:
            raise ValueError(f"sun.model: expected one of {SUN_MODELS}, got {sun_model!r}")
        if field_model != "none" and orbit is None:
            raise ValueError(f"magnetic_field.model {field_model!r} needs an orbit")
        d = np.asarray(sun_direction_N, float).reshape(3)
        nd = float(np.linalg.norm(d))
        if not (np.all(np.isfinite(d)) and nd > 0.0):
            raise ValueError("sun_direction: expected a finite non-zero 3-vector")
        self.epoch, self.orbit = epoch, orbit
        self.field_model, self.sun_model = field_model, sun_model
        self.sun_direction_N = d / nd
        self._field = None
        # the last times' Sun position and orbit positions (sun_N, illumination, earth_N
        # and the sensors ask for the same instants in a row): the very same calls on the
        # very same times, so the values are those of a fresh evaluation
        self._memo_sun: tuple[bytes, np.ndarray] | None = None
        self._memo_r: tuple[bytes, np.ndarray] | None = None
        # epv00 costs ~35 us per time: exact every 600 s, cubic between (error < 1e-5 m)
        self._sun = KnotInterpolator(lambda t: sun_position_N(epoch, t), SUN_KNOT_S, 86400.0)
        if field_model != "none":
            model = DipoleField(epoch) if field_model == "dipole" else IgrfField(epoch)
            self._field = FieldOnOrbit(model, orbit, epoch)

    @property
    def has_field(self) -> bool:
        """True unless the field model is ``none``."""
        return self._field is not None

    def b_N(self, t_s) -> np.ndarray:
        """Geomagnetic field at the spacecraft [T], N axes, (n, 3)."""
        if self._field is None:
            raise RuntimeError("no magnetic field model (magnetic_field.model is 'none')")
        return self._field.b_N(t_s)

    def _t(self, t_s) -> np.ndarray:
        return np.atleast_1d(np.asarray(t_s, float))

    def _sun_position(self, t: np.ndarray) -> np.ndarray:
        """The interpolated geocentric Sun [m] (n, 3) at ``t``, the last times' reused."""
        key = t.tobytes()
        m = self._memo_sun
        if m is None or m[0] != key:
            s = self._sun(t)
            s.flags.writeable = False
            self._memo_sun = m = (key, s)
        return m[1]

    def _orbit_positions(self, t: np.ndarray) -> np.ndarray:
        """``orbit.positions_N(t)`` [m] (n, 3), the last times' reused (an orbit error
        raises and caches nothing)."""
        key = t.tobytes()
        m = self._memo_r
        if m is None or m[0] != key:
            r = np.asarray(self.orbit.positions_N(t))
            r.flags.writeable = False
            self._memo_r = m = (key, r)
        return m[1]

    def sun_N(self, t_s) -> np.ndarray:
        """Unit vector to the Sun (n, 3), N axes: from the spacecraft (from Earth's centre
        without an orbit); the fixed model gives ``sun_direction_N``."""
        t = self._t(t_s)
        if self.sun_model == "fixed":
            return np.tile(self.sun_direction_N, (t.size, 1))
        s = self._sun_position(t)
        if self.orbit is not None:
            s = s - self._orbit_positions(t)
        return s / np.linalg.norm(s, axis=1)[:, None]

    def illumination(self, t_s) -> np.ndarray:
        """Illuminated fraction in [0, 1] (n,); 1 without an orbit. The fixed Sun is placed
        at 1 au along ``sun_direction_N`` for the shadow geometry."""
        t = self._t(t_s)
        if self.orbit is None:
            return np.ones(t.size)
        if self.sun_model == "fixed":
            s = np.tile(self.sun_direction_N * 149597870700.0, (t.size, 1))
        else:
            s = self._sun_position(t)
        return illumination(self._orbit_positions(t), s)

    def earth_N(self, t_s) -> np.ndarray:
        """Unit vector spacecraft -> Earth's centre (n, 3), N axes (needs an orbit)."""
        r = self._positions(t_s)
        return -r / np.linalg.norm(r, axis=1)[:, None]

    def earth_angular_radius(self, t_s) -> np.ndarray:
        """Angular radius of the spherical Earth seen from the spacecraft [rad] (n,)."""
        d = np.linalg.norm(self._positions(t_s), axis=1)
        return np.arcsin(np.clip(EARTH_RADIUS_M / d, 0.0, 1.0))

    def _positions(self, t_s) -> np.ndarray:
        if self.orbit is None:
            raise RuntimeError("the Earth direction needs an orbit")
        return self._orbit_positions(self._t(t_s))
