"""Torque generation at application points and superposition."""

import math

import pytest

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.wrench import ApplicationPoint, WrenchError, net_wrench


def close(a, b, tol=1e-15):
    return all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def test_force_through_centre_of_mass_gives_no_torque():
    p = ApplicationPoint("p", (0.5, -0.2, 0.3))
    w = p.to_body((1.0, -0.4, 0.6))  # F parallel to r: its line passes through the CoM
    assert close(w.torque_B, (0, 0, 0), 1e-16)
    assert w.force_B == (1.0, -0.4, 0.6)


def test_perpendicular_lever_gives_r_times_f_about_the_third_axis():
    p = ApplicationPoint("p", (0.0, 1.5, 0.0))
    w = p.to_body((2.0, 0.0, 0.0))
    # y × x = −z: magnitude |r||F| = 3 about −z
    assert w.torque_B == (0.0, 0.0, -3.0)


def test_rotated_mount_rotates_force_and_torque():
    # mount frame x axis along body +z (rotation of −90° about body y)
    q_BP = quat.from_axis_angle((0, 1, 0), -math.pi / 2)
    p = ApplicationPoint("thruster", (1.0, 0.0, 0.0), q_BP)
    w = p.to_body((2.0, 0.0, 0.0), (0.0, 0.0, 0.5))
    assert close(w.force_B, (0.0, 0.0, 2.0))
    # r × F = x × 2z = −2y; the mount z axis is body −x, so the pure torque gives −0.5 x
    assert close(w.torque_B, (-0.5, -2.0, 0.0))


def test_sources_superpose():
    a = ApplicationPoint("a", (0.0, 1.0, 0.0)).to_body((0.0, 0.0, 1.0))
    b = ApplicationPoint("b", (0.0, -1.0, 0.0)).to_body((0.0, 0.0, -1.0))
    c = ApplicationPoint("c", (0.0, 0.0, 0.0)).to_body((0.0, 0.0, 0.0), (0.0, 0.0, 0.25))
    net = net_wrench([a, b, c])
    assert net.force_B == (0.0, 0.0, 0.0)  # a couple: no net force
    assert net.torque_B == (2.0, 0.0, 0.25)  # both give +x, plus the pure torque
    assert net_wrench([]).torque_B == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("force", [(math.nan, 0, 0), (0, math.inf, 0), (1, 2)])
def test_unusable_force_is_refused(force):
    with pytest.raises(WrenchError, match="force at 'p'"):
        ApplicationPoint("p", (1, 0, 0)).to_body(force)


def test_bad_point_definition_is_refused():
    with pytest.raises(WrenchError, match="position of 'p'"):
        ApplicationPoint("p", (1, math.nan, 0))
    with pytest.raises(WrenchError, match="orientation of 'p'"):
        ApplicationPoint("p", (1, 0, 0), (0, 0, 0, 0))
