"""The device layer over DDS: the node with ``config/microsat.yaml`` (master mode, started
paused, stepped through the harness) publishes ``attitude_lvlh``, ``wheels/state``, the
IMU, the star tracker, ``/tf`` and ``/tf_static``; every message equals, bit for bit, what
the ROS-free Simulator with the same configuration gives offline, also after a wheel
command and after a reset (wheels back to their initial speed, sensors reseeded)."""

from __future__ import annotations

from pathlib import Path

import pytest
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from sim_helpers import issue12_microsat, step_each
from tf2_msgs.msg import TFMessage

from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.models.reaction_wheels import q_BW
from sdf_rotation_ros.ros import messages
from sdf_rotation_ros.simulator import ImuReading, Simulator

from ros_helpers import (
    DiagnosticsProbe,
    StampedMessages,
    assert_same_runs,
    init_rclpy,
    stepped_node,
)

REPO = Path(__file__).resolve().parents[1]
MICROSAT = issue12_microsat()  # its issue-12 devices (test_magnetics_node.py: issue 22's)
NS = "/devices_t"
MODE = {"clock_mode": "master", "start_paused": True, "start_time": 2.0,
        "command_timing": "stamp"}
START = 2_000_000_000


def offline() -> Simulator:
    values = load_params_file(str(MICROSAT))
    values.update(MODE)
    sim = Simulator(build_config(values))
    sim.start(START)
    return sim


class DeviceProbe(StampedMessages, Node):
    """Keeps every device message, by stamp."""

    def __init__(self) -> None:
        super().__init__("device_probe", namespace=NS)
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.msgs: dict[str, dict[int, object]] = {}
        self.static: list[TFMessage] = []
        for msg_type, topic in ((PoseStamped, "attitude_lvlh"), (JointState, "wheels/state"),
                                (Imu, "imu"), (PoseWithCovarianceStamped, "star_tracker"),
                                (TFMessage, "/tf")):
            self.msgs[topic] = {}
            self.create_subscription(msg_type, topic, lambda m, t=topic: self._keep(t, m),
                                     reliable)
        self.create_subscription(TFMessage, "/tf_static", self.static.append, latched)

    def _keep(self, topic: str, msg) -> None:
        stamp = msg.transforms[0].header.stamp if topic == "/tf" else msg.header.stamp
        self.msgs[topic][messages.stamp_to_ns(stamp)] = msg


@pytest.fixture(scope="module")
def node(tmp_path_factory):
    init_rclpy()
    with stepped_node(tmp_path_factory.mktemp("devices"), MODE,
                      ["--params-file", str(MICROSAT)], NS, DeviceProbe) as node:
        yield node


def _check(probe: DeviceProbe, samples, readings) -> None:
    imu = [r for r in readings if isinstance(r, ImuReading)]
    tracker = [r for r in readings if not isinstance(r, ImuReading)]
    assert samples and imu and tracker
    stamps = [s.stamp_ns for s in samples]
    want = {"attitude_lvlh": stamps, "wheels/state": stamps, "/tf": stamps,
            "imu": [r.stamp_ns for r in imu], "star_tracker": [r.stamp_ns for r in tracker]}
    probe.spin_until(lambda: all(set(k) <= set(probe.msgs[t]) for t, k in want.items()))
    for s in samples:
        lvlh = probe.msgs["attitude_lvlh"][s.stamp_ns]
        assert lvlh.header.frame_id == "body_lvlh"
        assert messages.pose_q_wxyz(lvlh) == s.q_LB
        wheels = probe.msgs["wheels/state"][s.stamp_ns]
        assert list(wheels.name) == ["rw_a", "rw_b", "rw_c", "rw_d"]
        assert tuple(wheels.position) == s.wheels.angle_rad
        assert tuple(wheels.velocity) == s.wheels.speed_rad_s
        assert tuple(wheels.effort) == s.wheels.torque_Nm
        body, lvlh_tf = probe.msgs["/tf"][s.stamp_ns].transforms
        assert (body.header.frame_id, body.child_frame_id) == ("inertial", "body")
        r = body.transform.rotation
        assert (r.w, r.x, r.y, r.z) == s.q_NB
        assert lvlh_tf.child_frame_id == "body_lvlh"
        r = lvlh_tf.transform.rotation  # LVLH → inertial: q_NB ⊗ q_LB*
        q_NL = quat.multiply(s.q_NB, quat.conjugate(s.q_LB))
        assert quat.angle_between((r.w, r.x, r.y, r.z), q_NL) < 1e-12
    for r in imu:
        msg = probe.msgs["imu"][r.stamp_ns]
        assert msg.header.frame_id == "imu" and msg.orientation_covariance[0] == -1.0
        a, b = msg.angular_velocity, msg.linear_acceleration
        assert (a.x, a.y, a.z) == r.rate_M and (b.x, b.y, b.z) == r.accel_M
        assert msg.angular_velocity_covariance[0] > 0.0
    for r in tracker:
        msg = probe.msgs["star_tracker"][r.stamp_ns]
        assert msg.header.frame_id == "inertial"
        o = msg.pose.pose.orientation
        assert (o.w, o.x, o.y, o.z) == r.q_NB
        cov = msg.pose.covariance
        assert [[cov[6 * (3 + i) + 3 + j] for j in range(3)] for i in range(3)] == \
            [list(row) for row in r.covariance_N]


def test_static_frames_of_every_device(node):
    _, probe, _ = node
    probe.spin_until(lambda: bool(probe.static))
    cfg = offline().config
    tfs = {t.child_frame_id: t for t in probe.static[-1].transforms}
    assert set(tfs) == {"imu", "star_tracker", "rw_a", "rw_b", "rw_c", "rw_d"}
    assert all(t.header.frame_id == "body" for t in tfs.values())
    for w in cfg.wheels:  # the wheel frame's +z is the spin axis
        r = tfs[w.name].transform.rotation
        assert (r.w, r.x, r.y, r.z) == q_BW(w.unit_axis_B)
        z_B = quat.rotate_body_to_inertial((r.w, r.x, r.y, r.z), (0.0, 0.0, 1.0))
        assert max(abs(a - b) for a, b in zip(z_B, w.unit_axis_B, strict=True)) < 1e-12
    (imu,) = cfg.imus
    t = tfs["imu"].transform
    assert (t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z) == imu.q_BM
    assert (t.translation.x, t.translation.y, t.translation.z) == imu.r_B


def test_device_outputs_equal_the_offline_simulator_bit_for_bit(node):
    harness, probe, _ = node
    harness.reset()
    probe.clear()
    sim = offline()
    samples, readings = step_each(sim, 0)
    samples += sim.step(0)  # the start-time state the node publishes at a reset
    s, r = step_each(sim, 300)
    harness.step(300)
    _check(probe, samples + s, readings + r)


def test_a_wheel_command_and_a_reset_repeat_the_offline_run(node):
    harness, probe, _ = node
    torques = {"rw_a": 0.0015, "rw_c": -0.0025}  # rw_c is beyond max_torque: clipped
    sim = offline()
    sim.step(0)
    step_each(sim, 50)
    assert sim.wheel_command(sim.time_ns, "wheels/command", list(torques),
                             list(torques.values()), stamp_ns=sim.time_ns) is None
    samples, readings = step_each(sim, 250)
    last = samples[-1].wheels
    assert last.torque_Nm[0] == 0.0015 and last.torque_Nm[2] == -0.002  # after the limits
    assert last.speed_rad_s[0] > 0.0 > last.speed_rad_s[2]
    runs = []
    for _ in range(2):  # the second after a reset: wheels and sensors start over
        harness.reset()
        probe.clear()
        harness.step(50)
        harness.wheel_command(torques)
        harness.step(250)
        _check(probe, samples, readings)
        runs.append({t: dict(m) for t, m in probe.msgs.items()})
    assert_same_runs(runs)  # bit for bit the same after the reset


def test_device_counters_and_bad_wheel_commands_in_the_diagnostics(node):
    harness, _, sim = node
    diag = DiagnosticsProbe("device_diag_probe", NS)
    try:
        harness.reset()
        harness.wheel_command({"rw_c": -0.0025})  # beyond max_torque: clipped each step
        pub = diag.create_publisher(JointState, f"{NS}/wheels/command", 10)
        diag.wait_for(lambda: pub.get_subscription_count() > 0, 20.0, "wheels/command")
        bad = [JointState(name=["rw_x"], effort=[0.001]),  # unknown wheel
               JointState(name=["rw_a"], effort=[float("nan")]),
               JointState(name=["rw_a", "rw_b"], effort=[0.001]),  # lengths differ
               JointState(name=["rw_a", "rw_a"], effort=[0.001, 0.001])]
        for msg in bad:
            pub.publish(msg)
        harness.step(100)
        want = {"rejected_unknown_wheel", "rejected_duplicate_wheel",
                "rejected_wheel_length_mismatch"}

        def seen() -> bool:
            d = diag.diagnostics
            return (all(int(d.get(k, 0)) >= 1 for k in want)
                    and int(d.get("wheel_commands_rejected", 0)) >= 4
                    and int(d.get("rw_c_torque_clipped", 0)) >= 100)

        diag.wait_for(seen, 20.0, "the device counters")
        d = diag.diagnostics
        assert int(d["imu_samples"]) > 0 and int(d["star_tracker_samples"]) > 0
        assert d["rw_a_torque_clipped"] == "0" and "rw_d_speed_limited" in d
    finally:
        diag.destroy_node()
    harness.reset()  # the wheels stopped for whatever runs next
    assert "Traceback" not in sim.output()
