"""The sun sensor models (models/sun_sensor.py; no ROS): the coarse cell's cosine law with
the illuminated fraction, the field of view and the clip at 0; the fine sensor's vector in
sensor axes, its validity ("fov", "umbra"; penumbra valid) and its small-angle noise about
the two axes normal to the Sun; the stream fixed by the seed, drawn whether valid or not."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.models.sun_sensor import SunSensor, SunSensorSpec

# sensor -> body: +90 deg about body y, which takes z to +x: the normal +z_S is body +x
Q_BS_X = quat.from_axis_angle((0.0, 1.0, 0.0), math.pi / 2)


def coarse(**kw) -> SunSensor:
    return SunSensor(SunSensorSpec("css", "coarse", 10.0, **kw))


def test_coarse_cosine_law_with_the_illuminated_fraction():
    cell = coarse(q_BS=Q_BS_X, scale=2.0, field_of_view=math.radians(80))
    # 60 deg from the normal (body +x), half lit: 2 cos 60 * 0.5 = 0.5
    sun_B = (math.cos(math.radians(60)), math.sin(math.radians(60)), 0.0)
    assert cell.sample(sun_B, 0.5).output == pytest.approx(0.5, abs=1e-15)
    # a length other than 1 is only a direction
    assert cell.sample(tuple(7.0 * c for c in sun_B), 1.0).output == pytest.approx(1.0)
    # sign-sensitive: the Sun on body -x is behind the cell: 0, not 2
    assert cell.sample((-1.0, 0.0, 0.0), 1.0).output == 0.0
    assert cell.sample((1.0, 0.0, 0.0), 1.0).output == pytest.approx(2.0)
    # outside the 80 deg field of view: 0 although cos 85 deg > 0
    sun85 = (math.cos(math.radians(85)), 0.0, math.sin(math.radians(85)))
    assert cell.sample(sun85, 1.0).output == 0.0
    # in umbra and with no Sun: 0
    assert cell.sample((1.0, 0.0, 0.0), 0.0).output == 0.0
    assert cell.sample((0.0, 0.0, 0.0), 1.0).output == 0.0


def test_coarse_noise_is_added_then_clipped_at_zero():
    sigma, n = 0.01, 10_000
    lit = coarse(noise=sigma, seed=7)
    out = np.array([lit.sample((0.0, 0.0, 1.0), 1.0).output for _ in range(n)])
    assert abs(out.mean() - 1.0) < 4 * sigma / math.sqrt(n)
    assert abs(out.std() - sigma) < 4 * sigma / math.sqrt(2 * n)
    # outside the field of view: max(0, noise): half the samples 0, the mean sigma/sqrt(2 pi)
    dark = coarse(noise=sigma, seed=7)
    out = np.array([dark.sample((0.0, 0.0, -1.0), 1.0).output for _ in range(n)])
    assert out.min() == 0.0
    assert abs(np.mean(out == 0.0) - 0.5) < 4 * 0.5 / math.sqrt(n)
    sd = sigma * math.sqrt(0.5 - 1 / (2 * math.pi))  # of max(0, N(0, sigma^2))
    assert abs(out.mean() - sigma / math.sqrt(2 * math.pi)) < 4 * sd / math.sqrt(n)


def fine(**kw) -> SunSensor:
    return SunSensor(SunSensorSpec("fss", "fine", 10.0, **kw))


def test_fine_vector_in_sensor_axes_and_its_reasons():
    sensor = fine(q_BS=Q_BS_X, field_of_view=math.radians(30))
    # 20 deg from body +x towards +y: in sensor axes (R_SB): z_S = x_B, y_S = y_B
    a = math.radians(20)
    s = sensor.sample((math.cos(a), math.sin(a), 0.0), 0.3)  # penumbra: valid
    assert s.valid and s.reason is None and s.output is None
    want = quat.rotate_inertial_to_body(Q_BS_X, (math.cos(a), math.sin(a), 0.0))
    assert s.vector_S == pytest.approx(want, abs=1e-15)
    assert s.vector_S == pytest.approx((0.0, math.sin(a), math.cos(a)), abs=1e-15)
    out = sensor.sample((-1.0, 0.0, 0.0), 1.0)  # behind the sensor
    assert (out.valid, out.reason, out.vector_S) == (False, "fov", None)
    b = math.radians(40)  # beyond the 30 deg
    assert sensor.sample((math.cos(b), 0.0, math.sin(b)), 1.0).reason == "fov"
    assert sensor.sample((1.0, 0.0, 0.0), 0.0).reason == "umbra"
    assert sensor.sample((0.0, 0.0, 0.0), 1.0).reason == "umbra"  # no Sun: dark
    assert sensor.invalid == {"fov": 2, "umbra": 2}


def test_fine_noise_is_about_the_two_axes_normal_to_the_sun():
    sigma, n = 1e-3, 10_000
    a = math.radians(25)
    s_S = (math.sin(a), 0.0, math.cos(a))  # tilted from +z towards +x
    sensor = fine(noise=sigma, seed=2, field_of_view=math.radians(60))
    v = np.array([sensor.sample(s_S, 1.0).vector_S for _ in range(n)])
    assert np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-15)
    # the two normal axes: y (unchanged by the tilt about y) and x carried onto s
    e_x = np.array((math.cos(a), 0.0, -math.sin(a)))
    e_y = np.array((0.0, 1.0, 0.0))
    # a rotation by dx about e_x moves s by dx (e_x × s) = -dx e_y; by dy about e_y,
    # dy (e_y × s) = dy e_x: each component along e_y and e_x is one axis's noise
    d1, d2 = v @ e_y, v @ e_x
    for d in (d1, d2):
        assert abs(d.mean()) < 4 * sigma / math.sqrt(n)
        assert abs(d.std() - sigma) < 4 * sigma / math.sqrt(2 * n)
    assert abs(np.corrcoef(d1, d2)[0, 1]) < 4 / math.sqrt(n)
    # no error along the direction itself beyond second order
    assert np.all(1.0 - v @ np.array(s_S) < 50 * sigma**2)


def test_one_small_rotation_hand_computed():
    # on the boresight, dx about x_S turns z to (0, -sin dx, cos dx); dy about y_S to
    # (sin dy, 0, cos dy)
    assert SunSensor.perturbed((0.0, 0.0, 1.0), 0.01, 0.0) == pytest.approx(
        (0.0, -math.sin(0.01), math.cos(0.01)), abs=1e-16)
    assert SunSensor.perturbed((0.0, 0.0, 1.0), 0.0, 0.02) == pytest.approx(
        (math.sin(0.02), 0.0, math.cos(0.02)), abs=1e-16)


def test_the_noise_depends_on_the_seed_and_the_sample_index_only():
    spec = SunSensorSpec("fss", "fine", 10.0, noise=1e-3, seed=9)
    a, b = SunSensor(spec), SunSensor(spec)
    suns = [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.1, 0.0, 1.0), (0.0, 0.2, 1.0)]
    # b sees an invalid sample in the middle: its later samples are a's all the same
    ra = [a.sample(s, 1.0) for s in (suns[0], suns[2], suns[2], suns[3])]
    rb = [b.sample(s, 1.0) for s in (suns[0], suns[1], suns[2], suns[3])]
    assert ra[0] == rb[0] and ra[2] == rb[2] and ra[3] == rb[3] and not rb[1].valid
    a.reset()
    assert a.sample(suns[0], 1.0) == ra[0]
    other = SunSensor(SunSensorSpec("fss", "fine", 10.0, noise=1e-3, seed=10))
    assert other.sample(suns[0], 1.0) != ra[0]


@pytest.mark.parametrize("kw, words", [
    (dict(type="medium"), "coarse or fine"),
    (dict(rate=0.0), "rate"),
    (dict(field_of_view=0.0), "field_of_view"),
    (dict(field_of_view=4.0), "field_of_view"),
    (dict(noise=math.nan), "noise"),
    (dict(scale=-1.0), "scale"),
])
def test_bad_specs_are_refused(kw, words):
    args = dict(name="s", type="coarse", rate=10.0) | kw
    with pytest.raises(ValueError, match=words):
        SunSensorSpec(**args)
