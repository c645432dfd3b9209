"""Writing rosbag2 bags: MCAP storage as ``rosbag2_storage_mcap`` (Jazzy) writes it, and
the ``metadata.yaml`` of bag format version 9."""

from __future__ import annotations

import os
import shutil
import struct
import uuid
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, NoReturn

from .cdr import _KIND_TYPE, _NS, _POSE, _TWIST, _WRENCH, _ZERO3, _state_struct
from .errors import BagError
from .metadata import metadata_lines, write_metadata_yaml
from .qos import _U64_MAX, INFINITE_NS, QosProfile, _qos_yaml, qos_profiles
from .typehash import (
    _installed_type_hash,
    _jazzy_store,
    message_definition,
    normalize_msgtype,
)

# rosbag2_storage_mcap's defaults: no compression, mcap-cpp's chunk size (768 KiB).
CHUNK_SIZE = 768 * 1024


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

    return f"sdf_rotation_ros.bags; {LIBRARY_IDENTIFIER}"
