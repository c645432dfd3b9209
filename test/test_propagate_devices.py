"""propagate with devices (issue 12): wheel commands from schedules and bags, every device
output in the bag and the CSV, against the Simulator driven directly."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from sim_helpers import assert_refused_before_running, issue12_microsat, read_csv, same_quat

from sdf_rotation_ros import offline
from sdf_rotation_ros.bags import BagWriter, cdr, list_topics, read_messages
from sdf_rotation_ros.simulator import ImuReading, Simulator
from sdf_rotation_ros.tools import propagate

REPO = Path(__file__).resolve().parent.parent
# config/microsat.yaml as issue 12 made it (test_propagate_magnetics.py and
# test_config_files.py cover issue 22's devices)
MICROSAT = issue12_microsat()
DURATION = 2.0
NS = 1_000_000_000

YAML_SCHEDULE = """\
- {t: 0.0, wheels: {rw_a: 0.001, rw_b: -0.0005}}
- {t: 0.5, frame_id: body, torque: [0.0, 0.0, 0.01]}
- {t: 0.75, wheels: {rw_c: 0.0015, rw_a: -0.002}, topic: wheels/command}
- {t: 1.2, wheels: {rw_d: 0.003}}
"""
# the same commands as CSV rows: one wheel a row, both kinds in one file
CSV_SCHEDULE = """\
t,frame_id,fx,fy,fz,tx,ty,tz,wheel,effort
0.0,,,,,,,,rw_a,0.001
0.0,,,,,,,,rw_b,-0.0005
0.5,body,0,0,0,0,0,0.01,,
0.75,,,,,,,,rw_c,0.0015
0.75,,,,,,,,rw_a,-0.002
1.2,,,,,,,,rw_d,0.003
"""
WHEEL_CMDS = [(0, ("rw_a", "rw_b"), (0.001, -0.0005)),
              (750_000_000, ("rw_c", "rw_a"), (0.0015, -0.002)),
              (1_200_000_000, ("rw_d",), (0.003,))]
WRENCH_CMDS = [(500_000_000, "body", (0.0, 0.0, 0.0), (0.0, 0.0, 0.01))]


def config():
    return propagate.load_config(str(MICROSAT))


def drive_directly(duration_s: float = DURATION):
    """The Simulator stepped to each command's time by hand, the command given there (stamp
    = its time, as propagate does): samples and readings of the whole run."""
    cfg = config()
    sim = Simulator(cfg)
    sim.start(0)
    events = sorted([(t, 1, (names, efforts)) for t, names, efforts in WHEEL_CMDS]
                    + [(t, 0, (frame, f, tau)) for t, frame, f, tau in WRENCH_CMDS],
                    key=lambda e: e[0])
    total = round(duration_s * NS) // cfg.step_ns
    samples, readings = [], []
    done = 0
    for t, kind, args in events:
        n = -((sim.time_ns - t) // cfg.step_ns)
        if n > 0:
            samples += sim.step(n)
            readings += sim.take_readings()
            done += n
        if kind:
            assert sim.wheel_command(t, "wheels/command", *args, stamp_ns=t) is None
        else:
            assert sim.command(t, "wrench", *args, stamp_ns=t) is None
    samples += sim.step(total - done)
    readings += sim.take_readings()
    return cfg, sim, samples, readings


def run_main(tmp_path: Path, commands: Path, *extra: str) -> int:
    return propagate.main(["--params-file", str(MICROSAT), "--commands", str(commands),
                           "--duration", str(DURATION), "--quiet", *extra])


@pytest.fixture(scope="module")
def direct():
    return drive_directly()


@pytest.fixture(scope="module")
def outputs(tmp_path_factory, direct):
    """One propagate run of the YAML schedule with --output and --csv."""
    tmp = tmp_path_factory.mktemp("devices")
    sched = tmp / "s.yaml"
    sched.write_text(YAML_SCHEDULE)
    bag, csv = tmp / "bag", tmp / "out.csv"
    assert run_main(tmp, sched, "--output", str(bag), "--csv", str(csv)) == 0
    return tmp, bag, csv


# -- wheel commands in schedules ------------------------------------------------------------
def test_a_schedule_with_wheel_rows_ends_bit_identical_to_the_simulator_driven_directly(
        tmp_path, direct):
    cfg, sim, _, _ = direct
    sched = tmp_path / "s.yaml"
    sched.write_text(YAML_SCHEDULE)
    wrenches, wheels, what = propagate.load_commands(str(sched), None, cfg)
    assert len(wrenches) == 1 and len(wheels) == 3, what
    summary = offline.run(cfg, wrenches, DURATION, wheel_commands=wheels)
    assert (summary.q_NB, summary.omega_B) == sim.state()
    assert summary.wheel_commands_accepted == 3 and summary.commands_accepted == 1
    assert summary.steps == round(DURATION * 1000)


@pytest.mark.parametrize("fmt", ["yaml", "csv"])
def test_yaml_and_csv_wheel_rows_give_the_simulators_publications(tmp_path, direct, fmt):
    _, _, samples, _ = direct
    sched = tmp_path / f"s.{fmt}"
    sched.write_text(YAML_SCHEDULE if fmt == "yaml" else CSV_SCHEDULE)
    out = tmp_path / "out.csv"
    assert run_main(tmp_path, sched, "--csv", str(out)) == 0
    _, rows = read_csv(out)
    assert len(rows) == len(samples)
    for row, s in zip(rows, samples, strict=True):
        assert row[0] == s.stamp_ns / 1e9
        assert same_quat(row[1:5], s.q_NB) and tuple(row[5:8]) == s.omega_B
        assert same_quat(row[8:12], s.q_LB)
        w = s.wheels
        assert row[12:] == [v for i in range(4)
                            for v in (w.angle_rad[i], w.speed_rad_s[i], w.torque_Nm[i])]


@pytest.mark.parametrize(("name", "text", "line", "words"), [
    ("s.yaml", "- {t: 0.0, wheels: {rw_a: 0.001}}\n- {t: 1.0, wheels: {rw_z: 0.001}}\n", 2,
     ["unknown_wheel", "rw_z"]),
    ("s.yaml", "- {t: 0.0, wheels: {rw_a: .nan}}\n", 1, ["not finite"]),
    ("s.yaml", "- {t: 0.0, wheels: {rw_a: 0.1}, frame_id: body}\n", 1, ["takes no frame_id"]),
    ("s.yaml", "- {t: 0.0, wheels: {}}\n", 1, ["wheels must be a mapping"]),
    ("s.yaml", "- {t: 0.0, wheels: {rw_a: fast}}\n", 1, ["must be a number"]),
    ("s.csv", "t,wheel,effort\n0.0,rw_a,0.001\n0.5,rw_q,0.001\n", 3, ["unknown_wheel"]),
    ("s.csv", "t,wheel,effort\n0.0,rw_a,inf\n", 2, ["effort is not finite"]),
    ("s.csv", "t,wheel,effort\n0.0,rw_a,\n", 2, ["effort is empty"]),
    ("s.csv", "t,frame_id,fx,fy,fz,tx,ty,tz,wheel,effort\n0.0,body,1,0,0,0,0,0,rw_a,0.1\n", 2,
     ["wrench cells"]),
    ("s.csv", "t,frame_id,fx,fy,fz,tx,ty,tz,wheel,effort\n0.0,body,1,0,0,0,0,0,,0.1\n", 2,
     ["has an effort"]),
    ("s.csv", "t,wheel\n0.0,rw_a\n", 1, ["missing column effort"]),
])
def test_a_bad_wheel_row_is_refused_before_running_naming_file_and_line(
        tmp_path, capsys, name, text, line, words):
    sched = tmp_path / name
    sched.write_text(text)
    out = tmp_path / "out.csv"
    assert run_main(tmp_path, sched, "--csv", str(out)) == 2
    assert_refused_before_running(capsys, sched, line, words, out)


def test_a_wheel_row_without_wheels_is_refused(tmp_path, capsys):
    sched = tmp_path / "s.yaml"
    sched.write_text("- {t: 0.0, wheels: {rw_a: 0.001}}\n")
    assert propagate.main(["--commands", str(sched), "--duration", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{sched}:1:" in err and "unknown_wheel" in err


# -- the bag --------------------------------------------------------------------------------
def stamp(m) -> int:
    return m.header.stamp.sec * NS + m.header.stamp.nanosec


def test_the_bag_has_each_device_topic_with_the_live_type_qos_and_count(outputs, direct):
    cfg, _, samples, readings = direct
    _, bag, _ = outputs
    imu, tracker = cfg.imus[0].name, cfg.star_trackers[0].name
    assert list_topics(bag) == {
        "/pose": cdr.POSE_STAMPED, "/twist": cdr.TWIST_STAMPED,
        "/net_wrench": cdr.WRENCH_STAMPED, "/attitude_lvlh": cdr.POSE_STAMPED,
        "/wheels/state": cdr.JOINT_STATE, f"/{imu}": cdr.IMU,
        f"/{tracker}": cdr.POSE_WITH_COVARIANCE_STAMPED, "/tf": cdr.TF_MESSAGE,
        "/tf_static": cdr.TF_MESSAGE}
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    counts = {name: t["message_count"] for name, t in topics.items()}
    publications = round(DURATION * cfg.publish_rate) + 1  # t = 0 … DURATION
    assert len(samples) == publications
    for name in ("/pose", "/attitude_lvlh", "/wheels/state", "/tf"):
        assert counts[name] == publications, name
    assert counts["/tf_static"] == 1
    imu_rate = 1e9 / (cfg.imu_steps[0] * cfg.step_ns)
    assert imu_rate == 200.0
    assert counts[f"/{imu}"] == round(DURATION * imu_rate) + 1
    assert counts[f"/{tracker}"] == sum(1 for r in readings if r.name == tracker) > 0

    def qos(name):
        q = topics[name]["topic_metadata"]["offered_qos_profiles"]
        q = yaml.safe_load(q) if isinstance(q, str) else q
        return [(p["history"], p["depth"], p["reliability"], p["durability"]) for p in q]

    for name in ("/attitude_lvlh", "/wheels/state", f"/{imu}", f"/{tracker}"):
        assert qos(name) == [("keep_last", 10, "reliable", "volatile")], name
    assert qos("/tf") == [("keep_last", 100, "reliable", "volatile")]
    assert qos("/tf_static") == [("keep_last", 1, "reliable", "transient_local")]  # latched


def test_the_bags_device_messages_are_the_simulators_outputs(outputs, direct):
    cfg, _, samples, readings = direct
    _, bag, _ = outputs
    msgs: dict[str, list] = {}
    for m in read_messages(bag):
        msgs.setdefault(m.topic, []).append(m)
    for s, m in zip(samples, msgs["/attitude_lvlh"], strict=True):
        o = m.msg.pose.orientation
        assert m.log_time_ns == stamp(m.msg) == s.stamp_ns
        assert (o.w, o.x, o.y, o.z) == s.q_LB and m.msg.header.frame_id == "body_lvlh"
    for s, m in zip(samples, msgs["/wheels/state"], strict=True):
        j = m.msg
        assert stamp(j) == s.stamp_ns and list(j.name) == list(cfg.wheel_names)
        assert (tuple(j.position), tuple(j.velocity), tuple(j.effort)) == (
            s.wheels.angle_rad, s.wheels.speed_rad_s, s.wheels.torque_Nm)
    for s, m in zip(samples, msgs["/tf"], strict=True):
        body, lvlh = m.msg.transforms
        assert (body.header.frame_id, body.child_frame_id) == ("inertial", "body")
        assert (lvlh.header.frame_id, lvlh.child_frame_id) == ("inertial", "body_lvlh")
        r = body.transform.rotation
        assert stamp(body) == stamp(lvlh) == s.stamp_ns and (r.w, r.x, r.y, r.z) == s.q_NB
    (static,) = msgs["/tf_static"]
    assert [t.child_frame_id for t in static.msg.transforms] == [
        *(s.name for s in cfg.imus), *(s.name for s in cfg.star_trackers), *cfg.wheel_names]
    by_sensor: dict[str, list] = {}
    for r in readings:
        by_sensor.setdefault(r.name, []).append(r)
    for name, rs in by_sensor.items():
        for r, m in zip(rs, msgs[f"/{name}"], strict=True):
            assert stamp(m.msg) == r.stamp_ns == m.log_time_ns
            if isinstance(r, ImuReading):
                a, b = m.msg.angular_velocity, m.msg.linear_acceleration
                assert (a.x, a.y, a.z) == r.rate_M and (b.x, b.y, b.z) == r.accel_M
                assert m.msg.header.frame_id == name
                assert m.msg.orientation_covariance[0] == -1.0
            else:
                o = m.msg.pose.pose.orientation
                assert (o.w, o.x, o.y, o.z) == r.q_NB
                c = m.msg.pose.covariance
                assert [[c[21 + 6 * i + j] for j in range(3)] for i in range(3)] == [
                    list(row) for row in r.covariance_N]
                assert m.msg.header.frame_id == "inertial"


def test_device_cdr_is_what_the_live_node_serializes():
    """The packed CDR deserializes (rclpy) to the messages ros/outputs.py publishes."""
    rclpy_serialization = pytest.importorskip("rclpy.serialization")
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage

    from sdf_rotation_ros.ros import messages

    def same(msg, data):
        assert rclpy_serialization.deserialize_message(data, type(msg)) == msg
        assert len(data) == len(rclpy_serialization.serialize_message(msg))

    js = JointState()
    js.name = ["rw_a", "rw_bb", "c"]
    messages.fill_joint_state(js, 1_500_000_001, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0],
                              [7.0, 8.0, 9.0])
    same(js, cdr.JointStatePacker(js.name).pack(1_500_000_001, [1.0, 2.0, 3.0],
                                                 [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]))
    imu = messages.make_imu("imu0", 0.1, 0.2)
    messages.fill_imu(imu, 3, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0))
    same(imu, cdr.ImuPacker("imu0", 0.1, 0.2).pack(3, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0)))
    p = PoseWithCovarianceStamped()
    p.header.frame_id = "inertial"
    cov = ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0))
    q = (0.5, 0.5, -0.5, 0.5)
    messages.fill_attitude_with_covariance(p, 7, q, cov)
    assert cdr.UNKNOWN_POSITION_VARIANCE == messages.UNKNOWN_POSITION_VARIANCE
    same(p, cdr.AttitudeCovariancePacker("inertial").pack(7, q, cov))
    tf = TFMessage(transforms=[messages.make_transform("inertial", "body", 5, q),
                               messages.make_transform("body", "st1", 0, (1.0, 0.0, 0.0, 0.0),
                                                       (1.0, 2.0, 3.0))])
    same(tf, cdr.TfPacker([("inertial", "body"), ("body", "st1")]).pack(
        [5, 0], [q, (1.0, 0.0, 0.0, 0.0)], [(0.0, 0.0, 0.0), (1.0, 2.0, 3.0)]))


# -- the CSV --------------------------------------------------------------------------------
def test_the_csv_has_lvlh_and_wheel_columns_and_a_file_per_sensor(outputs, direct):
    cfg, _, samples, readings = direct
    _, _, csv = outputs
    header, rows = read_csv(csv)
    assert header == ["t", "qw", "qx", "qy", "qz", "wx", "wy", "wz",
                      "lvlh_qw", "lvlh_qx", "lvlh_qy", "lvlh_qz",
                      *(f"{n}_{c}" for n in cfg.wheel_names for c in ("angle", "speed",
                                                                       "torque"))]
    assert len(rows) == len(samples)
    imu, tracker = cfg.imus[0].name, cfg.star_trackers[0].name
    h, imu_rows = read_csv(Path(f"{csv}.{imu}.csv"))
    assert h == ["t", "gx", "gy", "gz", "ax", "ay", "az"]
    imu_readings = [r for r in readings if r.name == imu]
    assert [tuple(r[1:]) for r in imu_rows] == [(*r.rate_M, *r.accel_M) for r in imu_readings]
    assert [r[0] for r in imu_rows] == [r.stamp_ns / 1e9 for r in imu_readings]
    h, st_rows = read_csv(Path(f"{csv}.{tracker}.csv"))
    assert h == ["t", "qw", "qx", "qy", "qz", "cxx", "cxy", "cxz", "cyy", "cyz", "czz"]
    st = [r for r in readings if r.name == tracker]
    assert [tuple(r[1:5]) for r in st_rows] == [r.q_NB for r in st]
    assert all(math.isclose(r[5], s.covariance_N[0][0]) for r, s in zip(st_rows, st,
                                                                         strict=True))


def test_a_sensor_csv_that_exists_is_refused_without_overwrite(tmp_path, capsys):
    sched = tmp_path / "s.yaml"
    sched.write_text(YAML_SCHEDULE)
    csv = tmp_path / "out.csv"
    (tmp_path / "out.csv.imu.csv").write_text("mine\n")
    assert run_main(tmp_path, sched, "--csv", str(csv)) == 2
    assert "out.csv.imu.csv exists" in capsys.readouterr().err
    assert (tmp_path / "out.csv.imu.csv").read_text() == "mine\n" and not csv.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv.imu.csv", "s.yaml"]


# -- replay from a bag ------------------------------------------------------------------------
def test_a_bag_of_wheels_command_replays_to_the_schedules_result(tmp_path, outputs):
    """wheels/command JointState (and wrench WrenchStamped) by header.stamp, as recorded
    live, give the same run as the schedule."""
    from sensor_msgs.msg import JointState

    from sdf_rotation_ros.ros import messages

    bag = tmp_path / "commands"
    with BagWriter(bag) as w:
        w.add_topic("wheels/command", cdr.JOINT_STATE)
        w.add_topic("wrench", cdr.WRENCH_STAMPED)
        for t, names, efforts in WHEEL_CMDS:
            msg = JointState()
            msg.header.stamp = messages.ns_to_stamp(t)
            msg.name, msg.effort = list(names), list(efforts)
            w.write("wheels/command", t + 1000, msg)  # received a little later
        for t, frame, f, tau in WRENCH_CMDS:
            w.write_wrench("wrench", t, frame, f, tau, log_time_ns=t + 1000)
    out = tmp_path / "replay.csv"
    assert run_main(tmp_path, bag, "--csv", str(out), "--start-time", "0") == 0
    _, _, csv = outputs
    assert out.read_text() == csv.read_text()
    assert Path(f"{out}.imu.csv").read_text() == Path(f"{csv}.imu.csv").read_text()


def test_a_bag_of_wheel_commands_only_replays(tmp_path, capsys):
    from sensor_msgs.msg import JointState

    from sdf_rotation_ros.ros import messages

    bag = tmp_path / "commands"
    with BagWriter(bag) as w:
        w.add_topic("wheels/command", cdr.JOINT_STATE)
        msg = JointState()
        msg.header.stamp = messages.ns_to_stamp(0)
        msg.name, msg.effort = ["rw_a"], [0.001]
        w.write("wheels/command", 0, msg)
    assert propagate.main(["--params-file", str(MICROSAT), "--commands", str(bag),
                           "--duration", "0.5", "--start-time", "0"]) == 0
    out = capsys.readouterr()
    assert "1 wheel commands from ['/wheels/command']" in out.err
    assert "wheel commands accepted: 1" in out.out


@pytest.mark.parametrize("pose_first", [True, False])
def test_a_bags_grid_starts_at_its_first_pose_whatever_comes_before(tmp_path, pose_first):
    """Without --start-time a bag's run starts at its first PoseStamped's stamp, read by
    the package's CDR parser: a wheels/command JointState as rclpy serializes it (empty
    position/velocity, which rosbags refuses) logged before that pose does not matter
    (before: "corrupt or unreadable bag ... CDR message size mismatch", exit 2)."""
    from sensor_msgs.msg import JointState

    from sdf_rotation_ros.ros import messages

    t0 = 2 * NS  # the live run's grid origin: its first pose's stamp
    bag = tmp_path / "live"
    with BagWriter(bag) as w:
        w.add_topic("wheels/command", cdr.JOINT_STATE)
        if pose_first:
            w.write_pose("pose", t0, "inertial", (0.0, 0.0, 0.0, 1.0))
        for t, names, efforts in WHEEL_CMDS:
            msg = JointState()
            msg.header.stamp = messages.ns_to_stamp(t0 + t)
            msg.name, msg.effort = list(names), list(efforts)
            # not pose_first: the first one logged a second before the node's first pose
            early = t == 0 and not pose_first
            w.write("wheels/command", t0 + t + (-NS if early else 1), msg)
        if not pose_first:
            w.write_pose("pose", t0, "inertial", (0.0, 0.0, 0.0, 1.0), log_time_ns=t0 + 1)
    out, ref = tmp_path / "out.csv", tmp_path / "ref.csv"
    assert run_main(tmp_path, bag, "--csv", str(out)) == 0
    # the same bag with the start given explicitly: the grid origin is the pose's stamp
    assert run_main(tmp_path, bag, "--csv", str(ref), "--start-time", "2") == 0
    assert out.read_text() == ref.read_text()
    # (which another start would not give: the CSV's t counts from the start)
    zero = tmp_path / "zero.csv"
    assert run_main(tmp_path, bag, "--csv", str(zero), "--start-time", "0") == 0
    assert read_csv(zero)[1] != read_csv(out)[1]


def test_the_tf_fast_path_packs_as_the_general_one():
    q1, q2 = (0.5, 0.5, -0.5, 0.5), (0.0, 1.0, 0.0, 0.0)
    one = cdr.TfPacker([("inertial", "body")])
    assert one.pack_rotations(7, q1) == one.pack([7], [q1], [(0.0, 0.0, 0.0)])
    two = cdr.TfPacker([("inertial", "body"), ("inertial", "body_lvlh")])
    assert two.pack_rotations(7, q1, q2) == two.pack([7, 7], [q1, q2], [(0.0,) * 3] * 2)
