"""Issue 22's ROS outputs without a ROS graph: the messages the node builds for a
magnetometer (sensor_msgs/MagneticField), a coarse sun sensor (sensor_msgs/Illuminance),
a fine one (geometry_msgs/Vector3Stamped) and the magnetorquers (``magnetorquers/state``,
JointState effort = dipole), through :class:`OutputSink` with recording publishers; the
last-line guard over their fields; ``/tf_static``'s new frames; ``record``'s default
topics; and propagate's CDR packers against what rclpy serializes for the same messages."""

from __future__ import annotations

import math

import pytest

from sdf_rotation_ros.bags import cdr
from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.clocked import MagnetorquersSample, Sample
from sdf_rotation_ros.core.wrench import Wrench
from sdf_rotation_ros.models.magnetometer import MagnetometerReading
from sdf_rotation_ros.models.reaction_wheels import q_BW
from sdf_rotation_ros.models.sun_sensor import SunSensorReading
from sdf_rotation_ros.ros import messages
from sdf_rotation_ros.ros.outputs import OutputSink, finite_outputs
from sdf_rotation_ros.tools.record import node_topics

from output_fakes import Buses, Node, Sim

NAN, INF = math.nan, math.inf
Z3 = (0.0, 0.0, 0.0)
S2 = math.sqrt(0.5)
DEVICES = {
    "orbit.radius": 7.0e6, "magnetic_field.model": "dipole",
    "magnetorquer_names": ["mtq_x", "mtq_y", "mtq_z"],
    "magnetorquers.mtq_x.axis": [1.0, 0.0, 0.0], "magnetorquers.mtq_x.max_dipole": 0.2,
    "magnetorquers.mtq_y.axis": [0.0, 2.0, 0.0], "magnetorquers.mtq_y.max_dipole": 0.2,
    "magnetorquers.mtq_z.axis": [0.0, 0.0, -1.0], "magnetorquers.mtq_z.max_dipole": 0.2,
    "magnetometer_names": ["mag"], "magnetometers.mag.rate": 10.0,
    "magnetometers.mag.noise": 3e-8, "magnetometers.mag.orientation": [0.0, 0.0, S2, S2],
    "sun_sensor_names": ["css_px", "fss"], "sun_sensors.css_px.rate": 10.0,
    "sun_sensors.css_px.noise": 0.02, "sun_sensors.css_px.orientation": [0.0, S2, 0.0, S2],
    "sun_sensors.fss.rate": 5.0, "sun_sensors.fss.type": "fine", "sun_sensors.fss.seed": 1,
}


def config():
    v = default_values()
    v.update(DEVICES)
    return build_config(v)


def sample(t: int, dipoles=(0.0, 0.0, 0.0)) -> Sample:
    return Sample(t, (1.0, 0.0, 0.0, 0.0), Z3, Wrench(Z3, Z3),
                  q_LB=(1.0, 0.0, 0.0, 0.0), magnetorquers=MagnetorquersSample(dipoles))


def mag(t: int, b=(1e-5, -2e-5, 3e-5)) -> MagnetometerReading:
    return MagnetometerReading("mag", t, b)


def coarse(t: int, out: float = 0.7) -> SunSensorReading:
    return SunSensorReading("css_px", t, "coarse", out, Z3, True, "")


def fine(t: int, v=(0.6, 0.0, 0.8), valid=True, reason="") -> SunSensorReading:
    return SunSensorReading("fss", t, "fine", 0.0, v if valid else Z3, valid, reason)


def run(samples: list, readings: list):
    node, buses = Node(), Buses()
    warned: list = []
    sink = OutputSink(node, Sim(readings), config(), lambda k, t: warned.append(k), buses)
    static = [m for topic, m in node.sent if topic == "/tf_static"]
    node.sent.clear()
    sink.emit(samples)
    published: dict[str, list] = {}
    for topic, msg in node.sent:
        published.setdefault(topic, []).append(msg)
    return node, sink, published, static, buses, warned


def test_new_devices_publish_their_types_frames_units_and_covariances():
    cfg = config()
    node, sink, pub, _, _, warned = run(
        [sample(10, (0.1, -0.2, 0.05)), sample(20, (0.0, 0.2, 0.0))],
        [mag(10), coarse(10), fine(10), mag(20, (4e-6, 5e-6, -6e-6)), coarse(20, 0.0),
         fine(20, valid=False, reason="fov")])
    assert not warned and sink.snapshot()["dropped_non_finite_readings"] == 0
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import Illuminance, JointState, MagneticField

    assert node.types["mag"] is MagneticField and node.types["css_px"] is Illuminance
    assert node.types["fss"] is Vector3Stamped
    assert node.types["magnetorquers/state"] is JointState
    m1, m2 = pub["mag"]
    assert m1.header.frame_id == "mag" and messages.stamp_to_ns(m1.header.stamp) == 10
    assert messages.magnetic_field(m1) == (1e-5, -2e-5, 3e-5)  # tesla, as read
    assert messages.magnetic_field(m2) == (4e-6, 5e-6, -6e-6)
    (spec,) = cfg.magnetometers
    v = 3e-8 ** 2  # noise² on the diagonal, zero elsewhere
    assert list(m1.magnetic_field_covariance) == [v, 0, 0, 0, v, 0, 0, 0, v]
    assert [[x for x in m1.magnetic_field_covariance[3 * i:3 * i + 3]] for i in range(3)] \
        == [list(r) for r in spec.covariance()]
    c1, c2 = pub["css_px"]
    assert c1.header.frame_id == "css_px" and (c1.illuminance, c2.illuminance) == (0.7, 0.0)
    assert c1.variance == 0.02 ** 2
    (f1,) = pub["fss"]  # the invalid one (Sun outside the field of view) is not published
    assert f1.header.frame_id == "fss" and messages.vector3(f1) == (0.6, 0.0, 0.8)
    assert messages.stamp_to_ns(f1.header.stamp) == 10
    s1, s2 = pub["magnetorquers/state"]
    assert list(s1.name) == ["mtq_x", "mtq_y", "mtq_z"]
    assert list(s1.effort) == [0.1, -0.2, 0.05] and list(s2.effort) == [0.0, 0.2, 0.0]
    assert len(s1.position) == len(s1.velocity) == 0
    assert [messages.stamp_to_ns(s.header.stamp) for s in (s1, s2)] == [10, 20]


def test_non_finite_new_fields_are_dropped_counted_and_never_published():
    good = [mag(10), coarse(10), fine(10)]
    bad = [mag(20, (1e-5, NAN, 0.0)), coarse(20, INF), fine(20, (NAN, 0.0, 1.0))]
    samples = [sample(10), sample(20, (0.1, NAN, 0.0)), sample(30, (0.0, 0.0, -INF))]
    _, sink, pub, _, buses, warned = run(samples, [*good, *bad])
    assert sink.snapshot() == {"dropped_non_finite_samples": 2,
                               "dropped_non_finite_readings": 3}
    assert warned == ["non_finite"]
    assert [len(pub[t]) for t in ("mag", "css_px", "fss", "magnetorquers/state", "pose")] \
        == [1, 1, 1, 1, 1]
    (b_samples, b_readings), = buses.got
    assert [s.stamp_ns for s in b_samples] == [10] and b_readings == good
    kept = [mag(0, (1e308, -1e308, 5e-324)), coarse(0, 0.0), fine(0, valid=False,
                                                                 reason="umbra")]
    assert finite_outputs([sample(0)], kept) == ([sample(0)], kept, 0, 0)


def test_tf_static_has_every_new_device_frame():
    cfg = config()
    *_, static, _, _ = run([], [])
    (msg,) = static
    tfs = {t.child_frame_id: t for t in msg.transforms}
    assert set(tfs) == {"mag", "css_px", "fss", "mtq_x", "mtq_y", "mtq_z"}
    assert all(t.header.frame_id == "body" for t in tfs.values())
    for s in (*cfg.magnetometers, *cfg.sun_sensors):
        r = tfs[s.name].transform.rotation
        assert (r.w, r.x, r.y, r.z) == s.q_BS
    r = tfs["mag"].transform.rotation  # orientation x, y, z, w = (0, 0, √½, √½)
    assert (r.x, r.y, r.z, r.w) == (0.0, 0.0, S2, S2)
    for m in cfg.magnetorquers:  # the torquer frame's +z is its dipole axis
        r = tfs[m.name].transform.rotation
        assert (r.w, r.x, r.y, r.z) == q_BW(m.unit_axis_B)
        z_B = quat.rotate_body_to_inertial((r.w, r.x, r.y, r.z), (0.0, 0.0, 1.0))
        assert max(abs(a - b) for a, b in zip(z_B, m.unit_axis_B, strict=True)) < 1e-12
    assert m.name == "mtq_z" and m.unit_axis_B == (0.0, 0.0, -1.0)


def test_record_wants_the_new_topics():
    topics = node_topics(config())
    for t in ("mag", "css_px", "fss", "magnetorquers/command", "magnetorquers/state"):
        assert t in topics


def test_propagate_cdr_is_what_the_node_serializes():
    """The packed CDR deserializes (rclpy) to the messages the node publishes."""
    ser = pytest.importorskip("rclpy.serialization")
    from sensor_msgs.msg import JointState

    def same(msg, data):
        assert ser.deserialize_message(data, type(msg)) == msg
        n = len(ser.serialize_message(msg))  # rclpy pads an empty sequence's end
        assert n - 16 < len(data) <= n  # up to 7 bytes per empty sequence

    cov = ((1e-16, 0.0, 0.0), (0.0, 2e-16, 0.0), (0.0, 0.0, 3e-16))
    m = messages.make_magnetic_field("mag0", cov)
    messages.fill_magnetic_field(m, 1_500_000_001, (1e-5, -2e-5, 3e-5))
    same(m, cdr.MagneticFieldPacker("mag0", cov).pack(1_500_000_001, (1e-5, -2e-5, 3e-5)))
    c = messages.make_illuminance("css_px", 4e-4)
    messages.fill_illuminance(c, 7, 0.25)
    same(c, cdr.IlluminancePacker("css_px", 4e-4).pack(7, 0.25))
    v = messages.make_vector3_stamped("fss")
    messages.fill_vector3_stamped(v, 2**31 * 10**9 - 1, (0.6, 0.0, 0.8))
    same(v, cdr.Vector3StampedPacker("fss").pack(2**31 * 10**9 - 1, (0.6, 0.0, 0.8)))
    for names in (["mtq_x", "mtq_y", "mtq_z"], ["a"], ["ab", "c"]):
        js = JointState(name=names)
        effort = [0.1 * (k + 1) for k in range(len(names))]
        messages.fill_joint_efforts(js, 11, effort)
        data = cdr.EffortPacker(names).pack(11, effort)
        same(js, data)
        assert cdr.parse_joint_state(data) == (11, names, [[], [], effort])


def test_magnetorquer_commands_are_read_from_a_bag_by_topic_name(tmp_path):
    from sdf_rotation_ros.bags import BagError, BagWriter, read_magnetorquer_commands

    with BagWriter(tmp_path / "bag") as w:
        mtq = w.add_topic("/ns/magnetorquers/command", cdr.JOINT_STATE)
        wheels = w.add_topic("/ns/wheels/command", cdr.JOINT_STATE)
        other = w.add_topic("/ns/mag", cdr.MAGNETIC_FIELD)
        w.write_raw(mtq, 30, cdr.EffortPacker(["mtq_x"]).pack(25, [0.5]))
        w.write_raw(wheels, 10, cdr.EffortPacker(["rw_a"]).pack(10, [0.001]))
        w.write_raw(mtq, 20, cdr.EffortPacker(["mtq_y", "mtq_z"]).pack(15, [-1.0, 2.0]))
        w.write_raw(other, 5, cdr.MagneticFieldPacker("mag", ((0.0,) * 3,) * 3).pack(
            5, (1e-5, 0.0, 0.0)))
    got = read_magnetorquer_commands(tmp_path / "bag")
    assert [(r.topic, r.log_time_ns, r.stamp_ns, r.names, r.dipoles) for r in got] == [
        ("/ns/magnetorquers/command", 20, 15, ("mtq_y", "mtq_z"), (-1.0, 2.0)),
        ("/ns/magnetorquers/command", 30, 25, ("mtq_x",), (0.5,))]
    assert [r.names for r in read_magnetorquer_commands(tmp_path / "bag",
                                                        ["/ns/wheels/command"])] == [("rw_a",)]
    with pytest.raises(BagError, match="/ns/mag is sensor_msgs/msg/MagneticField"):
        read_magnetorquer_commands(tmp_path / "bag", ["/ns/mag"])
