"""record over loopback DDS: the real attitude_sim, a publisher that appears after record
started, a crash of the recorded node; the bag is then read with rosbags (independent of
the writer, and it re-checks every type hash against the stored definition)."""

from __future__ import annotations

import itertools
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rosbags.highlevel import AnyReader

from sdf_rotation_ros import bags
from sdf_rotation_ros.ros.messages import stamp_to_ns

from bag_helpers import INF, rosidl_hash
from ros_helpers import Probe, SimProcess, init_rclpy, start_sim

RECORD = Path(sys.executable).with_name("record")
PUBLISH_HZ = 50.0
PERIOD_NS = 20_000_000
NS = "/rec"


class RecordProcess(SimProcess):
    """``record`` in a subprocess; stop() signals it and fails if it has to kill it."""

    def __init__(self, args: list[str], log: Path, cwd: Path) -> None:
        super().__init__(args, log, executable=RECORD, cwd=cwd)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        return super().stop(timeout=timeout, sig=sig)


def wait_until(probe: Probe, predicate: Callable[[], bool], timeout: float, what: str,
               rec: RecordProcess) -> None:
    def ready() -> bool:
        if rec.proc.poll() is not None:
            raise AssertionError(f"record exited {rec.proc.returncode}:\n{rec.output()}")
        return predicate()
    probe.wait_for(ready, timeout, what)


def test_records_attitude_sim_and_a_late_publisher(tmp_path):
    init_rclpy()
    sim = start_sim(tmp_path, extra=["-p", f"publish_rate:={PUBLISH_HZ}", "-r", f"__ns:={NS}"])
    bag = tmp_path / "bag"
    rec = RecordProcess(["--output", str(bag), "--namespace", NS], tmp_path / "record.log",
                        cwd=tmp_path)
    probe = Probe("record_probe", sim_namespace=NS)
    sent = []
    try:
        probe.wait_for_state(sim, count=5)
        for topic in (f"{NS}/pose", f"{NS}/twist", "/diagnostics"):
            wait_until(probe, lambda t=topic: f"subscribed to {t} " in rec.output(), 30.0,
                       f"record to subscribe to {topic}", rec)
        assert not bag.exists(), "the bag must appear under its name only when closed"
        assert f"subscribed to {NS}/wrench" not in rec.output()  # no publisher yet

        # A publisher that appears after record started: record must pick it up.
        pub = probe.create_publisher(WrenchStamped, f"{NS}/wrench", 10)
        wait_until(probe, lambda: pub.get_subscription_count() >= 2, 30.0,
                   "attitude_sim and record to subscribe to the new wrench publisher", rec)
        for k in range(8):
            msg = WrenchStamped()
            msg.header.stamp = probe.get_clock().now().to_msg()
            msg.header.frame_id = "thruster_yaw_pos" if k % 2 else "body"
            msg.wrench.force.x = 0.25 * k
            msg.wrench.torque.z = -0.5 * k
            pub.publish(msg)
            sent.append((stamp_to_ns(msg.header.stamp), msg.header.frame_id, (0.25 * k, 0.0, 0.0),
                         (0.0, 0.0, -0.5 * k)))
            probe.spin_for(0.02)
        # Enough poses for a /diagnostics message and for record to take the commands.
        probe.clear()
        wait_until(probe, lambda: len(probe.poses) >= 75, 30.0, "75 more poses", rec)
        # The recorded node crashes: the bag must stay valid.
        sim.proc.kill()
        sim.proc.wait(10)
        # record goes on after the crash. Stopped within a second of it, it could fault in
        # Fast DDS: a peer killed in the middle of a shared-memory write leaves the
        # receiving port locked, the port's listener thread rebuilds it after its lock
        # timeout, and participant deletion racing that rebuild touches the old, unmapped
        # port (3 of 79 runs stopped 0.2 s after the kill, 0 of 71 after 3 s).
        probe.spin_for(3.0)
        code = rec.stop(signal.SIGINT)
    finally:
        probe.destroy_node()
        if rec.proc.poll() is None:
            rec.stop()
        sim.stop()
    out = rec.output()
    assert code == 0, out
    wrote = re.search(r"\[record\] wrote (\d+) messages", out)
    assert wrote, out
    assert "Traceback" not in out, out
    assert bag.is_dir() and not list(tmp_path.glob(".bag.partial-*")), out
    assert sorted(p.name for p in bag.iterdir()) == ["bag_0.mcap", "metadata.yaml"]

    types = {f"{NS}/pose": bags.POSE_STAMPED, f"{NS}/twist": bags.TWIST_STAMPED,
             "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
             f"{NS}/wrench": bags.WRENCH_STAMPED,
             "/tf": "tf2_msgs/msg/TFMessage"}  # publish_tf: true by default (issue 12)
    net_wrench = f"{NS}/net_wrench"  # once attitude_sim publishes it
    faults = f"{NS}/faults"  # the same (latched: once the simulation starts)
    poses, twists, diagnostics = [], [], []
    with AnyReader([bag]) as reader:  # refuses the bag if a stored hash mismatches
        recorded = {c.topic: c.msgtype for c in reader.connections}
        assert recorded.items() >= types.items()
        assert set(recorded) - set(types) <= {net_wrench, faults}
        if net_wrench in recorded:
            types[net_wrench] = bags.WRENCH_STAMPED
        if faults in recorded:
            types[faults] = "diagnostic_msgs/msg/DiagnosticArray"
        assert recorded == types
        assert {c.topic: c.digest for c in reader.connections} == {
            t: rosidl_hash(ty) for t, ty in types.items()}
        counts = dict.fromkeys(types, 0)
        for conn, log_time, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] += 1
            if conn.topic == f"{NS}/pose":
                poses.append((stamp_to_ns(msg.header.stamp), log_time))
                assert msg.header.frame_id == "inertial"
            elif conn.topic == f"{NS}/twist":
                twists.append(stamp_to_ns(msg.header.stamp))
            elif conn.topic == "/diagnostics":
                diagnostics.append(msg)

    # Pose stamps: one publish period apart. A publication lost to a machine stall (the
    # publisher keeps 10) would show as a gap of whole periods; allow a rare one.
    stamps = [s for s, _ in poses]
    assert len(stamps) >= 75
    assert all((s - stamps[0]) % PERIOD_NS == 0 for s in stamps), "stamps off the grid"
    steps = [(b - a) // PERIOD_NS for a, b in itertools.pairwise(stamps)]
    assert min(steps) == 1, f"stamps not increasing period by period: {set(steps)}"
    missing = sum(d - 1 for d in steps)
    # A catch-up burst after a stall publishes its newest 10 and counts the rest (README
    # "Diagnostics"); those are not the recorder's losses.
    dropped = int({kv.key: kv.value for kv in diagnostics[-1].status[0].values}
                  ["dropped_publications"])
    assert missing - dropped <= 0.02 * len(stamps), \
        f"{missing} publications missing in {len(stamps)}, {dropped} dropped by the node"
    print(f"recorded {len(stamps)} poses, {missing} missing, {dropped} dropped by the node")
    # Log time = receipt time on the same clock: after the stamp, and not long after.
    assert all(0 <= log - s < 2_000_000_000 for s, log in poses)
    assert len(set(twists) & set(stamps)) >= 0.95 * len(stamps)
    assert diagnostics and diagnostics[-1].status[0].name == "attitude_sim: simulation"

    # The late publisher's commands, all of them, in order, with their stamps and values.
    records = bags.read_wrench_commands(bag, [f"{NS}/wrench"])
    assert [(r.stamp_ns, r.frame_id, r.force, r.torque) for r in records] == sent
    assert all(r.topic == f"{NS}/wrench" for r in records)

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["bag_0.mcap"]
    assert meta["message_count"] == sum(counts.values()) == int(wrote.group(1))
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert {k: v["message_count"] for k, v in topics.items()} == counts
    # What Fast DDS reports for attitude_sim's publishers (reliable, volatile; history is
    # not part of discovery), stored as rosbag2 Jazzy stores it.
    assert topics[f"{NS}/pose"]["topic_metadata"]["offered_qos_profiles"] == [{
        "history": "unknown", "depth": 0, "reliability": "reliable",
        "durability": "volatile", "deadline": INF, "lifespan": INF,
        "liveliness": "automatic", "liveliness_lease_duration": INF,
        "avoid_ros_namespace_conventions": False}]
    if net_wrench in types:  # transient local: record must have asked for it too
        (offered,) = topics[net_wrench]["topic_metadata"]["offered_qos_profiles"]
        assert offered["durability"] == "transient_local"
        nets = bags.read_wrench_commands(bag, [net_wrench])
        assert nets and all(r.frame_id for r in nets)
    if faults in types:  # latched too
        (offered,) = topics[faults]["topic_metadata"]["offered_qos_profiles"]
        assert offered["durability"] == "transient_local"


def test_sigterm_and_the_default_bag_name(tmp_path):
    init_rclpy()
    rec = RecordProcess(["--topics", "chatter", "--namespace", "/t2"], tmp_path / "rec.log",
                        cwd=tmp_path)
    probe = Probe("record_probe_2")
    try:
        pub = probe.create_publisher(PoseStamped, "/t2/chatter", 10)
        wait_until(probe, lambda: pub.get_subscription_count() >= 1, 30.0,
                   "record to subscribe to /t2/chatter", rec)
        for k in range(10):
            msg = PoseStamped()
            msg.header.frame_id = f"f{k}"
            msg.pose.orientation.w = 1.0
            pub.publish(msg)
            probe.spin_for(0.05)
        probe.spin_for(0.5)
        code = rec.stop(signal.SIGTERM)
    finally:
        probe.destroy_node()
        if rec.proc.poll() is None:
            rec.stop()
    out = rec.output()
    assert code == 0, out
    assert "Traceback" not in out, out
    (bag,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    assert re.fullmatch(r"rosbag2_\d{4}_\d{2}_\d{2}-\d{2}_\d{2}_\d{2}", bag.name), bag.name
    assert sorted(p.name for p in bag.iterdir()) == sorted([f"{bag.name}_0.mcap",
                                                           "metadata.yaml"])
    msgs = list(bags.read_messages(bag))
    assert 1 <= len(msgs) <= 10
    assert [m.msg.header.frame_id for m in msgs] == [f"f{k}" for k in range(10)][-len(msgs):]


def test_start_up_errors_exit_2(tmp_path):
    existing = tmp_path / "taken"
    existing.mkdir()
    for args, words in ((["--output", str(existing)], "already exists"),
                        (["--topics", "bad name!"], "invalid topic name")):
        started = time.monotonic()
        run = subprocess.run([str(RECORD), *args], check=False, capture_output=True, text=True,
                             timeout=60, cwd=tmp_path)
        assert run.returncode == 2, run.stderr
        lines = run.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], run.stderr
        print(f"record {args}: exit 2 in {time.monotonic() - started:.1f} s")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def _with_file_size_limit(size: int, argv: list[str]) -> list[str]:
    """``argv`` run with writes past ``size`` bytes failing with EFBIG (SIGXFSZ ignored), as
    writes to a full disk fail with ENOSPC; portable, no root or tmpfs needed. Set by a
    Python that then execs ``argv`` (limits and an ignored signal survive exec), not in a
    preexec_fn: this process has DDS threads."""
    code = ("import os, resource, signal, sys; "
            f"resource.setrlimit(resource.RLIMIT_FSIZE, ({size}, {size})); "
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN); os.execv(sys.argv[1], sys.argv[1:])")
    return [sys.executable, "-c", code, *argv]


class StatePublisher:
    """Pose and twist pairs on ``NS/pose`` and ``NS/twist``, stamps k ms, twist.z = k/1000."""

    def __init__(self, probe: Probe, topic_ns: str) -> None:
        from geometry_msgs.msg import TwistStamped

        self.probe = probe
        self.pose_pub = probe.create_publisher(PoseStamped, f"{topic_ns}/pose", 10)
        self.twist_pub = probe.create_publisher(TwistStamped, f"{topic_ns}/twist", 10)
        self.twist_type = TwistStamped
        self.sent: list[int] = []

    def wait_for_record(self, rec: subprocess.Popen) -> None:
        self.probe.wait_for(lambda: rec.poll() is not None or (
            self.pose_pub.get_subscription_count() >= 1
            and self.twist_pub.get_subscription_count() >= 1), 30.0, "record to subscribe")

    def publish_until(self, rec: subprocess.Popen, until: Callable[[], bool], frame: str,
                      timeout: float = 60.0) -> None:
        """Publish a pair every ~5 ms until ``until()``, record exits, or ``timeout`` [s]."""
        started = time.monotonic()
        while not until() and rec.poll() is None and time.monotonic() - started < timeout:
            k = len(self.sent)
            pose, twist = PoseStamped(), self.twist_type()
            for m in (pose, twist):
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
                m.header.frame_id = frame
            pose.pose.orientation.w = 1.0
            twist.twist.angular.z = 0.001 * k
            self.pose_pub.publish(pose)
            self.twist_pub.publish(twist)
            self.sent.append(k)
            self.probe.spin_for(0.005)


def flushed_twice(directory: Path, name: str) -> Callable[[], bool]:
    """True once the MCAP file in the hidden ``.NAME.partial-*`` directory has grown on two
    flushes (the second one, a second after the first, holds messages)."""
    sizes: set[int] = set()

    def check() -> bool:
        for part in directory.glob(f".{name}.partial-*"):
            size = (part / f"{name}_0.mcap").stat().st_size
            if size > 200:  # more than magic and header: a chunk
                sizes.add(size)
        return len(sizes) >= 2
    return check


def test_full_disk_keeps_what_was_recorded(tmp_path):
    # before: three chained tracebacks, exit 1, and the whole recording deleted
    init_rclpy()
    bag = tmp_path / "bag"
    log = tmp_path / "record.log"
    limit = 600_000
    with open(log, "wb") as out:
        rec = subprocess.Popen(_with_file_size_limit(limit, [
            str(RECORD), "--output", str(bag), "--namespace", "/full", "--topics", "pose",
            "twist"]), stdout=out, stderr=subprocess.STDOUT, cwd=tmp_path)
    probe = Probe("record_probe_full")
    pub = StatePublisher(probe, "/full")
    try:
        pub.wait_for_record(rec)
        # small messages until two chunks are on disk, then ~2 kB pairs until the limit
        pub.publish_until(rec, flushed_twice(tmp_path, "bag"), frame="small")
        small = len(pub.sent)
        pub.publish_until(rec, lambda: False, frame="f" * 1000)
        code = rec.wait(30)
    finally:
        probe.destroy_node()
        if rec.poll() is None:
            rec.kill()
            rec.wait()
    text = log.read_text(errors="replace")
    assert code == 1, text
    assert "Traceback" not in text, text
    errors = [line for line in text.splitlines() if line.startswith("[record] error:")]
    assert len(errors) == 1 and "File too large" in errors[0] and "kept the" in errors[0], text
    kept = int(errors[0].split("kept the ")[1].split()[0])
    assert bag.is_dir() and not list(tmp_path.glob(".bag.partial-*"))
    assert (bag / "bag_0.mcap").stat().st_size <= limit
    msgs = list(bags.read_messages(bag))
    assert len(msgs) == kept > 0
    stamps = [stamp_to_ns(m.msg.header.stamp) // 1_000_000 for m in msgs
              if m.topic == "/full/pose"]
    # what was flushed before the disk filled: in order, the small ones first
    assert stamps == sorted(stamps) and set(stamps) <= set(pub.sent)
    assert any(k < small for k in stamps), (small, stamps[:5])
    print(f"kept {kept} messages ({len(stamps)} poses) of {2 * len(pub.sent)} sent")


def test_bag_of_a_killed_record_is_recovered_by_reindex(tmp_path):
    # before: the partial bag was refused by propagate and plot ("no metadata.yaml"), with no
    # way to recover it
    from sdf_rotation_ros.tools import plot

    init_rclpy()
    bag = tmp_path / "bag"
    rec = RecordProcess(["--output", str(bag), "--namespace", "/kill", "--topics", "pose",
                         "twist"], tmp_path / "record.log", cwd=tmp_path)
    probe = Probe("record_probe_kill")
    pub = StatePublisher(probe, "/kill")
    try:
        pub.wait_for_record(rec.proc)
        pub.publish_until(rec.proc, flushed_twice(tmp_path, "bag"), frame="inertial")
        assert rec.proc.poll() is None, rec.output()
        rec.proc.kill()
        rec.proc.wait(10)
        rec.stop()
    finally:
        probe.destroy_node()
        if rec.proc.poll() is None:
            rec.stop()
    (part,) = tmp_path.glob(".bag.partial-*")
    assert not bag.exists()
    with pytest.raises(bags.BagError, match=r"no metadata\.yaml"):
        bags.read_messages(part)
    run = subprocess.run([str(RECORD.with_name("reindex")), str(part)], capture_output=True,
                         text=True, timeout=60, check=False)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith(f"reindexed {part}: ") and run.stdout.count("\n") == 1
    msgs = list(bags.read_messages(part))
    poses = [m for m in msgs if m.topic == "/kill/pose"]
    stamps = [stamp_to_ns(m.msg.header.stamp) // 1_000_000 for m in poses]
    assert stamps and set(stamps) <= set(pub.sent) and stamps == sorted(stamps)
    twists = {stamp_to_ns(m.msg.header.stamp) // 1_000_000: m.msg.twist.angular.z
              for m in msgs if m.topic == "/kill/twist"}
    assert all(z == 0.001 * k for k, z in twists.items())
    figs = tmp_path / "figs"
    assert plot.main([str(part), "--output", str(figs), "--pose-topic", "/kill/pose",
                      "--twist-topic", "/kill/twist"]) == 0
    assert len(list(figs.glob("*.png"))) == 2


REPO = Path(__file__).resolve().parents[1]
NODE_NS = "/rdisc"


def _renamed_microsat(path: Path) -> Path:
    """config/microsat.yaml with its IMU named ``gyro_x``, its tracker ``st_1`` and its
    magnetometer ``mag_1``: names no fixed default list has."""
    doc = yaml.safe_load((REPO / "config" / "microsat.yaml").read_text())
    p = doc["/**"]["ros__parameters"]
    p["imu_names"], p["star_tracker_names"] = ["gyro_x"], ["st_1"]
    p["imus"] = {"gyro_x": p["imus"]["imu"]}
    p["star_trackers"] = {"st_1": p["star_trackers"]["star_tracker"]}
    p["magnetometer_names"] = ["mag_1"]
    p["magnetometers"] = {"mag_1": p["magnetometers"]["magnetometer"]}
    path.write_text(yaml.safe_dump(doc))
    return path


def test_default_records_every_topic_of_a_node_started_after_it(tmp_path):
    # before: without --params-file the IMU and star tracker were not recorded (a fixed list
    # of 10 names), and nothing said when recording began
    from sensor_msgs.msg import JointState

    init_rclpy()
    params = _renamed_microsat(tmp_path / "params.yaml")
    bag = tmp_path / "bag"
    rec = RecordProcess(["--output", str(bag), "--namespace", NODE_NS],
                        tmp_path / "record.log", cwd=tmp_path)
    probe = Probe("record_probe_disc", sim_namespace=NODE_NS)
    sim = None
    # what the node publishes with this file (README "Devices"), and the wheel commands
    published = {f"{NODE_NS}/{t}": ty for t, ty in (
        ("pose", bags.POSE_STAMPED), ("twist", bags.TWIST_STAMPED),
        ("net_wrench", bags.WRENCH_STAMPED), ("attitude_lvlh", bags.POSE_STAMPED),
        ("wheels/state", "sensor_msgs/msg/JointState"), ("gyro_x", "sensor_msgs/msg/Imu"),
        ("st_1", "geometry_msgs/msg/PoseWithCovarianceStamped"),
        ("mag_1", "sensor_msgs/msg/MagneticField"),
        ("magnetorquers/state", "sensor_msgs/msg/JointState"),
        ("faults", "diagnostic_msgs/msg/DiagnosticArray"))}  # latched: its start-up set
    cells = yaml.safe_load(params.read_text())["/**"]["ros__parameters"]["sun_sensor_names"]
    assert len(cells) == 6  # microsat's coarse cells, one per face
    published.update({f"{NODE_NS}/{c}": "sensor_msgs/msg/Illuminance" for c in cells})
    published.update({"/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
                      "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage"})
    expected = {**published, f"{NODE_NS}/wheels/command": "sensor_msgs/msg/JointState"}

    def recorded(topics) -> bool:  # record has subscribed to each of them
        return all(any(i.node_name == "record" for i in probe.get_subscriptions_info_by_topic(t))
                   for t in topics)

    try:
        wait_until(probe, lambda: ("record", "/") in probe.get_node_names_and_namespaces(),
                   30.0, "record to be on the graph", rec)
        sim = start_sim(tmp_path, extra=["--params-file", str(params),
                                         "-r", f"__ns:={NODE_NS}"])
        probe.wait_for_state(sim, count=5, timeout=60.0)
        # a command topic of the node (it subscribes to it): recorded once it has a publisher
        pub = probe.create_publisher(JointState, f"{NODE_NS}/wheels/command", 10)
        try:
            wait_until(probe, lambda: recorded(expected), 30.0, "record to subscribe", rec)
        except AssertionError:
            raise AssertionError(f"record did not subscribe to "
                                 f"{[t for t in expected if not recorded([t])]}") from None
        wait_until(probe, lambda: pub.get_subscription_count() >= 2, 30.0,
                   "the node and record to match the command publisher", rec)
        for k in range(3):
            pub.publish(JointState(name=["rw_a"], effort=[1e-4 * k]))
            probe.spin_for(0.05)
        probe.wait_for_state(sim, count=30)
        probe.spin_for(1.0)
        assert sim.stop() == 0, sim.output()
        code = rec.stop()
    finally:
        probe.destroy_node()
        if sim is not None and sim.proc.poll() is None:
            sim.stop()
        if rec.proc.poll() is None:
            rec.stop()
    out = rec.output()
    assert code == 0 and "Traceback" not in out, out
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == expected
        counts = dict.fromkeys(expected, 0)
        for conn, _, _ in reader.messages():
            counts[conn.topic] += 1
    assert all(counts.values()), counts
    assert counts[f"{NODE_NS}/wheels/command"] == 3
    # what it said on stderr: what it waits for, what it records as that grows, when the
    # first message was written
    lines = out.splitlines()
    assert lines[0].startswith(f"[record] waiting for the topics of {NODE_NS}/attitude_sim; "
                               f"bag {bag} (until closed: .bag.partial-"), out
    said = [line for line in lines if line.startswith("[record] recording ")]
    assert said[-1] == (f"[record] recording {len(expected)} topics: "
                        f"{', '.join(sorted(expected))}"), out
    # each line says the whole set so far: it only grows (the node's topics show in a few
    # polls, the command publisher after them)
    sets = [line.split(": ", 1)[1].split(", ") for line in said]
    assert all(len(b) > len(a) and set(a) < set(b) for a, b in itertools.pairwise(sets)), out
    assert all(len(t) == int(line.split()[2]) for t, line in zip(sets, said, strict=True)), out
    first = re.search(r"^\[record\] first message written after (\d+\.\d\d) s \((\S+)\)$", out,
                      re.MULTILINE)
    assert first and float(first.group(1)) > 0 and first.group(2) in expected, out
    print(f"first message after {first.group(1)} s; {counts}")


def test_discovery_helpers():
    from sdf_rotation_ros.tools import record

    assert record.split_node_name("attitude_sim", "/sat1") == ("attitude_sim", "/sat1")
    assert record.split_node_name("/sat2/sim", "/ignored") == ("sim", "/sat2")
    assert record.split_node_name("attitude_sim", "/") == ("attitude_sim", "/")
    with pytest.raises(ValueError, match="invalid node name"):
        record.split_node_name("bad name", "/")
    assert [t for t in ("/pose", "/rosout", "/parameter_events", "/x/_action/status",
                        "/imu") if record.discoverable(t)] == ["/pose", "/imu"]
    assert 0.0 < record.process_age_s() < 3600.0 * 24 * 365


def test_a_bad_node_name_is_one_line_exit_2(tmp_path):
    run = subprocess.run([str(RECORD), "--node", "bad name", "--output", str(tmp_path / "b")],
                         check=False, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("[record] error: --node: invalid node name "
                                                   "'bad name'"), run.stderr
    assert not list(tmp_path.iterdir())
