"""Replay with devices: a stepped run of ``config/microsat.yaml`` with wheel commands,
recorded live with ``record``, replayed offline by ``propagate`` from its recorded
``wheels/command``: every IMU, star-tracker, wheel-state and LVLH message equal bit for bit
(sensor noise included: it depends on the seed and the sample index only)."""

from __future__ import annotations

from pathlib import Path

import yaml

from sdf_rotation_ros.bags import read_messages

from ros_helpers import init_rclpy, propagate_replay, record_stepped_run

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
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
    plan = [(40, {"rw_a": 0.0012}), (60, {"rw_b": -0.0008, "rw_c": 0.0005}),
            (25, {"rw_a": -0.002, "rw_d": 0.0019}), (75, {"rw_b": 0.0})]

    def drive(harness) -> None:
        for steps, torques in plan:
            harness.step(steps)
            harness.wheel_command(torques)
        harness.step(100)

    bag = record_stepped_run(tmp_path, params, NS, [*DEVICE_TOPICS, "wheels/command"], drive,
                             "replay_devices_probe")
    total_s = (sum(s for s, _ in [*plan, (100, None)])) / 1000
    live = by_stamp(bag, NS)
    assert len(live["imu"]) >= 200 * total_s  # 200 Hz, from the start time on
    out = tmp_path / "replay_bag"
    res = propagate_replay(params, bag, f"{NS}/wheels/command", total_s, out)
    assert res.returncode == 0, res.stderr
    replay = by_stamp(out, "")
    for topic in DEVICE_TOPICS:
        common = set(live[topic]) & set(replay[topic])
        assert len(common) >= len(live[topic]) - 1, topic  # the run's last instant, maybe
        assert {t: live[topic][t] for t in common} == {t: replay[topic][t] for t in common}
    speeds = {live["wheels/state"][t][4:8] for t in live["wheels/state"]}
    assert len(speeds) > 20  # the commands did act (31 publications, the first 5 at rest)
