"""The device UART frames as the ICD gives them, decoded with ``struct`` and
``binascii.crc_hqx`` (with init 0xFFFF it is CRC-16/CCITT-FALSE): nothing of the package,
so that the tests check the package against the ICD, not against itself; and a pty
client as C flight software opens one."""

from __future__ import annotations

import binascii
import os
import struct


def crc(data: bytes) -> int:
    return binascii.crc_hqx(data, 0xFFFF)


def parse(stream: bytes) -> list[tuple[int, bytes]]:
    """Every frame of a clean stream (asserts that nothing else is in it)."""
    out, i = [], 0
    while i < len(stream):
        assert stream[i:i + 2] == b"\xeb\x90", (i, stream[i:i + 8].hex())
        ftype, n = stream[i + 2], stream[i + 3]
        end = i + 4 + n + 2
        assert end <= len(stream), "a frame cut off"
        (got,) = struct.unpack(">H", stream[end - 2:end])
        assert got == crc(stream[i + 2:end - 2])
        out.append((ftype, stream[i + 4:end - 2]))
        i = end
    return out


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def frame(ftype: int, payload: bytes) -> bytes:
    body = bytes((ftype, len(payload))) + payload
    return b"\xeb\x90" + body + struct.pack(">H", crc(body))


def torque_frame(torques, order: str = "<") -> bytes:
    return frame(0x10, struct.pack(f"{order}{len(torques)}f", *torques))


def sync_frame(token: int) -> bytes:
    """A sync request (type 0x7F, a uint32 token), which the node echoes."""
    return frame(0x7F, struct.pack("<I", token))


def wait_sync(fd: int, token: int, timeout_s: float = 10.0) -> list[tuple[int, bytes]]:
    """Read from ``fd`` until the echo of sync ``token``; the frames before it."""
    import time

    data = b""
    want = sync_frame(token)
    end = time.monotonic() + timeout_s
    while want not in data:
        assert time.monotonic() < end, f"no echo of sync {token}"
        data += read_all(fd)
        time.sleep(0.0002)
    before, _, after = data.partition(want)
    assert after == b"", "bytes after the echo"
    return parse(before)


def client(path: str) -> int:
    """The pty as a C client opens it: O_NOCTTY, raw, non-blocking here."""
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    return fd


def read_all(fd: int) -> bytes:
    out = bytearray()
    while True:
        try:
            data = os.read(fd, 65536)
        except BlockingIOError:
            return bytes(out)
        if not data:
            return bytes(out)
        out += data
