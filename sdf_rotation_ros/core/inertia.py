"""Inertia tensor ``I_B`` [kg m²] about the centre of mass, body frame, validated once."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Mat3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]

SYMMETRY_RTOL = 1e-9
# Principal moments are eigenvalues computed in floating point: the triangle inequality
# allows equality (a flat plate), so compare with a small relative slack.
# Below this fraction of the largest principal moment a moment is zero (a rod, a point):
# its inverse would be ~1e16 and the dynamics garbage.
MIN_MOMENT_RATIO = 1e-12
TRIANGLE_RTOL = 1e-9
# Largest entry accepted [kg m²]. The Earth's moment of inertia is 8e37 kg m², so no body
# this simulator meets comes near it; beyond it, float arithmetic does: symmetrising a
# tensor of 1e308 entries overflows to inf and numpy's eigensolver fails
# ("Eigenvalues did not converge"), and I·ω, ω × I·ω overflow at modest rates.
MAX_ENTRY = 1e40


class InertiaError(ValueError):
    """An inertia tensor that is not physically valid; the message names the condition."""


@dataclass(frozen=True)
class Inertia:
    """Validated inertia tensor ``I_B`` and its inverse (rows as float tuples), kg m²."""

    matrix: Mat3
    inverse: Mat3
    principal_moments: tuple[float, float, float]

    @property
    def is_diagonal(self) -> bool:
        """True when every product of inertia is exactly zero."""
        m = self.matrix
        return m[0][1] == m[0][2] == m[1][0] == m[1][2] == m[2][0] == m[2][1] == 0.0

    @classmethod
    def from_matrix(cls, matrix: Sequence[Sequence[float]]) -> Inertia:
        """Build from a 3×3 (rows); raise :class:`InertiaError` if it is not valid."""
        try:
            m = np.array(matrix, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InertiaError(f"inertia is not a 3x3 array of numbers: {exc}") from None
        if m.shape != (3, 3):
            raise InertiaError(f"inertia must be 3x3, got shape {m.shape}")
        if not np.all(np.isfinite(m)):
            raise InertiaError(f"inertia is not finite: {m.tolist()}")
        scale = float(np.max(np.abs(m)))
        if scale > MAX_ENTRY:
            raise InertiaError(
                f"inertia has an entry of magnitude {scale:g} kg m^2, above {MAX_ENTRY:g} "
                "(beyond any physical body, and where float arithmetic overflows)"
            )
        asym = float(np.max(np.abs(m - m.T)))
        if asym > SYMMETRY_RTOL * scale:
            i, j = np.unravel_index(int(np.argmax(np.abs(m - m.T))), m.shape)
            raise InertiaError(
                f"inertia is not symmetric: I[{i}][{j}] = {m[i, j]!r} but "
                f"I[{j}][{i}] = {m[j, i]!r} (relative tolerance {SYMMETRY_RTOL:g})"
            )
        m = 0.5 * (m + m.T)
        try:
            eig = np.linalg.eigvalsh(m)
        except np.linalg.LinAlgError as exc:
            raise InertiaError(f"inertia: no principal moments ({exc}): {m.tolist()}") from None
        # relative: a rod's zero moment comes out of eigvalsh as ±1e-16 of the others
        if not eig[0] > MIN_MOMENT_RATIO * eig[2]:
            raise InertiaError(
                f"inertia is not positive definite: principal moments {eig.tolist()} "
                f"(the smallest must exceed {MIN_MOMENT_RATIO:g} of the largest)"
            )
        a, b, c = (float(e) for e in eig)  # ascending: c is the largest
        if c > (a + b) * (1.0 + TRIANGLE_RTOL):
            raise InertiaError(
                "principal moments break the triangle inequality: "
                f"{c!r} > {a!r} + {b!r} (largest must not exceed the sum of the other two)"
            )
        inv = np.linalg.inv(m)
        if not np.all(np.isfinite(inv)):
            raise InertiaError(f"inertia cannot be inverted in floating point: {m.tolist()}")
        return cls(
            matrix=_as_rows(m),
            inverse=_as_rows(inv),
            principal_moments=(a, b, c),
        )

    @classmethod
    def from_values(cls, values: Sequence[float]) -> Inertia:
        """Build from 9 values, row-major (the ROS parameter form)."""
        if len(values) != 9:
            raise InertiaError(f"inertia needs 9 values (row-major 3x3), got {len(values)}")
        v = list(values)
        return cls.from_matrix([v[0:3], v[3:6], v[6:9]])

    @classmethod
    def from_principal(
        cls,
        ixx: float,
        iyy: float,
        izz: float,
        ixy: float = 0.0,
        ixz: float = 0.0,
        iyz: float = 0.0,
    ) -> Inertia:
        """Build from moments and products of inertia (tensor entries, ``I[0][1] = ixy``)."""
        return cls.from_matrix([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])

    def times(self, v: Sequence[float]) -> tuple[float, float, float]:
        """``I_B v``."""
        return _mat_vec(self.matrix, v)


def _as_rows(m: np.ndarray) -> Mat3:
    return tuple(tuple(float(x) for x in row) for row in m)  # type: ignore[return-value]


def _mat_vec(m: Mat3, v: Sequence[float]) -> tuple[float, float, float]:
    return (
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    )

