"""Inertia tensor construction and validation."""

import math

import numpy as np
import pytest

from sdf_rotation_ros.core.inertia import Inertia, InertiaError

FULL = [[12.0, -1.5, 0.8], [-1.5, 9.0, -0.6], [0.8, -0.6, 7.0]]


def test_three_constructors_agree_and_inverse_is_right():
    a = Inertia.from_matrix(FULL)
    b = Inertia.from_values([x for row in FULL for x in row])
    c = Inertia.from_principal(12.0, 9.0, 7.0, ixy=-1.5, ixz=0.8, iyz=-0.6)
    assert a.matrix == b.matrix == c.matrix
    prod = np.array(a.matrix) @ np.array(a.inverse)
    assert np.max(np.abs(prod - np.eye(3))) < 1e-15
    assert sorted(a.principal_moments) == pytest.approx(sorted(np.linalg.eigvalsh(FULL)))
    assert not a.is_diagonal and Inertia.from_principal(1, 2, 3).is_diagonal


def test_flat_plate_is_allowed():
    plate = Inertia.from_principal(1.0, 2.0, 3.0)  # 3 = 1 + 2: equality is a flat plate
    assert plate.principal_moments[2] == pytest.approx(3.0)


@pytest.mark.parametrize(
    "matrix, condition",
    [
        ([[2, 0.1, 0], [0, 2, 0], [0, 0, 2]], "not symmetric"),
        ([[1, 0, 0], [0, -2, 0], [0, 0, 3]], "not positive definite"),
        ([[1, 2, 0], [2, 1, 0], [0, 0, 1]], "not positive definite"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, 2.5]], "triangle inequality"),
        ([[1, 0, 0], [0, math.nan, 0], [0, 0, 1]], "not finite"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, math.inf]], "not finite"),
        ([[1, 0], [0, 1]], "3x3"),
    ],
)
def test_invalid_tensor_is_refused_naming_the_condition(matrix, condition):
    with pytest.raises(InertiaError, match=condition):
        Inertia.from_matrix(matrix)


def test_messages_carry_the_numbers():
    with pytest.raises(InertiaError, match=r"2\.5.*> 1\.0.*\+ 1\.0"):
        Inertia.from_principal(1.0, 1.0, 2.5)
    with pytest.raises(InertiaError, match="9 values"):
        Inertia.from_values([1.0] * 8)


def test_tiny_asymmetry_within_tolerance_is_accepted():
    m = [[2.0, 1e-12, 0], [0, 2.0, 0], [0, 0, 2.0]]
    assert Inertia.from_matrix(m).matrix[0][1] == pytest.approx(5e-13)


@pytest.mark.parametrize("big", [1e308, 1.7e308, 1e41])
def test_entries_beyond_float_headroom_are_an_inertia_error(big):
    # 1e308 on the diagonal used to reach numpy's eigensolver as inf (m + m.T overflows):
    # LinAlgError "Eigenvalues did not converge", a traceback at start-up.
    with pytest.raises(InertiaError, match="above 1e"):
        Inertia.from_principal(big, big, big)
    with pytest.raises(InertiaError, match="above 1e"):
        Inertia.from_principal(1.0, 1.0, 1.0, ixy=big)


def test_largest_physical_bodies_are_still_accepted():
    earth = Inertia.from_principal(8.0e37, 8.0e37, 8.04e37)  # the Earth, roughly
    assert earth.principal_moments[2] == pytest.approx(8.04e37)
    tiny = Inertia.from_principal(1e-9, 1e-9, 1.5e-9)  # a chip-sized body
    assert tiny.inverse[0][0] == pytest.approx(1e9)


@pytest.mark.parametrize("seed", range(40))
def test_a_rod_in_any_orientation_is_refused_not_inverted(seed):
    # R diag(0, 2, 2) R^T: eigvalsh gives the zero moment as ±1e-16 of the others; it was
    # accepted (inverse ~1e16) or raised numpy's LinAlgError from inv, by orientation.
    import numpy as np

    from sdf_rotation_ros.core import quaternion as quat

    q = quat.normalize(tuple(np.random.default_rng(seed).normal(size=4)))
    r = np.array(quat.to_rotation_matrix(q))
    m = r @ np.diag([0.0, 2.0, 2.0]) @ r.T
    with pytest.raises(InertiaError, match="not positive definite"):
        Inertia.from_matrix((0.5 * (m + m.T)).tolist())


def test_subnormal_entries_are_refused():
    with pytest.raises(InertiaError):
        Inertia.from_principal(1e-320, 1e-320, 1e-320)
