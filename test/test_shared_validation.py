"""Cross-checks against the independent references in ``../shared/validation``.

The rest of the suite computes its references itself (``reference.py``); this module checks
that those are the shared cases and agree with the shared files, and runs the scenario
runner on the shared files as the README shows. Without ``../shared`` each test fails
when ``CI`` is ``true`` (CI always has it) and is skipped otherwise, e.g. in a colcon
workspace with only ``src/sdf_rotation_ros``.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from sdf_rotation_ros.tools.scenario import Scenario

from reference import (
    CASES,
    REFERENCE,
    REPO,
    RK4_WHOLE_RUN,
    SCENARIOS,
    SHARED,
    analytic_reference,
    attitude_errors,
    hp_reference,
    invariants,
    load_csv,
)

# How far the computed hp reference may be from the shared one (max over the run, attitude
# [rad] and |Δω| [rad/s]). The validation README: the references agree below 1e-12 rad at
# 100 s, except on the intermediate-axis case c (~1e-10, it amplifies every rounding).
# f runs 3600 s: 1e-12 over its first 100 s, 1e-11 over the whole run.
HP_AGREEMENT = {name: 1e-12 for name in CASES} | {"c_dzhanibekov": 1e-10, "f_long_asym": 1e-11}
# the only tests that may read ../shared (test/conftest.py fails any other that does)
pytestmark = pytest.mark.shared_cross_check


@pytest.fixture(autouse=True)
def shared_validation():
    """Fail (in CI) or skip (elsewhere) when ../shared/validation is not there."""
    if not SCENARIOS.is_dir():
        why = f"../shared is missing (no {SHARED / 'validation'}); SDF_SHARED_DIR can point at it"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{why}: CI must have ../shared beside the clone")
        pytest.skip(why)


def shared_rows(name: str, kind: str = "hp") -> np.ndarray:
    return load_csv(REFERENCE / f"{name}_{kind}.csv")[1]


def test_shared_scenarios_are_the_cases_defined_here():
    assert sorted(p.stem for p in SCENARIOS.glob("*.json")) == sorted(CASES)
    for name, case in CASES.items():
        data = json.loads((SCENARIOS / f"{name}.json").read_text(encoding="utf-8"))
        assert data["name"] == name
        assert {k: data[k] for k in case} == case, name  # every number, exactly


@pytest.mark.parametrize("name", sorted(CASES))
def test_computed_reference_agrees_with_the_shared_one(name):
    mine, shared = hp_reference(name), shared_rows(name)
    assert mine.shape == shared.shape
    assert np.array_equal(mine[:, 0], shared[:, 0])
    att = attitude_errors(mine[:, 1:5], shared[:, 1:5])
    rate = np.linalg.norm(mine[:, 5:8] - shared[:, 5:8], axis=1)
    assert att.max() < HP_AGREEMENT[name], att.max()
    assert rate.max() < HP_AGREEMENT[name], rate.max()
    first_100_s = mine[:, 0] <= 100.0
    if name != "c_dzhanibekov":
        assert att[first_100_s].max() < 1e-12 and rate[first_100_s].max() < 1e-12
    # the raw components too (the norm is not renormalised in either)
    assert np.abs(mine[:, 1:5] - shared[:, 1:5]).max() < 10 * HP_AGREEMENT[name]


@pytest.mark.parametrize("name", sorted(CASES))
def test_computed_invariants_agree_with_the_shared_files(name):
    mine = invariants(hp_reference(name), CASES[name]["inertia"])
    _, shared = load_csv(REFERENCE / f"{name}_hp_invariants.csv")
    assert mine.shape == shared.shape and np.array_equal(mine[:, 0], shared[:, 0])
    assert np.allclose(mine[:, 1], shared[:, 1], rtol=1e-13, atol=1e-15)
    assert np.allclose(mine[:, 2:6], shared[:, 2:6], rtol=0, atol=1e-13 * shared[:, 5].max())
    assert np.allclose(mine[:, 6], shared[:, 6], rtol=0, atol=1e-13)


@pytest.mark.parametrize("name", [n for n in sorted(CASES) if analytic_reference(n) is not None])
def test_closed_forms_agree_with_the_shared_analytic_files(name):
    mine, shared = analytic_reference(name), shared_rows(name, "analytic")
    assert np.array_equal(mine[:, 0], shared[:, 0])
    assert attitude_errors(mine[:, 1:5], shared[:, 1:5]).max() < 1e-13
    assert np.abs(mine[:, 5:8] - shared[:, 5:8]).max() < 1e-13


@pytest.mark.parametrize("name", sorted(CASES))
def test_rk4_on_the_shared_scenario_file_matches_the_shared_reference(name):
    got = np.array(list(Scenario.load(str(SCENARIOS / f"{name}.json")).run("rk4")))
    ref = shared_rows(name)
    assert got.shape == ref.shape and np.array_equal(got[:, 0], ref[:, 0])
    att_ref, rate_ref = RK4_WHOLE_RUN[name]
    assert attitude_errors(got[:, 1:5], ref[:, 1:5]).max() <= max(3 * att_ref, 1e-12)
    assert np.linalg.norm(got[:, 5:8] - ref[:, 5:8], axis=1).max() <= max(3 * rate_ref, 1e-12)


def test_cli_on_a_shared_scenario_writes_the_shared_reference_rows(tmp_path):
    out = tmp_path / "b.csv"
    res = subprocess.run(
        [sys.executable, "-m", "sdf_rotation_ros.tools.scenario",
         str(SCENARIOS / "b_torque_spinup.json"), "--out", str(out)],
        check=False, capture_output=True, text=True, cwd=REPO, timeout=120,
    )
    assert res.returncode == 0, res.stderr
    ref_text = (REFERENCE / "b_torque_spinup_hp.csv").read_text().splitlines()
    got_text = out.read_text().splitlines()
    assert got_text[0] == ref_text[0] == "t,qw,qx,qy,qz,wx,wy,wz"
    # same t column to the character, so a diff tool lines the rows up
    assert [r.split(",")[0] for r in got_text] == [r.split(",")[0] for r in ref_text]
    _, got = load_csv(out)
    assert attitude_errors(got[:, 1:5], shared_rows("b_torque_spinup")[:, 1:5]).max() < 3 * 5.2e-12

