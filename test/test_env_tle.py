"""TLE orbit (environment/tle.py) against published references:

- sgp4's own verification vectors (tcppver.out, Vallado et al. 2006, "Revisiting Spacetrack
  Report #3", AIAA 2006-6753, shipped with the sgp4 package) for satellite 00005: our N
  states turned back to TEME by the inverse of our TEME -> GCRS rotation must reproduce the
  TEME vectors, which checks the epoch/time mapping (minutes since the TLE epoch);
- the TEME -> GCRS rotation against Vallado's worked example (Fundamentals of Astrodynamics
  and Applications, 4th ed., Example 3-15 / AIAA 2006-6753 appendix C): TEME
  (5094.18016210, 6127.64465950, 6380.34453270) km at 2004-04-06 07:51:28.386009 UTC is
  GCRF (5102.50895790, 6123.01140070, 6378.13692820) km; Vallado's route is IAU-76/FK5 with
  EOP corrections, ours IAU 2006/2000A without: the documented accuracy is 0.5 m.
"""

import math
import pathlib

import numpy as np
import pytest
import sgp4

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.environment import parse_epoch
from sdf_rotation_ros.environment.tle import TleOrbit, lvlh_quaternion, teme_to_gcrs_matrix
from sdf_rotation_ros.models.orbit import CircularOrbit

DATA = pathlib.Path(sgp4.__file__).parent
ISS = ("1 25544U 98067A   21020.53488036  .00016717  00000-0  10270-3 0  9054",
       "2 25544  51.6423 353.0312 0000493 320.8755  39.2360 15.49309423 25703")


def _with_checksum(line: str) -> str:
    """Some lines of the verification file carry stale checksums: recompute column 69."""
    return line[:68] + str(sum(int(ch) if ch.isdigit() else ch == "-" for ch in line[:68]) % 10)


def _tle(satnum: str) -> tuple[str, str]:
    lines = (DATA / "SGP4-VER.TLE").read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith(f"1 {satnum}"))
    return _with_checksum(lines[i][:69]), _with_checksum(lines[i + 1][:69])


def _vectors(satnum: str) -> np.ndarray:
    rows, on = [], False
    for ln in (DATA / "tcppver.out").read_text().splitlines():
        if "xx" in ln:
            on = ln.split()[0] == satnum.lstrip("0")
            continue
        if on and ln.strip():
            rows.append([float(v) for v in ln.split()[:7]])
    return np.array(rows)


def _epoch_of(orbit_lines) -> str:
    import erfa
    from sgp4.api import Satrec
    sat = Satrec.twoline2rv(*orbit_lines)
    y, mo, d, (hh, mi, ss, frac) = erfa.d2dtf("UTC", 9, sat.jdsatepoch, sat.jdsatepochF)
    return f"{int(y):04d}-{int(mo):02d}-{int(d):02d}T{hh:02d}:{mi:02d}:{ss:02d}.{frac:09d}Z"


def test_vanguard_against_the_sgp4_verification_vectors():
    lines = _tle("00005")
    ref = _vectors("00005")
    assert ref.shape[0] >= 10
    ep = parse_epoch(_epoch_of(lines))
    orbit = TleOrbit(*lines, ep)
    t = ref[:, 0] * 60.0
    r_N, v_N = orbit.states_N(t)
    m = teme_to_gcrs_matrix(*ep.jd_tt(t))
    r_teme = np.einsum("nji,nj->ni", m, r_N) / 1000.0
    v_teme = np.einsum("nji,nj->ni", m, v_N) / 1000.0
    np.testing.assert_allclose(r_teme, ref[:, 1:4], rtol=0, atol=1e-6)   # km: 1 mm
    np.testing.assert_allclose(v_teme, ref[:, 4:7], rtol=0, atol=1e-8)   # km/s: 1e-5 m/s
    # and N really differs from TEME (2000-06: nutation + precession ~30" -> ~1 km)
    assert np.linalg.norm(r_N / 1000.0 - ref[:, 1:4], axis=1).min() > 0.5


def test_teme_to_gcrs_against_vallados_example():
    ep = parse_epoch("2004-04-06T07:51:28.386009Z")
    m = teme_to_gcrs_matrix(*ep.jd_tt(0.0))[0]
    r = m @ np.array([5094.18016210, 6127.64465950, 6380.34453270])
    v = m @ np.array([-4.746131487, 0.785818041, 5.531931288])
    r_ref = np.array([5102.50895790, 6123.01140070, 6378.13692820])
    v_ref = np.array([-4.7432201570, 0.7905364970, 5.5337557270])
    assert np.linalg.norm(r - r_ref) * 1000.0 < 0.5    # m; measured 0.11 m
    assert np.linalg.norm(v - v_ref) * 1000.0 < 1e-3   # m/s; measured 7e-5 m/s
    # the transposed (wrong-way) rotation is ~17 km off
    assert np.linalg.norm(m.T @ np.array([5094.18016210, 6127.64465950, 6380.34453270])
                          - r_ref) > 10.0


def test_lvlh_matches_the_circular_orbit_definition():
    c = CircularOrbit(radius=6878137.0, inclination=0.9, raan=0.4, u0=0.2)
    for t in (0.0, 700.0, 3100.0):
        r = np.array(c.position_N(t))
        # velocity by a central difference of the position (independent of _axes)
        v = (np.array(c.position_N(t + 1e-3)) - np.array(c.position_N(t - 1e-3))) / 2e-3
        q = lvlh_quaternion(r, v)
        np.testing.assert_allclose(q, c.q_NL(t), atol=1e-9)


def test_tle_orbit_lvlh_axes_and_mean_motion():
    orbit = TleOrbit(*ISS, parse_epoch("2021-01-20T12:50:13Z"))
    assert orbit.mean_motion == pytest.approx(15.49309423 * 2 * math.pi / 86400.0, rel=1e-12)
    assert orbit.period == pytest.approx(86400.0 / 15.49309423, rel=1e-12)
    # TLE epoch 21020.53488036 = 2021-01-20 12:50:13.6631 UTC; the simulation starts 0.6631 s
    # earlier
    assert orbit.days_from_tle_epoch * 86400.0 == pytest.approx(-0.6631, abs=1e-3)
    r, v = (a[0] for a in orbit.states_N([100.0]))
    assert 6.6e6 < np.linalg.norm(r) < 6.9e6 and 7.4e3 < np.linalg.norm(v) < 7.9e3
    q = orbit.q_NL(100.0)
    z_L = np.array(quat.rotate_body_to_inertial(q, (0.0, 0.0, 1.0)))
    y_L = np.array(quat.rotate_body_to_inertial(q, (0.0, 1.0, 0.0)))
    np.testing.assert_allclose(z_L, -r / np.linalg.norm(r), atol=1e-12)
    h = np.cross(r, v)
    np.testing.assert_allclose(y_L, -h / np.linalg.norm(h), atol=1e-12)
    np.testing.assert_allclose(orbit.unit_position_N(100.0), r / np.linalg.norm(r), atol=1e-15)
    np.testing.assert_allclose(orbit.position_N(100.0), r, rtol=0, atol=1e-9)
    np.testing.assert_allclose(orbit.positions_N([100.0])[0], r, rtol=0, atol=0)


def _bad_checksum(line: str) -> str:
    return line[:68] + str((int(line[68]) + 1) % 10)


@pytest.mark.parametrize("lines, needle", [
    ((ISS[0], _bad_checksum(ISS[1])), "checksum"),
    ((ISS[1], ISS[0]), "two-line element set"),
    (("hello", "world"), "two-line element set"),
    ((ISS[0][:30], ISS[1]), "two-line element set"),
    ((ISS[0], ISS[1][:20] + "x" + ISS[1][21:68]), "orbit.tle"),
    (_tle("33334"), "sgp4 error"),
])
def test_bad_tle_refused_in_one_line(lines, needle):
    with pytest.raises(ValueError) as info:
        TleOrbit(*lines, parse_epoch("2021-01-20T12:50:13Z"))
    msg = str(info.value)
    assert "\n" not in msg and needle in msg and msg.startswith("orbit.tle")


def test_sgp4_error_during_propagation_is_one_line():
    lines = _tle("33333")
    orbit = TleOrbit(*lines, parse_epoch(_epoch_of(lines)))
    with pytest.raises(ValueError) as info:
        orbit.positions_N(np.array([0.0, 8640.0]))
    msg = str(info.value)
    assert "\n" not in msg and "sgp4 error 4" in msg and "t = 8640 s" in msg


def test_circular_orbit_positions_N_vectorised():
    c = CircularOrbit(radius=7.0e6, inclination=1.2, raan=-0.7, u0=2.5)
    t = np.linspace(-100.0, 20000.0, 77)
    ref = np.array([c.position_N(float(x)) for x in t])
    np.testing.assert_allclose(c.positions_N(t), ref, rtol=0, atol=1e-8)
