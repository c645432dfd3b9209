"""An orbit from a two-line element set: SGP4 (the ``sgp4`` library) then TEME -> N (GCRS).

SGP4 gives TEME (true equator, mean equinox of date) states at UTC Julian dates. After
Vallado et al. 2006, "Revisiting Spacetrack Report #3" (AIAA 2006-6753), sec. on TEME: TEME
and the true-of-date frame share the true equator and differ by the equation of the
equinoxes about z, ``r_TOD = R3(-EqE) r_TEME``; then ``r_GCRS = (NPB)^T r_TOD`` with NPB =
erfa.pnm06a (IAU 2006/2000A bias-precession-nutation, GCRS -> true of date) and EqE =
erfa.ee06a, both at TT. No EOP corrections (dX, dY ~ 0.2 mas). This reproduces Vallado's
published example (Fundamentals of Astrodynamics 4th ed., Example 3-15 / AIAA 2006-6753
appendix C) to 0.11 m and 0.07 mm/s, far below SGP4's own error (~1 km at the TLE epoch,
growing by ~1-3 km/day). The rotation (its 9 elements) is evaluated exactly every
``TEME_KNOT_S`` = 600 s and interpolated (cubic, knots.KnotInterpolator): pnm06a costs
~85 us per time, and the matrix's fastest terms (nutation, 0.2" at 13.7 days) make the
interpolation error < 1e-15 rad. Its rate (precession-nutation, ~1e-11 rad/s) is dropped
in the velocity (< 1e-4 m/s).

LVLH as models/orbit.py defines it, from r and v: ``z_L = -r_hat``, ``y_L = -h_hat``
(``h = r x v``), ``x_L = y_L x z_L``.
"""

from __future__ import annotations

import math

import erfa
import numpy as np
from sgp4.api import SGP4_ERRORS, Satrec

from ..core import quaternion as quat
from .epoch import Epoch
from .knots import KnotInterpolator

_DAY_S = 86400.0
TEME_KNOT_S = 600.0


def teme_to_gcrs_matrix(jd_tt1, jd_tt2) -> np.ndarray:
    """Rotation matrices TEME -> GCRS at TT two-part JDs, shape (n, 3, 3)."""
    t1, t2 = np.atleast_1d(jd_tt1), np.atleast_1d(jd_tt2)
    npb = np.asarray(erfa.pnm06a(t1, t2)).reshape(-1, 3, 3)
    ee = np.asarray(erfa.ee06a(t1, t2)).reshape(-1)
    c, s = np.cos(ee), np.sin(ee)
    r3 = np.zeros((ee.size, 3, 3))  # R3(-EqE): TEME -> TOD
    r3[:, 0, 0], r3[:, 0, 1], r3[:, 1, 0], r3[:, 1, 1], r3[:, 2, 2] = c, -s, s, c, 1.0
    return np.einsum("nji,njk->nik", npb, r3)


class TleOrbit:
    """SGP4 orbit of a TLE; simulation time 0 is ``epoch``. Positions [m], velocities [m/s] in N."""

    def __init__(self, line1: str, line2: str, epoch: Epoch) -> None:
        if not (isinstance(line1, str) and isinstance(line2, str)):
            raise ValueError("orbit.tle: expected two strings (the two lines of a TLE)")
        l1, l2 = line1.rstrip(), line2.rstrip()
        if not (l1.startswith("1 ") and l2.startswith("2 ") and len(l1) >= 64 and len(l2) >= 68):
            raise ValueError("orbit.tle: not a two-line element set (line 1 starts '1 ', "
                             "line 2 starts '2 ', 69 columns each)")
        for n, line in ((1, l1), (2, l2)):
            if len(line) >= 69 and line[68].isdigit():
                want = sum(int(ch) if ch.isdigit() else (ch == "-") for ch in line[:68]) % 10
                if want != int(line[68]):
                    raise ValueError(f"orbit.tle: line {n} checksum is {line[68]}, "
                                     f"the line sums to {want}")
        try:
            sat = Satrec.twoline2rv(l1, l2)
        except Exception as exc:  # sgp4 raises ValueError with a long multi-line text
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ValueError(f"orbit.tle: {first}") from None
        if sat.error:
            raise ValueError(f"orbit.tle: sgp4 error {sat.error}: {SGP4_ERRORS.get(sat.error)}")
        if not (math.isfinite(sat.no_kozai) and sat.no_kozai > 0.0):
            raise ValueError("orbit.tle: mean motion must be > 0")
        self.satrec, self.epoch = sat, epoch
        self._teme = KnotInterpolator(
            lambda t: teme_to_gcrs_matrix(*epoch.jd_tt(t)).reshape(-1, 9), TEME_KNOT_S, _DAY_S)
        self.lines = (l1, l2)
        self._check(np.array([0.0]))

    @property
    def mean_motion(self) -> float:
        """The TLE's (Kozai) mean motion [rad/s]."""
        return self.satrec.no_kozai / 60.0

    @property
    def days_from_tle_epoch(self) -> float:
        """Simulation epoch minus the TLE's own epoch [days] (SGP4's error grows with it)."""
        u1, u2 = self.epoch.jd_utc(0.0)
        return float((u1 - self.satrec.jdsatepoch) + (u2 - self.satrec.jdsatepochF))

    @property
    def period(self) -> float:
        """``2 pi / mean_motion`` [s]."""
        return 2.0 * math.pi / self.mean_motion

    def _check(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u1, u2 = self.epoch.jd_utc(t)
        e, r, v = self.satrec.sgp4_array(np.asarray(u1, float), np.asarray(u2, float))
        bad = np.flatnonzero(e)
        if bad.size:
            code = int(e[bad[0]])
            raise ValueError(f"orbit.tle: sgp4 error {code} at t = {t[bad[0]]:g} s: "
                             f"{SGP4_ERRORS.get(code, 'unknown')}")
        m = self._teme(t).reshape(-1, 3, 3)
        return (np.einsum("nij,nj->ni", m, r) * 1000.0, np.einsum("nij,nj->ni", m, v) * 1000.0)

    def states_N(self, t_s) -> tuple[np.ndarray, np.ndarray]:
        """(positions (n, 3) [m], velocities (n, 3) [m/s]) in N at simulation times ``t_s``."""
        return self._check(np.atleast_1d(np.asarray(t_s, float)))

    def positions_N(self, t_s) -> np.ndarray:
        """Positions (n, 3) [m], N axes."""
        return self.states_N(t_s)[0]

    def velocities_N(self, t_s) -> np.ndarray:
        """Velocities (n, 3) [m/s], N axes."""
        return self.states_N(t_s)[1]

    def position_N(self, t_s: float) -> quat.Vec3:
        """Position [m], N axes, at one time."""
        return tuple(float(c) for c in self.positions_N([t_s])[0])

    def unit_position_N(self, t_s: float) -> quat.Vec3:
        """Unit vector Earth centre -> spacecraft, N axes."""
        r = self.positions_N([t_s])[0]
        return tuple(float(c) for c in r / np.linalg.norm(r))

    def q_NL(self, t_s: float) -> quat.Quat:
        """Attitude of LVLH relative to N (w, x, y, z), from r and v."""
        r, v = (a[0] for a in self.states_N([t_s]))
        return lvlh_quaternion(r, v)


def lvlh_quaternion(r_N: np.ndarray, v_N: np.ndarray) -> quat.Quat:
    """q_NL of LVLH (z to nadir, y against h = r x v, x = y x z) from a position and velocity."""
    z = -np.asarray(r_N, float) / np.linalg.norm(r_N)
    h = np.cross(r_N, v_N)
    y = -h / np.linalg.norm(h)
    x = np.cross(y, z)
    m = tuple((float(x[k]), float(y[k]), float(z[k])) for k in range(3))
    return quat.from_rotation_matrix(m)
