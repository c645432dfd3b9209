"""rosbag2 bags without rosbag2: write MCAP bags as ``ros2 bag record`` does, read any bag.

ROS-free (no rclpy import at module level), for the offline tools and the ``record`` node.

Writing (:class:`BagWriter`) uses the ``mcap`` library, the Python sibling of the C++ MCAP
library that rosbag2's own MCAP storage plugin is built on, so the file carries exactly what
``rosbag2_storage_mcap`` (ROS 2 Jazzy) writes: profile ``ros2``, one schema per type with
encoding ``ros2msg`` and the message definition assembled from the installed ``.msg`` files
as rosbag2's ``LocalMessageDefinitionSource`` does, one channel per topic with message
encoding ``cdr`` and the metadata ``offered_qos_profiles`` / ``topic_type_hash``, a
``rosbag2`` metadata record, and beside it the ``metadata.yaml`` of bag format version 9.
The type hash (RIHS01) is the one rosidl installs (``share/<pkg>/msg/<Type>.json``).

Reading (:func:`read_messages`, :func:`read_wrench_commands`, :func:`list_topics`) uses
``rosbags``, which reads rosbag2 bags in MCAP and sqlite3 storage and deserializes CDR into
objects with attribute access (``msg.header.stamp.sec``).

Times are integer nanoseconds. ROS messages order quaternions x, y, z, w.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import struct
import sys
import uuid
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache, lru_cache
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple, NoReturn

__all__ = [
    "POSE_STAMPED",
    "TWIST_STAMPED",
    "WRENCH_STAMPED",
    "BagError",
    "BagMessage",
    "BagWriter",
    "QosProfile",
    "WrenchRecord",
    "list_topics",
    "message_definition",
    "qos_profiles",
    "read_messages",
    "read_wrench_commands",
    "type_hash",
]

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"

BAG_FORMAT_VERSION = 9
ROS_DISTRO = "jazzy"
# rosbag2_storage_mcap's defaults: no compression, mcap-cpp's chunk size (768 KiB).
CHUNK_SIZE = 768 * 1024
# RMW_DURATION_INFINITE, what Fast DDS reports for an unset deadline/lifespan/lease.
INFINITE_NS = 2**63 - 1
_U64_MAX = 2**64 - 1
_NS = 1_000_000_000


class BagError(ValueError):
    """A bag that cannot be written or read; the message names the path and the problem."""


# --- QoS ------------------------------------------------------------------------------------

# Names as rmw_qos_*_to_str() gives them (what rosbag2 >= Jazzy writes), indexed by the rmw
# enum value (what bag versions <= 8 wrote).
_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown",
               "best_available")


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile as rosbag2 stores it; durations in ns (``INFINITE_NS``: unset)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def yaml_lines(self) -> list[str]:
        """The profile as the lines of one YAML sequence item, in rosbag2's key order."""
        def duration(key: str, ns: int) -> list[str]:
            sec, nsec = divmod(ns, _NS)
            return [f"  {key}:", f"    sec: {sec}", f"    nsec: {nsec}"]

        return [
            f"- history: {self.history}",
            f"  depth: {self.depth}",
            f"  reliability: {self.reliability}",
            f"  durability: {self.durability}",
            *duration("deadline", self.deadline_ns),
            *duration("lifespan", self.lifespan_ns),
            f"  liveliness: {self.liveliness}",
            *duration("liveliness_lease_duration", self.liveliness_lease_duration_ns),
            "  avoid_ros_namespace_conventions: "
            + ("true" if self.avoid_ros_namespace_conventions else "false"),
        ]


def _policy(value: Any, names: tuple[str, ...], what: str) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(names):
        return names[value]
    name = getattr(value, "name", value)  # an rclpy policy enum
    if isinstance(name, str) and name.lower() in names:
        return name.lower()
    raise BagError(f"QoS {what}: {value!r} is not one of {', '.join(names)}")


def _duration_ns(value: Any, what: str) -> int:
    if isinstance(value, dict):
        try:
            return int(value["sec"]) * _NS + int(value["nsec"])
        except (KeyError, TypeError, ValueError):
            raise BagError(f"QoS {what}: expected {{sec, nsec}}, got {value!r}") from None
    ns = getattr(value, "nanoseconds", value)  # an rclpy Duration
    if isinstance(ns, int) and not isinstance(ns, bool) and ns >= 0:
        return ns
    raise BagError(f"QoS {what}: expected a duration, got {value!r}")


def _parse_qos_words(spec: str) -> QosProfile:
    fields: dict[str, Any] = {}
    words = spec.replace(",", " ").split()
    i = 0
    while i < len(words):
        w = words[i].lower()
        if w in ("keep_last", "keep_all"):
            fields["history"] = w
            if w == "keep_last" and i + 1 < len(words) and words[i + 1].isdigit():
                fields["depth"] = int(words[i + 1])
                i += 1
            elif w == "keep_all":
                fields["depth"] = 0
        elif w == "depth" and i + 1 < len(words) and words[i + 1].isdigit():
            fields["depth"] = int(words[i + 1])
            i += 1
        elif w.isdigit():
            fields["depth"] = int(w)
        elif w in ("reliable", "best_effort"):
            fields["reliability"] = w
        elif w in ("volatile", "transient_local"):
            fields["durability"] = w
        elif w in ("automatic", "manual_by_topic"):
            fields["liveliness"] = w
        else:
            raise BagError(
                f"QoS {spec!r}: unknown word {words[i]!r} (known: reliable, best_effort, "
                "volatile, transient_local, keep_last [N], keep_all, depth N, automatic, "
                "manual_by_topic)")
        i += 1
    return QosProfile(**fields)


def _one_qos(spec: Any) -> QosProfile:
    if isinstance(spec, QosProfile):
        return spec
    if isinstance(spec, str):
        return _parse_qos_words(spec)
    if isinstance(spec, dict):
        get = spec.get
        lease = get("liveliness_lease_duration", INFINITE_NS)
        return QosProfile(
            history=_policy(get("history", "keep_last"), _HISTORY, "history"),
            depth=int(get("depth", 10)),
            reliability=_policy(get("reliability", "reliable"), _RELIABILITY, "reliability"),
            durability=_policy(get("durability", "volatile"), _DURABILITY, "durability"),
            deadline_ns=_duration_ns(get("deadline", INFINITE_NS), "deadline"),
            lifespan_ns=_duration_ns(get("lifespan", INFINITE_NS), "lifespan"),
            liveliness=_policy(get("liveliness", "automatic"), _LIVELINESS, "liveliness"),
            liveliness_lease_duration_ns=_duration_ns(lease, "liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(get("avoid_ros_namespace_conventions",
                                                     False)),
        )
    if hasattr(spec, "reliability") and hasattr(spec, "deadline"):  # an rclpy QoSProfile
        return QosProfile(
            history=_policy(spec.history, _HISTORY, "history"),
            depth=int(spec.depth),
            reliability=_policy(spec.reliability, _RELIABILITY, "reliability"),
            durability=_policy(spec.durability, _DURABILITY, "durability"),
            deadline_ns=_duration_ns(spec.deadline, "deadline"),
            lifespan_ns=_duration_ns(spec.lifespan, "lifespan"),
            liveliness=_policy(spec.liveliness, _LIVELINESS, "liveliness"),
            liveliness_lease_duration_ns=_duration_ns(spec.liveliness_lease_duration,
                                                      "liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(spec.avoid_ros_namespace_conventions),
        )
    raise BagError(f"QoS: cannot interpret {spec!r}")


def qos_profiles(spec: Any) -> list[QosProfile]:
    """Offered QoS profiles from a spec: words (``"reliable keep_last 10 volatile"``), a
    :class:`QosProfile`, an rclpy ``QoSProfile``, a dict as in ``metadata.yaml``, or a list
    of these (one per publisher)."""
    if isinstance(spec, (list, tuple)):
        return [_one_qos(s) for s in spec]
    return [_one_qos(spec)]


def _qos_yaml(profiles: Sequence[QosProfile]) -> str:
    """What rosbag2 puts in the channel metadata: YAML::Dump of the profile sequence."""
    if not profiles:
        return "[]"
    return "\n".join(line for p in profiles for line in p.yaml_lines())


# --- message definitions and type hashes ----------------------------------------------------

_TYPENAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$")
# rosbag2_cpp LocalMessageDefinitionSource's MSG_FIELD_TYPE_REGEX, verbatim.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string"})
_DELIMITER = "=" * 80 + "\n"


def normalize_msgtype(msgtype: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` → ``pkg/msg/Type``."""
    m = _TYPENAME.match(msgtype)
    if not m or "/srv/" in msgtype:
        raise BagError(f"message type {msgtype!r}: expected 'package/msg/Type'")
    return f"{m.group(1)}/msg/{m.group(2)}"


def _prefixes() -> list[Path]:
    """Install prefixes to search for ``share/<pkg>/msg``: AMENT_PREFIX_PATH, then sys.prefix."""
    out: list[Path] = []
    for p in [*os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep), sys.prefix]:
        if p and Path(p) not in out:
            out.append(Path(p))
    return out


@cache
def _share_file(pkg: str, name: str, ext: str, prefixes: tuple[Path, ...]) -> str | None:
    for prefix in prefixes:
        f = prefix / "share" / pkg / "msg" / f"{name}{ext}"
        if f.is_file():
            return f.read_text(encoding="utf-8")
    return None


def _msgdef_from_share(msgtype: str, prefixes: tuple[Path, ...]) -> str | None:
    """rosbag2's get_full_text for a .msg type: the root file, then each dependency not yet
    seen (sorted, depth first) after a delimiter line; None when a file is missing."""
    seen: set[str] = set()

    def text_of(ident: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"message type {msgtype!r}: definitions nest too deeply")
        m = _TYPENAME.match(ident)
        if not m:
            raise LookupError(ident)
        pkg, name = m.groups()
        text = _share_file(pkg, name, ".msg", prefixes)
        if text is None:
            raise LookupError(ident)
        deps = set()
        for field_type in _FIELD_TYPE.findall(text):
            if field_type in _PRIMITIVES:
                continue
            deps.add(field_type if "/" in field_type else f"{pkg}/{field_type}")
        out = text
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + _DELIMITER + "MSG: " + dep + "\n" + text_of(dep, depth - 1)
        return out

    try:
        return text_of(msgtype, 50)
    except LookupError:
        return None


@lru_cache(maxsize=1)
def _jazzy_store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def message_definition(msgtype: str) -> str:
    """The ``ros2msg`` definition text rosbag2 stores for ``msgtype``: from the installed
    ``.msg`` files, else (no install) generated by rosbags from its ROS 2 Jazzy types."""
    msgtype = normalize_msgtype(msgtype)
    text = _msgdef_from_share(msgtype, tuple(_prefixes()))
    if text is not None:
        return text
    store = _jazzy_store()
    if msgtype in store.fielddefs:
        return store.generate_msgdef(msgtype, ros_version=2)[0]
    raise BagError(f"message type {msgtype!r}: no .msg file under "
                   f"{', '.join(str(p / 'share') for p in _prefixes())} and not a ROS 2 "
                   "Jazzy type known to rosbags")


def type_hash(msgtype: str) -> str:
    """RIHS01 type hash of ``msgtype``: rosidl's (``share/<pkg>/msg/<Type>.json``), else
    computed by rosbags from its ROS 2 Jazzy types."""
    msgtype = normalize_msgtype(msgtype)
    pkg, _, name = msgtype.split("/")
    text = _share_file(pkg, name, ".json", tuple(_prefixes()))
    if text is not None:
        try:
            for entry in json.loads(text)["type_hashes"]:
                if entry["type_name"] == msgtype:
                    return str(entry["hash_string"])
        except (ValueError, KeyError, TypeError):
            pass
    store = _jazzy_store()
    if msgtype in store.fielddefs:
        return store.hash_rihs01(msgtype)
    raise BagError(f"message type {msgtype!r}: no type hash (no {name}.json installed and "
                   "not a ROS 2 Jazzy type known to rosbags)")


_installed_type_hash = type_hash


# --- CDR of the state messages ----------------------------------------------------------------

# XCDR1 little endian ("CDR_LE", what Fast DDS sends): encapsulation 00 01 00 00; alignment
# is counted from after it. Header = stamp (int32 sec, uint32 nanosec) + string (uint32
# length with the NUL, bytes, NUL); then 6 or 7 float64 aligned to 8.
_POSE, _TWIST, _WRENCH = 0, 1, 2
_KIND_TYPE = {_POSE: POSE_STAMPED, _TWIST: TWIST_STAMPED, _WRENCH: WRENCH_STAMPED}
_KIND_DOUBLES = {_POSE: 7, _TWIST: 6, _WRENCH: 6}
_ZERO3 = (0.0, 0.0, 0.0)


def _state_struct(kind: int, frame: bytes) -> struct.Struct:
    n = len(frame) + 1
    pad = -(12 + n) % 8
    return struct.Struct(f"<xBxxiII{n}s{pad}x{_KIND_DOUBLES[kind]}d")


def state_cdr(kind: str, stamp_ns: int, frame_id: str, values: Sequence[float]) -> bytes:
    """CDR of a PoseStamped (values: position xyz, orientation x,y,z,w), TwistStamped (linear
    xyz, angular xyz) or WrenchStamped (force xyz, torque xyz); ``kind`` pose|twist|wrench."""
    k = {"pose": _POSE, "twist": _TWIST, "wrench": _WRENCH}[kind]
    frame = frame_id.encode()
    sec, nsec = divmod(stamp_ns, _NS)
    return _state_struct(k, frame).pack(1, sec, nsec, len(frame) + 1, frame, *values)


# --- writing ----------------------------------------------------------------------------------


class _Topic:
    __slots__ = ("channel_id", "count", "msgdef", "msgtype", "name", "qos", "type_hash")

    def __init__(self, name: str, msgtype: str, channel_id: int, qos: list[QosProfile],
                 type_hash: str, msgdef: str) -> None:
        self.name = name
        self.msgtype = msgtype
        self.channel_id = channel_id
        self.qos = qos
        self.type_hash = type_hash
        self.msgdef = msgdef
        self.count = 0


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


_PLAIN = re.compile(r"^[A-Za-z0-9_/.][A-Za-z0-9_/.\-]*$")
_YAML_SPECIAL = {"true", "false", "yes", "no", "on", "off", "null", "~", "y", "n"}


def _yaml_str(s: str) -> str:
    if _PLAIN.match(s) and s.lower() not in _YAML_SPECIAL and not re.match(r"^[-+.\d]", s):
        return s
    return json.dumps(s)  # a JSON string is a valid double-quoted YAML scalar


def metadata_lines(topics: Sequence[Any], t_min_ns: int, t_max_ns: int,
                   file_name: str) -> list[str]:
    """BagMetadata (bag format 9) as rosbag2 Jazzy's YAML encoder writes it, without the
    outer key, for one storage file ``file_name``. ``topics`` have ``name``, ``msgtype``,
    ``qos`` (QosProfile list), ``type_hash`` and ``count``; log times in ns."""
    count = sum(t.count for t in topics)
    start = t_min_ns if count else INFINITE_NS
    duration = t_max_ns - t_min_ns if count else 0
    lines = [
        f"version: {BAG_FORMAT_VERSION}",
        "storage_identifier: mcap",
        "duration:", f"  nanoseconds: {duration}",
        "starting_time:", f"  nanoseconds_since_epoch: {start}",
        f"message_count: {count}",
    ]
    if topics:
        lines.append("topics_with_message_count:")
        for t in topics:
            lines += [
                "  - topic_metadata:",
                f"      name: {_yaml_str(t.name)}",
                f"      type: {t.msgtype}",
                "      serialization_format: cdr",
            ]
            if t.qos:
                lines.append("      offered_qos_profiles:")
                lines += ["        " + line for p in t.qos for line in p.yaml_lines()]
            else:
                lines.append("      offered_qos_profiles: []")
            lines += [f"      type_description_hash: {_yaml_str(t.type_hash or '')}",
                      f"    message_count: {t.count}"]
    else:
        lines.append("topics_with_message_count: []")
    lines += [
        'compression_format: ""',
        'compression_mode: ""',
        "relative_file_paths:", f"  - {file_name}",
        "files:",
        f"  - path: {file_name}",
        "    starting_time:", f"      nanoseconds_since_epoch: {start}",
        "    duration:", f"      nanoseconds: {duration}",
        f"    message_count: {count}",
        "custom_data: ~",
        f"ros_distro: {ROS_DISTRO}",
    ]
    return lines


def write_metadata_yaml(directory: Path, lines: Sequence[str]) -> Path:
    """Write ``directory/metadata.yaml`` from :func:`metadata_lines` and fsync it."""
    meta = directory / "metadata.yaml"
    with open(meta, "w", encoding="utf-8") as fh:
        fh.write("rosbag2_bagfile_information:\n")
        fh.write("".join(f"  {line}\n" for line in lines))
        fh.flush()
        os.fsync(fh.fileno())
    return meta


class BagWriter:
    """Write a rosbag2 bag (MCAP storage, metadata.yaml version 9) at ``path``.

    Use as a context manager. Everything is written into a hidden sibling directory that is
    renamed to ``path`` when the bag is closed without an exception, so a failed or
    interrupted run leaves nothing under ``path`` (with ``keep_on_failure``, a failed write
    keeps what is on disk: see :meth:`close`). With ``overwrite`` an existing bag (a
    directory with ``metadata.yaml``, or an empty directory) at ``path`` is replaced; any
    other existing path is refused.

    Topic names are stored absolute: ``pose`` is written as ``/pose``; either form may be
    passed to the write methods. Log and header times are integer ns.
    """

    def __init__(self, path: str | os.PathLike[str], *, overwrite: bool = False,
                 chunk_size: int = CHUNK_SIZE, keep_on_failure: bool = False) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self._overwrite = overwrite
        self._keep_on_failure = keep_on_failure
        self._check_target()
        name = self.path.name
        if not name or name in (".", ".."):
            raise BagError(f"{self.path}: not a usable bag name")
        self.file_name = f"{name}_0.mcap"
        self._tmp = self.path.with_name(f".{name}.partial-{os.getpid()}-{uuid.uuid4().hex[:8]}")
        try:
            self._tmp.parent.mkdir(parents=True, exist_ok=True)
            self._tmp.mkdir()
            self._file = open(self._tmp / self.file_name, "wb")  # closed in close()
        except OSError as exc:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise BagError(f"{self.path}: cannot create the bag: {exc.strerror}") from None
        self._mcap = Writer(self._file, chunk_size=chunk_size,
                            compression=CompressionType.NONE)
        self._mcap.start(profile="ros2", library=_library_id())
        self._add_message = self._mcap.add_message
        self._topics: dict[str, _Topic] = {}
        self._order: list[_Topic] = []
        self._schemas: dict[str, int] = {}
        self._codecs: dict[tuple[int, str, str], tuple[_Topic, struct.Struct, bytes]] = {}
        self._serializers: dict[str, Any] = {}
        self._t_min = INFINITE_NS
        self._t_max = 0
        self.message_count = 0
        self.closed = False
        # Why writing failed (an OSError's strerror: disk full, file too large); then
        # nothing more is written and close() keeps what is on disk (see close).
        self.write_failure: str | None = None

    # -- set-up --

    def _check_target(self) -> None:
        p = self.path
        if not p.exists() and not p.is_symlink():
            return
        if not self._overwrite:
            raise BagError(f"{p}: already exists (pass overwrite=True to replace a bag)")
        if not (p.is_dir() and ((p / "metadata.yaml").is_file() or not any(p.iterdir()))):
            raise BagError(f"{p}: exists and is not a rosbag2 bag; not replacing it")

    def add_topic(self, name: str, msgtype: str,
                  qos: Any = "reliable keep_last 10 volatile", *,
                  type_hash: str | None = None, msgdef: str | None = None) -> str:
        """Register topic ``name`` (made absolute) of ``msgtype`` (``pkg/msg/Type``) with its
        offered QoS (see :func:`qos_profiles`); returns the stored name. The definition and
        RIHS01 hash default to the installed ones. Registering the same name and type again
        does nothing; another type is an error."""
        self._check_open()
        msgtype = normalize_msgtype(msgtype)
        stored = _absolute(name)
        if (have := self._topics.get(stored)) is not None:
            if have.msgtype != msgtype:
                raise BagError(f"{self.path}: topic {stored} is already registered as "
                               f"{have.msgtype}, not {msgtype}")
            return stored
        profiles = qos_profiles(qos)
        hash_ = type_hash if type_hash is not None else _installed_type_hash(msgtype)
        text = msgdef if msgdef is not None else message_definition(msgtype)
        schema_id = self._schemas.get(msgtype)
        if schema_id is None:
            schema_id = self._mcap.register_schema(msgtype, "ros2msg", text.encode())
            self._schemas[msgtype] = schema_id
        channel_id = self._mcap.register_channel(
            stored, "cdr", schema_id,
            {"offered_qos_profiles": _qos_yaml(profiles), "topic_type_hash": hash_})
        topic = _Topic(stored, msgtype, channel_id, profiles, hash_, text)
        self._topics[stored] = topic
        self._topics[stored[1:]] = topic
        self._order.append(topic)
        return stored

    def topic_type(self, name: str) -> str | None:
        """The registered type of topic ``name``, or None."""
        t = self._topics.get(name)
        return None if t is None else t.msgtype

    # -- writing --

    def _check_open(self) -> None:
        if self.closed:
            raise BagError(f"{self.path}: the bag is closed")

    def _bad_time(self, log_time_ns: Any) -> int:
        """Slow path of the time check: ints of other types pass, anything else fails."""
        self._check_open()
        try:
            t = None if isinstance(log_time_ns, (float, bool)) else int(log_time_ns)
        except (TypeError, ValueError):
            t = None
        if t is None or t != log_time_ns:
            raise BagError(f"{self.path}: log time {log_time_ns!r} is not an integer number "
                           "of ns")
        if not 0 <= t <= _U64_MAX:
            raise BagError(f"{self.path}: log time {t} ns is out of range (0 … 2^64-1)")
        return t

    def _add(self, topic: _Topic, log_time_ns: int, data: bytes,
             publish_time_ns: int | None) -> None:
        if (log_time_ns.__class__ is not int or log_time_ns < 0 or log_time_ns > _U64_MAX
                or self.closed):
            log_time_ns = self._bad_time(log_time_ns)
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        elif publish_time_ns.__class__ is not int or not 0 <= publish_time_ns <= _U64_MAX:
            publish_time_ns = self._bad_time(publish_time_ns)
        try:  # a full chunk is written to the file here
            self._add_message(topic.channel_id, log_time_ns, data, publish_time_ns)
        except OSError as exc:
            raise self._failed(exc) from None
        topic.count += 1
        self.message_count += 1
        if log_time_ns < self._t_min:
            self._t_min = log_time_ns
        if log_time_ns > self._t_max:
            self._t_max = log_time_ns

    def _topic(self, name: str) -> _Topic:
        t = self._topics.get(name)
        if t is None:
            self._check_open()
            raise BagError(f"{self.path}: topic {name!r} is not registered (add_topic first)")
        return t

    def write_raw(self, topic: str, log_time_ns: int, data: bytes | memoryview, *,
                  publish_time_ns: int | None = None) -> None:
        """Append serialized CDR ``data`` (e.g. from an rclpy raw subscription) to ``topic``
        at ``log_time_ns``; ``publish_time_ns`` defaults to the log time."""
        self._add(self._topic(topic), log_time_ns, data, publish_time_ns)

    def write(self, topic: str, log_time_ns: int, msg: Any, *,
              publish_time_ns: int | None = None) -> None:
        """Serialize ``msg`` (an rclpy message or a rosbags message object, of the topic's
        type) to CDR and append it to ``topic`` at ``log_time_ns``."""
        t = self._topic(topic)
        self._add(t, log_time_ns, self._serialize(t, msg), publish_time_ns)

    def _serialize(self, t: _Topic, msg: Any) -> bytes:
        rosbags_type = getattr(msg, "__msgtype__", None)
        if isinstance(rosbags_type, str):
            if rosbags_type != t.msgtype:
                raise BagError(f"{self.path}: topic {t.name} is {t.msgtype}, got a "
                               f"{rosbags_type}")
            store = self._serializers.get(t.msgtype)
            if store is None:
                store = self._serializer_store(t)
            try:
                return store.serialize_cdr(msg, t.msgtype)
            except Exception as exc:  # rosbags raises assorted errors for bad field values
                raise BagError(f"{self.path}: cannot serialize a {t.msgtype} for {t.name}: "
                               f"{exc}") from None
        cls = type(msg)
        if hasattr(cls, "get_fields_and_field_types"):  # an rclpy (rosidl_generator_py) message
            rclpy_type = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
            if rclpy_type != t.msgtype:
                raise BagError(f"{self.path}: topic {t.name} is {t.msgtype}, got a "
                               f"{rclpy_type}")
            from rclpy.serialization import serialize_message

            return serialize_message(msg)
        raise BagError(f"{self.path}: cannot serialize a {cls.__name__} for {t.name}: "
                       "expected an rclpy or rosbags message (write_raw takes CDR bytes)")

    def _serializer_store(self, t: _Topic) -> Any:
        store = _jazzy_store()
        if t.msgtype not in store.fielddefs:
            from rosbags.typesys import Stores, get_types_from_msg, get_typestore

            store = get_typestore(Stores.EMPTY)
            try:
                store.register(get_types_from_msg(t.msgdef, t.msgtype))
            except Exception as exc:
                raise BagError(f"{self.path}: cannot use the definition of {t.msgtype}: "
                               f"{exc}") from None
        self._serializers[t.msgtype] = store
        return store

    def _codec(self, kind: int, topic: str, frame_id: str
               ) -> tuple[_Topic, struct.Struct, bytes]:
        self._check_open()
        t = self._topics.get(topic)
        if t is None:
            self.add_topic(topic, _KIND_TYPE[kind])
            t = self._topics[topic]
        elif t.msgtype != _KIND_TYPE[kind]:
            raise BagError(f"{self.path}: topic {t.name} is {t.msgtype}, not "
                           f"{_KIND_TYPE[kind]}")
        if not isinstance(frame_id, str):
            raise BagError(f"{self.path}: frame_id must be a string, got {frame_id!r}")
        frame = frame_id.encode()
        codec = (t, _state_struct(kind, frame), frame)
        self._codecs[(kind, topic, frame_id)] = codec
        return codec

    def _pack_error(self, what: str, topic: str, exc: Exception) -> BagError:
        self._check_open()
        return BagError(f"{self.path}: {what}({topic!r}): {exc}")

    def _write_state(self, kind: int, what: str, topic: str, stamp_ns: int, frame_id: str,
                     log_time_ns: int | None, first: Sequence[float],
                     second: Sequence[float]) -> None:
        """One stamped state message packed directly: header, then two 3- or 4-vectors."""
        codec = self._codecs.get((kind, topic, frame_id))
        if codec is None:
            codec = self._codec(kind, topic, frame_id)
        t, st, frame = codec
        try:
            sec, nsec = divmod(stamp_ns, _NS)
            data = st.pack(1, sec, nsec, len(frame) + 1, frame, *first, *second)
        except (TypeError, ValueError, struct.error) as exc:
            raise self._pack_error(what, topic, exc) from None
        self._add(t, stamp_ns if log_time_ns is None else log_time_ns, data, None)

    def write_pose(self, topic: str, stamp_ns: int, frame_id: str, q_xyzw: Sequence[float],
                   *, log_time_ns: int | None = None,
                   position: Sequence[float] = _ZERO3) -> None:
        """A ``geometry_msgs/PoseStamped``: attitude quaternion in ROS order **x, y, z, w**,
        ``position`` [m] (default zero), header stamp ``stamp_ns``; log time defaults to the
        stamp. The topic is registered (default QoS) on first use."""
        self._write_state(_POSE, "write_pose", topic, stamp_ns, frame_id, log_time_ns,
                          position, q_xyzw)

    def write_twist(self, topic: str, stamp_ns: int, frame_id: str, omega_B: Sequence[float],
                    *, log_time_ns: int | None = None,
                    linear: Sequence[float] = _ZERO3) -> None:
        """A ``geometry_msgs/TwistStamped``: ``twist.angular`` = ``omega_B`` [rad/s] (body
        frame, x, y, z), ``twist.linear`` = ``linear`` [m/s] (default zero); header stamp
        ``stamp_ns``, log time defaults to the stamp."""
        self._write_state(_TWIST, "write_twist", topic, stamp_ns, frame_id, log_time_ns,
                          linear, omega_B)

    def write_wrench(self, topic: str, stamp_ns: int, frame_id: str, force: Sequence[float],
                     torque: Sequence[float], *, log_time_ns: int | None = None) -> None:
        """A ``geometry_msgs/WrenchStamped``: ``force`` [N] and ``torque`` [N m] (x, y, z) in
        the frame ``frame_id``; header stamp ``stamp_ns``, log time defaults to the stamp."""
        self._write_state(_WRENCH, "write_wrench", topic, stamp_ns, frame_id, log_time_ns,
                          force, torque)

    # -- closing --

    def flush(self) -> None:
        """End the chunk in progress and hand everything to the OS (a crash of this process
        after a flush loses nothing flushed; the data stays in the hidden directory)."""
        self._check_open()
        try:
            self._mcap.flush()
        except OSError as exc:
            raise self._failed(exc) from None

    def _failed(self, exc: OSError) -> BagError:
        """Note a failed write (the MCAP writer's state is now unknown: no more writes)."""
        self.write_failure = exc.strerror or type(exc).__name__
        self._add_message = self._refuse
        return BagError(f"{self.path}: cannot write to {self._tmp}: {self.write_failure}")

    def _refuse(self, *_args: Any) -> None:
        raise BagError(f"{self.path}: not recording any more: an earlier write to "
                       f"{self._tmp} failed ({self.write_failure})")

    @property
    def partial_path(self) -> Path:
        """The hidden directory the bag is written into until it is closed."""
        return self._tmp

    def _metadata_lines(self) -> list[str]:
        """BagMetadata as rosbag2 Jazzy's YAML encoder writes it, without the outer key."""
        return metadata_lines(self._order, self._t_min, self._t_max, self.file_name)

    def close(self) -> Path:
        """Finish the MCAP file, write metadata.yaml, move the bag to its path; returns it.

        If a write failed (now or before: disk full, file too large), BagError is raised
        and the partial bag removed, or with ``keep_on_failure`` (a recording) kept: the
        file is cut after its last complete chunk and indexed as ``reindex`` does, the bag
        moved to its path, and the error says how many messages it holds (or, if even that
        fails, that the partial bag is left for ``reindex``).
        """
        if self.closed:
            return self.path
        if self.write_failure is not None:
            self._failed_close()
        try:
            lines = self._metadata_lines()
            self._mcap.flush()  # the last chunk first, then the rosbag2 metadata record
            self._mcap.add_metadata("rosbag2", {"serialized_metadata": "\n".join(lines)})
            self._mcap.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            write_metadata_yaml(self._tmp, lines)
            self._move_into_place()
        except OSError as exc:
            if self.write_failure is None:
                self.write_failure = exc.strerror or type(exc).__name__
            self._failed_close()
        except BaseException:
            self.abort()
            raise
        self.closed = True
        return self.path

    def _failed_close(self) -> NoReturn:
        """After a failed write: keep what is on disk readable (``keep_on_failure``) or
        remove it, then raise BagError."""
        from .reindex import reindex

        self._add_message = self._refuse
        if not self._keep_on_failure:
            self.abort()
            raise BagError(f"{self.path}: cannot finish the bag: cannot write to "
                           f"{self._tmp}: {self.write_failure}")
        self.closed = True
        try:
            self._file.close()  # flushes what is buffered, which may fail again
        except OSError:
            pass
        why = f"{self.path}: recording stopped: cannot write to {self._tmp}: {self.write_failure}"
        try:
            kept = reindex(self._tmp)
            self._move_into_place()
        except (BagError, OSError) as exc:
            detail = exc.strerror if isinstance(exc, OSError) else exc
            raise BagError(f"{why}; the partial bag is left in {self._tmp} ({detail}): run "
                           f"'reindex {self._tmp}' once there is room") from None
        raise BagError(f"{why}; kept the {kept.message_count} messages written before in "
                       f"{self.path} ({self.message_count - kept.message_count} received "
                       "messages lost)")

    def _move_into_place(self) -> None:
        self._check_target()  # it may have appeared meanwhile
        old = None
        if self.path.exists():
            old = self.path.with_name(f".{self.path.name}.old-{uuid.uuid4().hex[:8]}")
            os.rename(self.path, old)
        try:
            os.rename(self._tmp, self.path)
        except OSError:
            if old is not None:
                os.rename(old, self.path)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def abort(self) -> None:
        """Drop the bag: nothing is left under its path or in the hidden directory."""
        self.closed = True
        try:
            if not self._file.closed:
                self._file.close()
        except OSError:
            pass  # the file is being deleted: a failed flush of it does not matter
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _library_id() -> str:
    from mcap.writer import LIBRARY_IDENTIFIER

    return f"sdf_rotation_ros.bagio; {LIBRARY_IDENTIFIER}"


# --- reading ----------------------------------------------------------------------------------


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


def _describe(exc: BaseException) -> str:
    """A library exception as one short line."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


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
