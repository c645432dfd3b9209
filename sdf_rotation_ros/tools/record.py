"""``record``: record topics into a rosbag2 bag (MCAP storage) without rosbag2.

    record [--output DIR] [--topics T ...] [--params-file P] [--namespace NS] [--ros-args ...]

By default it records what ``attitude_sim`` publishes and the commands it takes: ``pose``,
``twist``, ``net_wrench``, ``/diagnostics``, ``wrench`` and the device topics with fixed
names (``wheels/command``, ``wheels/state``, ``attitude_lvlh``, ``/tf``, ``/tf_static``);
with ``--params-file`` (the node's) exactly the node's topics: its ``wrench_topics`` and
every configured device, sensors included (each named after its sensor). Relative names
are resolved in ``--namespace`` (default ``/``). Without ``--output`` the bag is
``rosbag2_YYYY_MM_DD-HH_MM_SS`` in the current directory, as with ``ros2 bag record``.

As rosbag2 does, it watches the ROS graph and subscribes to a topic once it has a publisher
(topics that appear later are picked up), with the type the graph reports, a QoS every
publisher is compatible with (reliable unless one is best effort, transient local only if
all are), stores each publisher's offered QoS and the type hash in the bag's metadata, and
logs each message with its receipt time (``received_timestamp``; the node's clock with
``use_sim_time``) and the publisher's source time as publish time. Messages are stored as
received (serialized CDR, raw subscriptions). Chunks go to disk every second; SIGINT or
SIGTERM closes the bag (metadata.yaml written, exit code 0). Until then the bag is in a
hidden directory beside DIR (see :class:`~sdf_rotation_ros.bags.BagWriter`).

When a write fails (disk full, file size limit) recording stops: the bag is cut after its
last complete chunk, indexed and moved to DIR, and one line on stderr says how many
messages it keeps; exit code 1. A bag left by a killed ``record`` is made readable with
``reindex`` (:mod:`.reindex`).
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rclpy.validate_full_topic_name import validate_full_topic_name

from ..bags import BagError, BagWriter
from ..ros import spinning

NODE_NAME = "record"
BASE_TOPICS = ("pose", "twist", "net_wrench", "/diagnostics")
DEVICE_TOPICS = ("wheels/command", "wheels/state", "attitude_lvlh", "/tf", "/tf_static")
DEFAULT_TOPICS = (*BASE_TOPICS, "wrench", *DEVICE_TOPICS)


def node_topics(config: Any) -> list[str]:
    """The topics of a node running ``config`` (a SimConfig): state, commands, devices."""
    topics = [*BASE_TOPICS, *config.wrench_topics]
    if config.wheels:
        topics += ["wheels/command", "wheels/state"]
    if config.orbit is not None:
        topics.append("attitude_lvlh")
    topics += [s.name for s in (*config.imus, *config.star_trackers)]
    if config.publish_tf:
        topics += ["/tf", "/tf_static"]
    return topics
# How often the graph is looked at for new topics (rosbag2's default polling interval is
# 100 ms) and how often the chunk in progress is written out.
POLL_PERIOD_S = 0.2
FLUSH_PERIOD_S = 1.0
# Keep-last depth of the recording subscriptions: room for a stalled second at 100 Hz.
DEPTH = 100


def default_bag_name(now: datetime.datetime | None = None) -> str:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS`` (local time), ``ros2 bag record``'s default name."""
    return (now or datetime.datetime.now()).strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


def resolve(topic: str, namespace: str) -> str:
    """Absolute topic name: ``/x`` stays, ``x`` goes into ``namespace``."""
    if topic.startswith("/"):
        return topic
    ns = namespace.strip("/")
    return f"/{ns}/{topic}" if ns else f"/{topic}"


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Type`` (what rosidl_runtime_py's get_message
    does; that package is not among the PyPI wheels)."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def subscription_qos(offered: Sequence[QoSProfile]) -> QoSProfile:
    """rosbag2's Rosbag2QoS::adapt_request_to_offers: a request every publisher matches."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    transient = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient
                    else DurabilityPolicy.VOLATILE))


def _graph_type_hash(infos: Sequence[Any]) -> str | None:
    """The publishers' common type hash (as rosbag2 takes it), or None to use the installed."""
    hashes = {str(h) for i in infos
              if (h := getattr(i, "topic_type_hash", None)) is not None and h.version > 0}
    return hashes.pop() if len(hashes) == 1 else None


class Recorder(Node):
    """Subscribes (raw) to the wanted topics as their publishers appear; writes to a bag."""

    def __init__(self, writer: BagWriter, topics: Sequence[str]) -> None:
        super().__init__(NODE_NAME)
        self.writer = writer
        self.wanted = list(dict.fromkeys(topics))
        self.subscriptions_: dict[str, Any] = {}
        self._warned: set[tuple[str, str]] = set()
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self.close_error: BagError | None = None
        self.get_logger().info(f"recording {', '.join(self.wanted)} into {writer.path} "
                               f"(until closed: {writer.partial_path.name})")
        self.create_timer(POLL_PERIOD_S, self.poll)
        self.create_timer(FLUSH_PERIOD_S, self._flush)
        self.poll()

    def _warn_once(self, topic: str, what: str) -> None:
        if (topic, what) not in self._warned:
            self._warned.add((topic, what))
            self.get_logger().warning(f"{topic}: {what}")

    def poll(self) -> None:
        """Subscribe to every wanted topic that now has a publisher."""
        pending = [t for t in self.wanted if t not in self.subscriptions_]
        if not pending:
            return
        graph = dict(self.get_topic_names_and_types())
        for topic in pending:
            types = graph.get(topic)
            if not types:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            msgtype = types[0]
            if len(types) > 1:
                self._warn_once(topic, f"has several types {types}; recording {msgtype}")
            try:
                cls = message_class(msgtype)
            except (ImportError, AttributeError, ValueError) as exc:
                self._warn_once(topic, f"not recorded: no Python message class for "
                                f"{msgtype} ({exc})")
                continue
            try:
                self.writer.add_topic(topic, msgtype, [i.qos_profile for i in infos],
                                      type_hash=_graph_type_hash(infos))
            except BagError as exc:
                self._warn_once(topic, f"not recorded: {exc}")
                continue
            self.subscriptions_[topic] = self.create_subscription(
                cls, topic, self._on_message(topic),
                subscription_qos([i.qos_profile for i in infos]), raw=True)
            self.get_logger().info(f"subscribed to {topic} ({msgtype})")

    def _on_message(self, topic: str) -> Callable[[bytes, dict], None]:
        write_raw = self.writer.write_raw
        clock = self.get_clock()

        def on_message(data: bytes, info: dict) -> None:
            received = (clock.now().nanoseconds if self._sim_time
                        else info.get("received_timestamp") or time.time_ns())
            try:
                write_raw(topic, received, data,
                          publish_time_ns=info.get("source_timestamp") or None)
            except BagError as exc:
                if self.writer.write_failure is not None:
                    raise  # the disk is full: stop recording (main says what was kept)
                self._warn_once(topic, f"message not recorded: {exc}")

        return on_message

    def _flush(self) -> None:
        if not self.writer.closed:
            self.writer.flush()

    def destroy_node(self) -> None:
        """Close the bag, then leave the graph (still under the quiet signal handlers).

        The executor has stopped, so no callback writes any more: closing first puts every
        message received on disk before DDS is torn down, which may take long or fail.
        """
        if not self.writer.closed:
            try:
                path = self.writer.close()
            except BagError as exc:  # a failed write: close kept what it could
                self.close_error = exc
            else:
                topics = sum(1 for _ in self.subscriptions_)
                print(f"[record] wrote {self.writer.message_count} messages on {topics} "
                      f"topics to {path}", file=sys.stderr, flush=True)
        super().destroy_node()


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="record", description="Record topics into a rosbag2 bag (MCAP storage).")
    p.add_argument("--output", "-o", metavar="DIR",
                   help="bag directory to create (default: rosbag2_YYYY_MM_DD-HH_MM_SS)")
    p.add_argument("--topics", nargs="+", metavar="T",
                   help=f"topics to record (default: {' '.join(DEFAULT_TOPICS)})")
    p.add_argument("--params-file", metavar="P",
                   help="the node's parameter file: record exactly its topics (devices too)")
    p.add_argument("--namespace", default="/", metavar="NS",
                   help="namespace for relative topic names (default: /)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``record``; returns the exit code."""
    argv = list(sys.argv if argv is None else argv)
    args = _parser().parse_args(remove_ros_args(argv)[1:])
    wanted: Sequence[str] = DEFAULT_TOPICS
    if args.params_file:
        from ..config import ConfigError, build_config, load_params_file

        try:
            wanted = node_topics(build_config(load_params_file(args.params_file)))
        except ConfigError as exc:
            print(f"[record] error: {exc}", file=sys.stderr)
            return 2
    topics = [resolve(t, args.namespace) for t in (args.topics or wanted)]
    for t in topics:
        try:
            validate_full_topic_name(t)
        except InvalidTopicNameException as exc:
            print(f"[record] error: invalid topic name {t!r}: {' '.join(str(exc).split())}",
                  file=sys.stderr)
            return 2
    output = Path(args.output) if args.output else Path(default_bag_name())
    try:
        writer = BagWriter(output, keep_on_failure=True)
    except BagError as exc:
        print(f"[record] error: {exc}", file=sys.stderr)
        return 2
    recorders: list[Recorder] = []

    def make() -> Recorder:
        recorders.append(Recorder(writer, topics))
        return recorders[-1]

    error: BagError | None = None
    try:
        spinning.run(make, argv)
    except BagError as exc:  # a write failed (disk full): the recording stopped
        error = exc
    finally:
        if not writer.closed:  # the node was never built: nothing was recorded
            writer.abort()
    # What close() kept of a failed recording says more than the failed write itself.
    error = next((r.close_error for r in recorders if r.close_error), error)
    if error is not None:
        print(f"[record] error: {error}", file=sys.stderr, flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
