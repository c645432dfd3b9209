"""CDR (XCDR1 little endian, what Fast DDS sends) of the state messages, packed directly."""

from __future__ import annotations

import struct
from collections.abc import Sequence

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
_NS = 1_000_000_000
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


# -- device messages (issue 12): each topic's layout is fixed once its frame names and
# wheel names are known, so each packs with one precomputed struct.Struct. ------------
JOINT_STATE = "sensor_msgs/msg/JointState"
IMU = "sensor_msgs/msg/Imu"
POSE_WITH_COVARIANCE_STAMPED = "geometry_msgs/msg/PoseWithCovarianceStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
UNKNOWN_POSITION_VARIANCE = 1e12  # [m²]: as ros/messages.py (a star tracker measures no position)


class _Layout:
    """A CDR layout built field by field: struct format and the offset (alignment counts
    from after the 4-byte encapsulation)."""

    def __init__(self) -> None:
        self.fmt = ["<xBxx"]
        self.pos = 0

    def _align(self, n: int) -> None:
        pad = -self.pos % n
        if pad:
            self.fmt.append(f"{pad}x")
            self.pos += pad

    def u32(self, code: str = "I") -> None:
        self._align(4)
        self.fmt.append(code)
        self.pos += 4

    def string(self, text: bytes) -> None:
        """A string: uint32 length (with NUL), bytes, NUL; args: length, bytes."""
        self.u32()
        self.fmt.append(f"{len(text) + 1}s")
        self.pos += len(text) + 1

    def header(self, frame: bytes) -> None:
        """std_msgs/Header: stamp (int32 sec, uint32 nanosec), frame_id."""
        self.u32("i")
        self.u32()
        self.string(frame)

    def doubles(self, n: int) -> None:
        if n:
            self._align(8)
            self.fmt.append(f"{n}d")
            self.pos += 8 * n

    def struct(self) -> struct.Struct:
        return struct.Struct("".join(self.fmt))


def _str_args(text: bytes) -> tuple[int, bytes]:
    return (len(text) + 1, text)


def _header_and_doubles(frame_id: str, n: int) -> tuple[struct.Struct, tuple[int, bytes]]:
    """The struct of a message made of a ``std_msgs/Header`` (frame ``frame_id``) and ``n``
    float64, and the frame's string args; pack args: 1, sec, nsec, *frame, *doubles."""
    frame = frame_id.encode()
    lay = _Layout()
    lay.header(frame)
    lay.doubles(n)
    return lay.struct(), _str_args(frame)


def _joint_state_head(names: Sequence[str], frame_id: str) -> tuple[_Layout, tuple]:
    """A ``sensor_msgs/JointState`` laid out up to its ``name`` list (fixed ``names``, frame
    ``frame_id``), and the constant args of that part (frame, name count, names)."""
    frame = frame_id.encode()
    lay = _Layout()
    lay.header(frame)
    prefix: tuple = (*_str_args(frame), len(names))
    lay.u32()
    for n in names:
        b = n.encode()
        lay.string(b)
        prefix += _str_args(b)
    return lay, prefix


class JointStatePacker:
    """``sensor_msgs/JointState`` of fixed joint names (frame_id ``frame_id``)."""

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        lay, self._prefix = _joint_state_head(names, frame_id)
        self._n = n = len(names)
        for _ in range(3):
            lay.u32()
            lay.doubles(n)
        self._struct = lay.struct()

    def pack(self, stamp_ns: int, position: Sequence[float], velocity: Sequence[float],
             effort: Sequence[float]) -> bytes:
        sec, nsec = divmod(stamp_ns, _NS)
        n = self._n
        return self._struct.pack(1, sec, nsec, *self._prefix, n, *position, n, *velocity, n,
                                 *effort)


class ImuPacker:
    """``sensor_msgs/Imu`` as the node fills it (``messages.make_imu``): no orientation
    (identity, ``orientation_covariance[0] = -1``), diagonal covariances."""

    def __init__(self, frame_id: str, rate_variance: float, accel_variance: float) -> None:
        self._struct, self._frame = _header_and_doubles(frame_id, 4 + 9 + 3 + 9 + 3 + 9)
        self._orientation = (0.0, 0.0, 0.0, 1.0, -1.0, *(0.0,) * 8)

        def diagonal(v: float) -> tuple[float, ...]:
            return (v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v)

        self._rate_cov, self._accel_cov = diagonal(rate_variance), diagonal(accel_variance)

    def pack(self, stamp_ns: int, rate_M: Sequence[float], accel_M: Sequence[float]) -> bytes:
        sec, nsec = divmod(stamp_ns, _NS)
        return self._struct.pack(1, sec, nsec, *self._frame, *self._orientation, *rate_M,
                                 *self._rate_cov, *accel_M, *self._accel_cov)


class AttitudeCovariancePacker:
    """``geometry_msgs/PoseWithCovarianceStamped`` as ``messages.fill_attitude_with_covariance``
    fills it: position zero with variance ``UNKNOWN_POSITION_VARIANCE``, attitude and its
    rotation covariance."""

    def __init__(self, frame_id: str,
                 position_variance: float = UNKNOWN_POSITION_VARIANCE) -> None:
        self._struct, self._frame = _header_and_doubles(frame_id, 7 + 36)
        self._pv = position_variance

    def pack(self, stamp_ns: int, q_NB_wxyz: Sequence[float],
             covariance_N: Sequence[Sequence[float]]) -> bytes:
        sec, nsec = divmod(stamp_ns, _NS)
        c = [0.0] * 36
        for i in range(3):
            c[7 * i] = self._pv
            row = covariance_N[i]
            for j in range(3):
                c[21 + 6 * i + j] = row[j]
        w, x, y, z = q_NB_wxyz
        return self._struct.pack(1, sec, nsec, *self._frame, 0.0, 0.0, 0.0, x, y, z, w, *c)


class TfPacker:
    """``tf2_msgs/TFMessage`` of fixed (parent, child) frame pairs, one stamp for all."""

    def __init__(self, pairs: Sequence[tuple[str, str]]) -> None:
        lay = _Layout()
        lay.u32()
        self._frames = []
        for parent, child in pairs:
            p, c = parent.encode(), child.encode()
            lay.header(p)
            lay.string(c)
            lay.doubles(7)
            self._frames.append((_str_args(p), _str_args(c)))
        self._struct = lay.struct()
        self._n = len(pairs)
        self._pack = self._struct.pack

    def pack_rotations(self, stamp_ns: int, *rotations_wxyz: Sequence[float]) -> bytes:
        """Every transform at ``stamp_ns`` with zero translation (the per-publication
        /tf: inertial → body, → LVLH): the fast path of :meth:`pack`."""
        sec, nsec = divmod(stamp_ns, _NS)
        if self._n == 1:
            (p, c), = self._frames
            q = rotations_wxyz[0]
            return self._pack(1, 1, sec, nsec, *p, *c, 0.0, 0.0, 0.0, q[1], q[2], q[3], q[0])
        args: list = [1, self._n]
        for (p, c), q in zip(self._frames, rotations_wxyz, strict=True):
            args += (sec, nsec, *p, *c, 0.0, 0.0, 0.0, q[1], q[2], q[3], q[0])
        return self._pack(*args)

    def pack(self, stamps_ns: Sequence[int], rotations_wxyz: Sequence[Sequence[float]],
             translations: Sequence[Sequence[float]]) -> bytes:
        args: list = [1, self._n]
        for (p, c), t_ns, q, r in zip(self._frames, stamps_ns, rotations_wxyz, translations,
                                      strict=True):
            sec, nsec = divmod(t_ns, _NS)
            args += (sec, nsec, *p, *c, *r, q[1], q[2], q[3], q[0])
        return self._struct.pack(*args)


# -- magnetics and Sun (issue 22) ---------------------------------------------------------
MAGNETIC_FIELD = "sensor_msgs/msg/MagneticField"
ILLUMINANCE = "sensor_msgs/msg/Illuminance"
VECTOR3_STAMPED = "geometry_msgs/msg/Vector3Stamped"


class EffortPacker:
    """``sensor_msgs/JointState`` of fixed joint names with ``effort`` only (``position``
    and ``velocity`` empty), as ``messages.fill_joint_efforts`` fills it: the
    ``magnetorquers/state`` message (effort = applied dipole [A m²])."""

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        lay, self._prefix = _joint_state_head(names, frame_id)
        self._n = n = len(names)
        lay.u32()  # position: empty
        lay.u32()  # velocity: empty
        lay.u32()
        lay.doubles(n)
        self._struct = lay.struct()

    def pack(self, stamp_ns: int, effort: Sequence[float]) -> bytes:
        sec, nsec = divmod(stamp_ns, _NS)
        return self._struct.pack(1, sec, nsec, *self._prefix, 0, 0, self._n, *effort)


class MagneticFieldPacker:
    """``sensor_msgs/MagneticField`` as ``messages.make_magnetic_field`` fills it: the field
    [T] in frame ``frame_id`` and a fixed 3×3 covariance [T²]."""

    def __init__(self, frame_id: str, covariance: Sequence[Sequence[float]]) -> None:
        self._struct, self._frame = _header_and_doubles(frame_id, 3 + 9)
        self._cov = tuple(float(covariance[i][j]) for i in range(3) for j in range(3))

    def pack(self, stamp_ns: int, b_S: Sequence[float]) -> bytes:
        sec, nsec = divmod(stamp_ns, _NS)
        return self._struct.pack(1, sec, nsec, *self._frame, *b_S, *self._cov)


class IlluminancePacker:
    """``sensor_msgs/Illuminance`` as ``messages.make_illuminance`` fills it: a coarse sun
    sensor's output and a fixed variance."""

    def __init__(self, frame_id: str, variance: float) -> None:
        self._struct, self._frame = _header_and_doubles(frame_id, 2)
        self._variance = float(variance)

    def pack(self, stamp_ns: int, output: float) -> bytes:
        sec, nsec = divmod(stamp_ns, _NS)
        return self._struct.pack(1, sec, nsec, *self._frame, output, self._variance)


class Vector3StampedPacker:
    """``geometry_msgs/Vector3Stamped`` in frame ``frame_id`` (a fine sun sensor's unit
    vector, sensor axes)."""

    def __init__(self, frame_id: str) -> None:
        self._struct, self._frame = _header_and_doubles(frame_id, 3)

    def pack(self, stamp_ns: int, v: Sequence[float]) -> bytes:
        sec, nsec = divmod(stamp_ns, _NS)
        return self._struct.pack(1, sec, nsec, *self._frame, *v)


def parse_stamp(data: bytes | memoryview) -> int:
    """The ``header.stamp`` [ns] of a serialized stamped message (one whose first field is a
    ``std_msgs/Header``: PoseStamped, JointState, ...), read from the CDR directly, whatever
    follows it; ValueError if the message is too short or the stamp not a ROS time."""
    if len(data) < 12:
        raise ValueError(f"{len(data)} bytes: too short for a header stamp")
    order = "<" if data[1] & 1 else ">"
    sec, nsec = struct.unpack_from(order + "iI", data, 4)
    if nsec >= _NS:
        raise ValueError(f"header.stamp.nanosec = {nsec} is not below 1e9")
    return sec * _NS + nsec


def parse_joint_state(data: bytes) -> tuple[int, list[str], list[list[float]]]:
    """A serialized ``sensor_msgs/JointState``: stamp [ns], names and the position,
    velocity and effort sequences.

    Fast DDS (and rclpy's serialize_message) sizes a message by its worst-case alignment:
    a JointState with empty ``position`` / ``velocity`` (what a controller sends) carries
    up to 7 unused bytes per empty sequence after its content, which ``rosbags`` refuses as
    a size mismatch. Trailing bytes are ignored here; ValueError if the content does not
    fit in the message."""
    order = "<" if data[1] & 1 else ">"
    body = memoryview(data)[4:]
    size = len(body)

    def u32(pos: int) -> tuple[int, int]:
        pos += -pos % 4
        return struct.unpack_from(order + "I", body, pos)[0], pos + 4

    try:
        sec, nsec = struct.unpack_from(order + "iI", body, 0)
        n, pos = u32(8)
        pos += n
        count, pos = u32(pos)
        if count > size:
            raise ValueError(f"{count} names in {size} bytes")
        names = []
        for _ in range(count):
            n, pos = u32(pos)
            if n < 1 or pos + n > size:
                raise ValueError("a name beyond the message")
            names.append(bytes(body[pos:pos + n - 1]).decode())
            pos += n
        seqs = []
        for _ in range(3):
            n, pos = u32(pos)
            if n:
                pos += -pos % 8
            if pos + 8 * n > size:
                raise ValueError("a sequence beyond the message")
            seqs.append(list(struct.unpack_from(f"{order}{n}d", body, pos)))
            pos += 8 * n
    except struct.error as exc:
        raise ValueError(f"truncated: {exc}") from None
    except UnicodeDecodeError:
        raise ValueError("a name is not UTF-8") from None
    return sec * _NS + nsec, names, seqs


def diagnostic_array_cdr(stamp_ns: int, frame_id: str,
                         statuses: Sequence[tuple[int, str, str, str,
                                                  Sequence[tuple[str, str]]]]) -> bytes:
    """A ``diagnostic_msgs/DiagnosticArray`` as CDR (little endian): ``statuses`` of
    (level, name, message, hardware_id, ((key, value), ...))."""
    out = bytearray(b"\x00\x01\x00\x00")  # encapsulation: CDR little endian

    def align(n: int) -> None:
        out.extend(b"\x00" * (-(len(out) - 4) % n))

    def u32(v: int) -> None:
        align(4)
        out.extend(struct.pack("<I", v))

    def text(v: str) -> None:
        b = v.encode()
        u32(len(b) + 1)
        out.extend(b + b"\x00")

    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    align(4)
    out.extend(struct.pack("<iI", sec, nsec))
    text(frame_id)
    u32(len(statuses))
    for level, name, message, hardware_id, values in statuses:
        out.append(level)
        text(name)
        text(message)
        text(hardware_id)
        u32(len(values))
        for key, value in values:
            text(key)
            text(value)
    return bytes(out)
