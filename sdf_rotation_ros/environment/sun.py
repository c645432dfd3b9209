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


def illumination(r_N: np.ndarray, sun_N_pos: np.ndarray) -> np.ndarray:
    """Illuminated fraction in [0, 1], shape (n,): spacecraft at ``r_N`` (n, 3) [m] from
    Earth's centre, Sun at ``sun_N_pos`` (n, 3) [m] from Earth's centre."""
    r = np.asarray(r_N, float).reshape(-1, 3)
    s = np.broadcast_to(np.asarray(sun_N_pos, float).reshape(-1, 3), r.shape) - r  # sc -> Sun
    dr, ds = np.linalg.norm(r, axis=1), np.linalg.norm(s, axis=1)
    a = np.arcsin(np.clip(SUN_RADIUS_M / ds, 0.0, 1.0))
    b = np.arcsin(np.clip(EARTH_RADIUS_M / np.maximum(dr, EARTH_RADIUS_M), 0.0, 1.0))
    c = np.arccos(np.clip(-np.einsum("ij,ij->i", r, s) / (dr * ds), -1.0, 1.0))
    out = np.ones_like(c)
    full = c < b - a                     # Sun disc wholly behind Earth's: umbra
    annular = (c < a - b) & ~full        # Earth disc wholly inside the Sun's
    part = (c < a + b) & ~full & ~annular
    out[full] = 0.0
    out[annular] = 1.0 - (b[annular] / a[annular]) ** 2
    if part.any():
        ap, bp, cp = a[part], b[part], c[part]
        x = (cp * cp + ap * ap - bp * bp) / (2.0 * cp)
        y = np.sqrt(np.maximum(ap * ap - x * x, 0.0))
        area = (ap * ap * np.arccos(np.clip(x / ap, -1.0, 1.0))
                + bp * bp * np.arccos(np.clip((cp - x) / bp, -1.0, 1.0)) - cp * y)
        out[part] = 1.0 - area / (np.pi * ap * ap)
    return np.clip(out, 0.0, 1.0)
