"""Knot interpolation (environment/knots.py): its error against the cubic Lagrange bound
3/128 h^4 max|f''''| on a function with known derivatives, exactness at the knots, block
edges, and the two slow quantities it serves (TEME -> GCRS rotation, Sun position)."""

import math

import numpy as np

from sdf_rotation_ros.environment import Environment, parse_epoch
from sdf_rotation_ros.environment.knots import KnotInterpolator
from sdf_rotation_ros.environment.sun import sun_position_N
from sdf_rotation_ros.environment.tle import TleOrbit, teme_to_gcrs_matrix


def test_error_within_the_cubic_bound_and_exact_at_knots():
    w = 2 * math.pi / 97.0
    calls = []

    def f(t):
        calls.append(t.size)
        return np.stack([np.sin(w * t), np.cos(3 * w * t)], axis=1)

    h = 4.0
    ip = KnotInterpolator(f, h, 200.0)
    t = np.random.default_rng(0).uniform(-300.0, 900.0, 5000)
    err = np.abs(ip(t) - f(t))
    bound = 3.0 / 128.0 * h ** 4 * np.array([w ** 4, (3 * w) ** 4])
    assert np.all(err.max(axis=0) <= bound)
    assert err[:, 1].max() > 0.1 * bound[1]  # the bound is tight: the test sees the cubic
    knots = np.array([-200.0, 0.0, 4.0, 196.0, 200.0, 204.0, 800.0])
    np.testing.assert_allclose(ip(knots), f(knots), rtol=0, atol=1e-15)
    # one call of f per block: 1200 s over 200 s blocks -> at most 7 blocks (plus the checks)
    n_block_calls = sum(1 for c in calls if c == 200 // 4 + 4)
    assert n_block_calls <= 7 + 4  # the 4-block cache may recompute evicted blocks


def test_teme_matrix_interpolation_against_exact():
    iss = ("1 25544U 98067A   21020.53488036  .00016717  00000-0  10270-3 0  9054",
           "2 25544  51.6423 353.0312 0000493 320.8755  39.2360 15.49309423 25703")
    ep = parse_epoch("2021-01-20T12:50:13Z")
    orbit = TleOrbit(*iss, ep)
    t = np.random.default_rng(2).uniform(0.0, 2 * 86400.0, 50)
    exact = teme_to_gcrs_matrix(*ep.jd_tt(t))
    np.testing.assert_allclose(orbit._teme(t).reshape(-1, 3, 3), exact, rtol=0, atol=1e-14)


def test_sun_interpolation_against_exact():
    ep = parse_epoch("2027-06-01T00:00:00Z")
    env = Environment(ep, None, "none", "ephemeris")
    t = np.random.default_rng(4).uniform(0.0, 3 * 86400.0, 200)
    got = env._sun(t)
    exact = sun_position_N(ep, t)
    assert np.linalg.norm(got - exact, axis=1).max() < 1e-2  # m, at 1.5e11 m


def test_non_finite_times_refused():
    import pytest
    ip = KnotInterpolator(lambda t: t[:, None], 1.0, 10.0)
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="finite"):
            ip(np.array([0.0, bad]))
