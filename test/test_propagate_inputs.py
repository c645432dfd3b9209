"""``propagate`` on the inputs of issue 11: what traced back, ran silently or said the
wrong thing before is one line and exit code 2 now, with nothing left behind; a signal
ends a run with 130 / 143; a params file means what it means to the node."""

from __future__ import annotations

import math
import os
import signal
import struct
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from test_propagate import INERTIA, PROPAGATE, params_file, run

from sdf_rotation_ros import interrupts, offline
from sdf_rotation_ros.bags import BagWriter
from sdf_rotation_ros.config import ConfigError, build_config, default_values, load_params_file
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.tools import propagate


def one_line_exit_2(res: subprocess.CompletedProcess, *words: str) -> str:
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def leftovers(folder: Path, inputs: set[str]) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in inputs)


# -- times ---------------------------------------------------------------------------------
@pytest.mark.parametrize(("args", "words"), [
    (["--start-time", "nan"], "--start-time must be"),
    (["--start-time", "inf"], "--start-time must be"),
    (["--start-time", "1e300"], "--start-time must be"),
    (["--start-time", "-1"], "--start-time must be"),
    (["--duration", "1e300"], "more than the 1e+10 a run may take"),
    (["--duration", "1e12"], "1e+15 physics steps at 1000 Hz"),
    (["--duration", "nan"], "--duration must be"),
    (["--start-time", "3e9", "--output", "o_bag"], "a ROS stamp in the bag"),
    (["--start-time", "2147483646", "--duration", "2", "--output", "o_bag"],
     "ends beyond 2147483647 s"),
])
def test_impossible_times_are_one_line(tmp_path, args, words):
    if "--duration" not in args:
        args = [*args, "--duration", "1"]
    # --duration 1e12 ran 10^15 steps without a word before: give it 60 s, not forever
    res = subprocess.run([str(PROPAGATE), *args, "--csv", "o.csv"], capture_output=True,
                         text=True, timeout=60, cwd=tmp_path, check=False)
    one_line_exit_2(res, words)
    assert leftovers(tmp_path, set()) == []


def test_a_start_time_beyond_int32_is_fine_without_a_bag(tmp_path):
    res = run("--start-time", "3e9", "--duration", "1", "--csv", tmp_path / "o.csv", "--quiet")
    assert res.returncode == 0, res.stderr
    rows = (tmp_path / "o.csv").read_text().splitlines()
    assert rows[1].startswith("0.0,") and rows[-1].startswith("1.0,")


# -- outputs -------------------------------------------------------------------------------
def test_one_name_for_both_outputs_is_refused_before_writing(tmp_path):
    res = run("--duration", 1, "--output", tmp_path / "x", "--csv", tmp_path / "x")
    line = one_line_exit_2(res, "--output and --csv both name")
    assert "partial" not in line
    assert leftovers(tmp_path, set()) == []  # before: the bag was left at x


def test_an_output_that_is_an_input_is_refused(tmp_path):
    sched = tmp_path / "s.csv"
    sched.write_text("t,frame_id,fx,fy,fz,tx,ty,tz\n0,body,0,0,0,0,0,0\n")
    res = run("--duration", 1, "--commands", sched, "--csv", sched, "--overwrite")
    one_line_exit_2(res, "--csv and --commands both name")
    assert sched.read_text().startswith("t,frame_id")


def test_a_full_disk_names_the_csv_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    real_open = open

    def full_disk(path, *args, **kwargs):
        real_open(path, *args, **kwargs).close()  # the partial file exists, as on a real disk
        return real_open("/dev/full", *args, **kwargs)

    monkeypatch.setattr(propagate, "open", full_disk, raising=False)
    out = tmp_path / "out.csv"
    code = propagate.main(["--duration", "5", "--csv", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"--csv {out}: cannot write: No space left on device" in err[0]  # before: ": No sp…"
    assert leftovers(tmp_path, set()) == []


# -- signals -------------------------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_mid_run_is_reported_and_leaves_nothing(tmp_path, sig):
    out, bag = tmp_path / "o.csv", tmp_path / "o_bag"
    proc = subprocess.Popen([str(PROPAGATE), "--duration", "50000", "--csv", str(out),
                             "--output", str(bag), "--quiet"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60
    while not list(tmp_path.glob("o.csv.partial-*")):  # the run has begun
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.02)
    time.sleep(0.2)  # well inside the 5e7 steps (minutes)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, (proc.returncode, stderr)  # before: 0
    lines = stderr.strip().splitlines()
    assert lines[-1] == f"propagate: interrupted by {sig.name}: stopped, nothing written"
    assert "Traceback" not in stderr and stdout == ""
    assert leftovers(tmp_path, set()) == []


class SwallowingOutputs:
    """Outputs whose writer swallows every exception (as a ``__del__`` or a library's
    ``except BaseException`` does) and in which the signal arrives, on the third chunk."""

    def __init__(self, sig: int) -> None:
        self.sig, self.chunks = sig, 0

    def samples(self, samples: list, t0_ns: int, readings=()) -> None:
        self.chunks += 1
        if self.chunks == 3:
            try:
                os.kill(os.getpid(), self.sig)
                for _ in range(1000):  # the handler runs at the next bytecode boundary
                    pass
            except BaseException:  # what the code a signal lands in may do
                pass

    def wrench(self, t_ns: int, w) -> None:
        pass


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_inside_code_that_swallows_exceptions_still_stops_the_run(sig):
    """Before: the handler raised where the signal landed, the code there swallowed it, and
    the run went on to its end with the signals ignored (once, in CI, a run did not end
    within 60 s of SIGTERM)."""
    config = build_config({**default_values(), "inertia": INERTIA})
    outputs = SwallowingOutputs(sig)
    old = [signal.signal(s, interrupts.interrupt) for s in interrupts.SIGNALS]
    try:
        with pytest.raises(interrupts.Interrupted) as caught:
            offline.run(config, [], 3600.0, outputs=outputs)  # 3.6e6 steps if not stopped
        assert caught.value.signum == sig
        assert outputs.chunks == 3  # stopped at the check after the chunk it arrived in
        for s in interrupts.SIGNALS:  # and the clean-up it sets off is not interrupted
            assert signal.getsignal(s) == signal.SIG_IGN
    finally:
        interrupts.reset()
        for s, handler in zip(interrupts.SIGNALS, old, strict=True):
            signal.signal(s, handler)


def test_a_signal_swallowed_while_the_simulator_starts_still_stops_the_run(monkeypatch):
    """Before: a SIGINT landing while numba loaded the cached physics was raised inside
    llvmlite's ctypes callback, which swallows it ("Exception ignored on calling ctypes
    callback function"), and the run went on with the signals ignored (a clean-clone CI
    run); here the Simulator's start takes the signal and swallows what it raises."""
    config = build_config({**default_values(), "inertia": INERTIA})
    start = offline.Simulator.__init__

    def swallowing_start(self, *args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # the handler runs at the next bytecode boundary
                pass
        except BaseException:  # what llvmlite's callback does
            pass
        start(self, *args, **kwargs)
    monkeypatch.setattr(offline.Simulator, "__init__", swallowing_start)
    old = [signal.signal(s, interrupts.interrupt) for s in interrupts.SIGNALS]
    try:
        with pytest.raises(interrupts.Interrupted) as caught:
            offline.run(config, [], 3600.0)  # 3.6e6 steps if not stopped
        assert caught.value.signum == signal.SIGINT
    finally:
        interrupts.reset()
        for s, handler in zip(interrupts.SIGNALS, old, strict=True):
            signal.signal(s, handler)


# -- schedule rows the simulator would reject ---------------------------------------------
@pytest.mark.parametrize(("rows", "line", "words"), [
    (["{t: 0, frame_id: body}", "{t: 1, frame_id: thruster_yow_pos, force: [1, 0, 0]}"], 2,
     "(unknown_frame)"),
    (["{t: 0.5, frame_id: body, force: [2.0e+5, 0, 0]}"], 1, "|force| = 200000 exceeds"),
    # 1e4 N along the yaw thruster's axis (body +y) at r = (0.5, 0.4, 0) m: 5000 N m about
    # the CoM, over a max_torque of 1000
    (["{t: 0, frame_id: thruster_yaw_pos, force: [1.0e+4, 0, 0]}"], 1,
     "|torque about the CoM| = 5000 exceeds"),
    (["{t: 0, frame_id: body, torque: [600, 0, 0]}", "{t: 0, frame_id: '', torque: [0, 0, 0]}",
      "{t: 1, frame_id: thruster_yaw_pos, torque: [0, 0, 900]}"], 3,
     "|tau| = 1081.67 N m"),  # hypot(600, 900): body and '' are two sources
    (["{t: 0, frame_id: thruster_yaw_pos, force: [1.7e+308, 1.7e+308, 0]}"], 1,
     "|force| = inf exceeds"),
])
def test_a_row_the_simulator_would_reject_is_refused_before_running(tmp_path, rows, line,
                                                                    words):
    sched = tmp_path / "s.yaml"
    sched.write_text("".join(f"- {r}\n" for r in rows))
    params = params_file(tmp_path, max_torque=1000.0, command_timeout=0.5)
    res = run("--params-file", params, "--commands", sched, "--duration", 2,
              "--csv", tmp_path / "o.csv")
    one_line_exit_2(res, f"{sched}:{line}: the simulator would reject it", words)
    assert leftovers(tmp_path, {"s.yaml", "params.yaml"}) == []


def test_the_check_before_the_run_agrees_with_the_run(tmp_path):
    """Independent of the pre-flight check: the same commands from a bag (replayed as
    recorded, rejections counted) are rejected exactly where the schedule was refused."""
    rows = [(0.0, "body", (0, 0, 600.0)), (0.2, "thruster_yaw_pos", (0, 0, 0)),
            (0.4, "", (0, 0, 300.0)), (0.6, "", (0, 0, 500.0))]
    params = params_file(tmp_path, max_torque=1000.0, command_timeout=0.1)
    sched = tmp_path / "s.yaml"
    sched.write_text("".join(f"- {{t: {t}, frame_id: '{f}', torque: {list(tq)}}}\n"
                             for t, f, tq in rows))
    res = run("--params-file", params, "--commands", sched, "--duration", 1)
    one_line_exit_2(res, f"{sched}:4: ", "the net over all sources would be")
    bag = tmp_path / "cmd_bag"
    with BagWriter(bag) as w:
        w.add_topic("wrench", "geometry_msgs/msg/WrenchStamped")
        for t, f, tq in rows:
            w.write_wrench("wrench", round(t * 1e9), f, (0.0, 0.0, 0.0), tq)
    res = run("--params-file", params, "--commands", bag, "--topics", "/wrench",
              "--start-time", 0, "--duration", 1)
    assert res.returncode == 0, res.stderr
    assert "commands accepted: 3  rejected: {'rejected_over_limit': 1}" in res.stdout
    # and a schedule that passes the check runs without a rejection
    sched.write_text("".join(f"- {{t: {t}, frame_id: '{f}', torque: {list(tq)}}}\n"
                             for t, f, tq in rows[:3]))
    res = run("--params-file", params, "--commands", sched, "--duration", 1)
    assert res.returncode == 0 and "commands accepted: 3\n" in res.stdout, res.stdout


# -- bags ----------------------------------------------------------------------------------
VECTOR3 = "float64 x\nfloat64 y\nfloat64 z\n"
SEP = "=" * 80 + "\n"


def test_a_wrench_schema_without_header_is_one_line(tmp_path):
    bag = tmp_path / "odd_bag"
    msgdef = ("geometry_msgs/Wrench wrench\n" + SEP + "MSG: geometry_msgs/Wrench\n"
              "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n" + SEP
              + "MSG: geometry_msgs/Vector3\n" + VECTOR3)
    with BagWriter(bag) as w:
        w.add_topic("wrench", "geometry_msgs/msg/WrenchStamped", msgdef=msgdef,
                    type_hash="RIHS01_" + "0" * 64)
        w.write_raw("wrench", 0, b"\x00\x01\x00\x00" + struct.pack("<6d", 1, 0, 0, 0, 0, 0))
    res = run("--commands", bag, "--topics", "/wrench", "--duration", 1)
    one_line_exit_2(res, "topic /wrench", "not the ROS 2 one")


# -- parameters: the node's meaning -------------------------------------------------------
@pytest.mark.parametrize(("params", "words"), [
    ({"comand_timeout": 1.0}, "'comand_timeout' (did you mean 'command_timeout'?)"),
    # orbit.radius is a parameter since the devices (issue 12): a misspelt nested name
    ({"orbitt": {"radius": 7.0e+6}}, "'orbitt.radius' (did you mean 'orbit.radius'?)"),
    ({"application_points": {"nozzle": {"position": [1.0, 0.0, 0.0]}}},
     "application point 'nozzle' is not in application_point_names"),
])
def test_unknown_parameter_names_are_refused_like_the_node(tmp_path, params, words):
    path = params_file(tmp_path, **params)
    one_line_exit_2(run("--params-file", path, "--duration", 1), "unknown parameter", words)
    with pytest.raises(ConfigError, match="unknown parameter"):
        load_params_file(str(path))


def test_rclpy_own_parameters_and_known_names_pass(tmp_path):
    path = params_file(tmp_path, use_sim_time=False, command_timeout=0.25,
                       application_point_names=["nozzle"],
                       application_points={"nozzle": {"position": [1.0, 0.0, 0.0]}})
    values = load_params_file(str(path))
    assert values["command_timeout"] == 0.25 and "use_sim_time" not in values
    assert build_config(values).points["nozzle"].r_B == (1.0, 0.0, 0.0)


@pytest.mark.parametrize(("text", "words"), [
    # the node: "Sequence should be of same type. Value type 'double' do not belong"
    ("attitude_sim:\n  ros__parameters:\n    inertia: [2, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 4.0]"
     "\n",
     "parameter 'inertia' = [2, 0.0,"),
    # the node: "Cannot have a value before ros__parameters"
    ("attitude_sim:\n  publish_rate: 50.0\n", "'attitude_sim/publish_rate': a value before"),
    ("other_node:\n  ros__parameters:\n    gains: [1, true]\n", "parameter 'gains'"),
])
def test_what_rcl_refuses_is_refused(tmp_path, text, words):
    """Before: propagate ran these (defaults or the mixed list) where the node refused."""
    path = tmp_path / "params.yaml"
    path.write_text(text)
    one_line_exit_2(run("--params-file", path, "--duration", 1), words)


def test_numbers_read_as_the_node_reads_them(tmp_path):
    """rcl reads `1e5` and `2.0e3` as doubles (the node started with `max_force: 1e5` and
    took 100000); YAML 1.1 reads them as text, so propagate refused the file before."""
    path = tmp_path / "params.yaml"
    path.write_text("attitude_sim:\n  ros__parameters:\n    max_force: 1e5\n"
                    "    max_torque: 2.0e3\n    inertial_frame_id: '1e5'\n")
    values = load_params_file(str(path))
    assert (values["max_force"], values["max_torque"]) == (100000.0, 2000.0)
    assert values["inertial_frame_id"] == "1e5"  # quoted: a string, for rcl too
    assert run("--params-file", path, "--duration", 1, "--quiet").returncode == 0


def test_a_section_for_a_namespaced_node_is_refused_like_the_node(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({"/sat1/attitude_sim": {"ros__parameters": {
        "inertia": INERTIA}}}))
    one_line_exit_2(run("--params-file", path, "--duration", 1), "'/sat1/attitude_sim'",
                    "none of it applies")


# -- quaternion ----------------------------------------------------------------------------
def test_a_large_finite_quaternion_is_not_called_non_finite(tmp_path):
    with pytest.raises(quat.QuaternionError) as info:
        quat.normalize((0.0, 0.0, 0.0, 1e200))
    assert "not finite" not in str(info.value) and "too large" in str(info.value)
    with pytest.raises(quat.QuaternionError, match="not finite"):
        quat.normalize((0.0, math.inf, 0.0, 1.0))
    values = default_values()
    values["initial_orientation"] = [0.0, 0.0, 0.0, 1e200]
    with pytest.raises(ConfigError, match="too large to normalise"):
        build_config(values)
    one_line_exit_2(run("--params-file",
                        params_file(tmp_path, initial_orientation=[0.0, 0.0, 0.0, 1e200]),
                        "--duration", 1), "too large to normalise")
