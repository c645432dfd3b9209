"""The magnetorquer model (models/magnetorquers.py; no ROS): the axis normalised and a zero
one refused, the net dipole sum m_i a_i, the clip to max_dipole counted."""

from __future__ import annotations

import math

import pytest

from sdf_rotation_ros.models.magnetorquers import DipoleLimits, MagnetorquerSpec, net_dipole_B


def test_the_axis_is_normalised_and_the_net_dipole_is_the_sum():
    x = MagnetorquerSpec("mtq_x", (2.0, 0.0, 0.0), 0.2)
    d = MagnetorquerSpec("mtq_d", (0.0, 3.0, -4.0), 0.5)
    assert x.unit_axis_B == (1.0, 0.0, 0.0)
    assert d.unit_axis_B == pytest.approx((0.0, 0.6, -0.8), abs=1e-16)
    # 0.1 on x, -0.25 along (0, 0.6, -0.8): (0.1, -0.15, 0.2); the sign of m matters
    assert net_dipole_B([x, d], [0.1, -0.25]) == pytest.approx((0.1, -0.15, 0.2), abs=1e-16)
    assert net_dipole_B([], []) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        net_dipole_B([x, d], [0.1])


def test_commands_beyond_max_dipole_are_clipped_and_counted():
    specs = [MagnetorquerSpec("a", (1.0, 0.0, 0.0), 0.2),
             MagnetorquerSpec("b", (0.0, 1.0, 0.0), 0.5)]
    limits = DipoleLimits(specs)
    assert limits.apply([0.3, -0.5]) == [0.2, -0.5]  # exactly at the limit: not clipped
    assert limits.apply([-1.0, -0.6]) == [-0.2, -0.5]
    assert limits.clipped == [2, 1]


@pytest.mark.parametrize("axis, dipole, words", [
    ((0.0, 0.0, 0.0), 1.0, "axis must not be zero"),
    ((1e-200, 0.0, 0.0), 1.0, "axis must not be zero"),  # its squared norm underflows
    ((1.0, math.nan, 0.0), 1.0, "axis must be 3 finite"),
    ((1.0, 0.0), 1.0, "axis must be 3 finite"),
    ((1.0, 0.0, 0.0), 0.0, "max_dipole"),
    ((1.0, 0.0, 0.0), math.inf, "max_dipole"),
])
def test_bad_specs_are_refused(axis, dipole, words):
    with pytest.raises(ValueError, match=words):
        MagnetorquerSpec("m", axis, dipole)
