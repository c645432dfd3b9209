"""The IMU model and its noise (models/imu.py, models/noise.py; no ROS).

Noise against its definitions: the Allan deviation of a long stationary run (allantools)
read on the −½ slope at τ = 1 s (angle random walk) and on the +½ slope (rate random walk),
the Gauss–Markov bias's standard deviation and correlation time, independence of two
sensors; the deterministic terms (mount rotation, lever arm, scale factor, misalignment,
saturation, quantisation) against hand-computed values.
"""

from __future__ import annotations

import math

import allantools
import numpy as np
import pytest

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.models.imu import Imu, ImuSpec
from sdf_rotation_ros.models.noise import ChannelSpec

Q_BM = quat.from_axis_angle((1.0, 2.0, 3.0), 0.7)  # a mount turned about an odd axis


def test_without_errors_the_samples_are_the_truth_in_mount_axes():
    imu = Imu(ImuSpec("imu", 100.0, q_BM=Q_BM, r_B=(0.3, -0.2, 0.1)), mass=50.0)
    w_B, wd_B, f_B = (0.1, -0.2, 0.3), (0.01, 0.02, -0.03), (1.0, 2.0, -4.0)
    rate, acc = imu.sample(w_B, wd_B, f_B)
    assert rate[0] == pytest.approx(quat.rotate_inertial_to_body(Q_BM, w_B), abs=1e-16)
    r = np.array((0.3, -0.2, 0.1))
    a_B = np.array(f_B) / 50.0 + np.cross(wd_B, r) + np.cross(w_B, np.cross(w_B, r))
    assert acc[0] == pytest.approx(quat.rotate_inertial_to_body(Q_BM, a_B), abs=1e-16)


def test_specific_force_hand_computed():
    # ω = 2 rad/s about z, ω̇ = 3 rad/s² about z, r = 1 m on x, F = 10 N on x, m = 5 kg:
    # F/m = (2, 0, 0), ω̇ × r = (0, 3, 0), ω × (ω × r) = (−4, 0, 0)
    imu = Imu(ImuSpec("imu", 10.0, r_B=(1.0, 0.0, 0.0)), mass=5.0)
    _, acc = imu.sample((0, 0, 2.0), (0, 0, 3.0), (10.0, 0, 0))
    assert acc[0].tolist() == [-2.0, 3.0, 0.0]
    unknown = Imu(ImuSpec("imu", 10.0, r_B=(1.0, 0.0, 0.0)), mass=0.0)  # only the rotation
    assert unknown.sample((0, 0, 2.0), (0, 0, 3.0), (10.0, 0, 0))[1][0].tolist() == [-4.0, 3.0, 0]


def test_allan_deviation_gives_the_angle_and_rate_random_walks():
    arw, rrw, rate = 1e-3, 1e-4, 10.0  # rad/√s, rad/s/√s, Hz; the slopes cross at τ ≈ 17 s
    imu = Imu(ImuSpec("imu", rate, seed=7, gyro=ChannelSpec(white=arw, random_walk=rrw)))
    n = 2_000_000  # 200 000 s: 400 clusters at the τ = 500 s read of the +½ slope
    rate_M, _ = imu.sample(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)))
    for axis in range(3):
        taus, adev, _, _ = allantools.oadev(rate_M[:, axis], rate=rate, data_type="freq",
                                            taus=[1.0, 500.0])
        assert taus.tolist() == [1.0, 500.0]
        # −½ slope at 1 s: σ = N / √τ (the +½ term adds 0.2 % there)
        assert adev[0] == pytest.approx(arw, rel=0.10)
        # +½ slope: σ = K √(τ / 3) (the −½ term adds 0.1 % at 500 s)
        assert adev[1] / math.sqrt(500.0 / 3.0) == pytest.approx(rrw, rel=0.10)
    # the slopes themselves: white noise alone falls as τ^-½
    white = Imu(ImuSpec("w", rate, seed=8, gyro=ChannelSpec(white=arw)))
    r, _ = white.sample(np.zeros((200_000, 3)), np.zeros((200_000, 3)), np.zeros((200_000, 3)))
    _, ad, _, _ = allantools.oadev(r[:, 0], rate=rate, data_type="freq", taus=[1.0, 100.0])
    assert math.log(ad[1] / ad[0]) / math.log(100.0) == pytest.approx(-0.5, abs=0.05)


def test_gauss_markov_bias_has_its_sigma_and_correlation_time():
    sigma, tc, rate = 0.01, 5.0, 10.0
    imu = Imu(ImuSpec("imu", rate, seed=3,
                      gyro=ChannelSpec(bias_sigma=sigma, bias_correlation_time=tc)))
    n = 200_000  # 4000 correlation times
    b, _ = imu.sample(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)))
    lag = round(tc * rate)
    for axis in range(3):
        x = b[:, axis]
        assert x.std() == pytest.approx(sigma, rel=0.05)
        rho = np.corrcoef(x[:-lag], x[lag:])[0, 1]
        assert rho == pytest.approx(math.exp(-1.0), abs=0.05)  # e^(-lag dt / T)
        rho2 = np.corrcoef(x[:-2 * lag], x[2 * lag:])[0, 1]
        assert rho2 == pytest.approx(math.exp(-2.0), abs=0.05)


def test_two_imus_are_uncorrelated_and_one_seed_repeats_bit_for_bit():
    spec = ChannelSpec(white=1e-3, random_walk=0.0, bias_sigma=1e-3, bias_correlation_time=2.0)
    a = Imu(ImuSpec("a", 100.0, seed=1, gyro=spec, accel=spec))
    b = Imu(ImuSpec("b", 100.0, seed=2, gyro=spec, accel=spec))
    z = np.zeros((50_000, 3))
    ga, aa = a.sample(z, z, z)
    gb, _ = b.sample(z, z, z)
    white = ChannelSpec(white=1e-3)
    wa = Imu(ImuSpec("a", 100.0, seed=1, gyro=white)).sample(z, z, z)[0]
    wb = Imu(ImuSpec("b", 100.0, seed=2, gyro=white)).sample(z, z, z)[0]
    for axis in range(3):  # 1/√N = 0.0045: 5 sigma
        assert abs(np.corrcoef(wa[:, axis], wb[:, axis])[0, 1]) < 0.022
        assert abs(np.corrcoef(wa[:, axis], Imu(ImuSpec("a", 100.0, seed=1, accel=white))
                               .sample(z, z, z)[1][:, axis])[0, 1]) < 0.022  # gyro vs accel
    assert not np.array_equal(ga, gb)
    # the same seed: the same samples, in one block, one at a time, and after a reset
    again = Imu(ImuSpec("a", 100.0, seed=1, gyro=spec, accel=spec))
    first = [again.sample((0, 0, 0), (0, 0, 0), (0, 0, 0)) for _ in range(300)]
    assert np.array_equal(np.vstack([g for g, _ in first]), ga[:300])
    assert np.array_equal(np.vstack([x for _, x in first]), aa[:300])
    again.reset()
    assert np.array_equal(again.sample(z[:300], z[:300], z[:300])[0], ga[:300])


def test_saturation_and_quantisation_are_exact():
    gyro = ChannelSpec(range=1.0, resolution=0.01)
    imu = Imu(ImuSpec("imu", 100.0, gyro=gyro))
    rate, _ = imu.sample((2.0, -3.0, 0.123456), (0, 0, 0), (0, 0, 0))
    assert rate[0].tolist() == [1.0, -1.0, 0.12]
    assert imu.gyro.saturated == 1
    rate, _ = imu.sample((0.5, 0.0, -0.0149), (0, 0, 0), (0, 0, 0))
    assert rate[0].tolist() == [0.5, 0.0, -0.01]
    assert imu.gyro.saturated == 1  # within range: not counted


def test_scale_factor_misalignment_and_constant_bias():
    spec = ChannelSpec(scale_factor=(0.01, -0.02, 0.0), misalignment=(0.0, 0.0, 1e-3),
                       constant_bias=(1e-4, 0.0, -2e-4))
    imu = Imu(ImuSpec("imu", 100.0, gyro=spec))
    rate, _ = imu.sample((1.0, 0.0, 0.5), (0, 0, 0), (0, 0, 0))
    # (I + [δ×]) v with δ = (0, 0, 1e-3): v + δ × v = (1, 1e-3, 0.5); then (1 + s) ⊙, + b
    assert rate[0] == pytest.approx([1.01 + 1e-4, 0.98e-3, 0.5 - 2e-4], rel=1e-15, abs=1e-18)


@pytest.mark.parametrize("bad", [{"white": -1.0}, {"range": math.nan},
                                 {"bias_sigma": 1.0, "bias_correlation_time": 0.0},
                                 {"scale_factor": (1.0, 0.0, 0.0)},
                                 {"constant_bias": (0.0, math.inf, 0.0)}])
def test_bad_channel_parameters_are_refused(bad):
    with pytest.raises(ValueError):
        ChannelSpec(**bad)


def test_scale_and_misalignment_give_the_same_bits_in_a_batch_as_one_at_a_time():
    """issue 22: Channel.measure multiplied the rows by the matrix with numpy's matmul, which
    rounds a (40, 3) product differently from a (1, 3) one (5.6e-17 rad/s apart here); so
    did the mount rotation in Imu.truth_M."""
    g = ChannelSpec(scale_factor=(0.01, -0.02, 0.03), misalignment=(1e-3, 2e-3, -3e-3))
    w = np.random.default_rng(1).normal(0.0, 0.1, (40, 3))
    f = np.random.default_rng(2).normal(0.0, 10.0, (40, 3))
    z = np.zeros((40, 3))
    for q in ((1.0, 0.0, 0.0, 0.0), Q_BM):
        one = Imu(ImuSpec("i", 100.0, q_BM=q, gyro=g, accel=g), mass=5.0)
        singles = [one.sample(w[k], z[k], f[k]) for k in range(40)]
        rate, acc = Imu(ImuSpec("i", 100.0, q_BM=q, gyro=g, accel=g), mass=5.0).sample(w, z, f)
        assert np.array_equal(rate, np.vstack([r for r, _ in singles]))
        assert np.array_equal(acc, np.vstack([a for _, a in singles]))
