"""Earth rotation (environment/earth.py) against the ERA's defining formula (IERS
Conventions 2010, eq. 5.15: ERA = 2 pi (0.7790572732640 + 1.00273781191135448 Du),
Du = JD(UT1) - 2451545.0), written here with the Julian date from calendar arithmetic."""

import math

import numpy as np
import pytest

from sdf_rotation_ros.environment import parse_epoch
from sdf_rotation_ros.environment.earth import era, r_EN, to_earth_fixed, to_inertial


def _era_ref(iso: str, t_s: np.ndarray) -> np.ndarray:
    days = (np.datetime64(iso.rstrip("Z")) - np.datetime64("2000-01-01T12:00:00")) / \
        np.timedelta64(1, "D")
    du = days + t_s / 86400.0
    return 2.0 * math.pi * ((0.7790572732640 + 0.00273781191135448 * du + du) % 1.0)


def test_era_against_the_iers_formula():
    iso = "2027-01-01T00:00:00Z"
    t = np.linspace(0.0, 3 * 86400.0, 301)
    got, ref = era(parse_epoch(iso), t), _era_ref(iso, t)
    diff = np.angle(np.exp(1j * (got - ref)))
    assert np.abs(diff).max() < 1e-10
    # the rate: 2 pi 1.00273781191135448 / 86400 = 7.2921151467e-5 rad/s
    rate = np.unwrap(got)
    assert (rate[-1] - rate[0]) / (t[-1] - t[0]) == pytest.approx(7.2921151467e-5, rel=1e-9)


def test_r_EN_sense_and_round_trip():
    ep = parse_epoch("2027-03-20T12:00:00Z")
    t = np.array([0.0, 1000.0, 50000.0])
    theta = era(ep, t)
    # the Greenwich meridian's direction in N is (cos ERA, sin ERA, 0): it maps to x_E
    g_N = np.stack([np.cos(theta), np.sin(theta), np.zeros(3)], axis=1)
    np.testing.assert_allclose(to_earth_fixed(ep, t, g_N), np.tile([1.0, 0.0, 0.0], (3, 1)),
                               atol=1e-15)
    m = r_EN(ep, t)
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", m, m), np.tile(np.eye(3), (3, 1, 1)),
                               atol=1e-15)
    v = np.random.default_rng(1).normal(size=(3, 3))
    np.testing.assert_allclose(to_inertial(ep, t, to_earth_fixed(ep, t, v)), v, atol=1e-14)
    # a fixed inertial vector turns westward (negative longitude rate) in E
    x_E = to_earth_fixed(ep, np.array([0.0, 10.0]), np.tile([1.0, 0.0, 0.0], (2, 1)))
    dlon = math.atan2(x_E[1, 1], x_E[1, 0]) - math.atan2(x_E[0, 1], x_E[0, 0])
    assert dlon == pytest.approx(-7.2921151467e-4, rel=1e-6)
