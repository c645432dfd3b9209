"""Quaternion algebra on plain float tuples.

Convention (``../shared/spec/rotational-dynamics.md``): ``q = (w, x, y, z)``, **scalar
first**, Hamilton product, mapping body to inertial: ``v_I = q ⊗ (0, v_B) ⊗ q*``.
ROS messages store the same quaternion as ``(x, y, z, w)``; convert with
:func:`from_xyzw` / :func:`to_xyzw` at the ROS boundary and nowhere else.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


class QuaternionError(ValueError):
    """A quaternion that cannot be used (wrong length, not finite, zero norm)."""


def as_quat(q: Sequence[float]) -> Quat:
    """Return ``q`` (scalar first) as a 4-tuple of floats; refuse a wrong length."""
    if len(q) != 4:
        raise QuaternionError(f"a quaternion has 4 components, got {len(q)}: {list(q)}")
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def multiply(a: Sequence[float], b: Sequence[float]) -> Quat:
    """Hamilton product ``a ⊗ b`` (both scalar first)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def conjugate(q: Sequence[float]) -> Quat:
    """Conjugate ``q*`` (the inverse of a unit quaternion)."""
    return (q[0], -q[1], -q[2], -q[3])


def norm(q: Sequence[float]) -> float:
    """Euclidean norm of the 4 components."""
    return math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


def normalize(q: Sequence[float]) -> Quat:
    """``q / ‖q‖``; refuses a non-finite or zero quaternion with :class:`QuaternionError`."""
    w, x, y, z = as_quat(q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(n):
        if all(math.isfinite(c) for c in (w, x, y, z)):  # finite, but the sum of squares is not
            raise QuaternionError(
                f"quaternion is too large to normalise (its squared norm overflows a "
                f"float; largest component {max(abs(w), abs(x), abs(y), abs(z)):g}): "
                f"{[w, x, y, z]}; scale it to about unit norm")
        raise QuaternionError(f"quaternion is not finite: {[w, x, y, z]}")
    if n < 1e-12:
        raise QuaternionError(f"quaternion has zero norm ({n:.3g}), no attitude: {[w, x, y, z]}")
    return (w / n, x / n, y / n, z / n)


def rotate_body_to_inertial(q: Sequence[float], v_B: Sequence[float]) -> Vec3:
    """``v_I = q ⊗ (0, v_B) ⊗ q*`` for unit ``q`` (body → inertial)."""
    w, x, y, z = q
    vx, vy, vz = v_B
    # v + 2 w (u × v) + 2 u × (u × v), u = (x, y, z): two cross products, no full products.
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def rotate_inertial_to_body(q: Sequence[float], v_I: Sequence[float]) -> Vec3:
    """``v_B = q* ⊗ (0, v_I) ⊗ q`` for unit ``q``."""
    return rotate_body_to_inertial(conjugate(q), v_I)


def to_rotation_matrix(q: Sequence[float]) -> tuple[Vec3, Vec3, Vec3]:
    """Rotation matrix ``R`` (rows) with ``v_I = R v_B`` for unit ``q``."""
    w, x, y, z = q
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def from_xyzw(q_xyzw: Sequence[float]) -> Quat:
    """ROS order ``(x, y, z, w)`` → internal scalar-first ``(w, x, y, z)``."""
    x, y, z, w = as_quat(q_xyzw)
    return (w, x, y, z)


def to_xyzw(q: Sequence[float]) -> tuple[float, float, float, float]:
    """Internal scalar-first ``(w, x, y, z)`` → ROS order ``(x, y, z, w)``."""
    return (q[1], q[2], q[3], q[0])


def from_axis_angle(axis: Sequence[float], angle_rad: float) -> Quat:
    """Rotation by ``angle_rad`` about ``axis`` (normalised here)."""
    ax, ay, az = (float(c) for c in axis)
    n = math.sqrt(ax * ax + ay * ay + az * az)
    if not (math.isfinite(n) and n > 0.0):
        raise QuaternionError(f"rotation axis must be finite and non-zero: {[ax, ay, az]}")
    s = math.sin(0.5 * angle_rad) / n
    return (math.cos(0.5 * angle_rad), ax * s, ay * s, az * s)


def angle_between(a: Sequence[float], b: Sequence[float]) -> float:
    """Rotation angle [rad, 0..π] of ``a⁻¹ ⊗ b``; ``q`` and ``-q`` count as the same attitude."""
    a = normalize(a)
    b = normalize(b)
    # |scalar part of a* ⊗ b| = |a · b|; atan2 keeps precision near zero where acos does not.
    d = abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3])
    v = multiply(conjugate(a), b)
    s = math.sqrt(v[1] * v[1] + v[2] * v[2] + v[3] * v[3])
    return 2.0 * math.atan2(s, d)


def from_rotation_matrix(m: Sequence[Sequence[float]]) -> Quat:
    """Unit quaternion of a proper rotation matrix (rows, ``v_I = R v_B``); Shepperd's method."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    tr = m00 + m11 + m22
    # Take the largest of the four candidates for the division: no loss of precision.
    if tr >= m00 and tr >= m11 and tr >= m22:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 >= m11 and m00 >= m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 >= m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    return normalize(q)
