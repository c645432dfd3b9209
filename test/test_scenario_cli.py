"""``python -m sdf_rotation_ros.tools.scenario``: the reference CSVs' format, clear errors.

The scenario files are written here from the cases in ``reference.py``; the run on
``../shared``'s own files is in ``test_shared_validation.py``.
"""

import json
import subprocess
import sys

import numpy as np

from reference import REPO, attitude_errors, hp_reference, load_csv, write_scenario


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "sdf_rotation_ros.tools.scenario", *map(str, args)],
        check=False, capture_output=True, text=True, cwd=REPO, timeout=120,
    )


def test_csv_has_the_reference_rows_and_format(tmp_path):
    out = tmp_path / "b.csv"
    res = run_cli(write_scenario(tmp_path, "b_torque_spinup"), "--out", out)
    assert res.returncode == 0, res.stderr
    ref = hp_reference("b_torque_spinup")
    got_text = out.read_text().splitlines()
    assert got_text[0] == "t,qw,qx,qy,qz,wx,wy,wz"
    # t = k·sample written as the shortest repr (0.30000000000000004, as the reference files
    # have it), so a diff tool lines the rows up
    assert [r.split(",")[0] for r in got_text[1:]] == [repr(float(t)) for t in ref[:, 0]]
    assert got_text[4].startswith("0.30000000000000004,")
    _, got = load_csv(out)
    assert attitude_errors(got[:, 1:5], ref[:, 1:5]).max() < 3 * 5.2e-12
    # sign-continuous like the reference: no jump between successive samples
    assert np.all(np.sum(got[1:, 1:5] * got[:-1, 1:5], axis=1) > 0)


def test_stdout_euler_and_dt_override(tmp_path):
    res = run_cli(write_scenario(tmp_path, "s_sanity_spin_z"), "--integrator", "euler",
                  "--dt", "0.005")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    ref = hp_reference("s_sanity_spin_z")
    assert len(lines) == len(ref) + 1
    last = np.array([float(x) for x in lines[-1].split(",")])
    err = attitude_errors(last[None, 1:5], ref[-1:, 1:5])[0]
    assert 1e-9 < err < 8.3e-8  # Euler: visible error, about half the dt=0.01 figure


def test_missing_file_gives_one_clear_line(tmp_path):
    res = run_cli(tmp_path / "nope.json")
    assert res.returncode != 0
    assert res.stderr.strip().count("\n") == 0
    assert "nope.json" in res.stderr and "cannot read" in res.stderr


def test_malformed_scenarios_give_one_clear_line(tmp_path):
    good = json.loads(write_scenario(tmp_path, "c_dzhanibekov").read_text())
    cases = {
        "missing": ({k: v for k, v in good.items() if k != "w0"}, "missing field 'w0'"),
        "inertia": ({**good, "inertia": [[1, 0, 0], [0, 1, 0], [0, 0, 5]]}, "triangle"),
        "dt": ({**good, "dt": -1}, "'dt' must be a positive number"),
        "q0": ({**good, "q0": [1, 0, 0]}, "'q0' must be a list of 4"),
        "sample": ({**good, "sample": 0.015}, "sample / dt must be a whole number"),
    }
    for label, (data, words) in cases.items():
        path = tmp_path / f"{label}.json"
        path.write_text(json.dumps(data))
        res = run_cli(path)
        assert res.returncode != 0, label
        assert words in res.stderr, (label, res.stderr)
        assert "Traceback" not in res.stderr and res.stderr.strip().count("\n") == 0
    broken = tmp_path / "broken.json"
    broken.write_text("{ not json")
    res = run_cli(broken)
    assert res.returncode != 0 and "not valid JSON" in res.stderr
