"""The FDIR flight software without ROS (``examples/fsw_ccsds_fdir.py``) in in-process
lockstep over the CCSDS/UDP bus (the package's Simulator and CCSDS port, no node): the
microsat of the unloading example, its wheels biased in the pyramid's null space
(±100 rad/s), rw_b seized at 120 s (stops in 5 s) and the gyro stuck at 200 s, both sent
by the test conductor as SET_FAULT telecommands (0x1891), and a re-pointing from 45 deg to
40 deg pitch between 230 s and 330 s. Against a node: test_fsw_fdir_node.py.

Measured (450 s): the seizure detected at 123 s (asserted within 5 s), the isolation and
the 3-wheel allocation from the next command on, pointing back below 0.1 deg from 150 s
(asserted from 155 s to the end; 0.35 deg peak in the transient); the gyro detected at
206 s (its stuck value is off by the ARW sample it froze on, 2.2e-4 rad/s on x; asserted
within 15 s), pointing at most 0.062 deg after it. A noiseless gyro stuck on the true rate
is detected only by the re-pointing: at 239 s (asserted 230 to 245 s). Without the FDIR
the seizure transient peaks at 0.82 deg and does not settle below 0.1 deg before the
gyro fault, after which pointing is lost (2.3 deg).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from docs_helpers import docs_command
from examples_loader import load_example, run_without_ros

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "fsw_ccsds_fdir.py"
F = load_example(EXAMPLE)
DURATION_S = 450.0
NOISELESS_GYRO = ["imus.imu.gyro.angle_random_walk:=0.0"]  # its bias (2.35e-6 rad/s) kept


def _errors(fsw):
    return (np.array([e[0] for e in fsw.errors]), np.array([e[1] for e in fsw.errors]))


@pytest.fixture(scope="module")
def runs():
    return F.run(DURATION_S)


def test_the_fdir_flight_software_imports_no_ros():
    r = run_without_ros(EXAMPLE)
    assert r.returncode == 0, r.stdout + r.stderr


def test_allocation_without_a_wheel_is_the_inverse_of_the_other_three_axes():
    axes = F.WHEEL_AXES
    for failed in range(4):
        alloc = F.allocation(failed)
        keep = [i for i in range(4) if i != failed]
        assert np.all(alloc[failed] == 0.0)
        np.testing.assert_allclose(axes @ alloc, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(alloc[keep] @ axes[:, keep], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(axes @ F.allocation(None), np.eye(3), atol=1e-12)


def test_reference_rate_and_acceleration_are_the_derivatives_of_the_pitch():
    for t in (231.0, 250.0, 280.0, 329.0):
        h = 1e-3
        _, r0, a0 = F.pitch(t)
        assert r0 == pytest.approx((F.pitch(t + h)[0] - F.pitch(t - h)[0]) / (2 * h), rel=1e-5)
        assert a0 == pytest.approx((F.pitch(t + h)[1] - F.pitch(t - h)[1]) / (2 * h),
                                   rel=1e-4, abs=1e-12)
    assert F.pitch(0.0)[0] == F.PITCH_FROM and F.pitch(400.0)[0] == F.PITCH_TO


def test_the_seizure_is_detected_isolated_and_recovered(runs):
    fsw, _ = runs
    assert fsw.sim_warnings == [] and fsw.sim_faults == {"rw_b": "seized", "imu.gyro": "stuck"}
    # detection: rw_b, within 5 s of the seizure; before it the residuals are far below
    # the threshold (the prediction u dt / J is the wheel's dynamics to < 0.1 rad/s)
    assert fsw.failed_wheel == F.SEIZED_WHEEL
    assert F.SEIZE_T < fsw.detections["wheel"] <= F.SEIZE_T + 5.0
    before = np.array([r for t, r in fsw.wheel_residuals if t <= F.SEIZE_T])
    assert len(before) > 100 and np.abs(before).max() < 0.1 * F.WHEEL_THRESHOLD
    # isolation: no torque to rw_b in any command after the detection; before it, some
    t_det = fsw.detections["wheel"]
    after = np.array([u for t, u in fsw.sent if t > t_det])
    assert len(after) > 300 and np.all(after[:, F.SEIZED_WHEEL] == 0.0)
    assert np.abs(np.array([u for t, u in fsw.sent if t <= t_det])[:, 1]).max() > 1e-5
    # reconfiguration: the PD's allocation is the 3x3 inverse of rw_a, rw_c, rw_d's axes
    keep = [0, 2, 3]
    np.testing.assert_allclose(fsw.pd.A_pinv[keep], np.linalg.inv(F.WHEEL_AXES[:, keep]),
                               atol=1e-12)
    assert np.all(fsw.pd.A_pinv[F.SEIZED_WHEEL] == 0.0)
    # the others carry the torque: each of the three commanded after the isolation
    assert np.all(np.abs(after[:, keep]).max(axis=0) > 1e-5)
    # pointing: a transient, then below 0.1 deg from 155 s to the end
    t, err = _errors(fsw)
    assert t[-1] >= DURATION_S - 1.0 and np.all(np.isfinite(err))
    assert err[(t > 60) & (t < F.SEIZE_T)].max() < 0.05
    assert err[(t > F.SEIZE_T) & (t < 150)].max() > 0.2  # the momentum dumped into the body
    assert err[t >= 155.0].max() < 0.1
    rec = F.recovered_from(fsw, F.SEIZE_T)
    assert rec is not None and rec <= 155.0


def test_the_stuck_gyro_is_detected_and_the_tracker_rate_takes_over(runs):
    fsw, _ = runs
    t_det = fsw.detections["gyro"]
    assert F.STUCK_T < t_det <= F.STUCK_T + 15.0
    sources = dict(fsw.rate_source)
    assert all(s == "gyro" for t, s in sources.items() if t < t_det)
    assert all(s == "tracker" for t, s in sources.items() if t >= t_det)
    # the window mean of the residual before the fault: below half the threshold
    g = np.array([r for t, r in fsw.gyro_residuals if 10.0 < t < F.STUCK_T])
    w = F.GYRO_WINDOW
    means = np.array([g[i - w + 1:i + 1].mean(axis=0) for i in range(w - 1, len(g))])
    assert np.abs(means).max() < 0.5 * F.GYRO_THRESHOLD
    t, err = _errors(fsw)
    assert err[t >= F.STUCK_T].max() < 0.1
    # the re-pointing was flown: the reference is 40 deg at the end
    assert F.pitch(t[-1])[0] == F.PITCH_TO


def test_a_gyro_stuck_on_the_truth_is_caught_by_the_re_pointing():
    """A noiseless gyro stuck at 200 s reads the true rate as long as the attitude is held:
    no detection before the re-pointing starts (230 s), then within 15 s."""
    fsw, _ = F.run(300.0, params=NOISELESS_GYRO)
    assert F.REPOINT_T < fsw.detections["gyro"] <= F.REPOINT_T + 15.0
    t, err = _errors(fsw)
    assert err[t >= 155.0].max() < 0.1


def test_without_fdir_the_faults_break_pointing(runs):
    fsw, _ = F.run(DURATION_S, fdir=False)
    assert fsw.detections == {} and fsw.failed_wheel is None and not fsw.gyro_failed
    assert all(s == "gyro" for _, s in fsw.rate_source)
    t, err = _errors(fsw)
    t_fdir, err_fdir = _errors(runs[0])
    np.testing.assert_array_equal(err[t < F.SEIZE_T], err_fdir[t_fdir < F.SEIZE_T])
    # the seizure: not below 0.1 deg in 155-200 s (the FDIR run is) ...
    window = (t >= 155.0) & (t < F.STUCK_T)
    assert err[window].max() > 0.1 > err_fdir[window].max()
    # ... and the stuck gyro then loses the pointing
    assert err[t >= F.STUCK_T].max() > 1.0


def test_the_conductor_s_device_indices_and_mode_codes_are_the_icd_s():
    """The example's SET_FAULT numbers (it may not import the package) against
    ``faults.device_order`` of its configuration and ``faults.MODE_CODES``."""
    from sdf_rotation_ros import faults
    from sdf_rotation_ros.config import build_config, load_params_files, parse_assignments

    values = load_params_files([str(REPO / f) for f in F.PARAMS_FILES])
    values.update({**parse_assignments(F.PARAMS), "ccsds_udp.enabled": True})
    order = faults.device_order(build_config(values))
    assert order[F.GYRO_INDEX] == "imu.gyro"
    assert order[F.WHEEL_INDEX:F.WHEEL_INDEX + 4] == list(F.WHEEL_NAMES)
    assert (F.STUCK_CODE, F.SEIZED_CODE) == (faults.MODE_CODES["stuck"],
                                             faults.MODE_CODES["seized"])
    assert [(t, order[i], faults.MODES_BY_CODE[c], list(v)) for t, i, c, v in F.FAULTS] == [
        (F.SEIZE_T, "rw_b", "seized", [F.SEIZE_S]), (F.STUCK_T, "imu.gyro", "stuck", [])]


def test_the_page_commands_run_as_written_and_print_the_measured_figures(tmp_path):
    """docs/guide/examples_fdir.md's block, run as a user reads it (``/tmp/`` sent to
    ``tmp_path``), prints the figures of the page's table and writes the plot."""
    commands = docs_command("cmd-fdir-in-process").replace("/tmp/", f"{tmp_path}/")
    for part in ("config", "examples", ".venv"):
        (tmp_path / part).symlink_to(REPO / part)
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", commands], cwd=tmp_path,
                          env=dict(os.environ, MPLBACKEND="Agg"), capture_output=True,
                          text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert "wheel fault detected at 123.0 s" in out and "gyro fault detected at 206.0 s" in out
    assert "below 0.1 deg from 150 s to the end" in out
    assert "after 200 s at most 0.0615 deg" in out
    assert (tmp_path / "fdir.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
