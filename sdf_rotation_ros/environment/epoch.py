"""The simulation epoch: the UTC instant of simulation time 0, and its time scales.

Simulation time ``t_s`` [s] is uniform (SI seconds, like TAI), so ``TAI(t) = TAI(epoch) + t``
and ``TT = TAI + 32.184 s``; UTC follows from TAI through erfa's leap-second table
(``erfa.dat``), so a leap second inside a run is handled. All Julian dates are two-part
``(jd1, jd2)`` for full precision (``jd1`` the epoch's day number, ``jd2`` the fraction).

Accepted text (strict ISO 8601, UTC only): ``YYYY-MM-DDTHH:MM:SS[.fff...]`` followed by ``Z``
or ``+00:00``. A date without a time, a local time without an offset, or any other offset is
refused (a start time is an instant, not a day; a non-UTC offset is almost always a mistake).
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass

import erfa
import numpy as np

from ..core.checks import clip

DEFAULT_EPOCH = "2027-01-01T00:00:00Z"
"""Default epoch: 2027-01-01 00:00:00 UTC (TT - UTC = 69.184 s, no leap second announced)."""

TT_MINUS_TAI_S = 32.184
_DAY_S = 86400.0
_FORM = re.compile(r"(\d{4})-(\d{2})-(\d{2})T(\d{2}):(\d{2}):(\d{2}(?:\.\d{1,9})?)(Z|\+00:00)")
_EXAMPLE = "expected an ISO 8601 UTC instant such as '2027-03-20T12:00:00Z' (offset Z or +00:00)"


@dataclass(frozen=True)
class Epoch:
    """A UTC instant (``iso``, normalised text) with its TAI and TT two-part Julian dates."""

    iso: str
    tai1: float
    tai2: float

    def jd_tai(self, t_s) -> tuple[np.ndarray, np.ndarray]:
        """TAI two-part JD at simulation time(s) ``t_s`` [s]."""
        return np.full(np.shape(t_s), self.tai1), self.tai2 + np.asarray(t_s, float) / _DAY_S

    def jd_tt(self, t_s) -> tuple[np.ndarray, np.ndarray]:
        """TT two-part JD at simulation time(s) ``t_s`` [s] (also used as TDB:
        ``abs(TDB - TT)`` < 2 ms)."""
        j1, j2 = self.jd_tai(t_s)
        return j1, j2 + TT_MINUS_TAI_S / _DAY_S

    def jd_utc(self, t_s) -> tuple[np.ndarray, np.ndarray]:
        """UTC two-part quasi-JD (erfa's convention in a leap-second day) at ``t_s`` [s]."""
        j1, j2 = self.jd_tai(t_s)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", erfa.ErfaWarning)  # "dubious year": far future
            u1, u2 = erfa.taiutc(j1, j2)
        return np.asarray(u1, float), np.asarray(u2, float)

    def decimal_year(self) -> float:
        """The epoch as a UTC calendar year with fraction (for coefficient tables)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", erfa.ErfaWarning)  # "dubious year": far future
            u = erfa.taiutc(self.tai1, self.tai2)
            y = erfa.d2dtf("UTC", 9, *u)[0]
            j0 = erfa.dtf2d("UTC", int(y), 1, 1, 0, 0, 0.0)
            j1 = erfa.dtf2d("UTC", int(y) + 1, 1, 1, 0, 0, 0.0)
        return float(y) + ((u[0] - j0[0]) + (u[1] - j0[1])) / ((j1[0] - j0[0]) + (j1[1] - j0[1]))


def parse_epoch(text: str) -> Epoch:
    """Parse an ISO 8601 UTC instant; one-line ``ValueError`` showing the expected form."""
    given = clip(repr(text))  # untrusted: a huge value makes one short line
    if not isinstance(text, str):
        raise ValueError(f"epoch: {_EXAMPLE}, got {given}")
    m = _FORM.fullmatch(text.strip())
    if m is None:
        raise ValueError(f"epoch: {_EXAMPLE}, got {given}")
    y, mo, d, hh, mi = (int(m.group(k)) for k in range(1, 6))
    sec = float(m.group(6))
    if not 1900 <= y <= 2100:
        raise ValueError(f"epoch: year {y} outside 1900..2100 (leap seconds, IGRF), got {given}")
    # erfa warns "dubious year" past its leap-second table (then UTC - TAI is held at the
    # last value): accepted; any other warning (e.g. seconds past the end of the day) refused
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", erfa.ErfaWarning)
            u1, u2 = erfa.dtf2d("UTC", y, mo, d, hh, mi, sec)
            t1, t2 = erfa.utctai(u1, u2)
        bad = [w for w in caught if "dubious year" not in str(w.message)]
        if bad:
            raise ValueError(str(bad[0].message))
    except (ValueError, erfa.ErfaError) as exc:
        raise ValueError(f"epoch: not a valid UTC instant ({exc}); {_EXAMPLE}, got {given}") \
            from None
    iso = f"{y:04d}-{mo:02d}-{d:02d}T{hh:02d}:{mi:02d}:{m.group(6)}Z"
    # keep the day number exact in jd1 and the fraction in jd2
    t1, t2 = float(t1), float(t2)
    whole = np.floor(t1 + t2 - 0.5) + 0.5
    return Epoch(iso=iso, tai1=float(whole), tai2=float((t1 - whole) + t2))
