"""Geomagnetic field (environment/magnetic.py) against references written here:

- the IGRF-14 coefficients are read from the .shc file by this test's own parser (not
  ppigrf's reader) and interpolated linearly in time;
- the independent IGRF reference is a Schmidt semi-normalised spherical-harmonic synthesis
  of the scalar potential V written here with scipy.special.lpmv (Condon-Shortley phase
  removed), and B = -grad V by central differences in Cartesian Earth-fixed coordinates
  (step 10 m: truncation ~1e-10 nT, rounding ~1e-6 nT). It shares no code with ppigrf's
  recursion nor with the module's spherical -> Cartesian conversion;
- the Earth rotation of the whole-chain test is the IERS Conventions 2010 eq. 5.15 formula
  of the ERA written here, with the UTC Julian date from calendar arithmetic.
"""

import math
import pathlib

import numpy as np
import pytest
from scipy.special import lpmv

from sdf_rotation_ros.environment import magnetic
from sdf_rotation_ros.environment.epoch import parse_epoch
from sdf_rotation_ros.models.orbit import CircularOrbit

A = 6371200.0
EPOCH = "2027-01-01T00:00:00Z"  # decimal year 2027.0


def _shc_coefficients(year: float) -> dict[tuple[int, int], float]:
    """{(n, m): g_nm, (n, -m): h_nm} [nT] at ``year``, linear between the tabulated years."""
    import ppigrf
    path = pathlib.Path(ppigrf.__file__).with_name("IGRF14.shc")
    rows = [ln.split() for ln in path.read_text().splitlines() if ln.strip() and ln[0] != "#"]
    years = np.array([float(v) for v in rows[1]])
    out = {}
    for row in rows[2:]:
        out[(int(row[0]), int(row[1]))] = float(np.interp(year, years, [float(v) for v in row[2:]]))
    return out


def _potential(coef, r_E: np.ndarray) -> np.ndarray:
    """Scalar potential [nT m] at Earth-fixed points (n, 3)."""
    x, y, z = r_E.T
    r = np.sqrt(x * x + y * y + z * z)
    ct, phi = z / r, np.arctan2(y, x)
    v = np.zeros_like(r)
    for n in range(1, 14):
        for m in range(0, n + 1):
            p = lpmv(m, n, ct) * (-1.0) ** m  # remove the Condon-Shortley phase
            if m > 0:
                p *= math.sqrt(2.0 * math.factorial(n - m) / math.factorial(n + m))
            g, h = coef[(n, m)], coef.get((n, -m), 0.0)
            v += A * (A / r) ** (n + 1) * (g * np.cos(m * phi) + h * np.sin(m * phi)) * p
    return v


def _reference_b_E(coef, r_E: np.ndarray, step: float = 10.0) -> np.ndarray:
    """B = -grad V [nT] by central differences."""
    out = np.empty_like(r_E)
    for k in range(3):
        d = np.zeros(3)
        d[k] = step
        out[:, k] = -(_potential(coef, r_E + d) - _potential(coef, r_E - d)) / (2.0 * step)
    return out


def _spherical_points() -> np.ndarray:
    pts = []
    for r_km, lat, lon in [(6371.2, 0.0, 0.0), (6871.2, 45.0, 30.0), (6878.0, -60.0, 200.0),
                           (7000.0, 80.0, -100.0), (6400.0, -35.0, -50.0),
                           (42164.0, 5.0, 75.0), (6771.0, 89.9, 10.0)]:
        la, lo = math.radians(lat), math.radians(lon)
        pts.append(r_km * 1000.0 * np.array([math.cos(la) * math.cos(lo),
                                             math.cos(la) * math.sin(lo), math.sin(la)]))
    return np.array(pts)


def test_degree1_coefficients_from_the_shc_file():
    coef = _shc_coefficients(2027.0)
    g10, g11, h11 = magnetic.igrf_degree1(parse_epoch(EPOCH))
    assert g10 == pytest.approx(coef[(1, 0)], abs=1e-6)
    assert g11 == pytest.approx(coef[(1, 1)], abs=1e-6)
    assert h11 == pytest.approx(coef[(1, -1)], abs=1e-6)
    # mid-interval as well (IGRF interpolates in decimal years)
    e = parse_epoch("2026-07-02T12:00:00Z")  # 2026.5
    assert magnetic.igrf_degree1(e)[0] == pytest.approx(_shc_coefficients(2026.5)[(1, 0)],
                                                        abs=1e-6)


def test_dipole_closed_form_at_its_poles_and_equator():
    """|B| = 2 B0 (a/r)^3 along the axis at both dipole poles, B0 (a/r)^3 against the
    dipole moment on its equator, with B0 = sqrt(g10^2 + g11^2 + h11^2)."""
    coef = _shc_coefficients(2027.0)
    m = np.array([coef[(1, 1)], coef[(1, -1)], coef[(1, 0)]])
    b0 = np.linalg.norm(m) * 1e-9
    mh = m / np.linalg.norm(m)  # points roughly to geographic south (g10 < 0)
    field = magnetic.DipoleField(parse_epoch(EPOCH))
    d = 7000e3
    k = (A / d) ** 3
    eq1 = np.cross(mh, [0.0, 0.0, 1.0])
    eq1 /= np.linalg.norm(eq1)
    eq2 = np.cross(mh, eq1)
    pts = np.array([d * mh, -d * mh, d * eq1, d * eq2, -d * eq1])
    b = field.b_E(pts)
    for i in (0, 1):  # at both poles: 2 B0 k along +mh (outward at +mh, inward at -mh)
        np.testing.assert_allclose(b[i], 2.0 * b0 * k * mh, rtol=1e-5, atol=1e-13)
    for i in (2, 3, 4):  # on the equator: B0 k along -mh (northward)
        np.testing.assert_allclose(b[i], -b0 * k * mh, rtol=1e-5, atol=1e-13)
    # sanity of direction: above the geographic north pole the field points down
    assert field.b_E(np.array([[0.0, 0.0, d]]))[0, 2] < -1e-5 * k


def test_igrf_against_an_independent_synthesis_to_1_nT():
    coef = _shc_coefficients(2027.0)
    pts = _spherical_points()
    got = magnetic.IgrfField(parse_epoch(EPOCH)).b_E(pts) * 1e9
    ref = _reference_b_E(coef, pts)
    err = np.linalg.norm(got - ref, axis=1)
    assert err.max() < 1.0, err  # measured 2e-5 nT
    assert np.linalg.norm(ref, axis=1).min() > 50.0  # the points are not trivially zero


def test_interpolated_field_on_an_orbit_matches_exact_igrf():
    """Cubic interpolation on 5 s knots vs exact ppigrf at off-knot times over 2 blocks."""
    ep = parse_epoch(EPOCH)
    orbit = CircularOrbit(radius=6878137.0, inclination=math.radians(97.4), raan=0.3, u0=0.1)
    fo = magnetic.FieldOnOrbit(magnetic.IgrfField(ep), orbit, ep)
    t = np.sort(np.random.default_rng(3).uniform(0.0, 1300.0, 400))
    err = np.linalg.norm(fo.b_N(t) - fo.exact_b_N(t), axis=1).max() * 1e9
    assert err < 1e-3, err  # bound 3/128 h^4 max|B''''|: ~2e-4 nT; measured ~2e-6 nT
    # the knots themselves are exact
    tk = np.array([0.0, 5.0, 600.0, 1195.0])
    np.testing.assert_allclose(fo.b_N(tk), fo.exact_b_N(tk), rtol=0, atol=1e-15)


def _era_hand(t_s: np.ndarray) -> np.ndarray:
    jd_utc = 2451545.0 + (np.datetime64("2027-01-01T00:00:00") -
                          np.datetime64("2000-01-01T12:00:00")) / np.timedelta64(1, "D")
    du = jd_utc - 2451545.0 + t_s / 86400.0
    return 2.0 * math.pi * ((0.7790572732640 + 0.00273781191135448 * du + du) % 1.0)


def _rot3(theta):
    c, s = np.cos(theta), np.sin(theta)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, s, z], -1), np.stack([-s, c, z], -1),
                     np.stack([z, z, o], -1)], -2)  # N -> E


def test_whole_chain_dipole_in_N_against_a_rotated_axis():
    """Dipole B_N on an orbit vs the dipole written directly in N with its axis turned by
    -ERA (hand formula): a sign error in either rotation is ~1e4 nT off."""
    ep = parse_epoch(EPOCH)
    coef = _shc_coefficients(2027.0)
    orbit = CircularOrbit(radius=6878137.0, inclination=math.radians(51.6), raan=1.0)
    t = np.linspace(0.0, 6000.0, 61)
    got = magnetic.FieldOnOrbit(magnetic.DipoleField(ep), orbit, ep).b_N(t) * 1e9
    m_E = np.array([coef[(1, 1)], coef[(1, -1)], coef[(1, 0)]])
    m_N = np.einsum("nji,j->ni", _rot3(_era_hand(t)), m_E)
    r = np.array([orbit.position_N(float(x)) for x in t])
    d = np.linalg.norm(r, axis=1)
    u = r / d[:, None]
    ref = (A / d)[:, None] ** 3 * (3.0 * np.einsum("ni,ni->n", m_N, u)[:, None] * u - m_N)
    assert np.abs(got - ref).max() < 1e-3  # nT


def test_whole_chain_igrf_in_N():
    """IGRF B_N on an orbit vs the independent synthesis at hand-rotated positions, turned
    back to N by hand."""
    ep = parse_epoch(EPOCH)
    coef = _shc_coefficients(2027.0)
    orbit = CircularOrbit(radius=6878137.0, inclination=math.radians(97.4), raan=2.0)
    t = np.array([0.0, 333.3, 1234.5, 2717.0, 4000.25])
    got = magnetic.FieldOnOrbit(magnetic.IgrfField(ep), orbit, ep).b_N(t) * 1e9
    rot = _rot3(_era_hand(t))
    r_E = np.einsum("nij,nj->ni", rot, np.array([orbit.position_N(float(x)) for x in t]))
    ref = np.einsum("nji,nj->ni", rot, _reference_b_E(coef, r_E))
    assert np.linalg.norm(got - ref, axis=1).max() < 1.0


def test_pole_is_finite():
    b = magnetic.IgrfField(parse_epoch(EPOCH)).b_E(np.array([[0.0, 0.0, 7e6], [0, 0, -7e6]]))
    assert np.all(np.isfinite(b))


def test_epoch_outside_igrf_refused():
    with pytest.raises(ValueError, match="IGRF"):
        magnetic.DipoleField(parse_epoch("2031-01-01T00:00:00Z"))
    with pytest.raises(ValueError, match="IGRF"):
        magnetic.IgrfField(parse_epoch("1899-01-01T00:00:00Z"))
