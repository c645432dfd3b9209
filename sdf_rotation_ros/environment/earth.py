"""Earth rotation: N (GCRS axes) -> E (Earth-fixed) by the Earth Rotation Angle only.

``r_E = R3(ERA) r_N`` with ``ERA = erfa.era00(UT1)`` (IAU 2000, SOFA) and UT1 taken = UTC:
|UT1 - UTC| < 0.9 s, i.e. at most 0.9 s x 7.29e-5 rad/s = 6.6e-5 rad (13.5") of longitude.
Precession, nutation and polar motion are neglected (the size is in
docs/explanation/environment.md). Earth is the WGS-84 equatorial sphere for eclipses.
"""

from __future__ import annotations

import erfa
import numpy as np

from .epoch import Epoch

EARTH_RADIUS_M = 6378137.0
"""WGS-84 equatorial radius [m]: the spherical Earth of the eclipse and Earth-limb models."""


def era(epoch: Epoch, t_s) -> np.ndarray:
    """Earth Rotation Angle [rad] at simulation time(s) ``t_s`` [s] (UT1 = UTC)."""
    u1, u2 = epoch.jd_utc(np.atleast_1d(np.asarray(t_s, float)))
    return np.asarray(erfa.era00(u1, u2), float)


def r_EN(epoch: Epoch, t_s) -> np.ndarray:
    """Rotation matrices N -> E, (n, 3, 3): ``R3(ERA) = [[c, s, 0], [-s, c, 0], [0, 0, 1]]``."""
    th = era(epoch, t_s)
    c, s = np.cos(th), np.sin(th)
    m = np.zeros((*th.shape, 3, 3))
    m[:, 0, 0] = c
    m[:, 0, 1] = s
    m[:, 1, 0] = -s
    m[:, 1, 1] = c
    m[:, 2, 2] = 1.0
    return m


def to_earth_fixed(epoch: Epoch, t_s, v_N: np.ndarray) -> np.ndarray:
    """Vectors (n, 3) in N -> E at the times ``t_s`` (n,)."""
    return np.einsum("nij,nj->ni", r_EN(epoch, t_s), np.asarray(v_N, float).reshape(-1, 3))


def to_inertial(epoch: Epoch, t_s, v_E: np.ndarray) -> np.ndarray:
    """Vectors (n, 3) in E -> N at the times ``t_s`` (n,)."""
    return np.einsum("nji,nj->ni", r_EN(epoch, t_s), np.asarray(v_E, float).reshape(-1, 3))
