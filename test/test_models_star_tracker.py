"""The star tracker model (models/star_tracker.py; no ROS): error statistics per sensor
axis against the configured σ, the Sun exclusion cone at its boundary, the rate limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.models.star_tracker import StarTracker, StarTrackerSpec

Q_BS = quat.from_axis_angle((0.3, -1.0, 0.5), 1.1)


def _error_S(tracker: StarTracker, q_true, q_meas) -> np.ndarray:
    """The small rotation from the true to the measured sensor frame, sensor axes [rad]."""
    q_NS = quat.multiply(q_true, tracker.q_BS)
    q_NS_m = quat.multiply(q_meas, tracker.q_BS)
    e = quat.multiply(quat.conjugate(q_NS), q_NS_m)
    if e[0] < 0:
        e = tuple(-c for c in e)
    return 2.0 * np.array(e[1:])  # small angles


def test_error_statistics_per_sensor_axis_match_the_configured_sigmas():
    sc, sa = 2e-5, 1.5e-4  # rad: a typical tracker, 4" cross-boresight, 30" about it
    st = StarTracker(StarTrackerSpec("st", 10.0, q_BS=Q_BS, cross_boresight_noise=sc,
                                     about_boresight_noise=sa, seed=11))
    rng = np.random.default_rng(0)
    errors = []
    for _ in range(12_000):
        q = quat.normalize(tuple(rng.standard_normal(4)))
        s = st.sample(q, (0.0, 0.0, 0.0))
        assert s.reason is None
        errors.append(_error_S(st, q, s.q_NB))
    e = np.array(errors)
    assert e.std(axis=0) == pytest.approx([sc, sc, sa], rel=0.05)
    assert abs(e.mean(axis=0)).max() < 4 * sa / math.sqrt(len(e))  # unbiased
    assert abs(np.corrcoef(e.T)[0, 1]) < 0.05  # independent axes
    # the covariance in inertial axes is that of the same error seen from N
    q = quat.normalize((0.3, 0.1, -0.7, 0.2))
    r_ns = np.array(quat.to_rotation_matrix(quat.multiply(q, st.q_BS)))
    c = st.covariance_N(q)
    assert np.allclose(r_ns.T @ c @ r_ns, np.diag([sc * sc, sc * sc, sa * sa]), rtol=1e-12,
                       atol=1e-21)


def test_sun_exclusion_at_the_cone_boundary():
    angle = math.radians(30.0)
    st = StarTracker(StarTrackerSpec("st", 10.0, q_BS=Q_BS, sun_exclusion_angle=angle),
                     sun_direction_N=(0.0, 0.0, 2.0))  # normalised: +z
    # attitudes putting the boresight at angle ± 1e-9 rad from the Sun
    q_SB = quat.conjugate(Q_BS)
    for offset, valid in ((1e-9, True), (-1e-9, False), (-0.3, False), (0.5, True)):
        q_NS = quat.from_axis_angle((1.0, 0.0, 0.0), angle + offset)
        q_NB = quat.multiply(q_NS, q_SB)
        b = st.boresight_N(q_NB)
        assert math.acos(b[2]) == pytest.approx(angle + offset, abs=1e-12)
        s = st.sample(q_NB, (0, 0, 0))
        assert (s.reason is None) is valid, offset
        assert (s.q_NB is None) is not valid
    assert st.invalid == {"sun": 2}
    no_sun = StarTracker(StarTrackerSpec("st", 10.0, sun_exclusion_angle=angle))
    assert no_sun.sample((1, 0, 0, 0), (0, 0, 0)).reason is None  # boresight on the Sun axis


def test_rate_limit_and_noise_stream_by_sample_index():
    spec = StarTrackerSpec("st", 10.0, cross_boresight_noise=1e-4, about_boresight_noise=1e-4,
                           max_rate=0.05, seed=5)
    st = StarTracker(spec)
    assert st.sample((1, 0, 0, 0), (0.0, 0.0, 0.0499)).reason is None
    assert st.sample((1, 0, 0, 0), (0.03, 0.0, 0.0401)).reason == "rate"  # |ω| = 0.05006
    assert st.invalid["rate"] == 1
    third = st.sample((1, 0, 0, 0), (0, 0, 0)).q_NB
    # an invalid sample still uses its draws: sample 3 is the same with or without it
    other = StarTracker(spec)
    other.sample((1, 0, 0, 0), (0, 0, 0))
    other.sample((1, 0, 0, 0), (0, 0, 0))
    assert other.sample((1, 0, 0, 0), (0, 0, 0)).q_NB == third
    st.reset()
    assert st.invalid == {} and st.samples == 0


def test_no_noise_gives_the_true_attitude():
    st = StarTracker(StarTrackerSpec("st", 10.0, q_BS=Q_BS))
    q = quat.normalize((0.2, -0.4, 0.5, 0.7))
    assert quat.angle_between(st.sample(q, (0, 0, 0)).q_NB, q) < 1e-15
