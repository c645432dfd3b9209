"""Quaternion algebra: scalar-first Hamilton convention, body → inertial."""

import math

import pytest

from sdf_rotation_ros.core import quaternion as quat


def close(a, b, tol=1e-15):
    return all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def test_hamilton_product_of_units():
    i, j, k = (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)
    assert quat.multiply(i, j) == (0, 0, 0, 1)  # i j = k (Hamilton, not JPL)
    assert quat.multiply(j, i) == (0, 0, 0, -1)
    assert quat.multiply(j, k) == (0, 1, 0, 0)
    assert quat.multiply(i, i) == (-1, 0, 0, 0)


def test_conjugate_inverts_unit_quaternion():
    q = quat.normalize((0.3, -0.5, 0.7, 0.2))
    assert close(quat.multiply(q, quat.conjugate(q)), quat.IDENTITY)


@pytest.mark.parametrize(
    "bad, words",
    [((0, 0, 0, 0), "zero norm"), ((1, math.nan, 0, 0), "not finite"),
     ((math.inf, 0, 0, 0), "not finite"), ((1, 0, 0), "4 components")],
)
def test_normalize_refuses_unusable_input(bad, words):
    with pytest.raises(quat.QuaternionError, match=words):
        quat.normalize(bad)


def test_rotation_maps_body_axes_to_inertial():
    q = quat.from_axis_angle((0, 0, 1), math.pi / 2)  # body x points along inertial y
    assert close(quat.rotate_body_to_inertial(q, (1, 0, 0)), (0, 1, 0))
    assert close(quat.rotate_inertial_to_body(q, (0, 1, 0)), (1, 0, 0))
    # and it equals the full sandwich product q ⊗ (0, v) ⊗ q*
    q = quat.normalize((0.9, 0.1, -0.3, 0.2))
    v = (0.4, -1.2, 2.5)
    sandwich = quat.multiply(quat.multiply(q, (0.0, *v)), quat.conjugate(q))
    assert close(quat.rotate_body_to_inertial(q, v), sandwich[1:], 1e-14)
    assert abs(sandwich[0]) < 1e-15


def test_rotation_matrix_round_trip():
    q = quat.normalize((-0.2, 0.5, 0.1, -0.8))
    m = quat.to_rotation_matrix(q)
    v = (1.0, 2.0, 3.0)
    mv = tuple(sum(m[r][c] * v[c] for c in range(3)) for r in range(3))
    assert close(mv, quat.rotate_body_to_inertial(q, v), 1e-14)
    back = quat.from_rotation_matrix(m)
    assert quat.angle_between(back, q) < 1e-14


def test_ros_order_round_trip():
    q = (0.1, 0.2, 0.3, 0.4)  # w, x, y, z
    assert quat.to_xyzw(q) == (0.2, 0.3, 0.4, 0.1)
    assert quat.from_xyzw(quat.to_xyzw(q)) == q


def test_angle_between_is_sign_invariant():
    a = quat.from_axis_angle((1, 1, 0), 0.3)
    b = quat.from_axis_angle((1, 1, 0), 0.3 + 1e-9)
    assert quat.angle_between(a, b) == pytest.approx(1e-9, rel=1e-6)
    assert quat.angle_between(a, tuple(-c for c in b)) == pytest.approx(1e-9, rel=1e-6)
    assert quat.angle_between(quat.IDENTITY, (0, 1, 0, 0)) == pytest.approx(math.pi)
