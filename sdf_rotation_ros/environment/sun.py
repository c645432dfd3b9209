"""The Sun: geocentric position from erfa.epv00 and the illuminated fraction in Earth's shadow.

``sun_position_N``: geometric geocentric Sun = - (heliocentric Earth) of ``erfa.epv00``
(VSOP2000-fitted series, ~ 5 km in the Earth's position, BCRS axes = GCRS axes to < 1 mas),
argument TDB taken = TT (|TDB - TT| < 1.7 ms). Neglected: light time (8.3 min; the
geometric direction differs from the apparent one by the annual aberration, < 20.5" =
0.0057 deg) and the Sun's parallax from the spacecraft is NOT neglected by ``Environment``
(it subtracts r_N).

``illumination``: conical umbra/penumbra with disc overlap (Montenbruck & Gill, Satellite
Orbits, 2000, sec. 3.4.2): apparent radii ``a = asin(R_sun / |s - r|)`` (Sun),
``b = asin(R_E / |r|)`` (Earth), separation ``c`` between the two centres seen from the
spacecraft; fraction = 1 - overlap area / (pi a^2). Sun radius 695 700 km (IAU 2015
nominal solar radius, Resolution B3); Earth the sphere of ``EARTH_RADIUS_M``.
"""

from __future__ import annotations

import erfa
import numpy as np

from ..models.noise import cross_rows
from .earth import EARTH_RADIUS_M
from .epoch import Epoch

SUN_MODELS = ("fixed", "ephemeris")
SUN_RADIUS_M = 6.957e8
AU_M = 149597870700.0


def sun_position_N(epoch: Epoch, t_s) -> np.ndarray:
    """Geocentric position of the Sun [m], N axes, shape (n, 3), at simulation times ``t_s``."""
    t1, t2 = epoch.jd_tt(np.atleast_1d(np.asarray(t_s, float)))
    pvh, _pvb = erfa.epv00(t1, t2)
    return -np.asarray(pvh["p"], float).reshape(-1, 3) * AU_M


def _segment(radius: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Area of a circular segment of half-angle ``half`` [rad]: R^2 (2h - sin 2h) / 2,
    by its series for small angles (no cancellation)."""
    th = 2.0 * half
    small = th < 0.1
    t2 = th * th
    series = th * t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0)))
    return 0.5 * radius * radius * np.where(small, series, th - np.sin(th))


def illumination(r_N: np.ndarray, sun_N_pos: np.ndarray) -> np.ndarray:
    """Illuminated fraction in [0, 1], shape (n,): spacecraft at ``r_N`` (n, 3) [m] from
    Earth's centre, Sun at ``sun_N_pos`` (n, 3) [m] from Earth's centre.

    The uncovered part of the Sun's disc is computed from the two circular segments of the
    overlap lens (half-angles by atan2), so a thin sliver near the umbra or a thin bite near
    first contact keeps its relative precision."""
    r = np.asarray(r_N, float).reshape(-1, 3)
    s = np.broadcast_to(np.asarray(sun_N_pos, float).reshape(-1, 3), r.shape) - r  # sc -> Sun
    dr, ds = np.linalg.norm(r, axis=1), np.linalg.norm(s, axis=1)
    a = np.arcsin(np.clip(SUN_RADIUS_M / ds, 0.0, 1.0))
    b = np.arcsin(np.clip(EARTH_RADIUS_M / np.maximum(dr, EARTH_RADIUS_M), 0.0, 1.0))
    c = np.arctan2(np.linalg.norm(cross_rows(-r, s), axis=1), -np.einsum("ij,ij->i", r, s))
    out = np.ones_like(c)
    full = c <= b - a                    # Sun disc wholly behind Earth's: umbra
    annular = (c <= a - b) & ~full       # Earth disc wholly inside the Sun's
    part = (c < a + b) & ~full & ~annular
    out[full] = 0.0
    out[annular] = 1.0 - (b[annular] / a[annular]) ** 2
    if part.any():
        ap, bp, cp = a[part], b[part], c[part]
        x = ((cp - bp) * (cp + bp) + ap * ap) / (2.0 * cp)  # Sun centre -> chord, along c
        y = np.sqrt(np.maximum((ap - x) * (ap + x), 0.0))    # half-chord
        earth_seg = _segment(bp, np.arctan2(y, cp - x))
        sun_disc = np.pi * ap * ap
        # x >= 0: the lens is the Sun's minor segment + Earth's segment (a bite);
        # x < 0: the uncovered part is the Sun's minor segment beyond the chord minus Earth's
        bite = x >= 0.0
        uncovered = np.where(bite, sun_disc - _segment(ap, np.arctan2(y, x)) - earth_seg,
                             _segment(ap, np.arctan2(y, -x)) - earth_seg)
        out[part] = uncovered / sun_disc
    return np.clip(out, 0.0, 1.0)
