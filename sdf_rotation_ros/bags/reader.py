"""Reading rosbag2 bags (MCAP and sqlite3 storage) with ``rosbags``."""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

from .cdr import _NS, JOINT_STATE, WRENCH_STAMPED
from .errors import BagError, _describe
from .typehash import _DELIMITER, _jazzy_store
from .writer import _absolute


class BagMessage(NamedTuple):
    """One message read from a bag; ``msg`` has attribute access (``msg.header.stamp.sec``)."""

    topic: str
    msgtype: str
    log_time_ns: int
    msg: Any


class WrenchRecord(NamedTuple):
    """One WrenchStamped from a bag: force [N], torque [N m] in frame ``frame_id``."""

    topic: str
    log_time_ns: int
    stamp_ns: int
    frame_id: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]


class WheelRecord(NamedTuple):
    """One ``wheels/command`` JointState from a bag: motor torques ``efforts`` [N m] for
    the wheels ``names`` (lengths as recorded, unchecked)."""

    topic: str
    log_time_ns: int
    stamp_ns: int
    names: tuple[str, ...]
    efforts: tuple[float, ...]


WHEEL_COMMAND_TOPIC = "wheels/command"
MAGNETORQUER_COMMAND_TOPIC = "magnetorquers/command"


def _open_reader(path: str | os.PathLike[str]) -> Any:
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such bag (the path does not exist)")
    if p.is_dir() and not (p / "metadata.yaml").is_file():
        if not any(p.iterdir()):
            raise BagError(f"{p}: not a rosbag2 bag: the directory is empty")
        raise BagError(f"{p}: not a rosbag2 bag: no metadata.yaml (a recording that did not "
                       "finish: 'reindex' repairs it; or not a bag)")
    try:
        from rosbags.rosbag2 import Reader

        reader = Reader(p)
        reader.open()
    except Exception as exc:  # rosbags: ReaderError, but also OSError, KeyError, …
        raise BagError(f"{p}: corrupt or unreadable bag: {_describe(exc)}") from None
    return reader


def _select(reader: Any, topics: Iterable[str] | None, p: Path) -> list[Any]:
    conns = list(reader.connections)
    if topics is None:
        return conns
    wanted = [_absolute(t) for t in ([topics] if isinstance(topics, str) else topics)]
    have = {c.topic for c in conns}
    if missing := [t for t in wanted if t not in have]:
        raise BagError(f"{p}: no topic {', '.join(missing)} in the bag "
                       f"(topics: {', '.join(sorted(have)) or 'none'})")
    return [c for c in conns if c.topic in wanted]


def _deserializers(conns: list[Any], p: Path) -> dict[int, Any]:
    """A CDR deserializer per connection: the bag's own definitions, else rosbags' Jazzy
    types (bags written without definitions)."""
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    out: dict[int, Any] = {}
    for c in conns:
        fmt, data = c.msgdef.format, c.msgdef.data
        try:
            if fmt == MessageDefinitionFormat.MSG and data:
                store.register(get_types_from_msg(data, c.msgtype))
            elif fmt == MessageDefinitionFormat.IDL and data:
                for part in data.split(_DELIMITER):
                    idl = part.split("\n", 1)[1] if part.startswith("IDL: ") else part
                    if idl.strip():
                        store.register(get_types_from_idl(idl))
        except Exception as exc:
            raise BagError(f"{p}: topic {c.topic}: cannot use the bag's definition of "
                           f"{c.msgtype}: {_describe(exc)}") from None
        if c.msgtype in store.fielddefs:
            out[c.id] = store.deserialize_cdr
        elif c.msgtype in _jazzy_store().fielddefs:
            out[c.id] = _jazzy_store().deserialize_cdr
        else:
            raise BagError(f"{p}: topic {c.topic}: type {c.msgtype} has no definition in the "
                           "bag and is not a ROS 2 Jazzy type known to rosbags (pass topics=)")
    return out


def read_messages(path: str | os.PathLike[str], topics: Iterable[str] | None = None
                  ) -> Iterator[BagMessage]:
    """The messages of a rosbag2 bag (a directory with metadata.yaml, MCAP or sqlite3
    storage; or a single ``.mcap`` / ``.db3`` file) in log-time order, deserialized;
    ``topics`` (names, ``pose`` = ``/pose``) limits them. Problems raise BagError, at the
    call for the bag as a whole, during iteration for a corrupt message."""
    p = Path(path)
    reader = _open_reader(p)
    try:
        conns = _select(reader, topics, p)
        deser = _deserializers(conns, p)
    except BaseException:
        reader.close()
        raise
    return _iterate(reader, conns, deser, p)


def _iterate(reader: Any, conns: list[Any], deser: dict[int, Any], p: Path
             ) -> Iterator[BagMessage]:
    conn, log_time = None, None
    counts = dict.fromkeys(deser, 0)
    try:
        if not conns:
            return
        for conn, log_time, raw in reader.messages(connections=conns):
            counts[conn.id] += 1
            yield BagMessage(conn.topic, conn.msgtype, log_time,
                             deser[conn.id](raw, conn.msgtype))
        # rosbags pairs metadata.yaml's topics with the storage's by name, type and QoS; a
        # bag where those disagree would otherwise read as silently empty.
        if lost := [c.topic for c in conns if c.msgcount and not counts[c.id]]:
            raise BagError(f"{p}: metadata.yaml lists messages on {', '.join(lost)} that the "
                           "storage file does not have under the same type and QoS")
    except BagError:
        raise
    except Exception as exc:
        where = f" (topic {conn.topic}, after log time {log_time} ns)" if conn else ""
        raise BagError(f"{p}: corrupt or unreadable bag{where}: {_describe(exc)}") from None
    finally:
        reader.close()


def list_topics(path: str | os.PathLike[str]) -> dict[str, str]:
    """``{topic: msgtype}`` of a bag (from its metadata)."""
    reader = _open_reader(path)
    try:
        return {c.topic: c.msgtype for c in reader.connections}
    finally:
        reader.close()


def read_wrench_commands(path: str | os.PathLike[str], topics: Iterable[str] | None = None
                         ) -> list[WrenchRecord]:
    """Every ``geometry_msgs/msg/WrenchStamped`` of the bag (or of ``topics``), sorted by log
    time (stable: ties keep the bag's order). BagError when there is none to read."""
    p = Path(path)
    available = list_topics(p)
    wrench_topics = sorted(t for t, ty in available.items() if ty == WRENCH_STAMPED)
    if topics is None:
        if not wrench_topics:
            listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(available.items()))
            raise BagError(f"{p}: no {WRENCH_STAMPED} topic in the bag "
                           f"(topics: {listing or 'none'})")
        selected = wrench_topics
    else:
        selected = [_absolute(t) for t in ([topics] if isinstance(topics, str) else topics)]
        for t in selected:
            if t in available and available[t] != WRENCH_STAMPED:
                raise BagError(f"{p}: topic {t} is {available[t]}, not {WRENCH_STAMPED}")
    records = []
    for m in read_messages(p, selected):
        try:
            h, w = m.msg.header, m.msg.wrench
            records.append(WrenchRecord(
                m.topic, m.log_time_ns, h.stamp.sec * _NS + h.stamp.nanosec, h.frame_id,
                (w.force.x, w.force.y, w.force.z), (w.torque.x, w.torque.y, w.torque.z)))
        except AttributeError as exc:  # the bag's own definition of the type lacks a field
            raise BagError(f"{p}: topic {m.topic}: its {WRENCH_STAMPED} definition in the "
                           f"bag is not the ROS 2 one ({_describe(exc)}; needs header.stamp, "
                           "header.frame_id, wrench.force, wrench.torque)") from None
    records.sort(key=lambda r: r.log_time_ns)
    return records


def first_stamp(path: str | os.PathLike[str], msgtype: str) -> tuple[str, int] | None:
    """The topic and ``header.stamp`` [ns] of the bag's first message (in log time) of type
    ``msgtype`` (a stamped type), or None if it has none. Read from the CDR directly
    (:func:`.cdr.parse_stamp`): no other message is deserialized, so one that ``rosbags``
    refuses (see :func:`read_wheel_commands`) does not stand in the way."""
    from .cdr import parse_stamp

    p = Path(path)
    reader = _open_reader(p)
    try:
        conns = [c for c in reader.connections if c.msgtype == msgtype]
        if not conns:
            return None
        for conn, log_time, raw in reader.messages(connections=conns):
            try:
                return conn.topic, parse_stamp(raw)
            except ValueError as exc:
                raise BagError(f"{p}: topic {conn.topic}: a {msgtype} that cannot be read "
                               f"(log time {log_time} ns): {exc}") from None
        return None
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f"{p}: corrupt or unreadable bag: {_describe(exc)}") from None
    finally:
        reader.close()


def read_wheel_commands(path: str | os.PathLike[str], topics: Iterable[str] | None = None
                        ) -> list[WheelRecord]:
    """Every ``sensor_msgs/msg/JointState`` wheel command of the bag, sorted by log time
    (stable): of ``topics``, else of each topic named ``wheels/command`` (in any
    namespace). An empty list when there is none. Read from the CDR directly
    (:func:`.cdr.parse_joint_state`): rosbags refuses Fast DDS's JointState with empty
    ``position`` / ``velocity`` (its trailing alignment bytes), what a controller sends."""
    return [WheelRecord(*r) for r in _joint_commands(path, topics, WHEEL_COMMAND_TOPIC)]


class MagnetorquerRecord(NamedTuple):
    """One ``magnetorquers/command`` JointState from a bag: dipoles ``dipoles`` [A m²] for
    the magnetorquers ``names`` (lengths as recorded, unchecked)."""

    topic: str
    log_time_ns: int
    stamp_ns: int
    names: tuple[str, ...]
    dipoles: tuple[float, ...]


def read_magnetorquer_commands(path: str | os.PathLike[str],
                               topics: Iterable[str] | None = None
                               ) -> list[MagnetorquerRecord]:
    """Every magnetorquer command (``sensor_msgs/msg/JointState``, ``effort`` = dipole
    [A m²]) of the bag, sorted by log time (stable): of ``topics``, else of each topic
    named ``magnetorquers/command`` (in any namespace); as :func:`read_wheel_commands`."""
    return [MagnetorquerRecord(*r)
            for r in _joint_commands(path, topics, MAGNETORQUER_COMMAND_TOPIC)]


def _joint_commands(path: str | os.PathLike[str], topics: Iterable[str] | None,
                    default_topic: str) -> list[tuple]:
    """(topic, log time, stamp, names, efforts) of the JointState commands of ``topics``,
    else of each topic named ``default_topic``, sorted by log time (stable)."""
    p = Path(path)
    available = list_topics(p)
    if topics is None:
        selected = sorted(t for t, ty in available.items()
                          if ty == JOINT_STATE and t.endswith("/" + default_topic))
    else:
        selected = [_absolute(t) for t in ([topics] if isinstance(topics, str) else topics)]
        for t in selected:
            if t in available and available[t] != JOINT_STATE:
                raise BagError(f"{p}: topic {t} is {available[t]}, not {JOINT_STATE}")
    if not selected:
        return []
    records = [(r.topic, r.log_time_ns, r.stamp_ns, r.names, r.effort)
               for r in read_joint_states(p, selected)]
    records.sort(key=lambda r: r[1])
    return records


class JointStateRecord(NamedTuple):
    """One ``sensor_msgs/msg/JointState`` from a bag, its sequences as recorded (lengths
    unchecked): ``position``, ``velocity``, ``effort`` per name."""

    topic: str
    log_time_ns: int
    stamp_ns: int
    names: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


def read_joint_states(path: str | os.PathLike[str], topics: Iterable[str]
                      ) -> Iterator[JointStateRecord]:
    """The JointStates of ``topics`` in log-time order, read from the CDR directly
    (:func:`.cdr.parse_joint_state`, as :func:`read_wheel_commands`: rosbags refuses some
    that rclpy and Fast DDS serialize). BagError for one that cannot be read."""
    from .cdr import parse_joint_state

    p = Path(path)
    reader = _open_reader(p)
    try:
        conns = _select(reader, topics, p)
        for conn, log_time, raw in reader.messages(connections=conns):
            try:
                stamp_ns, names, (pos, vel, eff) = parse_joint_state(raw)
            except (ValueError, IndexError) as exc:
                raise BagError(f"{p}: topic {conn.topic}: a {JOINT_STATE} that cannot be "
                               f"read (log time {log_time} ns): {exc}") from None
            yield JointStateRecord(conn.topic, log_time, stamp_ns, tuple(names), tuple(pos),
                                   tuple(vel), tuple(eff))
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f"{p}: corrupt or unreadable bag: {_describe(exc)}") from None
    finally:
        reader.close()


FAULTS_TOPIC = "faults"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"


class FaultRecord(NamedTuple):
    """One fault change read back from a bag's ``faults`` topic: ``device`` in ``mode``
    (``none``: cleared) with ``value`` from ``stamp_ns`` (the message's header stamp, the
    time the change acts from)."""

    topic: str
    log_time_ns: int
    stamp_ns: int
    device: str
    mode: str
    value: tuple[float, ...]


def read_fault_changes(path: str | os.PathLike[str]) -> list[FaultRecord]:
    """The fault changes recorded on each ``faults`` topic (``DiagnosticArray``: the full
    set of active faults at every change, one status per device, its ``mode`` and
    ``value`` keys; any namespace): each message against the one before, a device new or
    changed is a change to its mode and value, one gone a clearing. Sorted by log time;
    an empty list when the bag has no such topic."""
    import ast

    p = Path(path)
    available = list_topics(p)
    topics = sorted(t for t, ty in available.items()
                    if ty == DIAGNOSTIC_ARRAY and t.rsplit("/", 1)[-1] == FAULTS_TOPIC)
    out: list[FaultRecord] = []
    for topic in topics:
        before: dict[str, tuple[str, tuple[float, ...]]] = {}
        for m in read_messages(p, [topic]):
            try:
                stamp = m.msg.header.stamp.sec * _NS + m.msg.header.stamp.nanosec
                now = {}
                for st in m.msg.status:
                    kv = {v.key: v.value for v in st.values}
                    value = tuple(float(x) for x in ast.literal_eval(kv.get("value", "[]")))
                    now[st.name] = (kv.get("mode", st.message), value)
            except (AttributeError, ValueError, SyntaxError, TypeError) as exc:
                raise BagError(f"{p}: topic {topic}: a fault message that cannot be read "
                               f"(log time {m.log_time_ns} ns): {_describe(exc)}") from None
            for device, (mode, value) in now.items():
                if before.get(device) != (mode, value):
                    out.append(FaultRecord(topic, m.log_time_ns, stamp, device, mode, value))
            for device in before.keys() - now.keys():
                out.append(FaultRecord(topic, m.log_time_ns, stamp, device, "none", ()))
            before = now
    out.sort(key=lambda r: r.log_time_ns)
    return out
