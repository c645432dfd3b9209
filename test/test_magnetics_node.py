"""Issue 22's devices over DDS: one node (master mode, started paused, stepped through the
harness) with a magnetometer, a coarse and a fine sun sensor and three magnetorquers on an
orbit in the dipole field. Its ``mag`` (sensor_msgs/MagneticField), ``css_px``
(sensor_msgs/Illuminance), ``fss`` (geometry_msgs/Vector3Stamped), ``magnetorquers/state``
(JointState) and ``twist`` equal, bit for bit, what the ROS-free Simulator with the same
configuration gives offline, before and after a ``magnetorquers/command`` and after a
reset (sensors reseeded); bad commands are rejected and counted and the node goes on;
``/tf_static`` has the new frames."""

from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from magnetics_helpers import PARAMS, S2, TORQUERS
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Illuminance, JointState, MagneticField
from sim_helpers import step_each
from tf2_msgs.msg import TFMessage

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.models.magnetometer import MagnetometerReading
from sdf_rotation_ros.models.reaction_wheels import q_BW
from sdf_rotation_ros.models.sun_sensor import SunSensorReading
from sdf_rotation_ros.ros import messages
from sdf_rotation_ros.simulator import Simulator

from ros_helpers import (
    DiagnosticsProbe,
    StampedMessages,
    assert_same_runs,
    init_rclpy,
    stepped_node,
)

NS = "/magnetics_t"
START = 1_000_000_000
TOPICS = {"mag": MagneticField, "css_px": Illuminance, "fss": Vector3Stamped,
          "magnetorquers/state": JointState, "twist": TwistStamped}
DIPOLES = {"mtq_x": 3.0, "mtq_z": -9.0}  # mtq_z beyond max_dipole: clipped to -5


def offline() -> Simulator:
    v = default_values()
    v.update(PARAMS)
    sim = Simulator(build_config(v))
    sim.start(START)
    return sim


class Probe(StampedMessages, Node):
    """Keeps every message of TOPICS by stamp, and /tf_static."""

    def __init__(self) -> None:
        super().__init__("magnetics_probe", namespace=NS)
        reliable = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.msgs: dict[str, dict[int, object]] = {t: {} for t in TOPICS}
        self.static: list[TFMessage] = []
        for topic, msg_type in TOPICS.items():
            self.create_subscription(
                msg_type, topic,
                lambda m, t=topic: self.msgs[t].__setitem__(
                    messages.stamp_to_ns(m.header.stamp), m), reliable)
        self.create_subscription(TFMessage, "/tf_static", self.static.append, latched)


@pytest.fixture(scope="module")
def node(tmp_path_factory):
    init_rclpy()
    with stepped_node(tmp_path_factory.mktemp("magnetics"), PARAMS, [], NS,
                      Probe) as node:
        yield node


def _check(probe: Probe, samples: list, readings: list) -> None:
    """Every offline sample and reading arrived, equal bit for bit, typed and framed."""
    mags = [r for r in readings if isinstance(r, MagnetometerReading)]
    coarse = [r for r in readings if isinstance(r, SunSensorReading) and r.kind == "coarse"]
    fine = [r for r in readings if isinstance(r, SunSensorReading) and r.kind == "fine"
            and r.valid]
    assert samples and mags and coarse and fine
    stamps = [s.stamp_ns for s in samples]
    want = {"magnetorquers/state": stamps, "twist": stamps, "mag": [r.stamp_ns for r in mags],
            "css_px": [r.stamp_ns for r in coarse], "fss": [r.stamp_ns for r in fine]}
    probe.spin_until(lambda: all(set(k) <= set(probe.msgs[t]) for t, k in want.items()))
    for s in samples:
        st = probe.msgs["magnetorquers/state"][s.stamp_ns]
        assert list(st.name) == TORQUERS and not st.position and not st.velocity
        assert tuple(st.effort) == s.magnetorquers.dipole_Am2  # A m², after clipping
        assert messages.twist_omega(probe.msgs["twist"][s.stamp_ns]) == s.omega_B
    for r in mags:
        m = probe.msgs["mag"][r.stamp_ns]
        assert m.header.frame_id == "mag" and messages.magnetic_field(m) == r.b_S
        assert 1e-6 < math.dist(r.b_S, (0, 0, 0)) < 1e-4  # tesla at 520 km: tens of µT
        v = 5e-8 ** 2
        assert list(m.magnetic_field_covariance) == [v, 0, 0, 0, v, 0, 0, 0, v]
    for r in coarse:
        m = probe.msgs["css_px"][r.stamp_ns]
        assert m.header.frame_id == "css_px" and m.illuminance == r.output
        assert m.variance == 0.01 ** 2
    for r in fine:
        m = probe.msgs["fss"][r.stamp_ns]
        assert m.header.frame_id == "fss" and messages.vector3(m) == r.vector_S
        assert abs(math.dist(r.vector_S, (0, 0, 0)) - 1.0) < 1e-12
    invalid = {r.stamp_ns for r in readings if isinstance(r, SunSensorReading)
               and r.kind == "fine" and not r.valid}
    assert not invalid & set(probe.msgs["fss"])  # nothing published when invalid


def test_tf_static_has_the_new_device_frames(node):
    _, probe, _ = node
    probe.spin_until(lambda: bool(probe.static))
    cfg = offline().config
    tfs = {t.child_frame_id: t for t in probe.static[-1].transforms}
    assert set(tfs) == {"mag", "css_px", "fss", *TORQUERS}
    assert all(t.header.frame_id == "body" for t in tfs.values())
    for s in (*cfg.magnetometers, *cfg.sun_sensors):
        r = tfs[s.name].transform.rotation
        assert (r.w, r.x, r.y, r.z) == s.q_BS
    r = tfs["fss"].transform.rotation  # as configured: x, y, z, w
    assert (r.x, r.y, r.z, r.w) == (0.0, S2, 0.0, S2)
    for m in cfg.magnetorquers:
        r = tfs[m.name].transform.rotation
        assert (r.w, r.x, r.y, r.z) == q_BW(m.unit_axis_B)


def test_a_magnetorquer_command_and_a_reset_repeat_the_offline_run(node):
    harness, probe, _ = node
    sim = offline()
    samples, readings = step_each(sim, 0)
    samples += sim.step(0)  # the start-time state the node publishes at a reset
    s, r = step_each(sim, 100)
    samples, readings = samples + s, readings + r
    free = offline()  # the same run without the command
    free.step(0)
    free_samples, _ = step_each(free, 300)
    assert sim.magnetorquer_command(sim.time_ns, "magnetorquers/command", list(DIPOLES),
                                    list(DIPOLES.values()), stamp_ns=sim.time_ns) is None
    s, r = step_each(sim, 200)
    samples, readings = samples + s, readings + r
    assert samples[0].magnetorquers.dipole_Am2 == (0.0, 0.0, 0.0)
    assert samples[-1].magnetorquers.dipole_Am2 == (3.0, 0.0, -5.0)
    # the torque m × B acts: the rates part from the free run's after the command
    # (samples[k + 1] and free_samples[k] are the same instant: samples[0] is the start)
    assert samples[-1].stamp_ns == free_samples[-1].stamp_ns
    assert samples[-1].omega_B != free_samples[-1].omega_B
    assert samples[25].stamp_ns == free_samples[24].stamp_ns
    assert samples[25].omega_B == free_samples[24].omega_B  # up to the command: the same
    runs = []
    for _ in range(2):  # the second after a reset: commands dropped, sensors reseeded
        harness.reset()
        probe.clear()
        harness.step(100)
        harness.magnetorquer_command(DIPOLES)
        harness.step(200)
        _check(probe, samples, readings)
        runs.append({t: dict(m) for t, m in probe.msgs.items()})
    assert_same_runs(runs)  # bit for bit the same after the reset


def test_bad_magnetorquer_commands_are_rejected_counted_and_the_node_goes_on(node):
    harness, probe, sim = node
    diag = DiagnosticsProbe("magnetics_diag_probe", NS)
    try:
        harness.reset()
        harness.magnetorquer_command({"mtq_y": 1.5})
        pub = diag.create_publisher(JointState, f"{NS}/magnetorquers/command", 10)
        diag.wait_for(lambda: pub.get_subscription_count() > 0, 20.0, "magnetorquers/command")
        bad = [JointState(name=["mtq_w"], effort=[0.1]),  # no such torquer
               JointState(name=["mtq_x"], effort=[float("nan")]),
               JointState(name=["mtq_x", "mtq_y"], effort=[0.1])]  # lengths differ
        for msg in bad:
            pub.publish(msg)
        probe.clear()
        t0 = harness.time_ns  # the reset's own publication (zero dipoles) is stamped t0
        harness.step(50)
        want = {"rejected_unknown_magnetorquer", "rejected_non_finite",
                "rejected_magnetorquer_length_mismatch"}

        def seen() -> bool:
            d = diag.diagnostics
            return (all(int(d.get(k, 0)) >= 1 for k in want)
                    and int(d.get("magnetorquer_commands_rejected", 0)) >= 3
                    and int(d.get("mag_samples", 0)) > 0)

        diag.wait_for(seen, 20.0, "the magnetorquer rejections in /diagnostics")
        d = diag.diagnostics
        assert int(d["magnetorquer_commands_accepted"]) >= 1
        assert int(d["css_px_samples"]) > 0 and int(d["fss_samples"]) > 0
        for k in ("mtq_x_dipole_clipped", "mag_saturated", "fss_invalid_fov",
                  "fss_invalid_umbra"):
            assert k in d, k
        # the node goes on, holding the accepted command only
        got = probe.msgs["magnetorquers/state"]
        probe.spin_until(lambda: len([t for t in got if t > t0]) >= 12)  # 50 steps
        assert {tuple(m.effort) for t, m in got.items() if t > t0} == {(0.0, 1.5, 0.0)}
        harness.step(10)
    finally:
        diag.destroy_node()
    harness.reset()
    assert "Traceback" not in sim.output()
