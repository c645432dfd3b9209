"""Access to the independent references in ``../shared/validation`` (read-only)."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SDF_SHARED_DIR", REPO.parent / "shared"))
VALIDATION = SHARED / "validation"
SCENARIOS = VALIDATION / "scenarios"
REFERENCE = VALIDATION / "reference"


def scenario_names() -> list[str]:
    """Every scenario shipped in ``../shared/validation/scenarios``."""
    names = sorted(p.stem for p in SCENARIOS.glob("*.json"))
    if not names:
        raise FileNotFoundError(f"no scenarios under {SCENARIOS}: is ../shared beside the clone?")
    return names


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
