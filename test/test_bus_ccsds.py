"""The CCSDS/UDP bus without ROS: a Simulator with ``config/microsat.yaml`` and its
:class:`CcsdsUdpPort` on OS-chosen loopback ports, checked with a decoder written here
from the interface control document (``struct`` only, not the code's library):

- every telemetry packet's primary header (version, type, flag, APID, sequence flags,
  per-APID sequence count, length), cFE time and payload against the samples and readings
  of an independent run, for cfe7/cfe6 and little/big payloads; sequence counts wrap at
  2^14; housekeeping at 1 Hz of simulation time with the counters;
- telecommands built here (checksum by hand) move the spacecraft exactly as the same
  ``sim.wheel_command`` / ``sim.command`` calls do; envelope rejections are counted;
- every class of bad datagram (empty, short, length field, checksum, telemetry type,
  unknown id, function code, payload length, 64 KiB of random bytes) changes nothing but
  its counter and the command error counter, and logs one clipped line;
- a flood is taken at most MAX_DATAGRAMS_PER_POLL a poll; a port in use is one line.
"""

from __future__ import annotations

import dataclasses
import functools
import operator
import random
import socket
import struct
from pathlib import Path

import pytest

from sdf_rotation_ros.buses import ccsds_udp
from sdf_rotation_ros.buses.ccsds_udp import CcsdsUdpPort
from sdf_rotation_ros.config import ConfigError, build_config, load_params_file
from sdf_rotation_ros.simulator import ImuReading, Simulator, StarTrackerReading

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
LOOPBACK = "127.0.0.1"
WHEELS = ("rw_a", "rw_b", "rw_c", "rw_d")


# -- the independent decoder (from the README's interface control document) -------------
def parse(pkt: bytes, header: str = "cfe7") -> dict:
    """One telemetry packet: its header fields and payload bytes."""
    w0, w1, w2 = struct.unpack(">HHH", pkt[:6])
    out = {"msg_id": w0, "version": w0 >> 13, "type": (w0 >> 12) & 1, "shf": (w0 >> 11) & 1,
           "apid": w0 & 0x7FF, "seq_flags": w1 >> 14, "seq": w1 & 0x3FFF, "length": w2}
    seconds, sub = struct.unpack(">IH", pkt[6:12])
    out["time_s"] = seconds + sub / 65536.0
    out["seconds"], out["sub"] = seconds, sub
    n = 16 if header == "cfe7" else 12
    out["spare"] = pkt[12:n]
    out["payload"] = pkt[n:]
    return out


def xor_all(data: bytes) -> int:
    return functools.reduce(operator.xor, data, 0xFF)


def telecommand(fc: int, payload: bytes, seq: int = 0, msg_id: int = 0x1890,
                fix_checksum: bool = True) -> bytes:
    """A cFE command packet built from the ICD: primary header, function code, checksum."""
    pkt = bytearray(struct.pack(">HHHBB", msg_id, 0xC000 | seq, 8 + len(payload) - 7, fc, 0))
    pkt += payload
    if fix_checksum:
        pkt[7] = xor_all(bytes(pkt))  # 0xFF ^ all bytes with the checksum byte 0
    return bytes(pkt)


def config(**extra):
    values = load_params_file(str(MICROSAT))
    # the fixed Sun (sun_direction) whatever the file's sun.model: the star tracker sees
    # stars in these tests
    values.update({"ccsds_udp.enabled": True, "ccsds_udp.listen_port": 0,
                   "start_time": 2.0, "sun.model": "fixed", **extra})
    return build_config(values)


class Bus:
    """A simulator, its port, a telemetry receiver and a command sender, on loopback."""

    make_config = staticmethod(config)  # the config of ``extra`` (a subclass gives its own)

    def __init__(self, **extra) -> None:
        self.rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.rx.bind((LOOPBACK, 0))
        self.rx.setblocking(False)
        cfg = self.make_config(**{"ccsds_udp.telemetry_port": self.rx.getsockname()[1],
                                  **extra})
        self.sim = Simulator(cfg)
        self.sim.start(cfg.start_time_ns)
        self.logs: list[tuple[str, str]] = []
        self.port = CcsdsUdpPort(cfg.ccsds_udp, self.sim, lambda k, t: self.logs.append((k, t)))
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.addr = (LOOPBACK, self.port.listen_port)

    def send(self, data: bytes) -> None:
        self.tx.sendto(data, self.addr)

    def step(self, n: int) -> tuple[list, list]:
        self.port.poll(self.sim.time_ns)
        samples = self.sim.step(n)
        readings = self.sim.take_readings()
        self.port.emit(samples, readings)
        return samples, readings

    def received(self) -> list[bytes]:
        out = []
        while True:
            try:
                out.append(self.rx.recv(70000))
            except BlockingIOError:
                return out

    def close(self) -> None:
        self.port.close()
        self.port.close()  # idempotent
        self.rx.close()
        self.tx.close()


@pytest.fixture
def bus():
    b = Bus()
    yield b
    b.close()


def offline(**extra) -> Simulator:
    cfg = config(**extra)
    sim = Simulator(cfg)
    sim.record_invalid_readings(True)
    sim.start(cfg.start_time_ns)
    return sim


# -- telemetry ---------------------------------------------------------------------------
@pytest.mark.parametrize("header,order", [("cfe7", "little"), ("cfe6", "big"),
                                          ("cfe6", "little"), ("cfe7", "big")])
def test_telemetry_matches_the_icd_and_an_independent_run(header, order):
    b = Bus(**{"ccsds_udp.header": header, "ccsds_udp.byte_order": order})
    try:
        samples, readings = b.step(1100)  # 1.1 s: housekeeping at 2 s and 3 s
        pkts = [parse(p, header) for p in b.received()]
    finally:
        b.close()
    ref = offline()
    want_samples = ref.step(1100)
    want_readings = ref.take_readings()
    assert samples == want_samples and readings == want_readings
    o = "<" if order == "little" else ">"
    seq: dict[int, int] = {}
    by_id: dict[int, list[dict]] = {}
    last_time = -1.0
    for p in pkts:
        assert (p["version"], p["type"], p["shf"], p["seq_flags"]) == (0, 0, 1, 3)
        assert p["msg_id"] & 0xF800 == 0x0800
        assert p["length"] == (16 if header == "cfe7" else 12) + len(p["payload"]) - 7
        assert p["spare"] == (bytes(4) if header == "cfe7" else b"")
        assert p["seq"] == seq.get(p["apid"], 0)
        seq[p["apid"]] = p["seq"] + 1
        assert p["time_s"] >= last_time  # in time order
        last_time = p["time_s"]
        by_id.setdefault(p["msg_id"], []).append(p)

    def stamp(p):  # cFE time back to ns: seconds + subseconds (truncated to 2^-16 s)
        return p["seconds"] * 10**9 + p["sub"] * 10**9 / 65536

    truth = by_id[0x0891]
    assert len(truth) == len(want_samples) == 111  # with the start publication at 2 s
    for p, s in zip(truth, want_samples, strict=True):
        assert 0 <= s.stamp_ns - stamp(p) < 10**9 / 65536
        x, y, z, w, *omega = struct.unpack(o + "7d", p["payload"])
        assert (w, x, y, z) == s.q_NB and tuple(omega) == s.omega_B
    wheels = by_id[0x08B0]
    for p, s in zip(wheels, want_samples, strict=True):
        v = struct.unpack(o + "8d", p["payload"])
        assert v[:4] == s.wheels.speed_rad_s and v[4:] == s.wheels.torque_Nm
    imu = [r for r in want_readings if isinstance(r, ImuReading)]
    trk = [r for r in want_readings if isinstance(r, StarTrackerReading)]
    assert len(by_id[0x0892]) == len(imu) > 200 and len(by_id[0x08A0]) == len(trk) > 10
    for p, r in zip(by_id[0x0892], imu, strict=True):
        assert 0 <= r.stamp_ns - stamp(p) < 10**9 / 65536
        v = struct.unpack(o + "6d", p["payload"])
        assert v[:3] == r.rate_M and v[3:] == r.accel_M
    for p, r in zip(by_id[0x08A0], trk, strict=True):
        x, y, z, w, valid = struct.unpack(o + "4dB", p["payload"][:33])
        assert p["payload"][33:] == bytes(7)
        assert valid == int(r.valid) == 1 and (w, x, y, z) == r.q_NB
    hk = by_id[0x0890]
    assert [(h["seconds"], h["sub"]) for h in hk] == [(2, 0), (3, 0)]
    for h in hk:
        assert len(h["payload"]) == 28
        assert struct.unpack(o + "BBH6I", h["payload"]) == (0,) * 9
    cfg = ref.config  # and the packets of issue 22's devices, if microsat.yaml has them
    fine = [s for s in cfg.sun_sensors if s.type == "fine"]
    assert set(by_id) == {0x0890, 0x0891, 0x0892, 0x08A0, 0x08B0,
                          *([0x08B1] if cfg.magnetorquers else []),
                          *(0x08C0 + k for k in range(len(cfg.magnetometers))),
                          *([0x08D0] if len(fine) < len(cfg.sun_sensors) else []),
                          *(0x08D1 + k for k in range(len(fine)))}


def test_invalid_tracker_sample_is_sent_with_valid_0():
    # the tracker blinds above 3 deg/s: spin at 0.1 rad/s
    b = Bus(initial_angular_velocity=[0.0, 0.0, 0.1])
    try:
        b.step(200)
        trk = [parse(p) for p in b.received() if p[:2] == b"\x08\xa0"]
    finally:
        b.close()
    assert len(trk) >= 2
    for p in trk:
        x, y, z, w, valid = struct.unpack("<4dB", p["payload"][:33])
        assert valid == 0 and (x, y, z, w) == (0.0, 0.0, 0.0, 0.0)


def test_sequence_count_wraps_at_16384(bus):
    sample = bus.sim.step(10)[-1]
    raw: list[bytes] = []
    for k in range(16390):
        bus.port.emit([dataclasses.replace(sample, stamp_ns=sample.stamp_ns + k)], [])
        if k % 1000 == 0:
            raw += bus.received()  # keep the receiver's buffer from overflowing
    pkts = [parse(p) for p in raw + bus.received()]
    truth = [p["seq"] for p in pkts if p["apid"] == 0x091]
    assert truth == [k % 16384 for k in range(16390)]  # no packet lost on loopback
    assert truth[16382:16386] == [16382, 16383, 0, 1]


def test_reset_keeps_sequence_counts_and_restarts_the_hk_grid(bus):
    bus.step(1000)
    before = [parse(p) for p in bus.received()]
    bus.sim.reset(bus.sim.config.start_time_ns)
    bus.step(20)
    after = [parse(p) for p in bus.received()]
    last = max(p["seq"] for p in before if p["apid"] == 0x091)
    first = next(p for p in after if p["apid"] == 0x091)
    assert first["seq"] == last + 1 and first["time_s"] == 2.0
    hk = [p for p in after if p["apid"] == 0x090]
    assert len(hk) == 1 and hk[0]["time_s"] == 2.0


# -- telecommands ------------------------------------------------------------------------
def test_commands_over_udp_equal_the_simulator_calls_bit_for_bit(bus):
    ref = offline()
    bus.step(50)
    ref.step(50)
    torques = (0.0015, -0.001, 0.0005, -0.00025)
    bus.send(telecommand(2, struct.pack("<4d", *torques)))
    # point 1 = application_point_names[0]; microsat has the default points
    point = next(iter(bus.sim.config.points))
    wrench = struct.pack("<B7x6d", 1, 0.01, -0.02, 0.0, 0.0, 0.0, 0.001)
    bus.send(telecommand(3, wrench, seq=1))
    bus.send(telecommand(3, struct.pack("<B7x6d", 0, 0.0, 0.0, 0.0, 0.0, 0.0005, 0.0), seq=2))
    t = ref.time_ns
    assert ref.wheel_command(t, "x", WHEELS, torques, t) is None
    assert ref.command(t, "a", point, (0.01, -0.02, 0.0), (0.0, 0.0, 0.001), t) is None
    assert ref.command(t, "b", "", (0.0, 0.0, 0.0), (0.0, 0.0005, 0.0), t) is None
    got, _ = bus.step(300)
    want = ref.step(300)
    assert [(s.q_NB, s.omega_B, s.wheels) for s in got] == \
        [(s.q_NB, s.omega_B, s.wheels) for s in want]
    assert got[-1].wheels.torque_Nm == torques  # it did act
    assert abs(got[-1].omega_B[1] - want[0].omega_B[1]) > 0  # and moved the body
    snap = bus.port.snapshot()
    assert snap["ccsds_udp_commands"] == 3 and snap["ccsds_udp_command_errors"] == 0
    assert bus.sim.counters["wheel_commands_accepted"] == 1
    assert bus.sim.counters["commands_accepted"] == 2


def test_big_endian_commands():
    b = Bus(**{"ccsds_udp.byte_order": "big"})
    try:
        b.send(telecommand(2, struct.pack(">4d", 0.001, 0.0, 0.0, 0.0)))
        samples, _ = b.step(20)
    finally:
        b.close()
    assert samples[-1].wheels.torque_Nm == (0.001, 0.0, 0.0, 0.0)


def test_noop_reset_counters_and_housekeeping(bus):
    bus.send(telecommand(0, b""))
    bus.send(telecommand(0, b"", seq=1))
    bus.send(b"")
    bus.send(telecommand(2, struct.pack("<4d", 0.0, 0.0, 0.0, float("nan"))))  # non-finite
    bus.step(1000)
    hk = [parse(p) for p in bus.received() if p[:2] == b"\x08\x90"]
    # the first housekeeping went out at the first publication, after the poll
    assert struct.unpack("<BBH6I", hk[0]["payload"]) == (2, 2, 0, 4, 1, 0, 0, 0, 1)
    bus.send(telecommand(1, b""))
    bus.step(1000)
    hk = [parse(p) for p in bus.received() if p[:2] == b"\x08\x90"]
    assert struct.unpack("<BBH6I", hk[-1]["payload"]) == (0,) * 9
    assert bus.sim.counters["rejected_non_finite"] == 1


def test_envelope_rejections_are_counted(bus):
    cfg = bus.sim.config
    too_much = struct.pack("<B7x6d", 0, 0.0, 0.0, 0.0, 0.0, 0.0, 2 * cfg.max_torque)
    bus.send(telecommand(3, too_much))
    bus.send(telecommand(3, struct.pack("<B7x6d", 99, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
    q0 = bus.sim.state()
    bus.port.poll(bus.sim.time_ns)
    assert bus.sim.counters["rejected_over_limit"] == 1
    snap = bus.port.snapshot()
    assert snap["ccsds_udp_rejected"] == 2 and snap["ccsds_udp_command_errors"] == 2
    assert snap["ccsds_udp_commands"] == 0
    assert bus.sim.state() == q0 and bus.sim.net_wrench.torque_B == (0.0, 0.0, 0.0)
    assert any("point index 99" in t for _, t in bus.logs)


def _bad_datagrams() -> dict[str, tuple[bytes, str]]:
    ok = telecommand(0, b"")
    wrong_sum = bytearray(ok)
    wrong_sum[7] ^= 0x01
    rng = random.Random(13)
    noise = bytes(rng.getrandbits(8) for _ in range(65507))  # the largest IPv4 datagram
    return {
        "empty": (b"", "bad_length"),
        "short": (ok[:5], "bad_length"),
        "primary_only": (struct.pack(">HHH", 0x1890, 0xC000, 0), "bad_length"),
        "length_field": (ok + b"\x00", "bad_length"),
        "checksum": (bytes(wrong_sum), "bad_checksum"),
        "telemetry_type": (telecommand(0, b"", msg_id=0x0890), "unknown_id"),
        "unknown_id": (telecommand(0, b"", msg_id=0x1892), "unknown_id"),
        "function_code": (telecommand(9, b""), "bad_function_code"),
        "reserved_bit": (telecommand(0x80, b""), "bad_function_code"),
        "payload_length": (telecommand(2, struct.pack("<3d", 0.001, 0.0, 0.0)), "bad_length"),
        "too_long": (telecommand(3, bytes(200)), "bad_length"),
        "random_64k": (noise, "bad_length"),
    }


@pytest.mark.parametrize("case", sorted(_bad_datagrams()))
def test_bad_datagram_changes_nothing_but_its_counter(bus, case):
    data, kind = _bad_datagrams()[case]
    ref = offline()
    bus.send(data)
    got, _ = bus.step(100)
    want = ref.step(100)
    assert [(s.q_NB, s.omega_B, s.wheels) for s in got] == \
        [(s.q_NB, s.omega_B, s.wheels) for s in want]
    snap = bus.port.snapshot()
    assert snap["ccsds_udp_datagrams"] == 1 and snap[f"ccsds_udp_{kind}"] == 1
    assert snap["ccsds_udp_command_errors"] == 1 and snap["ccsds_udp_commands"] == 0
    assert sum(snap[f"ccsds_udp_{k}"] for k in ccsds_udp.HK_COUNTERS[1:]) == 1
    lines = [t for k, t in bus.logs if k == "ccsds_udp_bad_datagram"]
    assert len(lines) == 1 and kind in lines[0] and len(lines[0]) < 300
    assert ("\n" not in lines[0]) and (data[:4].hex() in lines[0])


def test_random_64_kib_in_the_decoder_directly(bus):
    rng = random.Random(14)
    for _ in range(50):
        bus.port.handle(bytes(rng.getrandbits(8) for _ in range(rng.choice((65536, 7, 64)))),
                        bus.sim.time_ns)
    snap = bus.port.snapshot()
    assert snap["ccsds_udp_datagrams"] == 50 and snap["ccsds_udp_command_errors"] == 50
    assert snap["ccsds_udp_commands"] == 0


def test_a_flood_is_taken_a_bounded_number_per_poll(bus):
    n = 3 * ccsds_udp.MAX_DATAGRAMS_PER_POLL
    for k in range(n):
        bus.send(b"\x00" * (k % 40))
    bus.port.poll(bus.sim.time_ns)
    assert bus.port.counts["datagrams"] == ccsds_udp.MAX_DATAGRAMS_PER_POLL
    for _ in range(3):
        bus.port.poll(bus.sim.time_ns)
    assert bus.port.counts["datagrams"] == n
    assert len([k for k, _ in bus.logs if k == "ccsds_udp_bad_datagram"]) == n  # warn throttles


def test_port_in_use_is_a_one_line_config_error(bus):
    taken = bus.port.listen_port
    with pytest.raises(ConfigError) as info:
        config_ = config(**{"ccsds_udp.listen_port": taken})
        CcsdsUdpPort(config_.ccsds_udp, Simulator(config_), lambda k, t: None)
    msg = str(info.value)
    assert "\n" not in msg and "in use" in msg and str(taken) in msg


def test_more_imus_than_telemetry_ids_is_a_one_line_config_error():
    names = [f"imu{k}" for k in range(15)]  # 0x0892 + 14 would be the first tracker's id
    extra = {"imu_names": names, **{f"imus.{n}.rate": 100.0 for n in names},
             **{f"imus.{n}.seed": k for k, n in enumerate(names)}}
    config_ = config(**extra)
    with pytest.raises(ConfigError) as info:
        CcsdsUdpPort(config_.ccsds_udp, Simulator(config_), lambda k, t: None)
    assert "\n" not in str(info.value) and "15 IMUs" in str(info.value)
    config_ = config(**{**extra, "imu_names": names[:14]})
    CcsdsUdpPort(config_.ccsds_udp, Simulator(config_), lambda k, t: None).close()


def test_telemetry_goes_only_to_the_configured_address(bus):
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.bind((LOOPBACK, 0))
    other.setblocking(False)
    try:
        # a command from another socket gets no reply there
        other.sendto(telecommand(0, b""), bus.addr)
        bus.step(20)
        with pytest.raises(BlockingIOError):
            other.recv(100)
        assert bus.received()
    finally:
        other.close()
