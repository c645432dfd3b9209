"""``propagate``: the node's parameter file and a schedule or bag in, the live node's
topics (bag) and the scenario runner's CSV out; clear errors; nothing partial on failure."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from sdf_rotation_ros.bags import BagWriter, list_topics, read_messages
from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.simulator import Simulator

PROPAGATE = Path(sys.executable).with_name("propagate")
INERTIA = [2.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 4.0]


def params_file(tmp_path: Path, key: str = "attitude_sim", **params) -> Path:
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({key: {"ros__parameters": {
        "inertia": INERTIA, "publish_rate": 10.0, **params}}}))
    return path


def run(*args, cwd=None):
    return subprocess.run([str(PROPAGATE), *map(str, args)], capture_output=True, text=True,
                          timeout=120, cwd=cwd, check=False)


def read_csv(path: Path) -> list[list[float]]:
    lines = path.read_text().splitlines()
    assert lines[0] == "t,qw,qx,qy,qz,wx,wy,wz"
    return [[float(x) for x in ln.split(",")] for ln in lines[1:]]


def test_schedule_burn_about_a_principal_axis_is_analytic(tmp_path):
    sched = tmp_path / "burn.yaml"
    sched.write_text(yaml.safe_dump([
        {"t": 1.0, "frame_id": "body", "torque": [0.0, 0.0, 0.8]},  # alpha_z = 0.2 rad/s²
        {"t": 3.5, "frame_id": "body", "torque": [0.0, 0.0, 0.0]},
    ]))
    out = tmp_path / "run.csv"
    res = run("--params-file", params_file(tmp_path), "--commands", sched, "--duration", 6,
              "--csv", out)
    assert res.returncode == 0, res.stderr
    rows = read_csv(out)
    assert len(rows) == 61 and rows[-1][0] == 6.0
    for t, *_q, wx, wy, wz in rows:
        burn = min(max(t - 1.0, 0.0), 2.5)  # exact: commands act at their step
        assert (wx, wy) == (0.0, 0.0) and wz == pytest.approx(0.2 * burn, rel=1e-12, abs=1e-15)
    # the summary: steps, simulated time, drift over the torque-free spans
    assert "steps: 6000" in res.stdout and "real-time factor" in res.stdout
    drift = float(res.stdout.split("max relative drift of energy ")[1].split(",")[0])
    assert drift < 1e-12


def test_bag_output_has_the_live_topics_types_and_stamps(tmp_path):
    sched = tmp_path / "s.csv"
    sched.write_text("t,frame_id,fx,fy,fz,tx,ty,tz\n0.25,thruster_yaw_pos,1,0,0,0,0,0\n"
                     "0.75,thruster_yaw_pos,0,0,0,0,0,0\n")
    bag = tmp_path / "out_bag"
    res = run("--params-file", params_file(tmp_path, key="/**"), "--commands", sched,
              "--duration", 2, "--output", bag, "--quiet")
    assert res.returncode == 0, res.stderr
    assert list_topics(bag) == {"/pose": "geometry_msgs/msg/PoseStamped",
                                "/twist": "geometry_msgs/msg/TwistStamped",
                                "/net_wrench": "geometry_msgs/msg/WrenchStamped",
                                "/tf": "tf2_msgs/msg/TFMessage"}  # publish_tf: true, as live
    msgs = list(read_messages(bag))
    poses = [m.msg for m in msgs if m.topic == "/pose"]
    stamps = [p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in poses]
    assert stamps == [k * 100_000_000 for k in range(21)]
    assert {p.header.frame_id for p in poses} == {"inertial"}
    nets = [m.msg for m in msgs if m.topic == "/net_wrench"]
    # start (zero), thruster on at 0.25 s (0.5 N m about +z), off at 0.75 s
    assert [n.header.stamp.sec * 10**9 + n.header.stamp.nanosec for n in nets] == \
        [0, 250_000_000, 750_000_000]
    assert [n.wrench.torque.z for n in nets] == pytest.approx([0.0, 0.5, 0.0], abs=1e-15)
    # the same states as the Simulator driven directly
    values = default_values()
    values.update({"inertia": INERTIA, "publish_rate": 10.0})
    sim = Simulator(build_config(values))
    sim.command(250_000_000, "wrench", "thruster_yaw_pos", (1, 0, 0), (0, 0, 0))
    sim.command(750_000_000, "wrench", "thruster_yaw_pos", (0, 0, 0), (0, 0, 0))
    expected = sim.step(2000)
    twists = [m.msg.twist.angular for m in msgs if m.topic == "/twist"]
    assert [(a.x, a.y, a.z) for a in twists] == [s.omega_B for s in expected]


@pytest.mark.parametrize("content, words", [
    ("- {t: 0.0, frame_id: body, torque: [0, 0, 1]}\n- {t: oops, frame_id: body}\n", "bad.yaml:2:"),
    ("- {t: 1.0, frame_id: body}\n- {t: 0.5, frame_id: body}\n", "bad.yaml:2:"),
    ("- {t: 0.0, frame_id: body, force: [1, .nan, 0]}\n", "bad.yaml:1:"),
])
def test_a_bad_schedule_is_one_line_exit_2_and_writes_nothing(tmp_path, content, words):
    sched = tmp_path / "bad.yaml"
    sched.write_text(content)
    out, bag = tmp_path / "o.csv", tmp_path / "o_bag"
    res = run("--commands", sched, "--duration", 1, "--csv", out, "--output", bag)
    assert res.returncode == 2, res.stderr
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and words in err[0] and "Traceback" not in res.stderr
    assert not out.exists() and not bag.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.yaml"]


@pytest.mark.parametrize("make", ["missing", "empty_dir", "garbage", "no_commands"])
def test_a_bad_bag_is_one_line_exit_2(tmp_path, make):
    bag = tmp_path / "in_bag"
    if make == "empty_dir":
        bag.mkdir()
    elif make == "garbage":
        bag.mkdir()
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
        (bag / "in_bag_0.mcap").write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 50)
    elif make == "no_commands":
        with BagWriter(bag) as w:
            w.add_topic("pose", "geometry_msgs/msg/PoseStamped")
            w.write_pose("pose", 0, "inertial", (0.0, 0.0, 0.0, 1.0))
    res = run("--commands", bag, "--duration", 1, "--csv", tmp_path / "o.csv")
    assert res.returncode == 2, res.stdout + res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert not (tmp_path / "o.csv").exists()


def test_unknown_frames_are_refused_and_params_are_validated_like_the_node(tmp_path):
    sched = tmp_path / "s.yaml"
    sched.write_text("- {t: 0.0, frame_id: body}\n"
                     "- {t: 0.5, frame_id: no_such_point, torque: [0, 0, 1]}\n")
    res = run("--params-file", params_file(tmp_path), "--commands", sched, "--duration", 1)
    # before: exit 0 with "rejected_unknown_frame: 1" in the summary
    assert res.returncode == 2 and f"{sched}:2: " in res.stderr, res.stdout + res.stderr
    assert "unknown frame_id" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    bad = params_file(tmp_path, inertia=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 5.0])
    res = run("--params-file", bad, "--duration", 1)
    assert res.returncode == 2 and "triangle inequality" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_euler_override_and_energy_drift_summary(tmp_path):
    path = params_file(tmp_path, initial_angular_velocity=[0.2, 1.0, 0.1])
    res_rk4 = run("--params-file", path, "--duration", 20)
    res_eul = run("--params-file", path, "--duration", 20, "--integrator", "euler")
    assert res_rk4.returncode == res_eul.returncode == 0

    def drift(out: str) -> float:
        return float(out.split("max relative drift of energy ")[1].split(",")[0])

    # torque-free the whole run: RK4 keeps energy, explicit Euler gains it (first order)
    assert drift(res_rk4.stdout) < 1e-9 < 1e-5 < drift(res_eul.stdout)
    assert math.isfinite(drift(res_eul.stdout))
