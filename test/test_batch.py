"""The numpy batch of bodies against the single-body propagator, body by body."""

import numpy as np
import pytest

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.batch import BatchPropagator
from sdf_rotation_ros.core.inertia import Inertia, InertiaError
from sdf_rotation_ros.core.propagator import Propagator

# Five different bodies: full tensors with products, diagonal, axisymmetric, near-flat.
INERTIAS_B = [
    [[12.0, -1.5, 0.8], [-1.5, 9.0, -0.6], [0.8, -0.6, 7.0]],
    [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]],
    [[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]],
    [[5.0, 0.4, -0.3], [0.4, 3.0, 0.2], [-0.3, 0.2, 2.5]],
    [[0.3, 0.01, 0.0], [0.01, 0.5, -0.02], [0.0, -0.02, 0.79]],
]
Q0_NB = [
    (0.9233805168766387, 0.10259783520851541, -0.3077935056255462, 0.20519567041703082),
    quat.IDENTITY,
    quat.from_axis_angle((1, 2, 3), 0.7),
    quat.from_axis_angle((-1, 0, 1), 2.5),
    (0.5, 0.5, -0.5, 0.5),
]
OMEGA0_B = [(0.1, -0.2, 0.3), (0.0, 0.0, 1.0), (0.5, 0.0, 0.2), (-0.3, 0.4, 0.1), (0.05, 1.2, 0.02)]
TAU_B = [(0.02, -0.01, 0.03), (0.0, 0.0, 0.0), (0.01, 0.02, 0.0), (-0.05, 0.0, 0.04),
         (0.001, -0.002, 0.0)]
DT = 0.01
STEPS = 500


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_batch_matches_single_body_propagator(integrator):
    batch = BatchPropagator(INERTIAS_B, Q0_NB, OMEGA0_B, DT, integrator)
    batch.set_torque(TAU_B)
    batch.step(STEPS)
    assert batch.steps == STEPS
    assert batch.t == pytest.approx(STEPS * DT)
    q_batch, w_batch = batch.q_NB, batch.omega_B
    for k in range(len(INERTIAS_B)):
        single = Propagator(Inertia.from_matrix(INERTIAS_B[k]), Q0_NB[k], OMEGA0_B[k], DT,
                            integrator)
        single.set_torque(TAU_B[k])
        single.step(STEPS)
        q, w = single.state
        assert quat.angle_between(q, q_batch[k]) < 1e-12, k
        assert np.max(np.abs(np.array(w) - w_batch[k])) < 1e-12, k
        assert abs(np.linalg.norm(q_batch[k]) - 1.0) < 1e-15


def test_stepping_in_pieces_equals_one_call_and_reset_restarts():
    a = BatchPropagator(INERTIAS_B, Q0_NB, OMEGA0_B, DT)
    b = BatchPropagator(INERTIAS_B, Q0_NB, OMEGA0_B, DT)
    a.set_torque(TAU_B)
    b.set_torque(TAU_B)
    a.step(30)
    for _ in range(3):
        b.step(10)
    assert np.array_equal(a.q_NB, b.q_NB) and np.array_equal(a.omega_B, b.omega_B)
    a.reset()
    assert a.steps == 0
    assert np.array_equal(a.omega_B, np.array(OMEGA0_B))
    assert np.array_equal(a.torque_B, np.zeros((5, 3)))


def test_shared_inertia_and_shared_torque_broadcast():
    batch = BatchPropagator(INERTIAS_B[0], Q0_NB[:2], OMEGA0_B[:2], DT)
    batch.set_torque((0.0, 0.0, 0.1))
    assert batch.inertia_B.shape == (2, 3, 3)
    assert batch.torque_B.shape == (2, 3)


@pytest.mark.parametrize(
    "inertia, words",
    [([[1, 0, 0], [0, 1, 0], [0, 0, 3]], "triangle"),
     ([[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], "not symmetric"),
     ([[-1, 0, 0], [0, 1, 0], [0, 0, 1]], "positive definite")],
)
def test_invalid_inertia_is_refused(inertia, words):
    with pytest.raises(InertiaError, match=words):
        BatchPropagator([INERTIAS_B[0], inertia], Q0_NB[:2], OMEGA0_B[:2], DT)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="unknown integrator"):
        BatchPropagator(INERTIAS_B, Q0_NB, OMEGA0_B, DT, "rk45")
    with pytest.raises(ValueError, match="non-zero norm"):
        BatchPropagator(INERTIAS_B[:1], [(0, 0, 0, 0)], OMEGA0_B[:1], DT)
    batch = BatchPropagator(INERTIAS_B, Q0_NB, OMEGA0_B, DT)
    with pytest.raises(ValueError, match="not finite"):
        batch.set_torque([(np.nan, 0, 0)] * 5)
