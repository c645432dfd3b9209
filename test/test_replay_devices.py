"""Replay with devices: a stepped run of ``config/microsat.yaml`` with wheel commands,
recorded live with ``record``, replayed offline by ``propagate`` from its recorded
``wheels/command``: every IMU, star-tracker, wheel-state and LVLH message equal bit for bit
(sensor noise included: it depends on the seed and the sample index only)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

from sdf_rotation_ros.bags import read_messages
from sdf_rotation_ros.ros.harness import Harness

from ros_helpers import Probe, SimProcess, init_rclpy

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
RECORD = Path(sys.executable).with_name("record")
PROPAGATE = Path(sys.executable).with_name("propagate")
ATTITUDE_SIM = Path(sys.executable).with_name("attitude_sim")
NS = "/rpd"
DEVICE_TOPICS = ("imu", "star_tracker", "wheels/state", "attitude_lvlh")


def by_stamp(bag: Path, ns: str) -> dict[str, dict[int, tuple]]:
    """{topic: {stamp: the message's numbers}} of the device topics of ``bag``."""
    out: dict[str, dict[int, tuple]] = {t: {} for t in DEVICE_TOPICS}
    for m in read_messages(bag, [f"{ns}/{t}" for t in DEVICE_TOPICS]):
        msg = m.msg
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        topic = m.topic[len(ns) + 1:]
        if topic == "imu":
            a, b = msg.angular_velocity, msg.linear_acceleration
            v = (a.x, a.y, a.z, b.x, b.y, b.z)
        elif topic == "star_tracker":
            o = msg.pose.pose.orientation
            v = (o.x, o.y, o.z, o.w, *msg.pose.covariance)
        elif topic == "wheels/state":
            v = (*msg.position, *msg.velocity, *msg.effort)
        else:
            o = msg.pose.orientation
            v = (o.x, o.y, o.z, o.w)
        out[topic][stamp] = v
    return out


def test_a_stepped_microsat_run_replays_bit_for_bit_with_its_sensors(tmp_path):
    init_rclpy()
    doc = yaml.safe_load(MICROSAT.read_text())
    doc["/**"]["ros__parameters"].update(
        {"clock_mode": "master", "start_paused": True, "start_time": 3.0})
    params = tmp_path / "params.yaml"  # the node's file, and propagate's
    params.write_text(yaml.safe_dump(doc))
    rec = SimProcess(["--output", str(tmp_path / "live_bag"), "--namespace", NS,
                      "--params-file", str(params)],
                     tmp_path / "record.log", executable=RECORD)
    sim = SimProcess(["--ros-args", "--params-file", str(params), "-r", f"__ns:={NS}"],
                     tmp_path / "sim.log", executable=ATTITUDE_SIM)
    probe = Probe("replay_devices_probe", NS)
    try:
        harness = Harness(f"{NS}/attitude_sim")
        topics = [f"{NS}/{t}" for t in (*DEVICE_TOPICS, "wheels/command")]
        probe.wait_for(lambda: all(any(i.node_name == "record" for i in
                                       probe.get_subscriptions_info_by_topic(t))
                                   for t in topics), 20.0, "record to subscribe")
        harness.reset()  # the start-time publications again, now that record listens
        plan = [(40, {"rw_a": 0.0012}), (60, {"rw_b": -0.0008, "rw_c": 0.0005}),
                (25, {"rw_a": -0.002, "rw_d": 0.0019}), (75, {"rw_b": 0.0})]
        for steps, torques in plan:
            harness.step(steps)
            harness.wheel_command(torques)
        harness.step(100)
        probe.spin_for(1.0)
        harness.close()
    finally:
        probe.destroy_node()
        assert sim.stop() == 0, sim.output()
        assert rec.stop() == 0, rec.output()
    total_s = (sum(s for s, _ in [*plan, (100, None)])) / 1000
    live = by_stamp(tmp_path / "live_bag", NS)
    assert len(live["imu"]) >= 200 * total_s  # 200 Hz, from the start time on
    out = tmp_path / "replay_bag"
    res = subprocess.run(
        [str(PROPAGATE), "--params-file", str(params), "--commands", str(tmp_path / "live_bag"),
         "--topics", f"{NS}/wheels/command", "--duration", str(total_s), "--output", str(out),
         "--quiet"], capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    replay = by_stamp(out, "")
    for topic in DEVICE_TOPICS:
        common = set(live[topic]) & set(replay[topic])
        assert len(common) >= len(live[topic]) - 1, topic  # the run's last instant, maybe
        assert {t: live[topic][t] for t in common} == {t: replay[topic][t] for t in common}
    speeds = {live["wheels/state"][t][4:8] for t in live["wheels/state"]}
    assert len(speeds) > 20  # the commands did act (31 publications, the first 5 at rest)
