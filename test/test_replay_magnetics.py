"""Replay with the magnetic devices: a stepped run with a magnetometer, coarse and fine
sun sensors and three magnetorquers in the dipole field, commanded on
``magnetorquers/command``, recorded live with ``record``, replayed offline by
``propagate`` from its recorded commands: every magnetometer, sun sensor, magnetorquer
state and twist message equal bit for bit (noise included: it depends on the seed and
the sample index only), under the same topics and types."""

from __future__ import annotations

from pathlib import Path

from magnetics_helpers import PARAMS

from sdf_rotation_ros.bags import list_topics, read_messages
from sdf_rotation_ros.bags.reader import read_joint_states

from ros_helpers import init_rclpy, propagate_replay, record_stepped_run, write_params

NS = "/rpm"
SENSORS = ("mag", "css_px", "fss", "twist")
TYPES = {"mag": "sensor_msgs/msg/MagneticField", "css_px": "sensor_msgs/msg/Illuminance",
         "fss": "geometry_msgs/msg/Vector3Stamped", "twist": "geometry_msgs/msg/TwistStamped",
         "magnetorquers/state": "sensor_msgs/msg/JointState"}


def by_stamp(bag: Path, ns: str) -> dict[str, dict[int, tuple]]:
    """{topic: {stamp: the message's numbers and frame}} of the compared topics of ``bag``."""
    out: dict[str, dict[int, tuple]] = {t: {} for t in TYPES}
    for m in read_messages(bag, [f"{ns}/{t}" for t in SENSORS]):
        msg, topic = m.msg, m.topic[len(ns) + 1:]
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if topic == "mag":
            f = msg.magnetic_field
            v = (f.x, f.y, f.z, *msg.magnetic_field_covariance)
        elif topic == "css_px":
            v = (msg.illuminance, msg.variance)
        elif topic == "fss":
            v = (msg.vector.x, msg.vector.y, msg.vector.z)
        else:
            a = msg.twist.angular
            v = (a.x, a.y, a.z)
        out[topic][stamp] = (msg.header.frame_id, *v)
    for r in read_joint_states(bag, [f"{ns}/magnetorquers/state"]):
        out["magnetorquers/state"][r.stamp_ns] = (r.names, r.position, r.velocity, r.effort)
    return out


def test_a_stepped_run_with_magnetorquer_commands_replays_bit_for_bit(tmp_path):
    init_rclpy()
    params = write_params(tmp_path / "params.yaml", PARAMS)  # the node's file, and propagate's
    plan = [(40, {"mtq_x": 2.0}), (60, {"mtq_y": -4.0, "mtq_z": 7.0}),
            (25, {"mtq_x": -1.0}), (75, {"mtq_y": 0.0})]

    def drive(harness) -> None:
        for steps, dipoles in plan:
            harness.step(steps)
            harness.magnetorquer_command(dipoles)
        harness.step(100)

    bag = record_stepped_run(tmp_path, params, NS, [*TYPES, "magnetorquers/command"], drive,
                             "replay_magnetics_probe")
    total_s = sum(s for s, _ in [*plan, (100, None)]) / PARAMS["physics_rate"]
    live = by_stamp(bag, NS)
    assert len(live["mag"]) >= 10 * total_s  # 10 Hz, from the start time on
    out = tmp_path / "replay_bag"
    res = propagate_replay(params, bag, f"{NS}/magnetorquers/command", total_s, out)
    assert res.returncode == 0, res.stderr
    replayed_types = list_topics(out)
    for topic, msgtype in TYPES.items():  # the node's names and types
        assert replayed_types[f"/{topic}"] == msgtype
        assert list_topics(bag)[f"{NS}/{topic}"] == msgtype
    replay = by_stamp(out, "")
    for topic in TYPES:
        common = set(live[topic]) & set(replay[topic])
        assert len(common) >= len(live[topic]) - 1, topic  # the run's last instant, maybe
        assert {t: live[topic][t] for t in common} == {t: replay[topic][t] for t in common}
    efforts = {v[3] for v in live["magnetorquers/state"].values()}
    assert (2.0, -4.0, 5.0) in efforts  # mtq_z's 7 clipped to max_dipole
    assert len({v[1:] for v in live["twist"].values()}) > 20  # it turns
