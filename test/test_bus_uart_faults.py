"""Fault injection on the device UARTs without ROS (issue 23): a Simulator and its ports
on ptys (the Rig of test_bus_uart.py), frames decoded here from the ICD (``struct`` and
``binascii.crc_hqx``), each faulted run against an unfaulted twin:

- ``garbage``: a sensor's frames go out with a wrong CRC, the rest of the frame unchanged;
- link faults out (frames) and in (command frames): ``drop`` at p = 0.3 within 3 sigma and
  reproducible, ``delay`` shifting exactly in simulation time, ``corrupt`` flipping exactly
  one bit (a corrupted command refused by the decoder's checks and counted);
- two identical runs with faults give identical bytes.
"""

from __future__ import annotations

import math
import os
import struct
import time

import pytest
from test_bus_uart import Rig, poll_until
from uart_helpers import crc, read_all, torque_frame

MS = 1_000_000


def split(stream: bytes) -> list[bytes]:
    """The frames of a stream by their length fields (the CRC not checked)."""
    out, i = [], 0
    while i < len(stream):
        assert stream[i:i + 2] == b"\xeb\x90", (i, stream[i:i + 8].hex())
        end = i + 6 + stream[i + 3]
        out.append(stream[i:end])
        i = end
    assert i == len(stream)
    return out


def crc_ok(frame: bytes) -> bool:
    return struct.unpack(">H", frame[-2:])[0] == crc(frame[2:-2])


class Reader:
    """What a port wrote to its pty, read in full: the port's ``bytes_out`` (+ sync
    echoes, none here) says how much is on its way."""

    def __init__(self, rig: Rig, name: str) -> None:
        self.rig, self.name, self.data = rig, name, bytearray()

    def drain(self) -> bytes:
        port = self.rig.ports[self.name]
        start = len(self.data)
        end = time.monotonic() + 10.0
        while len(self.data) < port.counters["bytes_out"]:
            assert time.monotonic() < end, "frames did not arrive"
            self.data += read_all(self.rig.fds[self.name])
        assert len(self.data) == port.counters["bytes_out"]
        return bytes(self.data[start:])


def within_3_sigma(k: int, n: int, p: float) -> bool:
    return abs(k - n * p) <= 3 * math.sqrt(n * p * (1 - p))


def is_subsequence(short: list, long: list) -> bool:
    it = iter(long)
    return all(any(x == y for y in it) for x in short)


def frames(tmp, name: str, calls: int, n: int, faults=(), sub: str = "r",
           raw: bool = False) -> tuple[list, Rig]:
    """Per call of ``n`` steps, the frames ``name``'s UART wrote (``raw``: its bytes); the
    Rig (closed)."""
    rig = Rig(tmp / sub)
    try:
        for args in faults:
            rig.sim.set_fault(*args)
        reader = Reader(rig, name)
        out = []
        for _ in range(calls):
            rig.step(n)
            data = reader.drain()
            out.append(data if raw else split(data))
        return out, rig
    finally:
        rig.close()


def flat(chunks) -> list[bytes]:
    return [f for c in chunks for f in c]


# -- garbage -----------------------------------------------------------------------------
def test_garbage_frames_carry_a_wrong_crc_and_nothing_else_changes(tmp_path):
    t = 300 * MS
    want, ref = frames(tmp_path, "star_tracker", 60, 10, sub="ref")
    got, rig = frames(tmp_path, "star_tracker", 60, 10,
                      [("star_tracker", "garbage", (), t)], sub="bad")
    stamps = [r.stamp_ns for r in ref.readings if r.name == "star_tracker"]
    want, got = flat(want), flat(got)
    assert len(want) == len(got) == len(stamps) > 5
    for a, b, stamp in zip(want, got, stamps, strict=True):
        assert crc_ok(a)
        assert crc_ok(b) == (stamp < t)
        assert b[:-2] == a[:-2]
        if stamp >= t:
            assert struct.unpack(">H", b[-2:])[0] == crc(a[2:-2]) ^ 0xFFFF
    assert rig.ports["star_tracker"].counters["garbage_sent"] == sum(s >= t for s in stamps)


def test_an_imu_channel_in_garbage_makes_the_imu_frame_garbage(tmp_path):
    got, _ = frames(tmp_path, "imu", 20, 10, [("imu.accel", "garbage")])
    got = flat(got)
    assert len(got) == 41 and not any(crc_ok(f) for f in got)


# -- link faults out -------------------------------------------------------------------
def test_drop_out_loses_30_percent_of_the_frames_within_3_sigma_reproducibly(tmp_path):
    fault = [("uart.imu", "drop", (0.3,))]
    want, _ = frames(tmp_path, "imu", 100, 100, sub="ref")
    got, rig = frames(tmp_path, "imu", 100, 100, fault, sub="a")
    again, _ = frames(tmp_path, "imu", 100, 100, fault, sub="b")
    want, got = flat(want), flat(got)
    n, lost = len(want), len(want) - len(got)
    assert n == 2001
    assert within_3_sigma(lost, n, 0.3), lost
    assert is_subsequence(got, want)
    assert flat(again) == got
    port = rig.ports["imu"]
    assert port.snapshot()["uart_imu_fault_dropped_out"] == lost
    assert port.counters["overruns"] == 0  # a lost frame took its time on the line only


def test_delay_out_shifts_the_frames_by_exactly_its_simulation_time(tmp_path):
    d = 50 * MS
    want, ref = frames(tmp_path, "imu", 100, 5, sub="ref")
    got, rig = frames(tmp_path, "imu", 100, 5, [("uart.imu", "delay", (d / 1e9,))],
                      sub="late")
    stamps = [r.stamp_ns for r in ref.readings if r.name == "imu"]
    want = flat(want)
    assert len(want) == len(stamps)
    for k, chunk in enumerate(got):  # call k ends at (k + 1) * 5 ms
        hi = (k + 1) * 5 * MS
        lo = -1 if k == 0 else k * 5 * MS
        assert chunk == [f for f, s in zip(want, stamps, strict=True) if lo < s + d <= hi], k
    assert not flat(got[:9]) and flat(got[10:])
    assert rig.ports["imu"].snapshot()["uart_imu_fault_delayed_out"] == len(want)


def test_corrupt_out_flips_exactly_one_bit_per_frame(tmp_path):
    want, _ = frames(tmp_path, "star_tracker", 40, 250, sub="ref")
    got, rig = frames(tmp_path, "star_tracker", 40, 250,
                      [("uart.star_tracker", "corrupt", (1.0,))], sub="bad", raw=True)
    want, stream = flat(want), b"".join(got)
    assert len(want) == 101 and len(stream) == sum(map(len, want))
    got, i = [], 0  # cut where the clean frames end (a flipped length byte misleads)
    for f in want:
        got.append(stream[i:i + len(f)])
        i += len(f)
    positions = set()
    for a, b in zip(want, got, strict=True):
        diff = int.from_bytes(a, "big") ^ int.from_bytes(b, "big")
        assert len(a) == len(b) and diff.bit_count() == 1
        assert b[:2] != b"\xeb\x90" or not crc_ok(b)  # a receiver refuses it
        positions.add(diff.bit_length())
    assert len(positions) > 50
    assert rig.ports["star_tracker"].snapshot()[
        "uart_star_tracker_fault_corrupted_out"] == 101


# -- link faults in --------------------------------------------------------------------
@pytest.fixture
def rig(tmp_path):
    r = Rig(tmp_path)
    yield r
    r.close()


REFUSED = ("bad_crc", "bad_header", "partial", "garbage_bytes")


def send_commands(rig: Rig, n: int) -> tuple[list[int], list[int]]:
    """``n`` torque commands, one per step: per command 1 if it was carried out, and how
    much the decoder's refusal counters grew."""
    port = rig.ports["wheels"]
    taken, refused = [], []
    for k in range(n):
        before = port.counters["commands"]
        bad = sum(port.counters[c] for c in REFUSED)
        os.write(rig.fds["wheels"], torque_frame([1e-5 * (k % 7), 0.0, 0.0, 0.0]))
        # frames_in: as they arrived, before the link's fault
        poll_until(port, rig.sim, lambda k=k: port.decoder.frames >= k + 1, "the frame")
        rig.step(1)
        taken.append(port.counters["commands"] - before)
        refused.append(sum(port.counters[c] for c in REFUSED) - bad)
    return taken, refused


def test_drop_in_loses_30_percent_of_the_commands_reproducibly(tmp_path):
    patterns = []
    for k in range(2):
        r = Rig(tmp_path / str(k))
        try:
            r.sim.set_fault("uart.wheels", "drop", [0.3])
            port = r.ports["wheels"]
            taken, refused = send_commands(r, 400)
            assert refused == [0] * 400
            assert port.snapshot()["uart_wheels_fault_dropped_in"] == taken.count(0)
            patterns.append(taken)
        finally:
            r.close()
    assert set(patterns[0]) == {0, 1} and within_3_sigma(patterns[0].count(0), 400, 0.3)
    assert patterns[0] == patterns[1]


def test_a_corrupted_command_frame_is_refused_by_the_decoder_and_counted(rig):
    rig.sim.set_fault("uart.wheels", "corrupt", [1.0])
    port = rig.ports["wheels"]
    n = 40
    taken, refused = send_commands(rig, n)
    c = port.snapshot()
    assert taken == [0] * n and c["uart_wheels_commands"] == 0
    assert c["uart_wheels_fault_corrupted_in"] == n
    assert all(refused)  # each one refused by a check (CRC, header, or a lost sync word)
    assert c["uart_wheels_bad_crc"] > 0 and c["uart_wheels_frames_in"] == n
    assert rig.sim.held_motor_commands == (0.0,) * 4
    assert any(k == "uart_wheels_input" for k, _ in rig.warnings)


def test_delay_in_takes_a_command_exactly_its_delay_later(rig):
    rig.sim.set_fault("uart.wheels", "delay", [0.02])
    port = rig.ports["wheels"]
    rig.step(3)
    t0 = rig.sim.time_ns
    os.write(rig.fds["wheels"], torque_frame([1e-3, 0.0, 0.0, 0.0]))
    poll_until(port, rig.sim, lambda: port.decoder.frames == 1, "the frame")
    taken_at = None
    for _ in range(40):
        now = rig.sim.time_ns
        rig.step(1)
        if taken_at is None and port.counters["commands"] == 1:
            taken_at = now
    assert taken_at == t0 + 20 * MS
    assert port.snapshot()["uart_wheels_fault_delayed_in"] == 1


# -- determinism ---------------------------------------------------------------------------
def test_two_identical_runs_with_faults_give_identical_bytes(tmp_path):
    streams = []
    for k in range(2):
        r = Rig(tmp_path / str(k))
        try:
            r.sim.set_fault("uart.imu", "corrupt", [0.3])
            r.sim.set_fault("uart.star_tracker", "drop", [0.5])
            r.sim.set_fault("star_tracker", "garbage", t_ns=400 * MS)
            r.sim.set_fault("uart.wheels", "delay", [0.007], t_ns=200 * MS)
            readers = {n: Reader(r, n) for n in r.fds}
            for n in (33, 100, 250, 117, 500):
                r.step(n)
                for rd in readers.values():
                    rd.drain()
            streams.append({n: bytes(rd.data) for n, rd in readers.items()})
        finally:
            r.close()
    assert all(len(v) > 150 for v in streams[0].values())
    assert streams[0] == streams[1]
