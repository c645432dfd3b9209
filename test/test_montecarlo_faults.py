"""Monte Carlo campaigns with a ``faults`` block (issue 23, no ROS): the drawn faults in
the rows, acting in the runs (a run equals the Simulator driven directly with
``set_fault``, bit for bit; a seized wheel spins the body up), reproducible from the seed,
exported as schedule fault rows, the compiled kernel refused (``compiled``) or fallen back
from (``auto``), ``--resume`` checked against the block."""

from __future__ import annotations

import ast
import math
import re
from pathlib import Path

import pytest

from sdf_rotation_ros.montecarlo import engine, runner
from sdf_rotation_ros.montecarlo.campaign import CampaignError, load_campaign
from sdf_rotation_ros.montecarlo.draw import draw_run
from sdf_rotation_ros.montecarlo.store import read_runs
from sdf_rotation_ros.simulator import Simulator
from sdf_rotation_ros.tools import montecarlo, propagate

pytest.importorskip("pyarrow")

S = 1_000_000_000
PARAMS = """\
/**:
  ros__parameters:
    physics_rate: 100.0
    publish_rate: 10.0
    inertia: [8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4]
    wheel_names: [rw_a, rw_b]
    wheels:
      rw_a: {axis: [1.0, 0.0, 0.0], spin_inertia: 0.01, max_torque: 0.05, initial_speed: 10.0}
      rw_b: {axis: [0.0, 0.6, 0.8], spin_inertia: 0.01, max_torque: 0.05, initial_speed: 50.0}
"""
COMMANDS = "- {t: 0.3, wheels: {rw_a: 0.004}}\n- {t: 1.0, wheels: {rw_a: 0.0}}\n"
FAULTS = """\
faults:
  - {device: rw_b, mode: seized, value: [0.2], time: 0.5}
  - {device: [thruster_yaw_pos, thruster_yaw_neg, thruster_pitch_neg], mode: off,
     time: {distribution: uniform, low: 0.2, high: 1.5}}
  - {device: rw_a, mode: derated, time: {distribution: normal, mean: 1.0, sigma: 0.1},
     value: [{distribution: uniform, low: 0.001, high: 0.002}]}
"""


def campaign(tmp: Path, faults: str = FAULTS, runs: int = 6, extra: str = "") -> Path:
    (tmp / "params.yaml").write_text(PARAMS)
    (tmp / "cmds.yaml").write_text(COMMANDS)
    path = tmp / "c.yaml"
    path.write_text(f"params_file: params.yaml\ncommands: cmds.yaml\nduration: 2.0\n"
                    f"runs: {runs}\nseed: 77\n{extra}{faults}")
    return path


def test_rows_hold_the_drawn_faults(tmp_path):
    c = load_campaign(str(campaign(tmp_path)), propagator="simulator")
    rows = [r.row for r in runner.run_batch(c, range(6))]
    for r in rows:
        assert (r["fault_0_device"], r["fault_0_mode"], r["fault_0_time_s"],
                r["fault_0_value"]) == ("rw_b", "seized", 0.5, "[0.2]")
        assert r["fault_1_device"] in ("thruster_yaw_pos", "thruster_yaw_neg",
                                       "thruster_pitch_neg")
        assert r["fault_1_mode"] == "off" and r["fault_1_value"] == "[]"
        assert 0.2 <= r["fault_1_time_s"] <= 1.5
        assert round(r["fault_1_time_s"] * 1e9) / 1e9 == r["fault_1_time_s"]  # whole ns
        assert r["fault_2_mode"] == "derated"
        (v,) = ast.literal_eval(r["fault_2_value"])
        assert 0.001 <= v <= 0.002
        assert r["propagator"] == "simulator"
    # dispersed: the draws differ from run to run
    assert len({r["fault_1_time_s"] for r in rows}) == 6
    assert len({r["fault_2_value"] for r in rows}) == 6
    assert len({r["fault_2_time_s"] for r in rows}) == 6
    assert len({r["fault_1_device"] for r in rows}) >= 2
    # the schema: strings for the device, mode and value, seconds for the time
    cols = {col.name: col for col in runner.columns(c)}
    assert (cols["fault_0_device"].kind, cols["fault_0_value"].kind) == ("string", "string")
    assert (cols["fault_1_time_s"].kind, cols["fault_1_time_s"].unit) == ("double", "s")


def test_each_run_is_the_simulator_driven_directly_with_its_faults(tmp_path):
    """The row's final state, bit for bit, from a Simulator given the same wheel commands
    and ``set_fault`` of the drawn faults at the drawn times, stepped straight through."""
    c = load_campaign(str(campaign(tmp_path)), propagator="simulator")
    for i in (0, 3):
        d = draw_run(c, i)
        row = runner.run_batch(c, [i])[0].row
        s = Simulator(d.config)
        s.start(0)
        for k in range(3):
            value = ast.literal_eval(row[f"fault_{k}_value"])
            s.set_fault(row[f"fault_{k}_device"], row[f"fault_{k}_mode"], value,
                        t_ns=round(row[f"fault_{k}_time_s"] * 1e9))
        s.wheel_command(round(0.3 * S), "wheels/command", ["rw_a"], [0.004],
                        stamp_ns=round(0.3 * S))
        s.step(30)
        s.wheel_command(S, "wheels/command", ["rw_a"], [0.0], stamp_ns=S)
        s.step(170)
        q, w = s.state()
        assert (row["final_qx"], row["final_qy"], row["final_qz"], row["final_qw"]) == \
            (q[1], q[2], q[3], q[0])
        assert (row["final_wx_rad_s"], row["final_wy_rad_s"], row["final_wz_rad_s"]) == w
        assert s.wheels().speed_rad_s[1] == 0.0  # rw_b seized from 0.5 s over 0.2 s
        assert s.counters["faults_set"] == 3


def test_a_seized_wheel_spins_the_body_up(tmp_path):
    """At rest with rw_b at 50 rad/s: without faults the body turns only by rw_a's small
    command; seized, rw_b's momentum J Omega = 0.5 N m s goes into the body, whose rate
    then is at least |H| / I_max (I_max < 9.7 kg m^2) minus rw_a's share."""
    only = "faults:\n  - {device: rw_b, mode: seized, value: [0.2], time: 0.5}\n"
    c = load_campaign(str(campaign(tmp_path, only, runs=2)), propagator="simulator")
    (tmp_path / "n").mkdir()
    plain = load_campaign(str(campaign(tmp_path / "n", "", runs=2)), propagator="simulator")
    seized = [r.row for r in runner.run_batch(c, range(2))]
    free = [r.row for r in runner.run_batch(plain, range(2))]
    h_rw_a_cmd = 0.004 * 0.7  # rw_a's motor impulse [N m s]: 0.004 N m for 0.7 s
    for a, b in zip(seized, free, strict=True):
        assert b["max_rate_rad_s"] <= h_rw_a_cmd / 6.0
        assert a["max_rate_rad_s"] >= (0.01 * 50.0 - h_rw_a_cmd) / 9.7


def test_the_same_seed_gives_the_same_draws_and_rows(tmp_path):
    path = campaign(tmp_path)
    a = load_campaign(str(path), propagator="simulator")
    b = load_campaign(str(path), propagator="simulator")
    for i in range(4):
        assert draw_run(a, i).dispersed == draw_run(b, i).dispersed
        assert draw_run(a, i).commands_yaml == draw_run(b, i).commands_yaml
    ra = [r.row for r in runner.run_batch(a, [1, 2])]
    rb = [r.row for r in runner.run_batch(b, [2, 1])][::-1]
    assert ra == rb
    # another seed, other draws
    path.write_text(path.read_text().replace("seed: 77", "seed: 78"))
    other = load_campaign(str(path), propagator="simulator")
    assert draw_run(other, 1).dispersed["fault_1_time_s"] != \
        draw_run(a, 1).dispersed["fault_1_time_s"]


def test_a_campaign_without_faults_draws_as_before(tmp_path):
    """The fault draws come last: adding a block leaves the other draws unchanged."""
    disp = ("dispersions:\n  - {parameter: initial_angular_velocity, distribution: normal, "
            "sigma: 0.01}\n")
    (tmp_path / "f").mkdir()
    with_f = load_campaign(str(campaign(tmp_path / "f", extra=disp)))
    without = load_campaign(str(campaign(tmp_path, "", extra=disp)))
    a, b = draw_run(with_f, 2).dispersed, draw_run(without, 2).dispersed
    assert {k: v for k, v in a.items() if not k.startswith("fault_")} == b


def test_export_run_writes_the_fault_rows_and_propagate_reproduces_the_row(tmp_path):
    path = campaign(tmp_path)
    c = load_campaign(str(path), propagator="simulator")
    row = runner.run_batch(c, [4])[0].row
    exp = tmp_path / "run4"
    assert montecarlo.main([str(path), "--export-run", "4", str(exp)]) == 0
    text = (exp / "commands.yaml").read_text()
    assert text.count("fault: {") == 3
    assert '{device: "rw_b", mode: "seized", value: [0.2]}' in text
    cfg = propagate.load_config(str(exp / "params.yaml"))
    cmds, devices, what = propagate.load_commands(str(exp / "commands.yaml"), config=cfg)
    assert "and 3 faults" in what
    from sdf_rotation_ros import offline

    s = offline.run(cfg, cmds, 2.0, wheel_commands=devices)
    assert s.omega_B == (row["final_wx_rad_s"], row["final_wy_rad_s"], row["final_wz_rad_s"])


def test_compiled_refuses_and_auto_falls_back(tmp_path, capsys):
    path = campaign(tmp_path, runs=3)
    out = tmp_path / "out"
    code = montecarlo.main([str(path), "--workers", "0", "--propagator", "compiled",
                            "--output", str(out), "--quiet", "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "propagator compiled: the compiled kernel does not model faults (the campaign's " \
           "faults block): use auto or simulator" in err
    assert not out.exists()  # refused before anything is written
    auto = load_campaign(str(path), propagator="auto")
    sim = load_campaign(str(path), propagator="simulator")
    assert not runner.uses_kernel(auto)
    assert engine.batch_size(auto, 1000, 0) == engine.batch_size(sim, 1000, 0)
    assert [r.row for r in runner.run_batch(auto, range(3))] == \
        [r.row for r in runner.run_batch(sim, range(3))]
    # fault rows in the commands file: the same rule
    (tmp_path / "cmds.yaml").write_text(COMMANDS + "- {t: 1.5, fault: {device: rw_a, "
                                        "mode: off}}\n")
    path.write_text(path.read_text().replace("faults:", "ignored:").split("ignored:")[0])
    with pytest.raises(runner.CompiledRefused, match=r"fault rows in commands"):
        runner.run_batch(load_campaign(str(path), propagator="compiled"), [0])
    rows = runner.run_batch(load_campaign(str(path), propagator="auto"), [0])
    assert rows[0].row["propagator"] == "simulator"


@pytest.mark.parametrize("block,words", [
    ("- {device: rw_c, mode: off, time: 1.0}", "faults[0]: unknown fault device 'rw_c'"),
    ("- {device: [rw_a, rw_x], mode: off, time: 1.0}", "faults[0]: unknown fault device"),
    ("- {device: rw_a, mode: bias, time: 1.0}", "faults[0]: rw_a: unknown mode 'bias'"),
    ("- {device: rw_a, mode: seized, time: 1.0}", "value needs 1 number"),
    ("- {device: rw_a, mode: seized, value: [{distribution: uniform, low: -1, high: 2}], "
     "time: 1.0}", "outside"),
    ("- {device: rw_a, mode: on, time: 1.0}", "faults[0].mode true"),
    ("- {device: rw_a, mode: off, time: -1.0}", "faults[0].time must be >= 0"),
    ("- {device: rw_a, mode: off, time: {distribution: uniform, low: 3, high: 1}}",
     "low must not exceed high"),
    ("- {device: rw_a, mode: off, time: {distribution: beta, a: 1}}",
     "faults[0].time.distribution must be uniform or normal"),
    ("- {device: rw_a, mode: off, time: {distribution: normal, mean: 1}}",
     "faults[0].time.sigma is required"),
    ("- {device: rw_a, mode: off}", "faults[0].time is required"),
    ("- {device: rw_a, mode: off, time: 1, at: 2}", "faults[0]: unknown key 'at'"),
    ("- {device: [], mode: off, time: 1}", "faults[0].device must be"),
    ("- rw_a", "faults[0] must be a mapping"),
])
def test_a_bad_faults_block_is_one_line_naming_the_entry(tmp_path, capsys, block, words):
    path = campaign(tmp_path, f"faults:\n  {block}\n")
    with pytest.raises(CampaignError, match=re.escape(words)):
        load_campaign(str(path))
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(tmp_path / "o"),
                            "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err


def test_a_drawn_fault_out_of_range_is_drawn_again(tmp_path):
    """A derated torque drawn normal about 0 N m is negative about half the time: the
    run's schedule check refuses it and it is drawn again (counted in ``redraws``)."""
    block = ("faults:\n  - {device: rw_a, mode: derated, time: 0.5, value: [{distribution: "
             "normal, mean: 0.0, sigma: 0.01}]}\n")
    c = load_campaign(str(campaign(tmp_path, block, runs=10)), propagator="simulator")
    draws = [draw_run(c, i) for i in range(10)]
    assert any(d.redraws for d in draws)  # about half the draws are negative
    for d in draws:
        (v,) = ast.literal_eval(d.dispersed["fault_0_value"])
        assert v >= 0.0


def test_resume_checks_the_faults(tmp_path, capsys):
    path = campaign(tmp_path, runs=4)
    out = tmp_path / "out"
    assert montecarlo.main([str(path), "--runs", "2", "--workers", "0", "--output", str(out),
                            "--quiet", "--no-figures"]) == 0
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--resume",
                            "--quiet", "--no-figures"]) == 0
    rows = read_runs(out / "runs.parquet")
    assert [r["run"] for r in rows] == [0, 1, 2, 3]
    c = load_campaign(str(path), propagator="simulator")
    assert rows[3]["fault_1_time_s"] == runner.run_batch(c, [3])[0].row["fault_1_time_s"]
    # another faults block: refused by the campaign check
    path.write_text(path.read_text().replace("high: 1.5", "high: 1.4"))
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--resume",
                            "--quiet", "--no-figures"]) == 2
    assert "key 'faults'" in capsys.readouterr().err
    # a table whose drawn device is not the entry's: refused by the table check
    path.write_text(path.read_text().replace("high: 1.4", "high: 1.5"))
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pq.read_table(out / "runs.parquet")
    k = t.schema.get_field_index("fault_0_device")
    t = t.set_column(k, t.schema.field(k), pa.array(["rw_a"] * 4))
    pq.write_table(t, out / "runs.parquet")
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out), "--resume",
                            "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "column 'fault_0_device' holds 'rw_a', not one of the campaign's faults[0]" in err


def test_nan_free_rows(tmp_path):
    c = load_campaign(str(campaign(tmp_path, runs=2)), propagator="simulator")
    for r in runner.run_batch(c, range(2)):
        assert all(math.isfinite(v) for k, v in r.row.items()
                   if isinstance(v, float) and k != "energy_drift")


def test_the_figures_take_the_drawn_fault_time_as_a_dispersed_column(tmp_path):
    """The string columns are left out of the figures; the drawn times are numeric."""
    from sdf_rotation_ros.montecarlo.figures import dispersed_columns, load

    path = campaign(tmp_path, runs=4)
    out = tmp_path / "out"
    assert montecarlo.main([str(path), "--workers", "0", "--output", str(out),
                            "--quiet"]) == 0
    assert sorted(p.name for p in out.glob("*.png"))
    cols, _ = load(str(out / "runs.parquet"))
    disp = dispersed_columns(cols)
    assert "fault_1_time_s" in disp and "fault_0_device" not in disp
