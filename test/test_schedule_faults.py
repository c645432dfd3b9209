"""Fault rows in schedules (issue 23, no ROS): the YAML and CSV forms, refused by file:line
before the run (exit 2 in ``propagate``), and applied by ``offline.run`` with
``Simulator.set_fault(..., t_ns=row time)``: the run's outcome equals a Simulator driven
directly with the same faults and commands, bit for bit."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from sdf_rotation_ros.config import build_config, load_params_files
from sdf_rotation_ros.offline import PropagateError, check_schedule, run
from sdf_rotation_ros.schedule import (
    FaultCommand,
    ScheduledFault,
    ScheduleError,
    WheelCommand,
    load_schedule,
)
from sdf_rotation_ros.simulator import Simulator
from sdf_rotation_ros.tools import propagate

REPO = Path(__file__).resolve().parents[1]
FILES = [str(REPO / "config" / "microsat.yaml"), str(REPO / "examples" / "microsat_unloading.yaml")]
S = 1_000_000_000


def config(**overrides):
    return build_config({**load_params_files(FILES), **overrides})


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


YAML = """\
- {t: 0.0, wheels: {rw_a: 0.001, rw_b: 0.002}}
- {t: 1.0, fault: {device: rw_b, mode: seized, value: [2.0]}}
- {t: 1.0, wheels: {rw_b: -0.002}}
- {t: 1.5, fault: {device: magnetometer, mode: off}}
- {t: 2.0, fault: {device: imu.gyro, mode: bias, value: [0.01, 0, -0.02]}}
- {t: 2.5, fault: {device: rw_a, mode: "stuck"}}
- {t: 3.0, fault: {device: magnetometer, mode: none}}
"""

CSV = """\
t,wheel,effort,fault_device,fault_mode,fault_value
0.0,rw_a,0.001,,,
0.0,rw_b,0.002,,,
1.0,,,rw_b,seized,2.0
1.0,rw_b,-0.002,,,
1.5,,,magnetometer,off,
2.0,,,imu.gyro,bias,"[0.01, 0, -0.02]"
2.5,,,rw_a,stuck,
3.0,,,magnetometer,none,
"""

FAULTS = [ScheduledFault(S, "rw_b", "seized", (2.0,)),
          ScheduledFault(3 * S // 2, "magnetometer", "off", ()),
          ScheduledFault(2 * S, "imu.gyro", "bias", (0.01, 0.0, -0.02)),
          ScheduledFault(5 * S // 2, "rw_a", "stuck", ()),
          ScheduledFault(3 * S, "magnetometer", "none", ())]


def test_yaml_and_csv_fault_rows_read_alike(tmp_path):
    y = [e for e in load_schedule(write(tmp_path, "s.yaml", YAML)) if isinstance(e, ScheduledFault)]
    c = [e for e in load_schedule(write(tmp_path, "s.csv", CSV)) if isinstance(e, ScheduledFault)]
    assert y == FAULTS
    assert c == FAULTS
    # unquoted YAML off (the boolean false) is off; semicolons or spaces split a CSV value
    y2 = load_schedule(write(tmp_path, "b.yaml", "- {t: 0, fault: {device: rw_a, mode: off}}\n"))
    assert y2 == [ScheduledFault(0, "rw_a", "off", ())]
    c2 = load_schedule(write(tmp_path, "b.csv", "t,fault_device,fault_mode,fault_value\n"
                             "0,imu.gyro,bias,0.5;1 2\n"))
    assert c2 == [ScheduledFault(0, "imu.gyro", "bias", (0.5, 1.0, 2.0))]


def test_check_schedule_keeps_faults_in_file_order_with_the_device_commands(tmp_path):
    _, devices = check_schedule(config(), str(write(tmp_path, "s.yaml", YAML)))
    assert [type(d) for d in devices] == [WheelCommand, FaultCommand, WheelCommand,
                                          FaultCommand, FaultCommand, FaultCommand,
                                          FaultCommand]
    assert devices[1] == FaultCommand(S, "rw_b", "seized", (2.0,))


def _direct(cfg, seconds: float):
    """The same run, the Simulator driven by hand: faults set up front at their times."""
    s = Simulator(cfg)
    s.start(0)
    for f in FAULTS:
        s.set_fault(f.device, f.mode, f.value, t_ns=f.t_ns)
    s.wheel_command(0, "wheels/command", ["rw_a", "rw_b"], [0.001, 0.002], stamp_ns=0)
    s.step(10)  # 10 Hz physics: to t = 1 s
    s.wheel_command(S, "wheels/command", ["rw_b"], [-0.002], stamp_ns=S)
    s.step(round(seconds * 10) - 10)
    return s


@pytest.mark.parametrize("name,text", [("s.yaml", YAML), ("s.csv", CSV)])
def test_a_run_with_fault_rows_is_the_directly_driven_simulators(tmp_path, name, text):
    cfg = config(**{"wheels.rw_b.initial_speed": 200.0})
    table, devices = check_schedule(cfg, str(write(tmp_path, name, text)))
    summary = run(cfg, table, 6.0, wheel_commands=devices)
    d = _direct(cfg, 6.0)
    assert summary.q_NB == d.state()[0] and summary.omega_B == d.state()[1]
    assert summary.faults_set == 5 == d.counters["faults_set"]
    assert summary.faults_active == {"rw_b": "seized", "imu.gyro": "bias", "rw_a": "stuck"}
    # the seizure acted: rw_b's speed is zero relative to the body (2 s after t = 1 s)
    ws = d.wheels()
    assert ws.speed_rad_s[1] == 0.0
    # and it matters: without the fault rows, the final state differs
    plain = [x for x in devices if not isinstance(x, FaultCommand)]
    other = run(cfg, table, 6.0, wheel_commands=plain)
    assert other.omega_B != summary.omega_B
    assert "faults set: 5" in "\n".join(summary.lines())


def test_faults_act_before_the_commands_of_their_step(tmp_path):
    """A wheel off at t = 1 s and a command at 1 s: the command is ignored (motor 0); with
    the fault at 1.1 s the command acts for one step first."""
    cfg = config(**{"disturbance_torques": []})
    text = "- {t: 1.0, fault: {device: rw_a, mode: off}}\n- {t: 1.0, wheels: {rw_a: 0.002}}\n"
    rec = _Rec()
    table, devices = check_schedule(cfg, str(write(tmp_path, "a.yaml", text)))
    run(cfg, table, 2.0, outputs=rec, wheel_commands=devices)
    assert all(s.wheels.torque_Nm[0] == 0.0 for s in rec.samples_)
    assert rec.faults_ == [[(S, "rw_a", "off")]]


class _Rec:
    def __init__(self):
        self.samples_, self.faults_ = [], []

    def samples(self, samples, t0_ns, readings=()):
        self.samples_ += samples

    def wrench(self, t_ns, w):
        pass

    def faults(self, changes):
        self.faults_.append([(t, f.device, f.mode) for t, f in changes])


@pytest.mark.parametrize("name,text,line,words", [
    ("s.yaml", "- {t: 0.0, wheels: {rw_a: 0.1}}\n- {t: 1.0, fault: {device: rw_e, mode: off}}\n",
     2, ["unknown fault device 'rw_e'"]),
    ("s.yaml", "- {t: 1.0, fault: {device: rw_a, mode: bias, value: [1.0]}}\n", 1,
     ["unknown mode 'bias'"]),
    ("s.yaml", "- {t: 1.0, fault: {device: rw_a, mode: seized}}\n", 1,
     ["value needs 1 number"]),
    ("s.yaml", "- {t: 1.0, fault: {device: imu.gyro, mode: bias, value: [1, 2]}}\n", 1,
     ["value needs 3 numbers"]),
    ("s.yaml", "- {t: 1.0, fault: {device: imu.gyro, mode: intermittent, value: [1.5]}}\n", 1,
     ["outside [0, 1]"]),
    ("s.yaml", "- {t: 1.0, fault: {device: rw_a, mode: seized, value: [.nan]}}\n", 1,
     ["not finite"]),
    ("s.yaml", "- {t: 1.0, fault: {device: rw_a, mode: on}}\n", 1,
     ["mode true", "quotes"]),
    ("s.yaml", "- {t: 1.0, fault: {device: rw_a, mode: off}, topic: x}\n", 1,
     ["takes no 'topic'"]),
    ("s.yaml", "- {t: 1.0, fault: {device: rw_a, mode: off, when: 3}}\n", 1,
     ["unknown key 'when'"]),
    ("s.yaml", "- {t: 1.0, fault: {mode: off}}\n", 1, ["missing key 'device'"]),
    ("s.yaml", "- {t: 1.0, fault: {device: rw_a, mode: seized, value: 5.0}}\n", 1,
     ["must be a list"]),
    ("s.csv", "t,fault_device,fault_mode,fault_value\n0.0,rw_a,off,\n1.0,rw_a,seized,-1\n", 3,
     ["outside"]),
    ("s.csv", "t,fault_device,fault_mode,fault_value\n0.0,rw_a,,\n", 2, ["fault_mode is empty"]),
    ("s.csv", "t,fault_device,fault_mode,fault_value\n0.0,rw_a,seized,inf\n", 2,
     ["fault_value is not finite"]),
    ("s.csv", "t,fault_device,fault_mode,fault_value\n0.0,rw_a,seized,fast\n", 2,
     ["fault_value is not a number"]),
    ("s.csv", "t,fault_device,fault_mode,fault_value\n0.0,,off,\n", 2,
     ["fault_device is empty"]),
    ("s.csv", "t,wheel,effort,fault_device,fault_mode\n0.0,,0.1,rw_a,off\n", 2,
     ["has cells effort"]),
    ("s.csv", "t,fault_device\n0.0,rw_a\n", 1, ["missing column fault_mode"]),
])
def test_a_bad_fault_row_is_refused_before_running_naming_file_and_line(
        tmp_path, capsys, name, text, line, words):
    import yaml

    sched = write(tmp_path, name, text)
    params = write(tmp_path, "p.yaml", yaml.safe_dump(
        {"attitude_sim": {"ros__parameters": load_params_files(FILES)}}))
    out = tmp_path / "out.csv"
    rc = propagate.main(["--params-file", str(params), "--commands", str(sched),
                         "--duration", "1.0", "--csv", str(out), "--quiet"])
    # (only propagate's lines: once, under xdist, stderr had one more line; not reproduced)
    lines = [x for x in capsys.readouterr().err.splitlines() if x.startswith("propagate")]
    assert rc == 2
    assert len(lines) == 1, lines
    err = lines[0]
    assert err.startswith(f"propagate: error: {sched}:{line}: "), err
    for w in words:
        assert w in err, err
    assert not out.exists()


def test_propagate_runs_a_schedule_with_faults(tmp_path, capsys):
    import yaml

    params = write(tmp_path, "p.yaml", yaml.safe_dump(
        {"attitude_sim": {"ros__parameters": {**load_params_files(FILES),
                                              "wheels.rw_b.initial_speed": 200.0}}}))
    sched = write(tmp_path, "s.yaml", YAML)
    rc = propagate.main(["--params-file", str(params), "--commands", str(sched),
                         "--duration", "6.0", "--csv", str(tmp_path / "o.csv")])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "and 5 faults" in captured.err
    assert "faults set: 5  active at the end: rw_b seized, imu.gyro bias, rw_a stuck" \
        in captured.out
    header, *rows = (tmp_path / "o.csv").read_text().splitlines()
    cols = header.split(",")
    speed = cols.index("rw_b_speed")
    last = rows[-1].split(",")
    assert float(last[speed]) == 0.0


def test_schedule_error_is_a_schedule_error_without_config(tmp_path):
    with pytest.raises(ScheduleError, match=r"b\.yaml:1: fault must be a mapping"):
        load_schedule(write(tmp_path, "b.yaml", "- {t: 0, fault: rw_a}\n"))
    with pytest.raises(PropagateError, match=r"c\.yaml:1: unknown fault device"):
        check_schedule(replace(config()), str(write(tmp_path, "c.yaml",
                                                    "- {t: 0, fault: {device: x, mode: off}}\n")))


def test_the_bag_gets_the_fault_changes_on_faults(tmp_path):
    """One DiagnosticArray per time a change acts from, the full active set each time."""
    import yaml

    from sdf_rotation_ros.bags import read_messages

    params = write(tmp_path, "p.yaml", yaml.safe_dump(
        {"attitude_sim": {"ros__parameters": load_params_files(FILES)}}))
    sched = write(tmp_path, "s.yaml", YAML)
    bag = tmp_path / "bag"
    assert propagate.main(["--params-file", str(params), "--commands", str(sched),
                           "--duration", "4.0", "--output", str(bag), "--quiet"]) == 0
    msgs = list(read_messages(bag, ["faults"]))
    assert [m.msgtype for m in msgs] == ["diagnostic_msgs/msg/DiagnosticArray"] * 5
    got = []
    for m in msgs:
        st = m.msg.header.stamp
        assert m.log_time_ns == st.sec * S + st.nanosec
        got.append((m.log_time_ns, [(s.name, s.message, int(s.level),
                                     {kv.key: kv.value for kv in s.values})
                                    for s in m.msg.status]))
    seized = ("rw_b", "seized", 1, {"mode": "seized", "value": "[2.0]", "since_s": "1.0"})
    mag = ("magnetometer", "off", 1, {"mode": "off", "value": "[]", "since_s": "1.5"})
    bias = ("imu.gyro", "bias", 1, {"mode": "bias", "value": "[0.01, 0.0, -0.02]",
                                    "since_s": "2.0"})
    stuck = ("rw_a", "stuck", 1, {"mode": "stuck", "value": "[]", "since_s": "2.5"})
    assert got == [(S, [seized]), (3 * S // 2, [seized, mag]),
                   (2 * S, [seized, mag, bias]), (5 * S // 2, [seized, mag, bias, stuck]),
                   (3 * S, [seized, bias, stuck])]


def test_a_bag_s_recorded_fault_changes_replay_bit_for_bit(tmp_path):
    """propagate of a run's own bag takes its ``faults`` changes back (each message against
    the one before; the run has no commands, so the bag holds all its inputs): the same
    states and the same magnetometer readings, the intermittent drops included; without
    the changes the states differ (the seizure)."""
    import yaml

    from sdf_rotation_ros.bags import read_fault_changes, read_messages

    values = {**load_params_files(FILES), "wheels.rw_b.initial_speed": 100.0,
              "wheels.rw_a.initial_speed": -80.0}  # no wheel commands: the bag has none
    params = write(tmp_path, "p.yaml", yaml.safe_dump(
        {"attitude_sim": {"ros__parameters": values}}))
    rows = [r for r in YAML.splitlines() if "fault" in r]
    sched = write(tmp_path, "s.yaml", "\n".join([
        "- {t: 0.5, fault: {device: magnetometer, mode: intermittent, value: [0.4]}}",
        *rows,
        "- {t: 3.2, fault: {device: magnetometer, mode: intermittent, value: [0.3]}}", ""]))
    first, second = tmp_path / "first", tmp_path / "second"
    args = ["--params-file", str(params), "--duration", "6.0", "--quiet"]
    assert propagate.main([*args, "--commands", str(sched), "--output", str(first)]) == 0
    changes = read_fault_changes(first)
    assert [(r.stamp_ns, r.device, r.mode) for r in changes] == [
        (S // 2, "magnetometer", "intermittent"), (S, "rw_b", "seized"),
        (3 * S // 2, "magnetometer", "off"), (2 * S, "imu.gyro", "bias"),
        (5 * S // 2, "rw_a", "stuck"), (3 * S, "magnetometer", "none"),
        (round(3.2 * S), "magnetometer", "intermittent")]
    assert changes[-1].value == (0.3,)
    assert propagate.main([*args, "--commands", str(first), "--output", str(second)]) == 0

    def run_of(bag):
        poses = [(m.log_time_ns, m.msg.pose.orientation.w, m.msg.pose.orientation.x)
                 for m in read_messages(bag, ["pose"])]
        mags = [(m.log_time_ns, m.msg.magnetic_field.x)
                for m in read_messages(bag, ["magnetometer"])]
        return poses, mags

    (p1, m1), (p2, m2) = run_of(first), run_of(second)
    assert p1 == p2 and m1 == m2
    assert 0 < len(m1) < 5  # 1 Hz for 6 s: off from 1.5 s to 3 s, and drops
    assert read_fault_changes(second) == changes
    plain = tmp_path / "plain"
    assert propagate.main([*args, "--output", str(plain)]) == 0
    assert run_of(plain)[0] != p1


def test_the_offline_tools_refuse_the_node_s_fault_parameters_saying_where_faults_go(
        tmp_path):
    from sdf_rotation_ros.config import ConfigError

    f = write(tmp_path, "f.yaml", '/**:\n  ros__parameters:\n    faults:\n'
              '      rw_a: {mode: "off"}\n')
    with pytest.raises(ConfigError) as exc:
        load_params_files([*FILES, str(f)])
    text = str(exc.value)
    assert "'faults.rw_a.mode'" in text and "schedule" in text and "\n" not in text
