"""Monte Carlo campaigns (issue 14): draws, validation, export, Parquet, resume, Dask.

ROS-free. The campaigns are tiny (the default spacecraft at 100 Hz, seconds of
simulated time); the Dask tests start their clusters on 127.0.0.1 with OS-chosen ports.
"""

from __future__ import annotations

import math
import os
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sdf_rotation_ros import offline
from sdf_rotation_ros.config import build_config
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.montecarlo import engine, runner
from sdf_rotation_ros.montecarlo.campaign import CampaignError, load_campaign
from sdf_rotation_ros.montecarlo.draw import DrawError, draw_run, run_rng, run_seed_sequence
from sdf_rotation_ros.montecarlo.runner import FINAL_COLUMNS
from sdf_rotation_ros.montecarlo.store import read_runs
from sdf_rotation_ros.tools import montecarlo, propagate

pytest.importorskip("pyarrow")

W_COLUMNS = ("final_wx_rad_s", "final_wy_rad_s", "final_wz_rad_s")  # final omega_B [rad/s]

REPO = Path(__file__).resolve().parents[1]
PARAMS = """\
/**:
  ros__parameters:
    physics_rate: 100.0
    publish_rate: 10.0
    inertia: {inertia}
"""
COMMANDS = """\
- {t: 0.5, frame_id: thruster_yaw_pos, force: [1.0, 0.0, 0.0]}
- {t: 1.0, frame_id: thruster_yaw_pos, force: [0.0, 0.0, 0.0]}
- {t: 1.2, frame_id: body, torque: [0.0, 0.2, -0.1]}
- {t: 1.7, frame_id: body, torque: [0.0, 0.0, 0.0]}
"""
INERTIA = [8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4]
DISPERSIONS = """\
  - {parameter: inertia, distribution: normal, sigma: 0.02, relative: true}
  - {parameter: initial_angular_velocity, distribution: normal, sigma: [0.01, 0.02, 0.03]}
  - {parameter: initial_orientation, distribution: random_rotation, max_angle: 0.3}
  - {parameter: application_points.thruster_yaw_pos.position, distribution: uniform,
     low: [-0.01, -0.02, 0.0], high: [0.01, 0.02, 0.05]}
  - {parameter: commands.scale, distribution: normal, sigma: 0.1}
  - {parameter: commands.time, distribution: uniform, low: -0.05, high: 0.05}
"""


def write_campaign(tmp: Path, body: str = "", *, duration: float = 2.0, runs: int = 6,
                   dispersions: str = DISPERSIONS, inertia=INERTIA, name="c.yaml") -> Path:
    """A tiny campaign in ``tmp``: its params file, schedule and campaign file."""
    (tmp / "params.yaml").write_text(PARAMS.format(inertia=list(inertia)))
    (tmp / "cmds.yaml").write_text(COMMANDS)
    path = tmp / name
    path.write_text(f"params_file: params.yaml\ncommands: cmds.yaml\nduration: {duration}\n"
                    f"runs: {runs}\nseed: 1234\n"
                    "target_orientation: [0.0, 0.0, 0.0, 1.0]\n"
                    f"{body}dispersions:\n{dispersions}")
    return path


def bits(v):
    """A value compared bit for bit (NaN equal to itself)."""
    return struct.pack("<d", v) if isinstance(v, float) else v


def same_rows(a: list[dict], b: list[dict]) -> bool:
    return [{k: bits(v) for k, v in r.items()} for r in a] == \
        [{k: bits(v) for k, v in r.items()} for r in b]


def same_bits(a, b) -> bool:
    return [bits(float(x)) for x in a] == [bits(float(x)) for x in b]


def within_1e12(a, b) -> bool:
    return bool(np.max(np.abs(np.subtract(a, b))) <= 1e-12)


def _kernel_backend() -> str:
    """The kernel backend a ``compiled`` campaign runs here."""
    from sdf_rotation_ros.core import kernel

    return "numba" if kernel.compiled_available() else "numpy"


# ---------------------------------------------------------------- seeds and draws

def test_run_streams_are_spawned_children_and_independent_of_order(tmp_path):
    c = load_campaign(str(write_campaign(tmp_path)))
    children = np.random.SeedSequence(1234).spawn(50)
    for i in (0, 7, 49):
        assert (run_seed_sequence(1234, i).generate_state(4)
                == children[i].generate_state(4)).all()
    forward = [draw_run(c, i).dispersed for i in range(6)]
    backward = [draw_run(c, i).dispersed for i in reversed(range(6))][::-1]
    assert forward == backward
    assert forward[0] != forward[1]  # runs differ
    # a batch's rows do not depend on its companions or their order
    together = runner.run_batch(c, [4, 1, 3])
    alone = [runner.run_batch(c, [i])[0] for i in (4, 1, 3)]
    assert same_rows([r.row for r in together], [r.row for r in alone])
    # the number of runs does not change run i
    c100 = load_campaign(str(tmp_path / "c.yaml"), runs=100)
    assert draw_run(c100, 3).dispersed == forward[3]


def test_dispersion_statistics(tmp_path):
    n = 2000
    c = load_campaign(str(write_campaign(tmp_path, runs=n)))
    draws = [draw_run(c, i) for i in range(n)]
    w = np.array([d.config.omega0_B for d in draws])
    sigma = np.array([0.01, 0.02, 0.03])
    # mean of n normal draws: sigma / sqrt(n) standard error; 4.5 of them
    assert np.all(np.abs(w.mean(axis=0)) < 4.5 * sigma / math.sqrt(n))
    # sample sigma: standard error sigma / sqrt(2 n)
    assert np.all(np.abs(w.std(axis=0, ddof=1) - sigma) < 4.5 * sigma / math.sqrt(2 * n))
    # inertia: symmetric, each unique entry nominal * (1 + N(0, 0.02))
    inertia = np.array([d.values["inertia"] for d in draws]).reshape(n, 3, 3)
    assert np.array_equal(inertia, inertia.transpose(0, 2, 1))
    nom = np.array(INERTIA).reshape(3, 3)
    for r, col in ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2)):
        rel = inertia[:, r, col] / nom[r, col] - 1.0
        assert abs(rel.mean()) < 4.5 * 0.02 / math.sqrt(n)
        assert abs(rel.std(ddof=1) - 0.02) < 4.5 * 0.02 / math.sqrt(2 * n)
    # off-diagonal draws independent of each other (their correlation ~ N(0, 1/n))
    assert abs(np.corrcoef(inertia[:, 0, 1], inertia[:, 0, 2])[0, 1]) < 4.5 / math.sqrt(n)
    # uniform offsets on a position: within bounds, mean (lo+hi)/2, variance (hi-lo)^2/12
    lo, hi = np.array([-0.01, -0.02, 0.0]), np.array([0.01, 0.02, 0.05])
    p = np.array([d.config.points["thruster_yaw_pos"].r_B for d in draws])
    off = p - np.array([0.5, 0.4, 0.0])
    assert np.all(off >= lo - 1e-15) and np.all(off <= hi + 1e-15)
    half = (hi - lo) / math.sqrt(12)
    assert np.all(np.abs(off.mean(axis=0) - (lo + hi) / 2) < 4.5 * half / math.sqrt(n))
    assert np.all(np.abs(off.std(axis=0) - half) < 0.05 * half)
    # random rotation: angle from the nominal (identity) at most max_angle, uniform in it,
    # axis isotropic
    angles = np.array([quat.angle_between(quat.IDENTITY, d.config.q0_NB) for d in draws])
    assert angles.max() <= 0.3 + 1e-12 and angles.max() > 0.29
    assert abs(angles.mean() - 0.15) < 4.5 * (0.3 / math.sqrt(12)) / math.sqrt(n)
    axes = np.array([d.config.q0_NB[1:] for d in draws])
    axes = axes / np.linalg.norm(axes, axis=1)[:, None]
    assert np.all(np.abs(axes.mean(axis=0)) < 4.5 * math.sqrt(1 / 3) / math.sqrt(n))
    np.testing.assert_allclose(angles, [d.dispersed["initial_orientation.angle_rad"]
                                        for d in draws], atol=1e-12)
    # command scale 1 + N(0, 0.1) on every force and torque; times moved by U(-50, 50) ms
    scale = np.array([d.dispersed["commands.scale"] for d in draws])
    assert abs(scale.mean() - 1.0) < 4.5 * 0.1 / math.sqrt(n)
    first = [d.commands[0] for d in draws]
    np.testing.assert_allclose([f.force[0] for f in first], scale, rtol=1e-15)
    t = np.array([f.t_ns for f in first])
    assert np.all(np.abs(t - 500_000_000) <= 50_000_000)
    assert abs(t.mean() - 5e8) < 4.5 * (1e8 / math.sqrt(12)) / math.sqrt(n)
    # sensor seeds: none here (no IMU); every run validated
    assert all(d.redraws == 0 for d in draws)


def test_redraws_are_counted_and_bounded(tmp_path, capsys):
    # principal moments 1, 1, 1.98: a +-2 % draw of zz breaks the triangle inequality
    # (Izz <= Ixx + Iyy) about a third of the time; the validator refuses it
    inertia = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.98]
    disp = "  - {parameter: inertia, distribution: normal, sigma: 0.02, relative: true}\n"
    c = load_campaign(str(write_campaign(tmp_path, dispersions=disp, inertia=inertia,
                                         runs=300)))
    draws = [draw_run(c, i) for i in range(300)]
    total = 0
    for d in draws:
        m = np.array(d.values["inertia"]).reshape(3, 3)
        ev = np.linalg.eigvalsh(m)
        assert ev[2] <= ev[0] + ev[1] + 1e-12  # the accepted draws are physical
        # an independent count: the same stream, drawn and judged here
        rng, refused = run_rng(1234, d.index), 0
        while True:  # xx, yy, zz, xy, xz, yz; the products stay 0
            e = np.sort(np.array([1.0, 1.0, 1.98]) * (1 + 0.02 * rng.standard_normal(6)[:3]))
            if e[2] <= e[0] + e[1]:
                break
            refused += 1
        assert d.redraws == refused
        total += refused
    assert 0.2 < total / (total + 300) < 0.5
    # a draw that can never pass: the campaign fails with one line (exit 2)
    bad = "  - {parameter: inertia, distribution: uniform, low: 0.0, high: 0.0}\n" \
          "  - {parameter: initial_angular_velocity, distribution: uniform, low: 200.0, " \
          "high: 300.0}\n"
    path = write_campaign(tmp_path, "max_redraws: 3\n", dispersions=bad, name="bad.yaml")
    with pytest.raises(DrawError, match="no valid draw in 4 tries"):
        draw_run(load_campaign(str(path)), 0)
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(tmp_path / "o"),
                            "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("montecarlo: error: run 0: no valid draw in 4 tries")
    assert "max_angular_velocity" in err and err.count("\n") == 1


@pytest.mark.parametrize("propagator", ["simulator", "compiled"])
def test_export_run_reproduces_the_row_bit_for_bit_through_propagate(tmp_path, capsys,
                                                                     propagator):
    """The issue: bit for bit with the same propagator, to 1e-12 rad and rad/s with the
    compiled kernel; measured bit for bit with numba (its tests assert equality), so
    that is asserted; the numpy backend (no numba) to 1e-12."""
    exact = propagator == "simulator" or _kernel_backend() == "numba"
    path = write_campaign(tmp_path, "trajectories: true\n", duration=3.0, runs=4)
    out = tmp_path / "out"
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out),
                            "--quiet", "--no-figures", "--propagator", propagator]) == 0
    rows = read_runs(out / "runs.parquet")
    row = rows[2]
    assert row["propagator"] == propagator
    close = same_bits if exact else within_1e12
    exp = tmp_path / "run2"
    assert montecarlo.main([str(path), "--export-run", "2", str(exp)]) == 0
    csv = tmp_path / "run2.csv"
    assert propagate.main(["--params-file", str(exp / "params.yaml"), "--commands",
                           str(exp / "commands.yaml"), "--duration", "3.0", "--csv", str(csv),
                           "--quiet"]) == 0
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    last = table[-1]
    assert last[0] == 3.0  # the last publication is the end of the run
    q = quat.from_xyzw([row["final_qx"], row["final_qy"], row["final_qz"], row["final_qw"]])
    got = (tuple(last[1:5]), tuple(last[5:8]))
    # the same bits (the CSV's quaternion may be the other sign: sign-continuous)
    sign = 1.0 if np.dot(last[1:5], q) > 0 else -1.0
    assert close([float(sign * x) for x in got[0]], q)
    assert close([float(x) for x in got[1]], [row[k] for k in W_COLUMNS])
    # the saved trajectory is propagate's publications at the sample times, bit for bit
    import pyarrow.parquet as pq

    tr = pq.read_table(out / "trajectories" / "run_000002.parquet").to_pydict()
    by_t = {round(r[0] * 1e9): r for r in table}
    for k, t in enumerate(tr["t"]):
        ref = by_t[round(t * 1e9)]
        s = 1.0 if np.dot(ref[1:5], [tr["qw"][k], tr["qx"][k], tr["qy"][k], tr["qz"][k]]) > 0 \
            else -1.0
        assert close([tr[c][k] for c in ("qw", "qx", "qy", "qz")], list(s * ref[1:5]))
        assert close([tr[c][k] for c in ("wx", "wy", "wz")], list(ref[5:8]))
    # and offline.run (propagate's run) on the same files gives the row's final state exactly
    cfg = propagate.load_config(str(exp / "params.yaml"))
    cmds, wheels, _ = propagate.load_commands(str(exp / "commands.yaml"), config=cfg)
    s = offline.run(cfg, cmds, 3.0, wheel_commands=wheels)
    assert close(s.q_NB, q) and close(s.omega_B, [row[k] for k in W_COLUMNS])


def test_parquet_columns_and_metrics(tmp_path):
    path = write_campaign(tmp_path, runs=5)
    out = tmp_path / "out"
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out),
                            "--quiet"]) == 0
    # one command: the table and the figures
    assert (out / "campaign_pointing_error.png").read_bytes()[:4] == b"\x89PNG"
    assert len(list(out.glob("campaign_pointing_error_max_rad_vs_*.png"))) == 1
    rows = read_runs(out / "runs.parquet")
    assert [r["run"] for r in rows] == list(range(5))
    need = {"run", "final_qx", "final_qy", "final_qz", "final_qw", *W_COLUMNS,
            "propagator", "redraws", "max_rate_rad_s", "pointing_error_final_rad",
            "pointing_error_mean_rad", "pointing_error_max_rad", "energy_drift", "momentum_drift",
            "inertia[0]", "initial_angular_velocity[2]", "initial_orientation.angle_rad",
            "commands.scale", "commands.time.max_abs_s",
            "application_points.thruster_yaw_pos.position[1]"}
    assert need <= set(rows[0])
    c = load_campaign(str(path))
    for r in rows:
        d = draw_run(c, r["run"])
        q = quat.from_xyzw([r[f"final_q{a}"] for a in "xyzw"])
        assert abs(quat.norm(q) - 1.0) < 1e-12
        # pointing error to the identity target: the final attitude's rotation angle
        assert r["pointing_error_final_rad"] == pytest.approx(
            quat.angle_between(quat.IDENTITY, q), abs=1e-12)
        assert r["pointing_error_max_rad"] >= r["pointing_error_mean_rad"] >= 0.0
        # max rate is at least the initial and the final rate
        assert r["max_rate_rad_s"] >= math.hypot(*d.config.omega0_B) - 1e-15
        assert r["max_rate_rad_s"] >= math.hypot(*(r[k] for k in W_COLUMNS))
        # the run's commands end by t = 1.75 s: the rest is torque-free, energy conserved
        assert r["torque_free_s"] > 0.2 and r["energy_drift"] < 1e-9
        assert r["momentum_drift"] < 1e-9
        # the schedule's 4 commands all act before the end and are valid: none rejected
        assert (r["commands_accepted"], r["commands_rejected"], r["fault"]) == (4, 0, "")
        assert r["inertia[1]"] == r["inertia[3]"]
        assert r["propagator"] == ("compiled" if _kernel_backend() == "numba"
                                   else "simulator")  # what auto picks
    meta = (out / "campaign.yaml").read_text()
    assert "params_file_sha256" in meta


def test_resume_after_an_interruption_recomputes_nothing_finished(tmp_path, monkeypatch):
    path = write_campaign(tmp_path, "batch_size: 2\n", runs=9)
    ref = tmp_path / "ref"
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(ref),
                            "--quiet", "--no-figures"]) == 0
    computed: list[int] = []
    real = runner.run_batch

    def interrupted(c, indices):
        if len(computed) >= 4:
            raise KeyboardInterrupt  # Ctrl-C (or a kill) in the third batch
        computed.extend(indices)
        return real(c, indices)

    out = tmp_path / "out"
    monkeypatch.setattr(runner, "run_batch", interrupted)
    with pytest.raises(KeyboardInterrupt):
        montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--quiet",
                         "--no-figures"])
    assert [r["run"] for r in read_runs(out / "runs.parquet")] == [0, 1, 2, 3]
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no torn file left
    # without --resume the directory is refused
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out),
                            "--quiet", "--no-figures"]) == 2
    computed.clear()

    def counting(c, indices):
        computed.extend(indices)
        return real(c, indices)

    monkeypatch.setattr(runner, "run_batch", counting)
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--resume",
                            "--quiet", "--no-figures"]) == 0
    assert sorted(computed) == [4, 5, 6, 7, 8]
    assert same_rows(read_runs(out / "runs.parquet"), read_runs(ref / "runs.parquet"))
    # a resume with more runs computes only the new ones
    computed.clear()
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--resume",
                            "--runs", "11", "--quiet", "--no-figures"]) == 0
    assert sorted(computed) == [9, 10]
    # a changed campaign is refused
    (tmp_path / "params.yaml").write_text(PARAMS.format(inertia=[8.0, 0.0, 0.0, 0.0, 9.0,
                                                                 0.0, 0.0, 0.0, 7.0]))
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--resume",
                            "--quiet", "--no-figures"]) == 2


def test_the_cli_killed_mid_campaign_resumes(tmp_path):
    path = write_campaign(tmp_path, "batch_size: 1\n", duration=40.0, runs=30)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "sdf_rotation_ros.tools.montecarlo", str(path), "--workers",
           "0", "--output", str(out), "--quiet", "--no-figures"]
    proc = subprocess.Popen(cmd, cwd=REPO)
    try:
        deadline = time.monotonic() + 60
        while not (out / "runs.parquet").exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    before = read_runs(out / "runs.parquet")
    assert 0 < len(before) < 30
    assert subprocess.run([*cmd, "--resume"], cwd=REPO, timeout=120, check=False).returncode == 0
    after = read_runs(out / "runs.parquet")
    assert [r["run"] for r in after] == list(range(30))
    assert same_rows(after[:len(before)], before)


def test_sigterm_stops_the_console_script_with_one_line(tmp_path):
    path = write_campaign(tmp_path, "batch_size: 1\n", duration=40.0, runs=30)
    out = tmp_path / "out"
    entry = ("import sys; from sdf_rotation_ros.entry import montecarlo; "
             "sys.argv[0] = 'montecarlo'; sys.exit(montecarlo())")
    proc = subprocess.Popen([sys.executable, "-c", entry, str(path), "--workers", "0",
                             "--output", str(out), "--quiet", "--no-figures"], cwd=REPO,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "runs.parquet").exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, err
    assert err.strip().splitlines() == [
        "montecarlo: interrupted by SIGTERM: the finished batches are in runs.parquet "
        "(--resume continues)"]
    assert 0 < len(read_runs(out / "runs.parquet")) < 30


# ---------------------------------------------------------------- bad campaign files

@pytest.mark.parametrize("edit, key", [
    (("dispersions:", "dispersion:"), "unknown key 'dispersion' (did you mean 'dispersions'?)"),
    (("seed: 1234\n", ""), "key 'seed' is required"),
    (("distribution: normal, sigma: [0.01", "distribution: gaussian, sigma: [0.01"),
     "dispersions[1].distribution"),
    (("parameter: inertia,", "parameter: inertai,"), "did you mean 'inertia'"),
    (("sigma: [0.01, 0.02, 0.03]", "sigma: [0.01, 0.02]"), "dispersions[1].sigma"),
    (("high: [0.01, 0.02, 0.05]", "high: [0.01, -0.03, 0.05]"), "dispersions[3]: low"),
    (("params_file: params.yaml", "params_file: nowhere.yaml"), "params_file"),
    (("parameter: inertia,", "parameter: physics_rate,"), "cannot be dispersed"),
    (("max_angle: 0.3", "max_angle: -0.3"), "dispersions[2].max_angle"),
    (("duration: 2.0", "duration: -1"), "duration"),
    (("runs: 6", "runs: 1.5"), "runs"),
    (("duration: 2.0", "duration: [2.0"), "not valid YAML"),
    (("runs: 6", "runs: 6\nsample_rate: 1.0e-300"), "sample_rate: 1e-300 Hz is below one "
     "sample in 1e+10 physics steps"),  # was an OverflowError (issue 19)
    (("runs: 6", "runs: 6\nsample_rate: 5.0e-324"), "sample_rate"),
])
def test_bad_campaign_files(tmp_path, capsys, edit, key):
    path = write_campaign(tmp_path)
    path.write_text(path.read_text().replace(*edit))
    assert montecarlo.main([str(path), "--workers", "0", "--output",
                            str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("montecarlo: error: ")
    assert key in err
    assert not (tmp_path / "o").exists()


def test_a_bad_schedule_names_its_line(tmp_path, capsys):
    path = write_campaign(tmp_path)
    (tmp_path / "cmds.yaml").write_text(COMMANDS + "- {t: 1.9, frame_id: nowhere}\n")
    with pytest.raises(CampaignError, match=r"cmds.yaml:5: the simulator would reject it"):
        load_campaign(str(path))


# ---------------------------------------------------------------- Dask

def _in_process_rows(path: Path, tmp: Path) -> list[dict]:
    out = tmp / "inproc"
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out),
                            "--quiet", "--no-figures"]) == 0
    return read_runs(out / "runs.parquet")


def test_local_cluster_of_two_workers_gives_the_in_process_rows(tmp_path):
    pytest.importorskip("distributed")
    path = write_campaign(tmp_path, "batch_size: 3\n", runs=10)
    out = tmp_path / "lc"
    assert montecarlo.main([str(path), "--workers", "2", "--output", str(out),
                            "--quiet", "--no-figures"]) == 0
    assert same_rows(read_runs(out / "runs.parquet"), _in_process_rows(path, tmp_path))


@pytest.fixture
def dask_cluster(tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes (no nanny: a SIGKILL is a lost
    worker) on 127.0.0.1, OS-chosen ports; killed at the end, even on failure."""
    pytest.importorskip("distributed")
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("no dask command beside the interpreter")
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--scheduler-file", str(sched_file), "--no-dashboard"],
                              cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(dask), "worker", "--nthreads", "1", "--scheduler-file", str(sched_file),
                 "--host", "127.0.0.1", "--no-dashboard", "--no-nanny"],
                cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from dask.distributed import Client

        with Client(scheduler_file=str(sched_file), timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
            addr = client.scheduler.address
        assert addr.startswith("tcp://127.0.0.1:")
        yield sched_file, procs[1:]
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)


def test_external_scheduler_and_a_killed_worker(tmp_path, dask_cluster):
    sched_file, workers = dask_cluster
    # first: the external cluster gives the in-process rows
    path = write_campaign(tmp_path, "batch_size: 2\n", runs=8)
    out = tmp_path / "ext"
    assert montecarlo.main([str(path), "--scheduler", str(sched_file), "--output", str(out),
                            "--quiet", "--no-figures"]) == 0
    assert same_rows(read_runs(out / "runs.parquet"), _in_process_rows(path, tmp_path))
    # then: one worker SIGKILLed mid-campaign; its batch is run again by the other
    # through the simulator: a compiled batch of one run is over in milliseconds, before
    # the watcher could see it running
    long = write_campaign(tmp_path, "batch_size: 1\npropagator: simulator\n", duration=200.0,
                          runs=16, name="long.yaml")
    out2 = tmp_path / "killed"
    from dask.distributed import Client

    watch = Client(scheduler_file=str(sched_file), timeout=60)
    pids = watch.run(os.getpid)  # worker address -> pid (no nanny: the dask worker's)
    assert sorted(pids.values()) == sorted(p.pid for p in workers)
    proc = subprocess.Popen([sys.executable, "-m", "sdf_rotation_ros.tools.montecarlo",
                             str(long), "--scheduler", str(sched_file), "--output", str(out2),
                             "--quiet", "--no-figures"], cwd=REPO)
    try:
        deadline = time.monotonic() + 60
        busy: dict = {}
        while time.monotonic() < deadline and proc.poll() is None:
            # mid-campaign: a worker runs a batch past the first four (keys end in the
            # batch's last run), so batches have finished before it and more follow. Not
            # "runs.parquet exists": the client may write the first rows only after the
            # last batch (once, every batch was done before the first write)
            busy = {a: ks for a, ks in watch.processing().items()
                    if any(str(k).startswith("montecarlo-")
                           and 4 <= int(str(k).rsplit("-", 1)[1]) < 12 for k in ks)}
            if busy:
                break
            time.sleep(0.02)
        assert busy, "no worker was running a batch while the campaign ran"
        victim = next(iter(busy))
        os.kill(pids[victim], signal.SIGKILL)  # its batch in progress is lost
        assert proc.wait(timeout=120) == 0
    finally:
        watch.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    rows = read_runs(out2 / "runs.parquet")
    assert [r["run"] for r in rows] == list(range(16))  # every run exactly once
    ref = tmp_path / "long_ref"
    assert montecarlo.main([str(long), "--workers", "0", "--output", str(ref),
                            "--quiet", "--no-figures"]) == 0
    assert same_rows(rows, read_runs(ref / "runs.parquet"))


def test_batches_cover_every_run_once():
    parts = engine.batches(list(range(3, 20)), 4)
    assert [i for b in parts for i in b] == list(range(3, 20))
    assert max(map(len, parts)) == 4


def test_compiled_tasks_take_ten_times_the_runs(tmp_path):
    path = write_campaign(tmp_path, duration=60.0, runs=10_000)
    sim = engine.batch_size(load_campaign(str(path), propagator="simulator"), 10_000, 0)
    # compiled without numba runs the kernel's numpy backend: the kernel either way
    comp = engine.batch_size(load_campaign(str(path), propagator="compiled"), 10_000, 0)
    assert sim >= 1 and comp == engine.KERNEL_GAIN * sim
    # at least two tasks per worker still
    two = engine.batch_size(load_campaign(str(path), propagator="compiled"), 40, 2)
    assert two == 10


# ---------------------------------------------------------------- compiled kernel

WHEELS = """\
    wheel_names: [rw_a, rw_b]
    wheels:
      rw_a: {axis: [1.0, 0.0, 0.0], spin_inertia: 0.01, max_torque: 0.05, max_speed: 300.0,
             initial_speed: 10.0}
      rw_b: {axis: [0.0, 0.6, 0.8], spin_inertia: 0.01, max_torque: 0.05}
"""
WHEEL_COMMANDS = """\
- {t: 0.3, wheels: {rw_a: 0.04, rw_b: -0.02}}
- {t: 0.5, frame_id: thruster_yaw_pos, force: [1.0, 0.0, 0.0]}
- {t: 1.0, frame_id: thruster_yaw_pos, force: [0.0, 0.0, 0.0]}
- {t: 1.25, wheels: {rw_a: -0.08, rw_b: 0.01}}
- {t: 1.6, wheels: {rw_a: 0.0, rw_b: 0.0}}
- {t: 1.995, frame_id: body, torque: [0.0, 0.0, 0.01]}
"""
# 3 N m about y from 0.5 s to 1.7 s: |omega_B| passes 0.2 rad/s in every run (a fault)
FAULT_COMMANDS = """\
- {t: 0.5, frame_id: body, torque: [0.0, 3.0, 0.0]}
- {t: 1.7, frame_id: body, torque: [0.0, 0.0, 0.0]}
"""
CASES = {"rigid": ("", COMMANDS), "wheels": (WHEELS, WHEEL_COMMANDS),
         "fault": ("    max_angular_velocity: 0.2\n", FAULT_COMMANDS)}
DRIFT_TOL = 1e-14  # the drifts here are ~1e-16 .. 2e-15; a torque inside a span gives > 1e-4


def case_campaign(tmp: Path, case: str, runs: int = 6) -> Path:
    extra, commands = CASES[case]
    path = write_campaign(tmp, runs=runs)
    (tmp / "params.yaml").write_text(PARAMS.format(inertia=INERTIA) + extra)
    (tmp / "cmds.yaml").write_text(commands)
    return path


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_rows_match_the_simulator_on_every_column(tmp_path, case):
    """Compiled and simulator rows of the same runs: every column but ``propagator``;
    floats to 1e-12 (drifts to DRIFT_TOL: the compiled ones are measured between samples,
    the simulator's at the spans' exact ends), the rest (the fault's text) exactly."""
    path = case_campaign(tmp_path, case)
    sim = runner.run_batch(load_campaign(str(path), propagator="simulator"), range(6))
    comp = runner.run_batch(load_campaign(str(path), propagator="compiled"), range(6))
    assert {r.row["propagator"] for r in comp} == {"compiled"}
    assert {r.row["propagator"] for r in sim} == {"simulator"}
    for a, b in zip(sim, comp, strict=True):
        assert set(a.row) == set(b.row)
        for k, va in a.row.items():
            vb = b.row[k]
            if k == "propagator":
                continue
            if k in ("energy_drift", "momentum_drift"):
                assert (math.isnan(va) and math.isnan(vb)) or abs(va - vb) <= DRIFT_TOL, k
            elif isinstance(va, float) and not math.isnan(va):
                assert abs(va - vb) <= 1e-12, (k, va, vb)
            else:
                assert bits(va) == bits(vb), (k, va, vb)
    rows = [r.row for r in comp]
    if case == "fault":
        assert all(re.fullmatch(r"\|omega_B\| would reach 0\.20\d+ rad/s, above "
                                r"max_angular_velocity 0\.2 rad/s at t = 1\.\d{9} s: "
                                "integration stopped at the last good state", r["fault"])
                   for r in rows)
        # stopped at the last good state, below the limit
        assert all(math.hypot(*(r[k] for k in W_COLUMNS)) <= 0.2
                   for r in rows)
    else:
        assert all(r["fault"] == "" for r in rows)
    if case == "wheels":
        # the motors act inside the torque-free spans (internal): the total inertial
        # momentum is kept; energy is no invariant
        assert all(math.isnan(r["energy_drift"]) and r["momentum_drift"] < 1e-13
                   for r in rows)
        # a command counts if it acts before the end (the last step starts at 1.99 s):
        # the torque at 1.995 +- 0.05 s does in some runs only
        c = load_campaign(str(path))
        acts = [sum(x.t_ns <= 1_990_000_000 for x in (*d.commands, *d.wheel_commands))
                for d in (draw_run(c, r["run"]) for r in rows)]
        assert [r["commands_accepted"] for r in rows] == acts and set(acts) == {5, 6}
        # spans [0, 0.5 + dt) and [1.0 + dt, 2.0): dt the time offset of the command
        assert all(1.3 < r["torque_free_s"] < 1.7 for r in rows)


def test_compiled_drift_sees_a_torque_inside_a_span(tmp_path, monkeypatch):
    """The drift metric is not vacuous: counted as torque-free, the thrust span drifts."""
    path = case_campaign(tmp_path, "rigid", runs=2)
    c = load_campaign(str(path), propagator="compiled")
    honest = runner.run_batch(c, [0])[0].row
    monkeypatch.setattr(runner, "_spans", lambda c, cfg, ev, tau: [(0, c.n_steps)])
    broken = runner.run_batch(c, [0])[0].row
    assert honest["energy_drift"] < 1e-14 and broken["energy_drift"] > 1e-4


def test_compiled_without_numba_runs_the_numpy_backend(tmp_path, monkeypatch):
    """``compiled`` without numba: the kernel's numpy backend (rows say compiled, equal to
    the simulator's to 1e-12); ``auto`` without numba: the simulator."""
    kernel = pytest.importorskip("sdf_rotation_ros.core.kernel")
    path = case_campaign(tmp_path, "wheels", runs=3)
    sim = runner.run_batch(load_campaign(str(path), propagator="simulator"), range(3))
    monkeypatch.setattr(kernel, "compiled_available", lambda: False)
    used = []
    real = kernel.run_batch
    monkeypatch.setattr(kernel, "run_batch",
                        lambda *a, **k: used.append(k["backend"]) or real(*a, **k))
    comp = runner.run_batch(load_campaign(str(path), propagator="compiled"), range(3))
    assert used == ["numpy"]
    for a, b in zip(sim, comp, strict=True):
        assert b.row["propagator"] == "compiled"
        for k in (*FINAL_COLUMNS, "max_rate_rad_s", "pointing_error_max_rad"):
            assert abs(a.row[k] - b.row[k]) <= 1e-12
    auto = runner.run_batch(load_campaign(str(path), propagator="auto"), range(3))
    assert used == ["numpy"] and same_rows([r.row for r in auto], [r.row for r in sim])


def test_the_nominal_campaign_config_is_the_params_file(tmp_path):
    c = load_campaign(str(write_campaign(tmp_path)))
    assert c.nominal == build_config(c.values)
    assert c.sample_steps == 10  # publish rate 10 Hz = the default 10 Hz sample rate


def test_device_parameters_and_sensor_seeds(tmp_path):
    micro = REPO / "config" / "microsat.yaml"
    disp = ("dispersions:\n"
            "  - {parameter: wheels.rw_a.spin_inertia, distribution: uniform, low: -0.1, "
            "high: 0.1, relative: true}\n"
            "  - {parameter: imus.imu.gyro.bias_sigma, distribution: normal, sigma: 0.1, "
            "relative: true}\n"
            "  - {parameter: wheels.rw_a.initial_speed, distribution: uniform, low: 100.0, "
            "high: 200.0}\n")
    path = tmp_path / "m.yaml"
    path.write_text(f"params_file: {micro}\nduration: 0.2\nruns: 300\nseed: 9\n{disp}")
    c = load_campaign(str(path))
    draws = [draw_run(c, i) for i in range(300)]
    j = np.array([d.config.wheels[0].spin_inertia for d in draws])
    assert np.all(np.abs(j / 4.77e-5 - 1.0) <= 0.1 + 1e-12)
    assert abs(j.mean() / 4.77e-5 - 1.0) < 4.5 * (0.2 / math.sqrt(12)) / math.sqrt(300)
    assert all(d.config.wheels[1].spin_inertia == 4.77e-5 for d in draws)  # rw_b nominal
    b = np.array([d.config.imus[0].gyro.bias_sigma for d in draws]) / 2.35e-6 - 1.0
    assert abs(b.std(ddof=1) - 0.1) < 4.5 * 0.1 / math.sqrt(600)
    # every sensor seed drawn from the run's stream: in range, per run, not the file's
    imu = [d.config.imus[0].seed for d in draws]
    st = [d.config.star_trackers[0].seed for d in draws]
    assert all(0 <= s < 2**31 for s in imu + st)
    assert len(set(imu)) == 300 and imu != st
    assert [d.dispersed["imus.imu.seed"] for d in draws] == imu
    # sensor_seeds: fixed keeps the parameter file's (1 and 2)
    path.write_text(path.read_text() + "sensor_seeds: fixed\n")
    fixed = draw_run(load_campaign(str(path)), 5)
    assert (fixed.config.imus[0].seed, fixed.config.star_trackers[0].seed) == (1, 2)
    # a run: no motor torque, so the wheel momentum is rw_a's J * Omega_0 along its axis
    # (its speed relative to the body moves only by a . omega_B change, ~1e-6 here)
    res = runner.run_batch(c, [3])[0].row
    h = draws[3].config.wheels[0].spin_inertia * draws[3].config.wheels[0].initial_speed
    assert 100.0 <= draws[3].config.wheels[0].initial_speed <= 200.0
    assert res["wheel_momentum_peak_Nms"] == pytest.approx(h, rel=1e-4)


@pytest.mark.parametrize("edit", ["integrator: euler", "friction"])
def test_a_batch_the_kernel_refuses(tmp_path, capsys, edit):
    """The real kernel refuses an euler integrator and wheel friction: under auto the
    batch runs through the simulator (and the rows say so), under compiled the campaign
    stops with one line naming the run and why, exit code 2."""
    path = case_campaign(tmp_path, "wheels", runs=3)
    if edit == "friction":  # the nominal has none: refused only once dispersed
        path.write_text(path.read_text() + "  - {parameter: wheels.rw_b.viscous_friction, "
                        "distribution: uniform, low: 1.0e-6, high: 2.0e-6}\n")
    else:
        params = tmp_path / "params.yaml"
        params.write_text(params.read_text() + "    integrator: euler\n")
    sim = runner.run_batch(load_campaign(str(path), propagator="simulator"), range(3))
    auto = runner.run_batch(load_campaign(str(path), propagator="auto"), range(3))
    assert same_rows([r.row for r in auto], [r.row for r in sim])
    capsys.readouterr()
    code = montecarlo.main([str(path), "--workers", "0", "--propagator", "compiled",
                            "--output", str(tmp_path / "out"), "--quiet", "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "propagator compiled" in err
    assert ("friction" in err and "run 0:" in err) if edit == "friction" else "euler" in err
    # refused in a batch on a worker (after the checks of the nominal and run 0): the
    # batch's error names its first refused run
    with pytest.raises(runner.CompiledRefused, match=r"^run 1: propagator compiled: .*"
                       + ("friction" if edit == "friction" else "euler")):
        runner.run_batch(load_campaign(str(path), propagator="compiled"), [1, 2])


def test_a_batch_mixing_rigid_bodies_and_gyrostats_is_grouped(tmp_path):
    """The kernel refuses a batch mixing the paths: the runner runs each group through
    it and keeps the runs' order (rows as each group's alone, bit for bit)."""
    (tmp_path / "r").mkdir()
    (tmp_path / "w").mkdir()
    cr = load_campaign(str(case_campaign(tmp_path / "r", "rigid", runs=4)),
                       propagator="compiled")
    cw = load_campaign(str(case_campaign(tmp_path / "w", "wheels", runs=4)),
                       propagator="compiled")
    rigid = [draw_run(cr, i) for i in range(4)]
    wheels = [draw_run(cw, i) for i in range(4)]
    mixed = [rigid[0], wheels[1], wheels[2], rigid[3]]
    got = runner.run_draws(cr, mixed)
    want = runner.run_draws(cr, [rigid[0], rigid[3]]) + runner.run_draws(cr, wheels[1:3])
    want = [want[0], want[2], want[3], want[1]]
    assert {r.row["propagator"] for r in got} == {"compiled"}
    assert same_rows([r.row for r in got], [r.row for r in want])


# ---------------------------------------------- what --resume trusts (issue 19)

@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished 4-run campaign (its file, its OUTPUT)."""
    tmp = tmp_path_factory.mktemp("finished")
    path = write_campaign(tmp, runs=4, duration=1.0)
    out = tmp / "out"
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--quiet",
                            "--no-figures"]) == 0
    return path, out


def _rewrite(out: Path, edit) -> None:
    import pyarrow.parquet as pq

    table = pq.read_table(out / "runs.parquet")
    pq.write_table(edit(table), out / "runs.parquet")


def _column(name, values):
    def edit(t):
        import pyarrow as pa

        i = t.column_names.index(name)
        return t.set_column(i, t.schema.field(i), pa.array(values, t.schema.field(i).type))
    return edit


def _scaled_row(name, row, factor):
    def edit(t):
        v = t.column(name).to_pylist()
        v[row] *= factor
        return _column(name, v)(t)
    return edit


def _cast(name, to):
    def edit(t):
        import pyarrow as pa

        i = t.column_names.index(name)
        return t.set_column(i, pa.field(name, getattr(pa, to)()), t.column(i).cast(to))
    return edit


def _unitless(t):
    """The table as montecarlo wrote it before issue 19: no units in the names, no
    schema metadata."""
    old = {"final_wx_rad_s": "final_wx", "final_wy_rad_s": "final_wy",
           "final_wz_rad_s": "final_wz", "max_rate_rad_s": "max_rate",
           "pointing_error_final_rad": "pointing_error_final"}
    t = t.rename_columns([old.get(n, n) for n in t.column_names])
    return t.replace_schema_metadata(None)


def _concat(t):
    import pyarrow as pa

    return pa.concat_tables([t, t.slice(2, 1)])


def _bytes(data):
    return lambda out: (out / "runs.parquet").write_bytes(data(out))


TABLE_FAULTS = [  # (what is done to OUTPUT, words of the one-line refusal)
    ("duplicated row", lambda o: _rewrite(o, _concat), "run 2 appears 2 times"),
    ("run 4 of 4", lambda o: _rewrite(o, _column("run", [0, 1, 2, 4])),
     "run 4 is outside 0 ... 3 (runs: 4)"),
    ("run -1", lambda o: _rewrite(o, _column("run", [-1, 1, 2, 3])), "run -1 is outside"),
    ("NaN result", lambda o: _rewrite(o, _column("max_rate_rad_s", [0.1, math.nan, 0.1,
                                                                      0.1])),
     "column 'max_rate_rad_s' is nan in the row of run 1"),
    ("inf dispersed value", lambda o: _rewrite(o, _column("inertia[0]", [8.0, 8.0, 8.0,
                                                                          math.inf])),
     "column 'inertia[0]' is inf in the row of run 3"),
    ("dropped column", lambda o: _rewrite(o, lambda t: t.drop_columns(["torque_free_s"])),
     "column 'torque_free_s' is missing"),
    ("extra column", lambda o: _rewrite(o, lambda t: t.append_column("x", t.column("run"))),
     "column 'x' is not one of this campaign's"),
    ("int as float", lambda o: _rewrite(o, _cast("redraws", "float64")),
     "column 'redraws' is double, expected int64"),
    ("float as int32", lambda o: _rewrite(o, _cast("commands_rejected", "int32")),
     "column 'commands_rejected' is int32, expected int64"),
    ("unit-less names (before issue 19)", lambda o: _rewrite(o, _unitless),
     "a table of schema version '1'"),
    ("not a unit quaternion", lambda o: _rewrite(o, _scaled_row("final_qw", 1, 1.001)),
     "the final attitude of run 1 is not a unit quaternion"),
    ("unknown propagator", lambda o: _rewrite(o, _column("propagator", ["x"] * 4)),
     "propagator 'x'"),
    ("negative count", lambda o: _rewrite(o, _column("commands_accepted", [4, -1, 4, 4])),
     "column 'commands_accepted' holds -1"),
    ("truncated", _bytes(lambda o: (o / "runs.parquet").read_bytes()[:300]),
     "not a readable Parquet file"),
    ("empty", _bytes(lambda o: b""), "not a readable Parquet file"),
    ("random bytes", _bytes(lambda o: np.random.default_rng(5).bytes(4096)),
     "not a readable Parquet file"),
]


@pytest.mark.parametrize("what, damage, words", TABLE_FAULTS, ids=[f[0] for f in TABLE_FAULTS])
def test_resume_refuses_a_table_that_is_not_the_campaigns(tmp_path, capsys, finished, what,
                                                         damage, words):
    import shutil

    path, done = finished
    out = tmp_path / "out"
    shutil.copytree(done, out)
    if what.startswith("run 4"):  # a consistent table with a run the campaign does not have
        q = [read_runs(out / "runs.parquet")[3][f"final_q{a}"] for a in "xyzw"]
        assert abs(math.hypot(*q) - 1.0) < 1e-12
    damage(out)
    before = (out / "runs.parquet").read_bytes()
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--resume",
                            "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"montecarlo: error: --resume: {out / 'runs.parquet'}: "), err
    assert words in err, err
    assert err.endswith("not this campaign's table (remove it to compute every run again, "
                        "or give a fresh --output)\n"), err
    assert (out / "runs.parquet").read_bytes() == before  # refused, not repaired


@pytest.mark.parametrize("text, words", [
    (b"dispersions: [a\n", "while parsing a flow sequence"),
    (bytes(range(128, 256)), "can't decode"),
    (b"- 1\n- 2\n", "a list, not a mapping"),
    (b"just text\n", "a str, not a mapping"),
])
def test_resume_refuses_a_garbage_campaign_yaml(tmp_path, capsys, finished, text, words):
    import shutil

    path, done = finished
    out = tmp_path / "out"
    shutil.copytree(done, out)
    (out / "campaign.yaml").write_bytes(text)
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--resume",
                            "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    assert err.startswith(f"montecarlo: error: --resume: {out / 'campaign.yaml'}: not a "
                          "campaign written by montecarlo ("), err


def test_resume_of_a_valid_table_computes_only_the_new_runs(tmp_path, finished, monkeypatch):
    import shutil

    path, done = finished
    out = tmp_path / "out"
    shutil.copytree(done, out)
    computed: list[int] = []
    real = runner.run_batch
    monkeypatch.setattr(runner, "run_batch",
                        lambda c, idx: computed.extend(idx) or real(c, idx))
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--resume",
                            "--runs", "6", "--quiet", "--no-figures"]) == 0
    assert computed == [4, 5]
    assert same_rows(read_runs(out / "runs.parquet")[:4], read_runs(done / "runs.parquet"))


def test_the_table_schema_carries_every_unit(finished):
    """Own columns: the unit in the name (``_rad``, ``_rad_s``, ``_s``, ``_Nms``) and in
    the field metadata; dispersed values: the parameter table's unit in the metadata."""
    import pyarrow.parquet as pq

    from sdf_rotation_ros.config import SPECS, named_specs

    path, out = finished
    c = load_campaign(str(path))
    schema = pq.read_schema(out / "runs.parquet")
    assert schema.metadata[b"sdf_rotation_ros.runs_schema"] == b"2"
    units = {f.name: f.metadata[b"unit"].decode() for f in schema}
    assert list(units) == [col.name for col in runner.columns(c)]
    suffix = {"rad": "_rad", "rad/s": "_rad_s", "s": "_s", "N m s": "_Nms"}
    specs = {s.name: s for s in (*SPECS.values(), *named_specs(c.values))}
    last_own = list(units).index("fault")
    for k, (name, unit) in enumerate(units.items()):
        if k <= last_own:
            if unit in suffix:
                assert name.endswith(suffix[unit]), (name, unit)
            else:
                assert unit in ("", "1"), (name, unit)
        elif name.endswith(".angle_rad"):
            assert unit == "rad"
        elif name == "commands.time.max_abs_s":
            assert unit == "s"
        elif name == "commands.scale" or name.startswith("initial_orientation["):
            assert unit == "1"
        else:
            assert unit == specs[name.split("[")[0]].unit, name
    assert units["inertia[0]"] == "kg m^2" and units["initial_angular_velocity[2]"] == "rad/s"
    assert units["application_points.thruster_yaw_pos.position[1]"] == "m"
    assert units["pointing_error_max_rad"] == "rad" and units["max_rate_rad_s"] == "rad/s"


# ---------------------------------------------- options refused in one line (issue 19)

@pytest.mark.parametrize("scheduler, words", [
    ("not an address", "--scheduler 'not an address': neither a scheduler address "
     "(tcp://HOST:PORT) nor a scheduler file"),
    ("tcp://127.0.0.1", "neither a scheduler address"),
    ("tcp://127.0.0.1:99999", "port outside 1 ... 65535"),
    ("{tmp}/nowhere/scheduler.json", "no such scheduler file"),
    ("{tmp}/junk.json", "not a scheduler file (JSON with an 'address')"),
    ("{tmp}/list.json", "no 'address' string"),
    ("{tmp}/bad_address.json", "the scheduler file's address 'garbage' is not usable"),
    ("{tmp}", "not a scheduler file (a directory?)"),
])
def test_a_bad_scheduler_is_one_line_naming_the_option(tmp_path, capsys, scheduler, words):
    path = write_campaign(tmp_path, runs=2)
    (tmp_path / "junk.json").write_text('{"address": "tcp://127.0.0.1:1", ')
    (tmp_path / "list.json").write_text('["tcp://127.0.0.1:8786"]')
    (tmp_path / "bad_address.json").write_text('{"address": "garbage"}')
    scheduler = scheduler.format(tmp=tmp_path)
    assert montecarlo.main([str(path), "--scheduler", scheduler, "--output",
                            str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("montecarlo: error: --scheduler "), err
    assert words in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("index", ["4", str(10**20)])
def test_export_run_beyond_the_campaign_is_refused(tmp_path, capsys, index):
    path = write_campaign(tmp_path, runs=4)
    assert montecarlo.main([str(path), "--export-run", index, str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert err == (f"montecarlo: error: --export-run {index}: the campaign's runs are 0 ... 3 "
                   "(runs: 4; --runs N takes more)\n")
    assert not (tmp_path / "e").exists()
    # the last run is exported, and --runs extends the campaign
    assert montecarlo.main([str(path), "--export-run", "3", str(tmp_path / "e3")]) == 0
    assert montecarlo.main([str(path), "--runs", "5", "--export-run", "4",
                            str(tmp_path / "e4")]) == 0


def _docs_block(after: str) -> str:
    """The first ```python block of the Monte Carlo page (docs/guide/montecarlo.md, where
    the README's campaign section moved) after the line ``after``."""
    text = (REPO / "docs" / "guide" / "montecarlo.md").read_text(encoding="utf-8")
    start = text.index(after)
    block = text.index("```python\n", start) + len("```python\n")
    return text[block:text.index("```", block)]


def test_the_docs_read_the_table_without_pandas(tmp_path, finished, monkeypatch):
    """The documentation's way to read runs.parquet (issue 19: ``to_pandas()`` failed, pandas is
    not installed) runs as written and gives the table's rows, units and statistics."""
    import builtins

    _, out = finished
    code = _docs_block("**Reading the table.**")
    assert '"/tmp/campaign_out/runs.parquet"' in code and "pandas" not in code
    real_import = builtins.__import__

    def no_pandas(name, *a, **k):  # the snippet must not need it, installed or not
        if name.split(".")[0] in ("pandas", "polars"):
            raise ImportError(name)
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    ns: dict = {}
    exec(compile(code.replace("/tmp/campaign_out", str(out)), "montecarlo.md", "exec"), ns)
    monkeypatch.undo()
    rows = read_runs(out / "runs.parquet")
    assert same_rows(ns["rows"], rows)
    assert ns["units"]["pointing_error_max_rad"] == "rad"
    assert ns["units"]["final_wx_rad_s"] == "rad/s" and ns["units"]["run"] == ""
    errs = [r["pointing_error_max_rad"] for r in rows]
    assert ns["worst"]["run"] == rows[int(np.argmax(errs))]["run"]
    finals = [r["pointing_error_final_rad"] for r in rows]
    assert ns["p99"] == pytest.approx(float(np.percentile(finals, 99)), rel=1e-12)
    assert ns["stopped"].num_rows == sum(1 for r in rows if r["fault"])
    assert ns["columns"]["run"] == [r["run"] for r in rows]
