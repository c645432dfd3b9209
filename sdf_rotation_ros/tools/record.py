"""``record``: record topics into a rosbag2 bag (MCAP storage) without rosbag2.

    record [--output DIR] [--node NAME] [--namespace NS] [--topics T ...]
           [--params-file P] [--ros-args ...]

By default it records every topic of the ``attitude_sim`` node (``--node``, resolved in
``--namespace``) that it finds on the ROS graph: what the node publishes (``pose``,
``twist``, ``net_wrench``, ``/diagnostics``, ``faults``, ``/tf``; with devices ``attitude_lvlh``,
``wheels/state``, ``magnetorquers/state``, ``/tf_static`` and each IMU, star tracker,
magnetometer and sun sensor under its own name; ``/clock`` in master mode) and what it
subscribes to (its ``wrench_topics``, ``wheels/command``, ``magnetorquers/command``,
``/clock`` in sim_time mode), found through the graph API
(``get_publisher_names_and_types_by_node`` / ``get_subscriber_names_and_types_by_node`` on
the node and its input node ``<name>_commands``). ``/rosout``, ``/parameter_events`` and
hidden topics (a name part starting with ``_``: the action's) are left out. The graph is
watched for the whole recording: a node started after ``record``, or restarted, is picked
up. ``--topics T …`` records exactly those topics instead (no discovery);
``--params-file`` (the node's) adds the topics that file gives the node, waited for from
the start. Relative names are resolved in ``--namespace`` (default ``/``). Without
``--output`` the bag is ``rosbag2_YYYY_MM_DD-HH_MM_SS`` in the current directory, as with
``ros2 bag record``.

On stderr: one line when it starts (what it waits for), ``[record] recording N topics: …``
each time the set of recorded topics grows, and ``[record] first message written after
X s`` (seconds since the process started).

As rosbag2 does, it subscribes to a topic once it has a publisher, with the type the graph
reports, a QoS every publisher is compatible with (reliable unless one is best effort,
transient local only if all are), stores each publisher's offered QoS and the type hash in
the bag's metadata, and logs each message with its receipt time (``received_timestamp``;
the node's clock with ``use_sim_time``) and the publisher's source time as publish time.
rclpy (Jazzy) has no graph-change event, so the graph is polled: every 20 ms until every
wanted topic is recorded and for 10 s after each change, every 200 ms otherwise. Messages
are stored as received (serialized CDR, raw subscriptions). Chunks go to disk every second;
SIGINT or SIGTERM closes the bag (metadata.yaml written, exit code 0). Until then the bag
is in a hidden directory beside DIR (see :class:`~sdf_rotation_ros.bags.BagWriter`).

When a write fails (disk full, file size limit) recording stops: the bag is cut after its
last complete chunk, indexed and moved to DIR, and one line on stderr says how many
messages it keeps; exit code 1. A bag left by a killed ``record`` is made readable with
``reindex`` (:mod:`.reindex`).
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import importlib.util
import os
import sys
import time
import types
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.exceptions import (
    InvalidNamespaceException,
    InvalidNodeNameException,
    InvalidTopicNameException,
    NoTypeSupportImportedException,
)
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rclpy.type_support import check_for_type_support
from rclpy.utilities import remove_ros_args
from rclpy.validate_full_topic_name import validate_full_topic_name
from rclpy.validate_namespace import validate_namespace
from rclpy.validate_node_name import validate_node_name

from ..bags import BagError, BagWriter
from ..ros import spinning

NODE_NAME = "record"
DEFAULT_NODE = "attitude_sim"
# Topics every rclpy node has, not the simulation's: left out of what is discovered
# (``--topics`` can still name them).
EXCLUDED_TOPICS = frozenset({"/rosout", "/parameter_events"})
BASE_TOPICS = ("pose", "twist", "net_wrench", "/diagnostics", "faults")
# The message types of attitude_sim's topics, most common first. While it waits for the
# node, record loads their Python classes and type support (up to ~0.3 s each the first
# time, under 5 ms to subscribe afterwards), so that it subscribes as soon as the node's
# topics show.
NODE_TYPES = ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TwistStamped",
              "geometry_msgs/msg/WrenchStamped", "diagnostic_msgs/msg/DiagnosticArray",
              "tf2_msgs/msg/TFMessage", "sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu",
              "geometry_msgs/msg/PoseWithCovarianceStamped", "rosgraph_msgs/msg/Clock",
              "sensor_msgs/msg/MagneticField", "sensor_msgs/msg/Illuminance",
              "geometry_msgs/msg/Vector3Stamped")


def node_topics(config: Any) -> list[str]:
    """The topics of a node running ``config`` (a SimConfig): state, commands, devices."""
    topics = [*BASE_TOPICS, *config.wrench_topics]
    if config.wheels:
        topics += ["wheels/command", "wheels/state"]
    if config.magnetorquers:
        topics += ["magnetorquers/command", "magnetorquers/state"]
    if config.orbit is not None:
        topics.append("attitude_lvlh")
    topics += [s.name for s in (*config.imus, *config.star_trackers, *config.magnetometers,
                                *config.sun_sensors)]
    if config.publish_tf:
        topics += ["/tf", "/tf_static"]
    return topics


# How often the graph is looked at: rclpy (Jazzy) has no graph-change event (rclpy issue
# 929), so it is polled, fast while something is missing or has just changed (a query of
# the local graph costs ~0.1 ms), slower once the set of topics has stood still for
# SETTLE_S; rosbag2 polls every 100 ms.
FAST_POLL_S = 0.02
SLOW_POLL_S = 0.2
SETTLE_S = 10.0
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


def split_node_name(node: str, namespace: str) -> tuple[str, str]:
    """(name, namespace) of ``node`` (``name``, in ``namespace``, or ``/ns/name``); raises
    ValueError naming what is wrong."""
    full = resolve(node, namespace)
    ns, _, name = full.rpartition("/")
    ns = ns or "/"
    try:
        validate_node_name(name)
        validate_namespace(ns)
    except (InvalidNodeNameException, InvalidNamespaceException) as exc:
        raise ValueError(f"invalid node name {node!r}: {' '.join(str(exc).split())}") from None
    return name, ns


def process_age_s() -> float:
    """Seconds since this process started (Linux: its start time in /proc/self/stat, on
    CLOCK_BOOTTIME); 0.0 where that cannot be read."""
    try:
        with open("/proc/self/stat", encoding="ascii") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        started = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22: starttime
        return max(0.0, time.clock_gettime(time.CLOCK_BOOTTIME) - started)
    except (OSError, ValueError, IndexError, AttributeError):
        return 0.0


def load_type_support_only() -> bool:
    """Load ``rosidl_generator_py`` without its code generator; True if done.

    Every generated message module imports ``import_type_support`` from that package when
    its type support is first loaded (rclpy's first node does it). The package's
    ``__init__`` also imports ``generate_py`` (lark, empy: 0.3 s quiet, 2 s measured under
    load), which only a build uses; it treats that import's failure as normal (logged at
    debug level). Here the package gets only ``import_type_support``, from its own module,
    before rclpy asks for it; nothing is done if it is already imported or laid out
    otherwise.
    """
    name = "rosidl_generator_py"
    if name in sys.modules:
        return False
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        return False
    package = types.ModuleType(name)
    package.__spec__, package.__file__ = spec, spec.origin
    package.__path__ = list(spec.submodule_search_locations)
    sys.modules[name] = package
    try:
        impl = importlib.import_module(f"{name}.import_type_support_impl")
        package.import_type_support = impl.import_type_support
    except (ImportError, AttributeError):
        del sys.modules[name]  # the real package, as usual
        sys.modules.pop(f"{name}.import_type_support_impl", None)
        return False
    package.__all__ = ["import_type_support"]
    return True


# What loading a message class can raise (not installed, not a message, no type support).
CLASS_ERRORS = (ImportError, AttributeError, ValueError, RuntimeError,
                NoTypeSupportImportedException)


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Type`` (what rosidl_runtime_py's get_message
    does; that package is not among the PyPI wheels), its type support loaded."""
    pkg, kind, name = msgtype.split("/")
    cls = getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    check_for_type_support(cls)
    return cls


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


def discoverable(topic: str) -> bool:
    """A topic of the node that the default recording takes (not rosout, parameter events
    or a hidden topic)."""
    return topic not in EXCLUDED_TOPICS and not topic_or_service_is_hidden(topic)


class Recorder(Node):
    """Subscribes (raw) to the wanted topics as their publishers appear; writes to a bag.

    ``topics``: recorded from the start (as soon as each has a publisher); ``nodes``:
    (name, namespace) of nodes whose every topic (published or subscribed, see
    :func:`discoverable`) is added as the graph shows it, for as long as it runs.
    ``started``: the ``time.monotonic()`` of the process start, for the first-message line.
    """

    def __init__(self, writer: BagWriter, topics: Sequence[str],
                 nodes: Sequence[tuple[str, str]] = (), started: float | None = None) -> None:
        super().__init__(NODE_NAME)
        self.writer = writer
        self.wanted: dict[str, str | None] = dict.fromkeys(topics)  # topic: the node's type
        self.nodes = list(nodes)
        self.subscriptions_: dict[str, Any] = {}
        self.first_message_s: float | None = None
        self._started = time.monotonic() if started is None else started
        self._warned: set[tuple[str, str]] = set()
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self.close_error: BagError | None = None
        self._announced = 0
        self._changed = time.monotonic()
        self._period = FAST_POLL_S
        self._warm = list(NODE_TYPES) if self.nodes else []
        what = [f"the topics of {_full(n)}" for n in self.nodes[:1]] + list(self.wanted)
        print(f"[record] waiting for {', '.join(what) or 'nothing'}; bag {writer.path} "
              f"(until closed: {writer.partial_path.name})", file=sys.stderr, flush=True)
        # Steady clocks: with use_sim_time a stopped /clock must not stop the recording.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._poll_timer = self.create_timer(FAST_POLL_S, self.poll, clock=steady)
        self.create_timer(FLUSH_PERIOD_S, self._flush, clock=steady)
        self.poll()

    def _warn_once(self, topic: str, what: str) -> None:
        if (topic, what) not in self._warned:
            self._warned.add((topic, what))
            self.get_logger().warning(f"{topic}: {what}")

    def discover(self) -> list[tuple[str, list[str]]]:
        """(topic, types) of every discoverable topic of the watched nodes now on the graph."""
        if not self.nodes:
            return []
        present = set(self.get_node_names_and_namespaces())
        found: list[tuple[str, list[str]]] = []
        for name, ns in self.nodes:
            if (name, ns) not in present:
                continue
            for query in (self.get_publisher_names_and_types_by_node,
                          self.get_subscriber_names_and_types_by_node):
                try:
                    found += query(name, ns)
                except RuntimeError:  # NodeNameNonExistentError: it left meanwhile
                    continue
        return [(t, types) for t, types in found if discoverable(t)]

    def poll(self) -> None:
        """Add the watched nodes' new topics; subscribe to every wanted topic that now has
        a publisher; say what is recorded when that grows."""
        for topic, found in self.discover():
            if topic not in self.wanted or (self.wanted[topic] is None and found):
                if topic not in self.wanted:
                    self._changed = time.monotonic()
                self.wanted[topic] = found[0] if found else None
        # the node's state first (its types in NODE_TYPES order; each first import costs)
        rank = {t: i for i, t in enumerate(NODE_TYPES)}
        pending = sorted((t for t in self.wanted if t not in self.subscriptions_),
                         key=lambda t: rank.get(self.wanted[t] or "", len(rank)))
        if not (pending and self._subscribe(pending)) and self._warm:
            self._warm_up(self._warm.pop(0))  # nothing to subscribe to yet
        if len(self.subscriptions_) > self._announced:
            self._announced = len(self.subscriptions_)
            self._changed = time.monotonic()
            print(f"[record] recording {self._announced} topics: "
                  f"{', '.join(sorted(self.subscriptions_))}", file=sys.stderr, flush=True)
        missing = len(self.subscriptions_) < len(self.wanted) or (
            self.nodes and not self.subscriptions_)
        period = (FAST_POLL_S if missing or time.monotonic() - self._changed < SETTLE_S
                  else SLOW_POLL_S)
        if period != self._period:
            self._period = period
            self._poll_timer.timer_period_ns = int(period * 1e9)

    def _warm_up(self, msgtype: str) -> None:
        try:
            message_class(msgtype)
        except CLASS_ERRORS:
            pass  # not installed: a topic of that type says so when it shows

    def _subscribe(self, pending: Iterable[str]) -> int:
        """Subscribe to those of ``pending`` that have a publisher; returns how many."""
        done = 0
        graph = dict(self.get_topic_names_and_types())
        for topic in pending:
            types = graph.get(topic)
            if not types:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            node_type = self.wanted.get(topic)
            msgtype = node_type if node_type in types else types[0]
            if len(types) > 1:
                self._warn_once(topic, f"has several types {types}; recording {msgtype}")
                infos = [i for i in infos if i.topic_type == msgtype] or infos
            try:
                cls = message_class(msgtype)
            except CLASS_ERRORS as exc:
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
            done += 1
        return done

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
                return
            if self.first_message_s is None:
                self.first_message_s = time.monotonic() - self._started
                print(f"[record] first message written after {self.first_message_s:.2f} s "
                      f"({topic})", file=sys.stderr, flush=True)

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


def _full(node: tuple[str, str]) -> str:
    name, ns = node
    return f"{ns.rstrip('/')}/{name}"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="record", description="Record topics into a rosbag2 bag (MCAP storage).")
    p.add_argument("--output", "-o", metavar="DIR",
                   help="bag directory to create (default: rosbag2_YYYY_MM_DD-HH_MM_SS)")
    p.add_argument("--node", default=DEFAULT_NODE, metavar="NAME",
                   help="record every topic this node publishes or subscribes to, as the "
                        "graph shows them, devices included, except /rosout, "
                        "/parameter_events and hidden topics; relative names are in "
                        f"--namespace (default: {DEFAULT_NODE})")
    p.add_argument("--topics", nargs="+", metavar="T",
                   help="record exactly these topics instead (no discovery of --node)")
    p.add_argument("--params-file", metavar="P",
                   help="the node's parameter file: also wait for the topics it gives the "
                        "node from the start")
    p.add_argument("--namespace", default="/", metavar="NS",
                   help="namespace for relative topic and node names (default: /)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``record``; returns the exit code."""
    started = time.monotonic() - process_age_s()
    load_type_support_only()
    argv = list(sys.argv if argv is None else argv)
    args = _parser().parse_args(remove_ros_args(argv)[1:])
    wanted: list[str] = []
    nodes: list[tuple[str, str]] = []
    if args.topics:
        wanted = list(args.topics)
    else:
        try:
            name, ns = split_node_name(args.node, args.namespace)
        except ValueError as exc:
            print(f"[record] error: --node: {exc}", file=sys.stderr)
            return 2
        nodes = [(name, ns), (name + spinning.INPUT_NODE_SUFFIX, ns)]
    if args.params_file:
        from ..config import ConfigError, build_config, load_params_file

        try:
            wanted += node_topics(build_config(load_params_file(args.params_file)))
        except ConfigError as exc:
            print(f"[record] error: {exc}", file=sys.stderr)
            return 2
    topics = [resolve(t, args.namespace) for t in wanted]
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
        recorders.append(Recorder(writer, topics, nodes, started))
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
