"""The validation cases and their references, computed here at test time.

The suite needs no file from outside the package: each case below is the physics of one of
``../shared/validation/scenarios`` (inertia, q0, w0, torque, dt, duration, sample), and its
high-precision reference is integrated on demand the way ``../shared/validation/README.md``
says its ``*_hp.csv`` were made: scipy's DOP853, rtol 1e-13, atol 1e-15, sampled at
t = k·sample. Closed-form solutions check the integrator where one exists.
``test_shared_validation.py`` checks all of this against ``../shared`` when it is there.

Quaternions are scalar first (w, x, y, z), body → inertial; ω in rad/s, body frame.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import os
from pathlib import Path

import numpy as np

from sdf_rotation_ros.core.inertia import Inertia
from sdf_rotation_ros.tools.scenario import Scenario

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SDF_SHARED_DIR", REPO.parent / "shared"))
VALIDATION = SHARED / "validation"
SCENARIOS = VALIDATION / "scenarios"
REFERENCE = VALIDATION / "reference"

# The scenario JSON schema: inertia [kg m², body, about the CoM], q0 (w,x,y,z), w0 [rad/s],
# torque [N m, body, constant], dt, duration, sample [s].
CASES: dict[str, dict] = {
    "s_sanity_spin_z": {  # 0.1 rad/s about z from identity: q(10) = [cos .5, 0, 0, sin .5]
        "inertia": [[10, 0, 0], [0, 20, 0], [0, 0, 30]],
        "q0": [1, 0, 0, 0], "w0": [0, 0, 0.1], "torque": [0, 0, 0],
        "dt": 0.01, "duration": 10, "sample": 1.0,
    },
    "a_pure_spin": {  # spin about principal z from 30° about x
        "inertia": [[10, 0, 0], [0, 20, 0], [0, 0, 30]],
        "q0": [0.9659258262890683, 0.25881904510252074, 0.0, 0.0],
        "w0": [0, 0, 0.5], "torque": [0, 0, 0],
        "dt": 0.01, "duration": 60, "sample": 0.1,
    },
    "b_torque_spinup": {  # from rest, 0.3 N m about principal z: wz = 0.01 t
        "inertia": [[10, 0, 0], [0, 20, 0], [0, 0, 30]],
        "q0": [0.9238795325112867, 0.0, 0.3826834323650898, 0.0],
        "w0": [0, 0, 0], "torque": [0, 0, 0.3],
        "dt": 0.01, "duration": 60, "sample": 0.1,
    },
    "c_dzhanibekov": {  # torque-free, near the intermediate axis (flip every ~11 s)
        "inertia": [[1, 0, 0], [0, 2, 0], [0, 0, 3]],
        "q0": [1, 0, 0, 0], "w0": [0.01, 2, 0.01], "torque": [0, 0, 0],
        "dt": 0.01, "duration": 100, "sample": 0.1,
    },
    "d_axisym_nutation": {  # torque-free prolate axisymmetric body (It = 10, Ia = 4)
        "inertia": [[10, 0, 0], [0, 10, 0], [0, 0, 4]],
        "q0": [0.9396926207859084, 0.19746542181734925, 0.19746542181734925,
               0.19746542181734925],
        "w0": [0.1, 0, 1.0], "torque": [0, 0, 0],
        "dt": 0.01, "duration": 120, "sample": 0.1,
    },
    "e_full_inertia_torque": {  # products of inertia and a constant body torque
        "inertia": [[12, -1.5, 0.8], [-1.5, 9, -0.6], [0.8, -0.6, 7]],
        "q0": [0.9233805168766387, 0.10259783520851541, -0.3077935056255462,
               0.20519567041703082],
        "w0": [0.1, -0.2, 0.3], "torque": [0.02, -0.01, 0.03],
        "dt": 0.01, "duration": 100, "sample": 0.1,
    },
    "f_long_asym": {  # long torque-free asymmetric tumble (polhode about the minor axis)
        "inertia": [[3, 0, 0], [0, 4, 0], [0, 0, 5]],
        "q0": [0.8253356149096783, 0.17111250937867467, -0.28518751563112443,
               0.45630002500979916],
        "w0": [0.3, 0.1, 0.2], "torque": [0, 0, 0],
        "dt": 0.01, "duration": 3600, "sample": 1.0,
    },
}

# Whole-run RK4 at each case's dt, as ../shared/validation/README.md gives it for a correct
# implementation: (max attitude error [rad], max |Δω| [rad/s]) against the hp reference.
RK4_WHOLE_RUN = {
    "s_sanity_spin_z": (5.6e-14, 0.0),
    "a_pure_spin": (9.5e-12, 0.0),
    "b_torque_spinup": (5.2e-12, 5.0e-14),
    "c_dzhanibekov": (3.2e-08, 3.0e-08),
    "d_axisym_nutation": (7.4e-10, 7.8e-11),
    "e_full_inertia_torque": (1.1e-11, 1.7e-12),
    "f_long_asym": (1.2e-10, 1.9e-12),
}


def scenario(name: str) -> Scenario:
    """The case as the scenario runner's ``Scenario``."""
    c = CASES[name]
    return Scenario(
        name=name, inertia=Inertia.from_matrix(c["inertia"]),
        q0=tuple(map(float, c["q0"])), w0=tuple(map(float, c["w0"])),
        torque=tuple(map(float, c["torque"])),
        dt=float(c["dt"]), duration=float(c["duration"]), sample=float(c["sample"]),
    )


def write_scenario(directory: Path, name: str) -> Path:
    """Write the case as a scenario JSON file (the runner's input format); returns its path."""
    path = Path(directory) / f"{name}.json"
    path.write_text(json.dumps({"name": name, **CASES[name]}, indent=1), encoding="utf-8")
    return path


def sample_times(name: str) -> np.ndarray:
    """t = k·sample for k = 0 … duration/sample [s], computed as the runner computes them."""
    c = CASES[name]
    n = round(c["duration"] / c["sample"])
    return np.array([k * float(c["sample"]) for k in range(n + 1)])


def _rhs(inertia: list, torque: list):
    """d/dt (q, ω_B): q̇ = ½ q ⊗ (0, ω_B), ω̇_B = I⁻¹(τ_B − ω_B × I ω_B), written out
    independently of the package's core (full tensor, no principal axes)."""
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(inertia, float).tolist()
    (ia, ib, ic), (id_, ie, if_), (ig, ih, ii) = np.linalg.inv(np.asarray(inertia, float)).tolist()
    tx, ty, tz = map(float, torque)

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        qw, qx, qy, qz, wx, wy, wz = y
        hx, hy, hz = a * wx + b * wy + c * wz, d * wx + e * wy + f * wz, g * wx + h * wy + i * wz
        rx, ry, rz = tx - (wy * hz - wz * hy), ty - (wz * hx - wx * hz), tz - (wx * hy - wy * hx)
        return [0.5 * (-qx * wx - qy * wy - qz * wz), 0.5 * (qw * wx + qy * wz - qz * wy),
                0.5 * (qw * wy + qz * wx - qx * wz), 0.5 * (qw * wz + qx * wy - qy * wx),
                ia * rx + ib * ry + ic * rz, id_ * rx + ie * ry + if_ * rz,
                ig * rx + ih * ry + ii * rz]

    return rhs


@functools.cache
def hp_reference(name: str) -> np.ndarray:
    """Rows ``t,qw,qx,qy,qz,wx,wy,wz`` of the case integrated with DOP853 (rtol 1e-13,
    atol 1e-15) at the sample times; q is not renormalised and is sign-continuous."""
    from scipy.integrate import solve_ivp  # only the tests that need a reference need scipy

    c = CASES[name]
    t = sample_times(name)
    sol = solve_ivp(_rhs(c["inertia"], c["torque"]), (0.0, t[-1]),
                    [*map(float, c["q0"]), *map(float, c["w0"])],
                    method="DOP853", rtol=1e-13, atol=1e-15, t_eval=t)
    assert sol.success, sol.message
    rows = np.column_stack([t, sol.y.T])
    rows.setflags(write=False)  # cached: shared by every test
    return rows


def _axis_angle(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])


def _multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product row by row (w, x, y, z)."""
    pw, pv = p[..., :1], p[..., 1:]
    qw, qv = q[..., :1], q[..., 1:]
    return np.concatenate([pw * qw - np.sum(pv * qv, axis=-1, keepdims=True),
                           pw * qv + qw * pv + np.cross(pv, qv)], axis=-1)


def analytic_reference(name: str) -> np.ndarray | None:
    """Closed-form rows ``t,qw,…,wz`` at the sample times, or None where there is none:
    spin and constant torque about one principal axis (s, a, b), and torque-free
    axisymmetric nutation (d): q = R(ĥ_N, |H| t / I_t) ⊗ q0 ⊗ R(e_3, σ t), σ = ω_3 (1 − I_a/I_t),
    ω_B = R_3(−σ t) ω_B(0)."""
    c = CASES[name]
    inertia = np.asarray(c["inertia"], float)
    q0, w0, tau = (np.asarray(c[k], float) for k in ("q0", "w0", "torque"))
    t = sample_times(name)
    if not np.array_equal(inertia, np.diag(np.diag(inertia))):
        return None
    moments = np.diag(inertia)
    axes = [k for k in range(3) if w0[k] != 0 or tau[k] != 0]
    if len(axes) <= 1:  # principal-axis spin with torque about the same axis
        k = axes[0] if axes else 2
        rate = w0[k] + tau[k] / moments[k] * t
        angle = w0[k] * t + 0.5 * tau[k] / moments[k] * t**2
        axis = np.eye(3)[k]
        q = _multiply(q0, np.stack([_axis_angle(axis, a) for a in angle]))
        w = np.zeros((t.size, 3))
        w[:, k] = rate
        return np.column_stack([t, q, w])
    if moments[0] == moments[1] and not tau.any():  # axisymmetric about z, torque-free
        i_t, i_a = moments[0], moments[2]
        sigma = w0[2] * (1 - i_a / i_t)
        h_n = rotate(q0, inertia @ w0)
        q = np.stack([_multiply(_multiply(_axis_angle(h_n, np.linalg.norm(h_n) / i_t * ti), q0),
                                _axis_angle((0, 0, 1), sigma * ti)) for ti in t])
        cs, sn = np.cos(sigma * t), np.sin(sigma * t)
        w = np.column_stack([cs * w0[0] + sn * w0[1], -sn * w0[0] + cs * w0[1],
                             np.full(t.size, w0[2])])
        return np.column_stack([t, q, w])
    return None


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v_N = q ⊗ (0, v_B) ⊗ q* with q normalised first; rows of q and v, or single ones."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, u = q[..., :1], q[..., 1:]
    v = np.asarray(v, float)
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def invariants(rows: np.ndarray, inertia) -> np.ndarray:
    """Rows ``t,T,Hx,Hy,Hz,Hnorm,qnorm_minus_1`` of reference rows: kinetic energy ½ωᵀIω [J],
    inertial angular momentum H_N = q (I ω_B) q* [N m s], and ‖q‖ − 1."""
    inertia = np.asarray(inertia, float)
    q, w = rows[:, 1:5], rows[:, 5:8]
    h_b = w @ inertia.T
    energy = 0.5 * np.sum(w * h_b, axis=1)
    h_n = rotate(q, h_b)
    return np.column_stack([rows[:, 0], energy, h_n, np.linalg.norm(h_n, axis=1),
                            np.linalg.norm(q, axis=1) - 1.0])


def load_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and float rows of a reference CSV."""
    with open(path, encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = np.array([[float(x) for x in row] for row in reader])
    return header, rows


def attitude_errors(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Angle [rad] of ``q_a⁻¹ ⊗ q_b`` row by row (sign-invariant), scalar-first rows."""
    d = np.abs(np.sum(q_a * q_b, axis=1))
    # |vector part of a* ⊗ b| = sqrt(1 - d²) for unit quaternions; use the cross form directly
    wa, va = q_a[:, :1], q_a[:, 1:]
    wb, vb = q_b[:, :1], q_b[:, 1:]
    v = wa * vb - wb * va - np.cross(va, vb)
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=1), d)
