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
