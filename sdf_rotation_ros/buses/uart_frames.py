"""Device UART frames (issue 13), no ROS, no I/O: encoding, payloads and a streaming
decoder that resynchronises on the sync word.

Frame: sync ``0xEB 0x90``, uint8 type, uint8 payload length, payload, CRC-16/CCITT-FALSE
(poly 0x1021, init 0xFFFF, no reflection, no final XOR) over type, length and payload,
big-endian. Payloads in the UART's byte order (``little`` or ``big``); see
docs/reference/icd.md, "Device UART frames", for every byte.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping, Sequence

SYNC = b"\xeb\x90"
HEADER_BYTES = 4  # sync, type, length
CRC_BYTES = 2
OVERHEAD_BYTES = HEADER_BYTES + CRC_BYTES
MAX_PAYLOAD = 255

TYPE_IMU = 0x01  # uint32 sample count, float32 rate[3] [rad/s], float32 acceleration[3] [m/s²]
TYPE_STAR_TRACKER = 0x02  # uint32 sample count, float64 q (x, y, z, w), uint8 valid
TYPE_WHEELS = 0x03  # float32 speed[N] [rad/s]
TYPE_MAGNETOMETER = 0x04  # uint32 sample count, float32 B[3] [T, sensor axes]
# uint32 sample count, then coarse: float32 output, fine: float32 unit vector[3] [sensor
# axes]; uint8 valid
TYPE_SUN_SENSOR = 0x05
TYPE_WHEEL_TORQUE = 0x10  # in: float32 motor torque[N] [N m]
TYPE_MAGNETORQUER_DIPOLE = 0x11  # in: float32 dipole[N] [A m²]
TYPE_SYNC = 0x7F  # in: a 4-byte token; echoed at once, after every frame before it is taken

IMU_PAYLOAD = 4 + 6 * 4
STAR_TRACKER_PAYLOAD = 4 + 4 * 8 + 1
MAGNETOMETER_PAYLOAD = 4 + 3 * 4
COARSE_SUN_PAYLOAD = 4 + 4 + 1
FINE_SUN_PAYLOAD = 4 + 3 * 4 + 1
F32_MAX = 3.4028234663852886e38


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _crc_table()


def crc16_ccitt_false(data: bytes | bytearray | memoryview, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (check value 0x29B1 for ``b"123456789"``)."""
    table = _TABLE
    for b in bytes(data):
        crc = ((crc << 8) & 0xFF00) ^ table[(crc >> 8) ^ b]
    return crc


def encode_frame(frame_type: int, payload: bytes) -> bytes:
    """One frame: sync, type, length, ``payload``, CRC (big-endian)."""
    if not 0 <= frame_type <= 0xFF or len(payload) > MAX_PAYLOAD:
        raise ValueError(f"frame type {frame_type} or payload of {len(payload)} bytes out of range")
    body = bytes((frame_type, len(payload))) + payload
    return SYNC + body + crc16_ccitt_false(body).to_bytes(2, "big")


def order_char(byte_order: str) -> str:
    """The :mod:`struct` prefix of a UART byte order (``little`` or ``big``)."""
    return "<" if byte_order == "little" else ">"


def _f32(values: Sequence[float]) -> list[float]:
    """``values`` as float32 can carry them: beyond its range ±inf (struct would raise)."""
    out = [float(v) for v in values]
    return [math.copysign(math.inf, v) if math.isfinite(v) and abs(v) > F32_MAX else v
            for v in out]


def imu_payload(count: int, rate_M: Sequence[float], accel_M: Sequence[float],
                byte_order: str) -> bytes:
    """Type 0x01: sample ``count`` (uint32, wraps), rate [rad/s] and specific force
    [m/s²] in the IMU's mount axes, float32."""
    return struct.pack(f"{order_char(byte_order)}I6f", count & 0xFFFFFFFF,
                       *_f32((*rate_M, *accel_M)))


def star_tracker_payload(count: int, q_xyzw: Sequence[float], valid: bool,
                         byte_order: str) -> bytes:
    """Type 0x02: sample ``count`` (uint32, wraps), measured body → inertial attitude
    (x, y, z, w) float64 (zeros when not ``valid``), uint8 valid."""
    return struct.pack(f"{order_char(byte_order)}I4dB", count & 0xFFFFFFFF,
                       *(float(x) for x in q_xyzw), 1 if valid else 0)


def magnetometer_payload(count: int, b_S: Sequence[float], byte_order: str) -> bytes:
    """Type 0x04: sample ``count`` (uint32, wraps), measured field [T] in the
    magnetometer's sensor axes, float32."""
    return struct.pack(f"{order_char(byte_order)}I3f", count & 0xFFFFFFFF, *_f32(b_S))


def coarse_sun_payload(count: int, output: float, byte_order: str) -> bytes:
    """Type 0x05, a coarse sun sensor (L = 9): sample ``count`` (uint32, wraps), output
    (float32, the unit of ``scale``), uint8 valid (always 1)."""
    return struct.pack(f"{order_char(byte_order)}IfB", count & 0xFFFFFFFF,
                       *_f32((output,)), 1)


def fine_sun_payload(count: int, vector_S: Sequence[float], valid: bool,
                     byte_order: str) -> bytes:
    """Type 0x05, a fine sun sensor (L = 17): sample ``count`` (uint32, wraps), measured
    Sun unit vector in sensor axes (float32, zeros when not ``valid``), uint8 valid."""
    v = vector_S if valid else (0.0, 0.0, 0.0)
    return struct.pack(f"{order_char(byte_order)}I3fB", count & 0xFFFFFFFF, *_f32(v),
                       1 if valid else 0)


def wheels_payload(speeds: Sequence[float], byte_order: str) -> bytes:
    """Type 0x03: wheel speeds relative to the body [rad/s], float32, in ``wheel_names``
    order."""
    return struct.pack(f"{order_char(byte_order)}{len(speeds)}f", *_f32(speeds))


def wheel_torque_payload(torques: Sequence[float], byte_order: str) -> bytes:
    """Type 0x10: motor torques [N m], float32, in ``wheel_names`` order."""
    return struct.pack(f"{order_char(byte_order)}{len(torques)}f", *_f32(torques))


def dipole_payload(dipoles: Sequence[float], byte_order: str) -> bytes:
    """Type 0x11: magnetorquer dipoles [A m²], float32, in ``magnetorquer_names`` order."""
    return struct.pack(f"{order_char(byte_order)}{len(dipoles)}f", *_f32(dipoles))


def decode_floats(payload: bytes, byte_order: str) -> tuple[float, ...]:
    """A payload of float32 values (types 0x03, 0x10 and 0x11)."""
    return struct.unpack(f"{order_char(byte_order)}{len(payload) // 4}f", payload)


class FrameDecoder:
    """Streaming decoder: feed bytes as they come, take whole frames with a good CRC.

    ``accept`` maps each frame type this end takes to its payload length; a header of
    another type or length is refused at once (``bad_header``), without waiting for a
    payload it does not have. After a bad header or CRC only the sync word is dropped
    and the search goes on from the next byte, so a frame that follows garbage or a
    damaged frame is still found. A frame with a bad CRC that has a sync word inside
    was cut short by the next frame: counted ``partial`` (else ``bad_crc``); so is a
    frame still incomplete ``timeout_ns`` after its sync word arrived (:meth:`expire`).
    Bytes before a sync word are counted ``garbage_bytes``. Memory is bounded by the
    longest accepted frame.
    """

    def __init__(self, accept: Mapping[int, int], timeout_ns: int) -> None:
        self.accept = dict(accept)
        self.timeout_ns = timeout_ns
        self.buf = bytearray()
        self.since_ns: int | None = None  # when the pending frame's sync word arrived
        self.frames = 0
        self.bad_crc = 0
        self.bad_header = 0
        self.partial = 0
        self.garbage_bytes = 0
        self.last_bad = b""  # the bytes of the latest refused frame (for the log)

    def feed(self, data: bytes, now_ns: int) -> list[tuple[int, bytes]]:
        """Frames completed by ``data`` (received at ``now_ns``): ``(type, payload)``."""
        self.buf += data
        out: list[tuple[int, bytes]] = []
        buf = self.buf
        while True:
            i = buf.find(SYNC)
            if i < 0:
                keep = 1 if buf[-1:] == SYNC[:1] else 0  # maybe the first half of a sync
                self.garbage_bytes += len(buf) - keep
                del buf[:len(buf) - keep]
                self.since_ns = None
                break
            if i:
                self.garbage_bytes += i
                del buf[:i]
                self.since_ns = None
            if self.since_ns is None:
                self.since_ns = now_ns
            if len(buf) < HEADER_BYTES:
                break
            frame_type, length = buf[2], buf[3]
            if self.accept.get(frame_type) != length:
                self.bad_header += 1
                self._refuse(HEADER_BYTES)
                continue
            total = OVERHEAD_BYTES + length
            if len(buf) < total:
                break
            body = bytes(buf[2:total - CRC_BYTES])
            if crc16_ccitt_false(body) == int.from_bytes(buf[total - 2:total], "big"):
                out.append((frame_type, body[2:]))
                self.frames += 1
                del buf[:total]
                self.since_ns = None
                continue
            if buf.find(SYNC, 2, total) >= 0:
                self.partial += 1
            else:
                self.bad_crc += 1
            self._refuse(total)
        return out

    def expire(self, now_ns: int) -> list[tuple[int, bytes]]:
        """Drop a frame still incomplete ``timeout_ns`` after its sync word (``partial``);
        frames found in its bytes."""
        if self.since_ns is None or now_ns - self.since_ns < self.timeout_ns:
            return []
        if len(self.buf) >= 2 and self.buf[:2] == SYNC:
            self.partial += 1
            self._refuse(len(self.buf))
        self.since_ns = None
        return self.feed(b"", now_ns)

    def _refuse(self, n: int) -> None:
        """Drop the sync word at the front (the rest is searched again)."""
        self.last_bad = bytes(self.buf[:n])
        del self.buf[:2]
        self.since_ns = None
