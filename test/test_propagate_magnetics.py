"""propagate with magnetorquers (issue 22, no ROS node): schedule rows (YAML and CSV) and
``magnetorquers/command`` from a bag, against the Simulator driven directly, bit for bit;
bad rows refused by file and line; the new readings in the sensor CSVs; a Monte Carlo
dispersion of a new parameter."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from sim_helpers import assert_refused_before_running, read_csv, same_quat

from sdf_rotation_ros import offline
from sdf_rotation_ros.bags import BagWriter, cdr
from sdf_rotation_ros.simulator import MagnetometerReading, Simulator, SunSensorReading
from sdf_rotation_ros.tools import propagate

NS = 1_000_000_000
DURATION = 2.0
PARAMS = {
    "inertia": [0.05, 0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0, 0.01], "publish_rate": 20.0,
    "physics_rate": 200.0, "application_point_names": [], "orbit.radius": 6_878_137.0,
    "orbit.inclination": 1.7, "magnetic_field.model": "dipole", "sun.model": "ephemeris",
    "initial_angular_velocity": [0.1, -0.05, 0.08],
    "magnetorquer_names": ["mtq_x", "mtq_y", "mtq_z"],
    "magnetorquers.mtq_x.axis": [1.0, 0.0, 0.0], "magnetorquers.mtq_x.max_dipole": 0.2,
    "magnetorquers.mtq_y.axis": [0.0, 1.0, 0.0], "magnetorquers.mtq_y.max_dipole": 0.2,
    "magnetorquers.mtq_z.axis": [0.0, 0.0, 1.0], "magnetorquers.mtq_z.max_dipole": 0.2,
    "magnetometer_names": ["mag"], "magnetometers.mag.rate": 10.0,
    "magnetometers.mag.noise": 1.0e-7, "magnetometers.mag.seed": 3,
    "sun_sensor_names": ["css", "fss"], "sun_sensors.css.type": "coarse",
    "sun_sensors.css.rate": 10.0, "sun_sensors.fss.type": "fine", "sun_sensors.fss.rate": 5.0,
    "sun_sensors.fss.seed": 1,
}
YAML_SCHEDULE = """\
- {t: 0.0, magnetorquers: {mtq_x: 0.1, mtq_z: -0.05}}
- {t: 0.5, frame_id: body, torque: [0.0, 0.0, 0.0001]}
- {t: 0.75, magnetorquers: {mtq_y: 0.15}, topic: magnetorquers/command}
- {t: 1.2, magnetorquers: {mtq_x: 0.5}}
"""
CSV_SCHEDULE = """\
t,frame_id,fx,fy,fz,tx,ty,tz,magnetorquer,dipole
0.0,,,,,,,,mtq_x,0.1
0.0,,,,,,,,mtq_z,-0.05
0.5,body,0,0,0,0,0,0.0001,,
0.75,,,,,,,,mtq_y,0.15
1.2,,,,,,,,mtq_x,0.5
"""
MTQ_CMDS = [(0, ("mtq_x", "mtq_z"), (0.1, -0.05)), (750_000_000, ("mtq_y",), (0.15,)),
            (1_200_000_000, ("mtq_x",), (0.5,))]
WRENCH_CMDS = [(500_000_000, "body", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0001))]


@pytest.fixture(scope="module")
def params(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("mtq") / "params.yaml"
    path.write_text(yaml.safe_dump({"attitude_sim": {"ros__parameters": PARAMS}}))
    return path


@pytest.fixture(scope="module")
def direct(params):
    """The Simulator stepped to each command's time by hand (stamp = its time)."""
    cfg = propagate.load_config(str(params))
    sim = Simulator(cfg)
    sim.start(0)
    events = sorted([(t, 1, a) for t, *a in MTQ_CMDS] + [(t, 0, a) for t, *a in WRENCH_CMDS],
                    key=lambda e: e[0])
    total = round(DURATION * NS) // cfg.step_ns
    samples, readings, done = [], [], 0
    for t, kind, args in events:
        n = -((sim.time_ns - t) // cfg.step_ns)
        if n > 0:
            samples += sim.step(n)
            readings += sim.take_readings()
            done += n
        if kind:
            assert sim.magnetorquer_command(t, "magnetorquers/command", *args,
                                            stamp_ns=t) is None
        else:
            assert sim.command(t, "wrench", *args, stamp_ns=t) is None
    samples += sim.step(total - done)
    readings += sim.take_readings()
    return cfg, sim, samples, readings


def run_main(params: Path, commands: Path, *extra: str) -> int:
    return propagate.main(["--params-file", str(params), "--commands", str(commands),
                           "--duration", str(DURATION), "--quiet", *extra])


def test_a_schedule_with_magnetorquer_rows_ends_bit_identical_to_the_direct_simulator(
        tmp_path, direct):
    cfg, sim, _, _ = direct
    sched = tmp_path / "s.yaml"
    sched.write_text(YAML_SCHEDULE)
    wrenches, devices, what = propagate.load_commands(str(sched), None, cfg)
    assert len(wrenches) == 1 and len(devices) == 3 and "3 magnetorquer commands" in what
    summary = offline.run(cfg, wrenches, DURATION, wheel_commands=devices)
    assert (summary.q_NB, summary.omega_B) == sim.state()
    assert summary.magnetorquer_commands_accepted == 3 and summary.commands_accepted == 1
    assert summary.torque_free_s == 0.0  # a held dipole is a torque
    assert "magnetorquer commands accepted: 3" in "\n".join(summary.lines())


@pytest.mark.parametrize("fmt", ["yaml", "csv"])
def test_yaml_and_csv_magnetorquer_rows_give_the_simulators_outputs(tmp_path, params, direct,
                                                                     fmt):
    _, _, samples, readings = direct
    sched = tmp_path / f"s.{fmt}"
    sched.write_text(YAML_SCHEDULE if fmt == "yaml" else CSV_SCHEDULE)
    out = tmp_path / "out.csv"
    assert run_main(params, sched, "--csv", str(out)) == 0
    header, rows = read_csv(out)
    assert header[-3:] == ["mtq_x_dipole", "mtq_y_dipole", "mtq_z_dipole"]
    assert header[8:12] == ["lvlh_qw", "lvlh_qx", "lvlh_qy", "lvlh_qz"]
    assert len(rows) == len(samples)
    for row, s in zip(rows, samples, strict=True):
        assert row[0] == s.stamp_ns / 1e9 and same_quat(row[1:5], s.q_NB)
        assert tuple(row[5:8]) == s.omega_B
        assert tuple(row[12:15]) == s.magnetorquers.dipole_Am2
    assert rows[-1][12:15] == [0.2, 0.15, -0.05]  # mtq_x clipped to max_dipole
    _, mag = read_csv(Path(f"{out}.mag.csv"))
    want = [r for r in readings if isinstance(r, MagnetometerReading)]
    assert mag == [[r.stamp_ns / 1e9, *r.b_S] for r in want] and len(mag) == 21
    _, css = read_csv(Path(f"{out}.css.csv"))
    assert css == [[r.stamp_ns / 1e9, r.output] for r in readings
                   if isinstance(r, SunSensorReading) and r.name == "css"]
    _, fss = read_csv(Path(f"{out}.fss.csv"))
    assert fss == [[r.stamp_ns / 1e9, *r.vector_S] for r in readings
                   if isinstance(r, SunSensorReading) and r.name == "fss" and r.valid]


def test_a_bag_of_magnetorquer_commands_replays_to_the_schedules_result(tmp_path, params):
    """magnetorquers/command JointState (effort = dipole) by header.stamp, as recorded
    live, gives the same CSVs as the schedule, bit for bit."""
    from sensor_msgs.msg import JointState

    from sdf_rotation_ros.ros import messages

    sched = tmp_path / "s.yaml"
    sched.write_text(YAML_SCHEDULE)
    ref = tmp_path / "ref.csv"
    assert run_main(params, sched, "--csv", str(ref)) == 0
    bag = tmp_path / "commands"
    with BagWriter(bag) as w:
        w.add_topic("magnetorquers/command", cdr.JOINT_STATE)
        w.add_topic("wrench", cdr.WRENCH_STAMPED)
        for t, names, dipoles in MTQ_CMDS:
            msg = JointState()
            msg.header.stamp = messages.ns_to_stamp(t)
            msg.name, msg.effort = list(names), list(dipoles)
            w.write("magnetorquers/command", t + 1000, msg)
        for t, frame, f, tau in WRENCH_CMDS:
            w.write_wrench("wrench", t, frame, f, tau, log_time_ns=t + 1000)
    out = tmp_path / "replay.csv"
    assert run_main(params, bag, "--csv", str(out), "--start-time", "0") == 0
    for suffix in ("", ".mag.csv", ".css.csv", ".fss.csv"):
        assert Path(f"{out}{suffix}").read_text() == Path(f"{ref}{suffix}").read_text()


@pytest.mark.parametrize(("name", "text", "line", "words"), [
    ("s.yaml", "- {t: 0.0, magnetorquers: {mtq_x: 0.1}}\n- {t: 1.0, magnetorquers: "
     "{mtq_w: 0.1}}\n", 2, ["unknown_magnetorquer", "mtq_w"]),
    ("s.yaml", "- {t: 0.0, magnetorquers: {mtq_x: .inf}}\n", 1, ["not finite"]),
    ("s.yaml", "- {t: 0.0, magnetorquers: {mtq_x: 0.1}, torque: [0, 0, 1]}\n", 1,
     ["takes no torque"]),
    ("s.yaml", "- {t: 0.0, magnetorquers: {mtq_x: 0.1}, wheels: {rw: 0.1}}\n", 1,
     ["takes no", "row of"]),
    ("s.yaml", "- {t: 0.0, magnetorquers: []}\n", 1, ["magnetorquers must be a mapping"]),
    ("s.yaml", "- {t: 0.0, magnetorquers: {mtq_x: strong}}\n", 1, ["must be a number [A m^2]"]),
    ("s.csv", "t,magnetorquer,dipole\n0.0,mtq_x,0.1\n0.5,mtq_q,0.1\n", 3,
     ["unknown_magnetorquer"]),
    ("s.csv", "t,magnetorquer,dipole\n0.0,mtq_x,nan\n", 2, ["dipole is not finite"]),
    ("s.csv", "t,magnetorquer,dipole\n0.0,mtq_x,\n", 2, ["dipole is empty"]),
    ("s.csv", "t,frame_id,fx,fy,fz,tx,ty,tz,magnetorquer,dipole\n0.0,body,1,0,0,0,0,0,mtq_x,"
     "0.1\n", 2, ["wrench cells"]),
    ("s.csv", "t,frame_id,fx,fy,fz,tx,ty,tz,magnetorquer,dipole\n0.0,body,0,0,0,0,0,0,,0.1\n",
     2, ["has a dipole"]),
    ("s.csv", "t,wheel,effort,magnetorquer,dipole\n0.0,rw,0.1,mtq_x,0.1\n", 2,
     ["another device"]),
    ("s.csv", "t,magnetorquer\n0.0,mtq_x\n", 1, ["missing column dipole"]),
])
def test_a_bad_magnetorquer_row_is_refused_before_running_naming_file_and_line(
        tmp_path, capsys, params, name, text, line, words):
    sched = tmp_path / name
    sched.write_text(text)
    out = tmp_path / "out.csv"
    assert run_main(params, sched, "--csv", str(out)) == 2
    assert_refused_before_running(capsys, sched, line, words, out)


def test_a_magnetorquer_row_without_magnetorquers_is_refused(tmp_path, capsys):
    sched = tmp_path / "s.yaml"
    sched.write_text("- {t: 0.0, magnetorquers: {mtq_x: 0.1}}\n")
    assert propagate.main(["--commands", str(sched), "--duration", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{sched}:1:" in err and "unknown_magnetorquer" in err


def test_the_offline_summary_counts_only_what_the_simulator_took(direct):
    _, sim, _, _ = direct
    snap = sim.snapshot()
    assert snap["magnetorquer_commands_accepted"] == 3 and snap["mtq_x_dipole_clipped"] == 1
    assert math.isfinite(snap["mag_samples"]) and snap["mag_samples"] == 21
    assert np.isfinite(sim.state()[1]).all()


# -- Monte Carlo ----------------------------------------------------------------------------
def write_campaign(tmp: Path, runs: int = 3) -> Path:
    params = {k: v for k, v in PARAMS.items() if k != "application_point_names"}
    (tmp / "params.yaml").write_text(
        yaml.safe_dump({"attitude_sim": {"ros__parameters": params}}))
    (tmp / "cmds.yaml").write_text(YAML_SCHEDULE)
    path = tmp / "c.yaml"
    path.write_text(
        "params_file: params.yaml\ncommands: cmds.yaml\nduration: 1.0\n"
        f"runs: {runs}\nseed: 99\ntarget_orientation: [0.0, 0.0, 0.0, 1.0]\n"
        "dispersions:\n"
        "  - {parameter: magnetorquers.mtq_x.max_dipole, distribution: uniform, low: 0.05,"
        " high: 0.15}\n"
        "  - {parameter: magnetometers.mag.constant_bias, distribution: normal,"
        " sigma: [1.0e-7, 1.0e-7, 1.0e-7]}\n"
        "  - {parameter: commands.scale, distribution: normal, sigma: 0.1}\n")
    return path


def test_a_campaign_disperses_the_new_parameters_through_the_simulator(tmp_path, capsys):
    """auto falls back to the Simulator (the kernel has no m × B torque); each row's
    dispersed max_dipole is its run's, and --export-run + propagate give its final state
    bit for bit."""
    pytest.importorskip("pyarrow")
    from sdf_rotation_ros.montecarlo.campaign import load_campaign
    from sdf_rotation_ros.montecarlo.draw import draw_run
    from sdf_rotation_ros.montecarlo.store import read_runs
    from sdf_rotation_ros.tools import montecarlo

    path = write_campaign(tmp_path)
    out = tmp_path / "out"
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--quiet",
                            "--no-figures"]) == 0
    rows = read_runs(out / "runs.parquet")
    c = load_campaign(str(path))
    draws = [draw_run(c, i) for i in range(3)]
    assert {r["propagator"] for r in rows} == {"simulator"}
    maxima = [d.config.magnetorquers[0].max_dipole for d in draws]
    assert [r["magnetorquers.mtq_x.max_dipole"] for r in rows] == maxima
    assert len(set(maxima)) == 3 and all(0.25 <= m <= 0.35 for m in maxima)  # 0.2 + offset
    assert [d.config.magnetometers[0].constant_bias for d in draws] == [
        tuple(r[f"magnetometers.mag.constant_bias[{k}]"] for k in range(3)) for r in rows]
    # the scaled magnetorquer rows made it into the run's schedule
    assert "magnetorquers: {" in draws[1].commands_yaml
    exp = tmp_path / "run1"
    assert montecarlo.main([str(path), "--export-run", "1", str(exp)]) == 0
    cfg = propagate.load_config(str(exp / "params.yaml"))
    cmds, devices, _ = propagate.load_commands(str(exp / "commands.yaml"), config=cfg)
    s = offline.run(cfg, cmds, 1.0, wheel_commands=devices)
    assert s.magnetorquer_commands_accepted == 2  # the third acts at 1.2 s, after the end
    assert list(s.omega_B) == [rows[1][k] for k in ("final_wx_rad_s", "final_wy_rad_s",
                                                     "final_wz_rad_s")]
    # compiled cannot be honoured: one line naming why
    capsys.readouterr()
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(tmp_path / "o2"),
                            "--quiet", "--no-figures", "--propagator", "compiled"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no magnetorquer torque" in err[0], err


def test_the_batch_kernel_refuses_a_tle_and_magnetorquer_commands_only(tmp_path):
    from sdf_rotation_ros import batch_runs
    from sdf_rotation_ros.config import build_config, default_values
    from sdf_rotation_ros.schedule import MagnetorquerCommand

    cfg = build_config({**default_values(), **PARAMS})
    batch_runs.batch_model([cfg])  # sensors, field, ephemeris Sun: the dynamics unchanged
    idle = batch_runs.held_inputs([cfg], [((), ())], 10)
    assert idle.rejected.tolist() == [0]
    with pytest.raises(ValueError, match="no magnetorquer torque"):
        batch_runs.held_inputs([cfg], [((), [MagnetorquerCommand(0, "m", ("mtq_x",),
                                                                  (0.1,))])], 10)
    tle = {**default_values(), "orbit.radius": 0.0, "epoch": "2019-12-09T17:00:00Z",
           "orbit.tle": ["1 25544U 98067A   19343.69339541  .00001764  00000-0  38792-4 0  "
                         "9991", "2 25544  51.6439 211.2001 0007417  17.6667  85.6398 "
                         "15.50103472202482"], "disturbance_torques": ["gravity_gradient"]}
    with pytest.raises(ValueError, match="no TLE orbit"):
        batch_runs.batch_model([build_config(tle)])
