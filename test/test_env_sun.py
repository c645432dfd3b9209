"""Sun and Earth's shadow (environment/sun.py, Environment) against independent references.

Sun direction: erfa.plan94 (Simon et al. 1994 analytical theory, a different theory from
epv00's series) gives the heliocentric Earth-Moon barycentre; the geocentric Sun is taken
as minus that. The barycentre is up to 4 700 km from Earth's centre (6.5" seen from the
Sun) and plan94 is good to a few arcsec, so the two agree to ~9" over 2027; the test asks
0.005 deg (18"), inside the issue's 0.01 deg, and far below a sign or frame error.

Eclipse: the conical model's boundaries are the two cones tangent to Earth and Sun: the
penumbral cone (vertex sunward at D R_E/(R_S + R_E), sin(half-angle) = (R_S + R_E)/D) and
the umbral cone (vertex behind Earth at D R_E/(R_S - R_E), sin = (R_S - R_E)/D). For a
circular equatorial orbit and the Sun at (cos beta, 0, sin beta) D, the satellite at
argument of latitude u meets them where a quadratic in cos u vanishes (solved here).
"""

import math

import numpy as np
import pytest

from sdf_rotation_ros.environment import Environment, parse_epoch
from sdf_rotation_ros.environment.earth import EARTH_RADIUS_M
from sdf_rotation_ros.environment.sun import AU_M, SUN_RADIUS_M, illumination, sun_position_N
from sdf_rotation_ros.models.orbit import CircularOrbit

R = 6878137.0
STEP = 1e-3  # s


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_sun_direction_over_a_year_against_plan94():
    import erfa
    e = parse_epoch("2027-01-01T00:00:00Z")
    t = np.arange(0.0, 366 * 86400.0, 2 * 86400.0)
    got = _unit(sun_position_N(e, t))
    ref = _unit(-erfa.plan94(*e.jd_tt(t), 3)["p"])
    ang = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", got, ref), -1.0, 1.0)))
    assert ang.max() < 0.005, ang.max()
    # the Sun's distance: perihelion in early January (0.9833 au), aphelion in early July
    d = np.linalg.norm(sun_position_N(e, t), axis=1) / AU_M
    assert d.min() == pytest.approx(0.98333, abs=2e-4) and t[d.argmin()] < 6 * 86400.0
    assert d.max() == pytest.approx(1.01670, abs=2e-4)
    assert 180 * 86400.0 < t[d.argmax()] < 190 * 86400.0


def test_sun_at_the_march_equinox_2027():
    """The March equinox of 2027 is 2027-03-20 20:25 UTC (USNO/IMCCE tables): the Sun is
    then at ecliptic longitude 0 of date, i.e. -p_A in J2000 (GCRS) axes, with the general
    precession p_A = 5028.796"/century x 0.272 century = 0.380 deg. So its GCRS declination
    is asin(sin(eps) sin(-p_A)) = -0.151 deg and right ascension -0.349 deg (nutation, 17",
    and aberration, 20", stay below 0.005 deg in declination)."""
    e = parse_epoch("2027-03-20T20:25:00Z")
    s = _unit(sun_position_N(e, np.array([0.0])))[0]
    eps, p_a = math.radians(23.4393), math.radians(5028.796 / 3600 * (27.22 / 100))
    assert math.degrees(math.asin(s[2])) == pytest.approx(
        math.degrees(math.asin(math.sin(eps) * math.sin(-p_a))), abs=0.006)
    assert math.degrees(math.atan2(s[1], s[0])) == pytest.approx(
        math.degrees(math.atan(math.cos(eps) * math.tan(-p_a))), abs=0.015)


def _cos_u(beta: float, kind: str) -> float:
    c, d = math.cos(beta), AU_M
    if kind == "penumbra":
        x0 = d * EARTH_RADIUS_M / (SUN_RADIUS_M + EARTH_RADIUS_M)
        tan2 = math.tan(math.asin((SUN_RADIUS_M + EARTH_RADIUS_M) / d)) ** 2
        qa, qb, qc = R * R * c * c * (1 + tan2), -2 * tan2 * x0 * R * c, tan2 * x0 * x0 - R * R
    else:
        x0 = d * EARTH_RADIUS_M / (SUN_RADIUS_M - EARTH_RADIUS_M)
        tan2 = math.tan(math.asin((SUN_RADIUS_M - EARTH_RADIUS_M) / d)) ** 2
        qa, qb, qc = R * R * c * c * (1 + tan2), 2 * tan2 * x0 * R * c, tan2 * x0 * x0 - R * R
    roots = np.roots([qa, qb, qc])
    return float(min(roots.real))  # the root behind Earth (cos u < 0)


@pytest.mark.parametrize("beta_deg", [0.0, 35.0, 60.0])
def test_eclipse_entry_and_exit_times_to_one_step(beta_deg):
    """On a 1 ms grid the first (last) sample in penumbra (umbra) is within one step of the
    cones' closed-form crossing, and the state changes only once in the window."""
    beta = math.radians(beta_deg)
    orbit = CircularOrbit(radius=R)
    n = orbit.mean_motion
    sun_pos = AU_M * np.array([math.cos(beta), 0.0, math.sin(beta)])
    k = (np.arange(-400, 401) + 0.37) * STEP  # the grid does not hold the event itself
    for kind in ("penumbra", "umbra"):
        u_in = math.acos(_cos_u(beta, kind))
        for t_event, entering in ((u_in / n, True), ((2 * math.pi - u_in) / n, False)):
            t = t_event + k
            f = illumination(orbit.positions_N(t), np.tile(sun_pos, (t.size, 1)))
            inside = f < 1.0 if kind == "penumbra" else f == 0.0
            assert inside.any() and not inside.all()
            idx = np.flatnonzero(inside)
            t_cross = t[idx[0]] if entering else t[idx[-1]]
            assert abs(t_cross - t_event) <= STEP, (kind, entering, t_cross - t_event)
            assert np.all(np.diff(inside.astype(int)) * (1 if entering else -1) >= 0)


def test_penumbra_is_monotonic_and_bounded():
    orbit = CircularOrbit(radius=R)
    n = orbit.mean_motion
    beta = math.radians(20.0)
    sun_pos = AU_M * np.array([math.cos(beta), 0.0, math.sin(beta)])
    t_pe, t_ue = (math.acos(_cos_u(beta, k)) / n for k in ("penumbra", "umbra"))
    t = np.arange(t_pe - 1.0, t_ue + 1.0, STEP)
    f = illumination(orbit.positions_N(t), np.tile(sun_pos, (t.size, 1)))
    assert np.all((f >= 0.0) & (f <= 1.0))
    assert np.all(np.diff(f) <= 0.0)  # entering: never brighter
    assert f[0] == 1.0 and f[-1] == 0.0
    assert 0.3 < f[np.searchsorted(t, 0.5 * (t_pe + t_ue))] < 0.7  # about half at mid-way
    # exit: mirror image, never darker
    t2 = 2 * math.pi / n - t[::-1]
    f2 = illumination(orbit.positions_N(t2), np.tile(sun_pos, (t2.size, 1)))
    assert np.all(np.diff(f2) >= 0.0)


def test_full_sunlight_when_beta_is_large():
    orbit = CircularOrbit(radius=R)
    beta = math.asin(EARTH_RADIUS_M / R) + math.radians(2.0)
    sun_pos = AU_M * np.array([math.cos(beta), 0.0, math.sin(beta)])
    t = np.linspace(0.0, orbit.period, 20001)
    f = illumination(orbit.positions_N(t), np.tile(sun_pos, (t.size, 1)))
    assert np.all(f == 1.0)


def test_environment_sun_earth_and_shadow():
    e = parse_epoch("2027-01-01T00:00:00Z")
    orbit = CircularOrbit(radius=R, inclination=0.5)
    t = np.linspace(0.0, orbit.period, 4001)
    env = Environment(e, orbit, "none", "ephemeris")
    s_from_sc = env.sun_N(t)
    ref = _unit(sun_position_N(e, t) - orbit.positions_N(t))
    np.testing.assert_allclose(s_from_sc, ref, atol=1e-15)
    # the parallax of the spacecraft: up to R / 1 au = 4.6e-5 rad from the geocentric direction
    geo = Environment(e, None, "none", "ephemeris").sun_N(t)
    par = np.arccos(np.clip(np.einsum("ij,ij->i", s_from_sc, geo), -1, 1))
    assert 3e-5 < par.max() < 5e-5
    np.testing.assert_allclose(env.earth_N(t), -_unit(orbit.positions_N(t)), atol=1e-15)
    np.testing.assert_allclose(env.earth_angular_radius(t), math.asin(EARTH_RADIUS_M / R))
    f = env.illumination(t)
    assert f.min() == 0.0 and f.max() == 1.0  # this orbit sees an eclipse
    fixed = Environment(e, orbit, "none", "fixed", (0.0, 2.0, 0.0))
    np.testing.assert_array_equal(fixed.sun_N(t[:3]), np.tile([0.0, 1.0, 0.0], (3, 1)))
    assert fixed.illumination(t).min() == 0.0
    np.testing.assert_array_equal(Environment(e, None).illumination(t[:5]), np.ones(5))
    assert not env.has_field
    with pytest.raises(RuntimeError):
        env.b_N(t)


@pytest.mark.parametrize("kw, key", [
    ({"field_model": "igrf13"}, "magnetic_field.model"), ({"sun_model": "sun"}, "sun.model"),
    ({"sun_direction_N": (0.0, 0.0, 0.0)}, "sun_direction")])
def test_environment_refusals(kw, key):
    with pytest.raises(ValueError, match=key):
        Environment(parse_epoch("2027-01-01T00:00:00Z"), CircularOrbit(radius=R), **kw)


def test_field_model_needs_an_orbit():
    with pytest.raises(ValueError, match="needs an orbit"):
        Environment(parse_epoch("2027-01-01T00:00:00Z"), None, "dipole")


def test_partial_fraction_against_a_quadrature_of_the_discs():
    """Disc-overlap fraction (the model's planar discs of angular radii a, b at separation
    c) vs counting points of a 1601 x 1601 grid over the Sun's disc: agree to 2e-3."""
    rng = np.random.default_rng(7)
    r_sc = np.array([R, 0.0, 0.0])
    d = AU_M
    a = math.asin(SUN_RADIUS_M / d)  # Sun seen from the spacecraft (distance ~ d)
    b = math.asin(EARTH_RADIUS_M / R)
    g = np.linspace(-1.0, 1.0, 1601)
    gx, gy = np.meshgrid(g, g)
    disc = gx * gx + gy * gy <= 1.0
    for c in rng.uniform(b - a, b + a, 6):
        # Sun direction from the spacecraft at angle c from the Earth direction (-x)
        u = np.array([-math.cos(c), math.sin(c), 0.0])
        sun_pos = r_sc + u * math.sqrt(d * d)  # |s - r| = d
        got = illumination(r_sc[None, :], sun_pos[None, :])[0]
        px, py = c + a * gx, a * gy  # Sun disc points; Earth disc centred at 0
        lit = disc & (px * px + py * py > b * b)
        assert got == pytest.approx(lit.sum() / disc.sum(), abs=2e-3), c
