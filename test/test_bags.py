"""bags: bags written by BagWriter, checked with independent readers (rosbags for the bag,
mcap-ros2-support for the MCAP file and CDR); bags written by rosbags (standing in for
``ros2 bag record``) read by read_wrench_commands; one clear BagError for broken bags."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from sdf_rotation_ros import bags
from sdf_rotation_ros.bags import (
    POSE_STAMPED,
    TWIST_STAMPED,
    WRENCH_STAMPED,
    BagError,
    BagWriter,
    WrenchRecord,
)
from sdf_rotation_ros.ros.messages import stamp_to_ns

from bag_helpers import INF, SHARE, rosidl_hash

DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
STATE_TYPES = [POSE_STAMPED, TWIST_STAMPED, WRENCH_STAMPED, DIAGNOSTIC_ARRAY]
DEFAULT_QOS = {
    "history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
    "deadline": INF, "lifespan": INF, "liveliness": "automatic",
    "liveliness_lease_duration": INF, "avoid_ros_namespace_conventions": False,
}
T0 = 1_700_000_000 * 10**9  # a plausible epoch stamp [ns]


# --- definitions and hashes --------------------------------------------------------------------

@pytest.mark.parametrize("msgtype", STATE_TYPES)
def test_type_hash_is_rosidls_and_matches_the_definition(msgtype):
    assert bags.type_hash(msgtype) == rosidl_hash(msgtype)
    # rosbags recomputes RIHS01 from the definition text we store: it must agree.
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(bags.message_definition(msgtype), msgtype))
    assert store.hash_rihs01(msgtype) == rosidl_hash(msgtype)


def test_message_definition_is_assembled_as_rosbag2_does(tmp_path, monkeypatch):
    """rosbag2's LocalMessageDefinitionSource: root file verbatim (comments included), then
    each dependency once, sorted, depth first, after an 80 '=' line and 'MSG: pkg/Type'."""
    files = {
        ("fake_msgs", "Outer"): "# Outer: Words here are no types\nfake_msgs/Inner inner\n"
                                "Inner[] more  # same type, relative\nother_msgs/Leaf[3] l\n"
                                "uint8 K=1\nstring<=5 name\n",
        ("fake_msgs", "Inner"): "other_msgs/Leaf leaf\nfloat64 x\n",
        ("other_msgs", "Leaf"): "int32 v\n",
    }
    for (pkg, name), text in files.items():
        d = tmp_path / "share" / pkg / "msg"
        d.mkdir(parents=True, exist_ok=True)
        (d / f"{name}.msg").write_text(text)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    sep = "\n" + "=" * 80 + "\n"
    expected = (files["fake_msgs", "Outer"] + sep + "MSG: fake_msgs/Inner\n"
                + files["fake_msgs", "Inner"] + sep + "MSG: other_msgs/Leaf\n"
                + files["other_msgs", "Leaf"])
    assert bags.message_definition("fake_msgs/msg/Outer") == expected


def test_pose_definition_holds_the_installed_files_in_rosbag2_order():
    text = bags.message_definition(POSE_STAMPED)
    parts = text.split("\n" + "=" * 80 + "\n")
    assert parts[0] == (SHARE / "geometry_msgs/msg/PoseStamped.msg").read_text()
    headers = [p.split("\n", 1)[0] for p in parts[1:]]
    assert headers == ["MSG: geometry_msgs/Pose", "MSG: geometry_msgs/Point",
                       "MSG: geometry_msgs/Quaternion", "MSG: std_msgs/Header",
                       "MSG: builtin_interfaces/Time"]
    for part in parts[1:]:
        ident, body = part.split("\n", 1)
        pkg, name = ident[len("MSG: "):].split("/")
        assert body == (SHARE / pkg / "msg" / f"{name}.msg").read_text()


# --- CDR ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("frame_id", ["", "a", "body", "inertial", "thruster_yaw_pos"])
def test_state_cdr_equals_rclpys_serialization(frame_id):
    from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
    from rclpy.serialization import serialize_message

    stamp = T0 + 123_456_789
    pose = PoseStamped()
    twist = TwistStamped()
    wrench = WrenchStamped()
    for m in (pose, twist, wrench):
        m.header.frame_id = frame_id
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp, 10**9)
    p, o = pose.pose.position, pose.pose.orientation
    (p.x, p.y, p.z, o.x, o.y, o.z, o.w) = (1.5, -2.0, 3.25, 0.1, -0.2, 0.3, 0.927)
    lin, ang = twist.twist.linear, twist.twist.angular
    (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z) = (0.0, 0.5, 0.0, 1e-3, -2e-3, 3e-3)
    f, t = wrench.wrench.force, wrench.wrench.torque
    (f.x, f.y, f.z, t.x, t.y, t.z) = (1.0, 2.0, 3.0, -4.0, 5.0, -6.0)
    cases = [("pose", pose, (1.5, -2.0, 3.25, 0.1, -0.2, 0.3, 0.927)),
             ("twist", twist, (0.0, 0.5, 0.0, 1e-3, -2e-3, 3e-3)),
             ("wrench", wrench, (1.0, 2.0, 3.0, -4.0, 5.0, -6.0))]
    # Fast DDS leaves its padding bytes (before the first float64) uninitialised: skip those.
    end_of_string = 4 + 4 + 4 + 4 + len(frame_id) + 1
    pad = -(end_of_string - 4) % 8
    for kind, msg, values in cases:
        ours = bags.state_cdr(kind, stamp, frame_id, values)
        theirs = serialize_message(msg)
        assert len(ours) == len(theirs), kind
        assert ours[:end_of_string] == theirs[:end_of_string], kind
        assert ours[end_of_string + pad:] == theirs[end_of_string + pad:], kind
        assert ours[end_of_string:end_of_string + pad] == bytes(pad)


# --- writing: the bag as rosbag2 writes it -----------------------------------------------------

def write_state_bag(path: Path, n: int = 50) -> dict:
    """pose/twist/wrench at 100 Hz plus a DiagnosticArray (rclpy message) and a raw
    PoseStamped; returns what was written."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message

    written = {"pose": [], "twist": [], "wrench": []}
    with BagWriter(path) as w:
        w.add_topic("/diagnostics", DIAGNOSTIC_ARRAY, "reliable keep_last 10")
        w.add_topic("raw_pose", POSE_STAMPED, "best_effort keep_last 5 volatile")
        for k in range(n):
            stamp = T0 + k * 10_000_000
            angle = 0.01 * k
            q = (0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2))
            omega = (0.001 * k, -0.002, 0.01)
            force, torque = (float(k), 0.0, -1.0), (0.0, 0.5 * k, 0.0)
            w.write_pose("pose", stamp, "inertial", q)
            w.write_twist("twist", stamp, "body", omega)
            w.write_wrench("wrench", stamp, "thruster_yaw_pos", force, torque,
                           log_time_ns=stamp + 1000)
            written["pose"].append((stamp, q))
            written["twist"].append((stamp, omega))
            written["wrench"].append((stamp, force, torque))
        diag = DiagnosticArray()
        diag.header.stamp.sec = T0 // 10**9
        diag.status = [DiagnosticStatus(name="attitude_sim: simulation", level=b"\x00",
                                        values=[KeyValue(key="physics_steps", value="42")])]
        w.write("/diagnostics", T0 + 5, diag)
        raw = PoseStamped()
        raw.header.frame_id = "raw"
        raw.pose.orientation.w = 1.0
        w.write_raw("raw_pose", T0 + 7, serialize_message(raw), publish_time_ns=T0 + 3)
    return written


def test_written_bag_reads_back_with_rosbags(tmp_path):
    bag = tmp_path / "state"
    written = write_state_bag(bag)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "state_0.mcap"]
    got = {"pose": [], "twist": [], "wrench": []}
    other = {}
    # AnyReader also recomputes each type's RIHS01 from the stored definition and refuses
    # the bag when it differs from the stored hash.
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {"/pose": POSE_STAMPED, "/twist": TWIST_STAMPED,
                         "/wrench": WRENCH_STAMPED, "/diagnostics": DIAGNOSTIC_ARRAY,
                         "/raw_pose": POSE_STAMPED}
        assert {c.topic: c.digest for c in reader.connections} == {
            t: rosidl_hash(ty) for t, ty in types.items()}
        for conn, log_time, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            name = conn.topic[1:]
            if name == "pose":
                o = msg.pose.orientation
                got["pose"].append((stamp_to_ns(msg.header.stamp), (o.x, o.y, o.z, o.w)))
                assert log_time == stamp_to_ns(msg.header.stamp)
                assert msg.header.frame_id == "inertial"
            elif name == "twist":
                a = msg.twist.angular
                got["twist"].append((stamp_to_ns(msg.header.stamp), (a.x, a.y, a.z)))
                assert (msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z) == (0, 0, 0)
            elif name == "wrench":
                f, t = msg.wrench.force, msg.wrench.torque
                got["wrench"].append((stamp_to_ns(msg.header.stamp), (f.x, f.y, f.z),
                                      (t.x, t.y, t.z)))
                assert log_time == stamp_to_ns(msg.header.stamp) + 1000
                assert msg.header.frame_id == "thruster_yaw_pos"
            else:
                other[name] = (log_time, msg)
    assert got == written
    log_time, diag = other["diagnostics"]
    assert log_time == T0 + 5
    assert diag.status[0].name == "attitude_sim: simulation"
    assert (diag.status[0].values[0].key, diag.status[0].values[0].value) == ("physics_steps",
                                                                              "42")
    assert other["raw_pose"][1].header.frame_id == "raw"


def test_written_mcap_file_decodes_with_mcap_ros2(tmp_path):
    bag = tmp_path / "state"
    written = write_state_bag(bag)
    mcap_file = bag / "state_0.mcap"
    got = {"pose": [], "twist": [], "wrench": []}
    publish_times = {}
    with open(mcap_file, "rb") as fh:
        decoded = list(make_reader(fh, decoder_factories=[DecoderFactory()])
                       .iter_decoded_messages(log_time_order=True))
    for _schema, channel, message, msg in decoded:
        name = channel.topic[1:]
        if name == "pose":
            o = msg.pose.orientation
            got["pose"].append((stamp_to_ns(msg.header.stamp), (o.x, o.y, o.z, o.w)))
        elif name == "twist":
            a = msg.twist.angular
            got["twist"].append((stamp_to_ns(msg.header.stamp), (a.x, a.y, a.z)))
        elif name == "wrench":
            f, t = msg.wrench.force, msg.wrench.torque
            got["wrench"].append((stamp_to_ns(msg.header.stamp), (f.x, f.y, f.z), (t.x, t.y, t.z)))
        else:
            publish_times[name] = (message.log_time, message.publish_time)
    assert got == written
    assert publish_times == {"diagnostics": (T0 + 5, T0 + 5), "raw_pose": (T0 + 7, T0 + 3)}

    with open(mcap_file, "rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
        records = list(reader.iter_metadata())
    assert header.profile == "ros2"
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {POSE_STAMPED, TWIST_STAMPED, WRENCH_STAMPED, DIAGNOSTIC_ARRAY}
    for name, schema in schemas.items():
        assert schema.encoding == "ros2msg"
        assert schema.data.decode() == bags.message_definition(name)
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    qos_by_topic = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
                    for t in metadata["topics_with_message_count"]}
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
        ty = summary.schemas[channel.schema_id].name
        assert channel.metadata["topic_type_hash"] == rosidl_hash(ty)
        # rosbag2 stores the same profiles in the channel as a YAML string.
        assert yaml.safe_load(channel.metadata["offered_qos_profiles"]) == \
            qos_by_topic[channel.topic]
    assert [r.name for r in records] == ["rosbag2"]
    assert yaml.safe_load(records[0].metadata["serialized_metadata"]) == metadata


def test_messages_read_from_a_bag_are_written_again(tmp_path):
    """write() takes the (rosbags) objects read_messages yields: a bag can be copied."""
    source, copy = tmp_path / "source", tmp_path / "copy"
    write_state_bag(source, 10)
    with BagWriter(copy) as w:
        for topic, msgtype in bags.list_topics(source).items():
            w.add_topic(topic, msgtype)
        for m in bags.read_messages(source):
            w.write(m.topic, m.log_time_ns, m.msg)
    with AnyReader([source]) as a, AnyReader([copy]) as b:
        original = [(c.topic, t, raw) for c, t, raw in a.messages()]
        copied = [(c.topic, t, raw) for c, t, raw in b.messages()]
    # the same CDR bytes, except padding bytes rclpy's serializer leaves undefined
    assert [(t, ts, len(r)) for t, ts, r in original] == [(t, ts, len(r)) for t, ts, r in copied]
    assert [r for t, _, r in original if t != "/diagnostics" and t != "/raw_pose"] == \
        [r for t, _, r in copied if t != "/diagnostics" and t != "/raw_pose"]


def test_metadata_yaml_is_rosbag2_jazzy_version_9(tmp_path):
    bag = tmp_path / "state"
    n = 50
    write_state_bag(bag, n)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    first, last = T0, T0 + (n - 1) * 10_000_000 + 1000  # the last wrench's log time
    count = 3 * n + 2
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["state_0.mcap"]
    assert meta["starting_time"] == {"nanoseconds_since_epoch": first}
    assert meta["duration"] == {"nanoseconds": last - first}
    assert meta["message_count"] == count
    assert meta["files"] == [{"path": "state_0.mcap",
                              "starting_time": {"nanoseconds_since_epoch": first},
                              "duration": {"nanoseconds": last - first},
                              "message_count": count}]
    assert (meta["compression_format"], meta["compression_mode"]) == ("", "")
    assert meta["custom_data"] is None
    assert meta["ros_distro"] == "jazzy"
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert {k: v["message_count"] for k, v in topics.items()} == {
        "/pose": n, "/twist": n, "/wrench": n, "/diagnostics": 1, "/raw_pose": 1}
    for t in topics.values():
        tm = t["topic_metadata"]
        assert tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"] == rosidl_hash(tm["type"])
    assert topics["/pose"]["topic_metadata"]["offered_qos_profiles"] == [DEFAULT_QOS]
    assert topics["/raw_pose"]["topic_metadata"]["offered_qos_profiles"] == [
        {**DEFAULT_QOS, "reliability": "best_effort", "depth": 5}]


def test_qos_specs():
    assert bags.qos_profiles("best_effort keep_all transient_local") == [bags.QosProfile(
        history="keep_all", depth=0, reliability="best_effort", durability="transient_local")]
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    offered = QoSProfile(history=HistoryPolicy.UNKNOWN, depth=0,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=Duration(seconds=1.5))
    (p,) = bags.qos_profiles([offered])
    assert (p.history, p.depth, p.reliability, p.durability) == (
        "unknown", 0, "reliable", "transient_local")
    assert p.deadline_ns == 1_500_000_000
    assert p.yaml_lines()[4:7] == ["  deadline:", "    sec: 1", "    nsec: 500000000"]
    # bag version <= 8 wrote the rmw enum values: read the same
    assert bags.qos_profiles({"history": 3, "reliability": 2, "durability": 1}) == [
        bags.QosProfile(history="unknown", reliability="best_effort",
                         durability="transient_local")]
    with pytest.raises(BagError, match="unknown word 'reliabel'"):
        bags.qos_profiles("reliabel")


# --- writing: atomicity and refusals -----------------------------------------------------------

def leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir())


def test_nothing_is_left_when_the_writer_fails(tmp_path):
    bag = tmp_path / "run"
    with pytest.raises(RuntimeError), BagWriter(bag) as w:
        w.write_pose("pose", T0, "inertial", (0.0, 0.0, 0.0, 1.0))
        assert w.partial_path.is_dir() and not bag.exists()
        raise RuntimeError("simulated failure")
    assert leftovers(tmp_path) == []
    with pytest.raises(BagError), BagWriter(bag) as w:
        w.write_pose("pose", T0, "inertial", (0.0, 0.0, 1.0))  # 3 components: refused
    assert leftovers(tmp_path) == []


def test_existing_paths(tmp_path):
    bag = tmp_path / "run"
    with BagWriter(bag) as w:
        w.write_wrench("wrench", T0, "a", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(BagError, match="already exists"):
        BagWriter(bag)
    with BagWriter(bag, overwrite=True) as w:
        w.write_wrench("wrench", T0 + 1, "b", (2.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert [r.frame_id for r in bags.read_wrench_commands(bag)] == ["b"]
    assert leftovers(tmp_path) == ["run"]
    precious = tmp_path / "project"
    precious.mkdir()
    (precious / "notes.txt").write_text("keep me")
    with pytest.raises(BagError, match="not a rosbag2 bag; not replacing"):
        BagWriter(precious, overwrite=True)
    assert (precious / "notes.txt").read_text() == "keep me"


def test_bad_writes_are_bag_errors(tmp_path):
    with BagWriter(tmp_path / "b") as w:
        w.write_pose("pose", T0, "inertial", (0.0, 0.0, 0.0, 1.0))
        bad = [
            lambda: w.write_raw("nowhere", T0, b"\x00\x01\x00\x00"),
            lambda: w.write_pose("pose", -1, "inertial", (0.0, 0.0, 0.0, 1.0)),
            lambda: w.write_pose("pose", T0, "inertial", (0.0, 0.0, 0.0, 1.0),
                                 log_time_ns=1.5e18),
            lambda: w.write_pose("pose", T0, "inertial", (0.0, 0.0, "x", 1.0)),
            lambda: w.write_twist("pose", T0, "body", (0.0, 0.0, 0.0)),  # pose is PoseStamped
            lambda: w.write("pose", T0, object()),
            lambda: w.add_topic("pose", TWIST_STAMPED),
            lambda: w.add_topic("x", "no_such_msgs/msg/Nothing"),
        ]
        for call in bad:
            with pytest.raises(BagError) as info:
                call()
            assert str(tmp_path) in str(info.value) or "no_such_msgs" in str(info.value)
    # the refused writes left the bag as it was: one pose
    assert [m.topic for m in bags.read_messages(tmp_path / "b")] == ["/pose"]
    with pytest.raises(BagError, match="closed"):
        w.write_pose("pose", T0, "inertial", (0.0, 0.0, 0.0, 1.0))


# --- reading bags written by another library ----------------------------------------------------

RECORDED_QOS = Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.VOLATILE,
                   QosTime(9223372036, 854775807), QosTime(9223372036, 854775807),
                   QosLiveliness.AUTOMATIC, QosTime(9223372036, 854775807), False)


def write_recorded_fixture(path: Path, storage: StoragePlugin) -> list[WrenchRecord]:
    """A bag as ``ros2 bag record`` writes one (bag version 9, the definitions and RIHS01
    hashes of the types, the publishers' QoS as the graph reports them, cdr), written with
    rosbags: two WrenchStamped topics and a PoseStamped one, log times interleaved."""
    store = get_typestore(Stores.ROS2_JAZZY)
    Wrench = store.types[WRENCH_STAMPED]
    Pose = store.types[POSE_STAMPED]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    WrenchBody = store.types["geometry_msgs/msg/Wrench"]
    expected = []
    with RosbagsWriter(path, version=9, storage_plugin=storage) as writer:
        conns = {
            topic: writer.add_connection(topic, ty, typestore=store,
                                         offered_qos_profiles=[RECORDED_QOS])
            for topic, ty in (("/sat/wrench", WRENCH_STAMPED), ("/pose", POSE_STAMPED),
                              ("/sat/wrench_aux", WRENCH_STAMPED))
        }
        for k in range(20):
            topic = "/sat/wrench" if k % 3 else "/sat/wrench_aux"
            log_time = T0 + 1_000_000 * (20 - k if k % 2 else k)  # not in topic order
            stamp = log_time - 250_000
            frame = f"thruster_{k % 4}"
            force, torque = (0.5 * k, -1.0, 2.0), (0.0, 0.1 * k, -0.25)
            msg = Wrench(Header(Time(*divmod(stamp, 10**9)), frame),
                         WrenchBody(Vector3(*force), Vector3(*torque)))
            writer.write(conns[topic], log_time, store.serialize_cdr(msg, WRENCH_STAMPED))
            expected.append(WrenchRecord(topic, log_time, stamp, frame, force, torque))
            pose = Pose(Header(Time(*divmod(stamp, 10**9)), "inertial"),
                        store.types["geometry_msgs/msg/Pose"](
                            store.types["geometry_msgs/msg/Point"](0.0, 0.0, 0.0),
                            store.types["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0)))
            writer.write(conns["/pose"], log_time + 1, store.serialize_cdr(pose, POSE_STAMPED))
    return sorted(expected, key=lambda r: r.log_time_ns)


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3],
                         ids=["mcap", "sqlite3"])
def test_reads_wrench_commands_of_a_recorded_bag(tmp_path, storage):
    bag = tmp_path / "recorded"
    expected = write_recorded_fixture(bag, storage)
    assert bags.list_topics(bag) == {"/sat/wrench": WRENCH_STAMPED, "/pose": POSE_STAMPED,
                                      "/sat/wrench_aux": WRENCH_STAMPED}
    records = bags.read_wrench_commands(bag)
    assert records == expected
    assert [r.log_time_ns for r in records] == sorted(r.log_time_ns for r in records)
    only = bags.read_wrench_commands(bag, ["sat/wrench_aux"])
    assert only == [r for r in expected if r.topic == "/sat/wrench_aux"] and only
    poses = list(bags.read_messages(bag, ["/pose"]))
    assert len(poses) == 20
    assert all(m.msgtype == POSE_STAMPED and m.msg.pose.orientation.w == 1.0 for m in poses)


def test_reads_a_plain_mcap_file_written_by_mcap_ros2(tmp_path):
    """A .mcap file without metadata.yaml, written by mcap-ros2-support from dicts."""
    from mcap_ros2.writer import Writer as McapRos2Writer

    path = tmp_path / "commands.mcap"
    expected = []
    with open(path, "wb") as fh:
        writer = McapRos2Writer(fh)
        schema = writer.register_msgdef(WRENCH_STAMPED,
                                        bags.message_definition(WRENCH_STAMPED))
        for k in range(5):
            log_time, stamp = T0 + 10 * k, T0 + 10 * k - 3
            writer.write_message(
                topic="/cmd", schema=schema, log_time=log_time, publish_time=log_time,
                message={"header": {"stamp": {"sec": stamp // 10**9,
                                              "nanosec": stamp % 10**9},
                                    "frame_id": f"p{k}"},
                         "wrench": {"force": {"x": 1.0 * k, "y": 2.0, "z": 3.0},
                                    "torque": {"x": -1.0, "y": 0.0, "z": 0.5 * k}}})
            expected.append(WrenchRecord("/cmd", log_time, stamp, f"p{k}", (1.0 * k, 2.0, 3.0),
                                         (-1.0, 0.0, 0.5 * k)))
        writer.finish()
    assert bags.read_wrench_commands(path) == expected


# --- broken bags: one clear BagError ------------------------------------------------------------

def good_bag(path: Path) -> Path:
    with BagWriter(path) as w:
        for k in range(2000):
            w.write_wrench("wrench", T0 + k * 10**6, "thruster_yaw_pos", (1.0, 0.0, 0.0),
                           (0.0, 0.0, 0.0))
            w.write_pose("pose", T0 + k * 10**6, "inertial", (0.0, 0.0, 0.0, 1.0))
    return path


def truncate(bag: Path) -> None:
    f = bag / f"{bag.name}_0.mcap"
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])


def garbage(bag: Path) -> None:
    (bag / f"{bag.name}_0.mcap").write_bytes(bytes(range(256)) * 64)


def flip_chunk_bytes(bag: Path) -> None:
    f = bag / f"{bag.name}_0.mcap"
    data = bytearray(f.read_bytes())
    middle = len(data) // 2  # inside the one chunk: 400 kB of messages
    for i in range(middle, middle + 100):
        data[i] ^= 0xFF
    f.write_bytes(bytes(data))


CORRUPTIONS = {
    "missing": (lambda bag: None, "does not exist"),
    "empty directory": (lambda bag: bag.mkdir(), "empty"),
    "no metadata.yaml": (lambda bag: (good_bag(bag) / "metadata.yaml").unlink(),
                         "no metadata.yaml"),
    "truncated mcap": (lambda bag: truncate(good_bag(bag)), "corrupt"),
    "garbage mcap": (lambda bag: garbage(good_bag(bag)), "corrupt"),
    "corrupt chunk": (lambda bag: flip_chunk_bytes(good_bag(bag)), "corrupt"),
    "mcap file removed": (lambda bag: (good_bag(bag) / f"{bag.name}_0.mcap").unlink(),
                          "missing"),
    "garbage metadata.yaml": (
        lambda bag: (good_bag(bag) / "metadata.yaml").write_text("{{{ not: yaml"), "YAML"),
    "metadata.yaml of something else": (
        lambda bag: (good_bag(bag) / "metadata.yaml").write_text("answer: 42\n"),
        "rosbag2_bagfile_information"),
}


@pytest.mark.parametrize("case", list(CORRUPTIONS))
def test_broken_bags_give_one_clear_error(tmp_path, case):
    bag = tmp_path / "bag"
    damage, words = CORRUPTIONS[case]
    damage(bag)
    for read in (bags.read_wrench_commands, lambda p: list(bags.read_messages(p)),
                 bags.list_topics):
        if case == "corrupt chunk" and read is bags.list_topics:
            continue  # the metadata is intact: the damage shows when messages are read
        with pytest.raises(BagError) as info:
            read(bag)
        exc = info.value
        assert type(exc) is BagError
        assert exc.__cause__ is None, "a library error is chained"
        assert exc.__context__ is None or exc.__suppress_context__, "a library error leaks"
        message = str(exc)
        assert "\n" not in message
        assert message.startswith(str(bag)), message
        assert words in message, message


def test_bag_without_wrench_topics(tmp_path):
    bag = tmp_path / "poses"
    with BagWriter(bag) as w:
        w.write_pose("pose", T0, "inertial", (0.0, 0.0, 0.0, 1.0))
    with pytest.raises(BagError, match=r"no geometry_msgs/msg/WrenchStamped topic .*"
                                       r"/pose \(geometry_msgs/msg/PoseStamped\)"):
        bags.read_wrench_commands(bag)
    with pytest.raises(BagError, match="topic /pose is geometry_msgs/msg/PoseStamped"):
        bags.read_wrench_commands(bag, ["pose"])
    with pytest.raises(BagError, match="no topic /wrench in the bag"):
        bags.read_wrench_commands(bag, ["wrench"])


def test_bench_script_runs():
    import subprocess

    bench = Path(__file__).resolve().parents[1] / "bench" / "bag_write.py"
    run = subprocess.run([sys.executable, str(bench), "--quick"], capture_output=True,
                         text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stderr
    assert "BagWriter.write_pose" in run.stdout and "baseline" in run.stdout, run.stdout
