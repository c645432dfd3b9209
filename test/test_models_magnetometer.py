"""The magnetometer model (models/magnetometer.py; no ROS): the mount rotation, the torquer
coupling, scale factor and misalignment in the IMU's order, bias, saturation, quantisation
against hand-computed values; batches equal single samples; the seed fixes the stream; the
white noise and the Gauss–Markov bias have the statistics they are given."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.models.magnetometer import Magnetometer, MagnetometerSpec

Q_BS = quat.from_axis_angle((1.0, -2.0, 0.5), 1.1)  # a mount turned about an odd axis
B_B = (2.1e-5, -3.4e-5, 1.7e-5)  # [T], about LEO's


def test_with_zero_noise_the_reading_is_r_sb_b_b_to_rounding():
    mag = Magnetometer(MagnetometerSpec("mag", 10.0, q_BS=Q_BS))
    got = mag.sample(B_B)[0]
    # R_SB b_B by the quaternion rotation (an independent path from the matrix product)
    want = quat.rotate_inertial_to_body(Q_BS, B_B)
    assert got == pytest.approx(want, rel=0, abs=1e-20)


def test_a_quarter_turn_mount_permutes_the_axes_with_their_signs():
    # sensor -> body: +90 deg about body z, so x_S = y_B, y_S = -x_B, z_S = z_B
    q = quat.from_axis_angle((0.0, 0.0, 1.0), math.pi / 2)
    got = Magnetometer(MagnetometerSpec("mag", 10.0, q_BS=q)).sample((1e-5, 2e-5, 3e-5))[0]
    assert got == pytest.approx([2e-5, -1e-5, 3e-5], abs=1e-20)


def test_torquer_coupling_adds_c_times_the_dipoles_in_sensor_axes():
    c = ((1e-6, 0.0), (0.0, -2e-6), (5e-7, 0.0))  # 3 x 2 [T / (A m^2)]
    mag = Magnetometer(MagnetometerSpec("mag", 10.0, torquer_coupling=c))
    got = mag.sample(np.zeros((2, 3)), [[0.2, 0.0], [-0.1, 0.5]])
    assert got[0] == pytest.approx([2e-7, 0.0, 1e-7], abs=1e-22)
    assert got[1] == pytest.approx([-1e-7, -1e-6, -5e-8], abs=1e-22)
    with pytest.raises(ValueError, match="dipoles"):
        mag.sample(B_B, [1.0, 2.0, 3.0])


def test_scale_factor_misalignment_and_bias_in_the_imu_order():
    # (1 + s) ⊙ ((I + [δ×]) b) + b_c: misalignment first, then scale, then the bias
    s, d, bc = (0.1, -0.2, 0.05), (0.01, -0.02, 0.03), (1e-7, -2e-7, 3e-7)
    b = np.array((1e-5, 2e-5, -3e-5))
    got = Magnetometer(MagnetometerSpec("mag", 10.0, scale_factor=s, misalignment=d,
                                        constant_bias=bc)).sample(b)[0]
    m = b + np.cross(d, b)
    want = (1.0 + np.array(s)) * m + np.array(bc)
    assert got == pytest.approx(want, rel=1e-14, abs=1e-22)
    # the other order, diag(1 + s) applied before the misalignment, differs: the test
    # sees the order
    other = (1.0 + np.array(s)) * b
    other = other + np.cross(d, other) + np.array(bc)
    assert np.max(np.abs(other - want)) > 1e-9


def test_range_and_resolution():
    mag = Magnetometer(MagnetometerSpec("mag", 10.0, range=5e-5, resolution=1e-6))
    got = mag.sample([(7e-5, -8e-5, 1.26e-5), (1.24e-5, 0.0, -4.9e-5)])
    assert got[0] == pytest.approx([5e-5, -5e-5, 1.3e-5], abs=1e-20)
    assert got[1] == pytest.approx([1.2e-5, 0.0, -4.9e-5], abs=1e-20)
    assert mag.channel.saturated == 1


def spec_with_noise(seed: int = 3, **kw) -> MagnetometerSpec:
    return MagnetometerSpec("mag", 50.0, q_BS=Q_BS, noise=2e-7, bias_sigma=5e-8,
                            bias_correlation_time=30.0, seed=seed,
                            scale_factor=(0.01, -0.02, 0.03), misalignment=(1e-3, 2e-3, -3e-3),
                            torquer_coupling=((1e-6,), (0.0,), (-1e-6,)), **kw)


def test_a_batch_equals_one_sample_at_a_time_and_reset_repeats_it():
    rng = np.random.default_rng(1)
    b, m = rng.normal(0, 3e-5, (40, 3)), rng.normal(0, 0.2, (40, 1))
    one = Magnetometer(spec_with_noise())
    singles = np.array([one.sample(b[i], m[i])[0] for i in range(40)])
    batch = Magnetometer(spec_with_noise())
    got = np.concatenate([batch.sample(b[:7], m[:7]), batch.sample(b[7:], m[7:])])
    assert np.array_equal(got, singles)
    batch.reset()
    assert np.array_equal(batch.sample(b, m), singles)
    other = Magnetometer(spec_with_noise(seed=4)).sample(b, m)
    assert not np.array_equal(other, singles)


def test_white_noise_mean_and_sigma():
    n, sigma = 10_000, 3e-7
    mag = Magnetometer(MagnetometerSpec("mag", 10.0, noise=sigma, seed=11))
    err = mag.sample(np.tile(B_B, (n, 1))) - np.array(B_B)
    # the mean within 4 sigma of its standard error; the standard deviation within 4 of
    # its own (sigma / sqrt(2 n))
    assert np.all(np.abs(err.mean(axis=0)) < 4 * sigma / math.sqrt(n))
    assert np.all(np.abs(err.std(axis=0) - sigma) < 4 * sigma / math.sqrt(2 * n))
    assert np.array(mag.covariance()) == pytest.approx(np.eye(3) * sigma**2, rel=1e-15)


def test_gauss_markov_bias_correlation():
    # dt = 0.1 s, T = 1 s: the lag-1 correlation of the bias is exp(-0.1)
    n, sigma = 10_000, 1e-7
    mag = Magnetometer(MagnetometerSpec("mag", 10.0, bias_sigma=sigma,
                                        bias_correlation_time=1.0, seed=5))
    e = mag.sample(np.zeros((n, 3)))[:, 0]
    assert abs(e.std() - sigma) < 0.1 * sigma  # ~200 correlation times
    r1 = float(np.corrcoef(e[:-1], e[1:])[0, 1])
    assert r1 == pytest.approx(math.exp(-0.1), abs=0.02)


@pytest.mark.parametrize("kw, words", [
    (dict(rate=0.0), "rate"),
    (dict(noise=-1.0), "noise"),
    (dict(torquer_coupling=((1.0,), (2.0,))), "torquer_coupling"),
    (dict(torquer_coupling=((1.0,), (2.0, 3.0), (4.0,))), "torquer_coupling"),
    (dict(bias_sigma=1e-7), "bias_correlation_time"),
    (dict(scale_factor=(1.0, 0.0, 0.0)), "scale_factor"),
])
def test_bad_specs_are_refused(kw, words):
    args = dict(name="m", rate=10.0) | kw
    with pytest.raises(ValueError, match=words):
        MagnetometerSpec(**args)
