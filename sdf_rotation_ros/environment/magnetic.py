"""The geomagnetic field: IGRF-14 (through ppigrf) or its tilted centred dipole, Earth-fixed.

Both models take Earth-fixed Cartesian positions ``r_E`` (n, 3) [m] and return the field
``b_E`` (n, 3) [T] in the same axes. The coefficients are IGRF-14's (the ``IGRF14.shc`` that
ppigrf ships, read with ppigrf's own ``read_shc``) at the epoch, linear in decimal years as
IGRF defines (ppigrf's own interpolation is linear in datetime, so it is given the datetime
that makes the two agree; the 2025-2030 column is the secular-variation extrapolation); they
are held at the epoch during a run (secular variation < ~100 nT/yr, < 0.3 nT per day).

- ``DipoleField``: degree 1 only, ``V = a (a/r)^2 (m . r_hat)`` with ``m = (g11, h11, g10)``,
  ``B = (a/r)^3 [3 (m . r_hat) r_hat - m]``, ``a = 6371.2 km``.
- ``IgrfField``: ppigrf.igrf_gc (geocentric r, colatitude, longitude) to degree 13; its
  (B_r, B_theta, B_phi) are turned into Earth-fixed Cartesian components. One call costs
  ~20 ms whatever the number of points (it rereads the coefficient file), so
  ``FieldOnOrbit`` evaluates it on a knot grid in blocks and interpolates (below).

``FieldOnOrbit(field, orbit, epoch).b_N(t_s)``: B at the spacecraft in N. Dipole: exact at
every time. IGRF: exact values at knots every ``KNOT_S`` seconds, computed
``BLOCK_S`` seconds at a time (one ppigrf call per block, a few blocks cached), and the
4-point cubic Lagrange interpolant on the knots around t (knots.KnotInterpolator). Its
error is at most ``3/128 h^4 max|d^4 B/dt^4|``: B along a LEO orbit varies on the orbital
time scale (|B| ~ 5e4 nT, harmonics k n with n ~ 1.1e-3 rad/s), so at h = 5 s the bound is
~1e-4 nT; measured on a 500 km polar orbit: 2e-6 nT (the test asks < 1e-3 nT).
"""

from __future__ import annotations

import datetime as _dt
import warnings

import numpy as np

from .earth import to_earth_fixed, to_inertial
from .epoch import Epoch
from .knots import KnotInterpolator

FIELD_MODELS = ("none", "dipole", "igrf")
IGRF_REFERENCE_RADIUS_M = 6371200.0
KNOT_S = 5.0
BLOCK_S = 600.0
_NT = 1e-9
_POLE_DEG = 1e-7  # colatitude kept this far from the poles (ppigrf divides B_phi by sin)


def _ppigrf():
    from ppigrf import ppigrf  # the module (read_shc, shc_fn_igrf14); lazy: it pulls pandas
    return ppigrf


def _model_datetime(epoch: Epoch, g) -> _dt.datetime:
    """The datetime to give ppigrf so that its interpolation (linear in datetime between the
    tabulated models) equals IGRF's own (linear in decimal years)."""
    y = epoch.decimal_year()
    years = np.array([t.year + (t.day_of_year - 1) / 365.0 for t in g.index])  # 1900.0, 1905.0..
    if not years[0] <= y <= years[-1]:
        raise ValueError(f"epoch {epoch.iso} outside IGRF-14's span "
                         f"{g.index[0].date()} .. {g.index[-1].date()}")
    k = min(int(np.searchsorted(years, y, side="right")) - 1, years.size - 2)
    t0, t1 = g.index[k].to_pydatetime(), g.index[k + 1].to_pydatetime()
    return t0 + (t1 - t0) * ((y - years[k]) / (years[k + 1] - years[k]))


def igrf_degree1(epoch: Epoch) -> tuple[float, float, float]:
    """IGRF-14 ``(g10, g11, h11)`` [nT] at the epoch, linear in time between the models."""
    g, h = _ppigrf().read_shc(_ppigrf().shc_fn_igrf14)
    when = np.datetime64(_model_datetime(epoch, g), "ns").astype(np.int64)
    knots = g.index.values.astype("datetime64[ns]").astype(np.int64)
    g10 = float(np.interp(when, knots, g[(1, 0)].to_numpy(float)))
    g11 = float(np.interp(when, knots, g[(1, 1)].to_numpy(float)))
    h11 = float(np.interp(when, knots, h[(1, 1)].to_numpy(float)))
    return g10, g11, h11


class DipoleField:
    """Tilted centred dipole from IGRF-14's degree 1 at the epoch; ``b_E(r_E)`` [T], E axes."""

    def __init__(self, epoch: Epoch) -> None:
        g10, g11, h11 = igrf_degree1(epoch)
        self.m_nT = np.array([g11, h11, g10])
        self.b0 = float(np.linalg.norm(self.m_nT)) * _NT
        """Equatorial field at the reference radius [T]."""

    def b_E(self, r_E: np.ndarray) -> np.ndarray:
        """Field [T] at Earth-fixed positions ``r_E`` (n, 3) [m]."""
        r = np.asarray(r_E, float).reshape(-1, 3)
        d = np.linalg.norm(r, axis=1)
        u = r / d[:, None]
        k = (IGRF_REFERENCE_RADIUS_M / d) ** 3 * _NT
        return k[:, None] * (3.0 * (u @ self.m_nT)[:, None] * u - self.m_nT)


def spherical_to_cartesian(r_E: np.ndarray, b_r, b_theta, b_phi) -> np.ndarray:
    """Field components (radial, south, east) at ``r_E`` (n, 3) -> Earth-fixed Cartesian."""
    r = np.asarray(r_E, float).reshape(-1, 3)
    rho = np.hypot(r[:, 0], r[:, 1])
    th, ph = np.arctan2(rho, r[:, 2]), np.arctan2(r[:, 1], r[:, 0])
    st, ct, sp, cp = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    e_r = np.stack([st * cp, st * sp, ct], axis=1)
    e_t = np.stack([ct * cp, ct * sp, -st], axis=1)
    e_p = np.stack([-sp, cp, np.zeros_like(sp)], axis=1)
    return (np.asarray(b_r)[:, None] * e_r + np.asarray(b_theta)[:, None] * e_t
            + np.asarray(b_phi)[:, None] * e_p)


class IgrfField:
    """IGRF-14 to degree 13 through ppigrf (geocentric), at the epoch; ``b_E(r_E)`` [T]."""

    def __init__(self, epoch: Epoch) -> None:
        g, _h = _ppigrf().read_shc(_ppigrf().shc_fn_igrf14)
        self.date = _model_datetime(epoch, g)

    def b_E(self, r_E: np.ndarray) -> np.ndarray:
        """Field [T] at Earth-fixed positions ``r_E`` (n, 3) [m]: one ppigrf call."""
        r = np.asarray(r_E, float).reshape(-1, 3)
        d = np.linalg.norm(r, axis=1)
        th = np.degrees(np.arctan2(np.hypot(r[:, 0], r[:, 1]), r[:, 2]))
        th = np.clip(th, _POLE_DEG, 180.0 - _POLE_DEG)
        ph = np.degrees(np.arctan2(r[:, 1], r[:, 0]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            br, bt, bp = _ppigrf().igrf_gc(d / 1000.0, th, ph, self.date)
        return spherical_to_cartesian(r, br[0], bt[0], bp[0]) * _NT


class FieldOnOrbit:
    """B in N [T] at the spacecraft of ``orbit`` (anything with ``positions_N(t)``)."""

    def __init__(self, field, orbit, epoch: Epoch, knot_s: float = KNOT_S,
                 block_s: float = BLOCK_S, cache_blocks: int = 4) -> None:
        self.field, self.orbit, self.epoch = field, orbit, epoch
        self.exact = isinstance(field, DipoleField)
        self._knots = KnotInterpolator(self.exact_b_N, knot_s, block_s, cache_blocks)

    def exact_b_N(self, t_s) -> np.ndarray:
        """The model evaluated at each time (no interpolation) [T], (n, 3)."""
        t = np.atleast_1d(np.asarray(t_s, float))
        r_E = to_earth_fixed(self.epoch, t, self.orbit.positions_N(t))
        return to_inertial(self.epoch, t, self.field.b_E(r_E))

    def b_N(self, t_s) -> np.ndarray:
        """B at the spacecraft [T], N axes, (n, 3), at simulation times ``t_s`` [s]."""
        return self.exact_b_N(t_s) if self.exact else self._knots(t_s)
