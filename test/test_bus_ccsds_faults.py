"""Fault injection on the CCSDS/UDP bus without ROS (issue 23), in the Bus rig of
test_bus_ccsds.py (a Simulator, its port, loopback sockets) and decoded from the ICD here:

- the link's faults in and out against an unfaulted twin run: ``drop`` at p = 0.3 loses
  a subsequence of the twin's packets within 3 sigma, reproducibly, and its pattern starts
  again at a Simulator reset; ``delay`` shifts the stream by exactly its time of
  simulation; ``corrupt`` flips exactly one bit per packet, and a corrupted telecommand is
  refused by the existing checks and counted;
- ``garbage``: a sensor's packets carry a wrong Packet Error Control field (found by a
  CRC written here), the payload unchanged;
- telecommand 0x1891 SET_FAULT for a sensor, a wheel and the link, seen in the telemetry
  and the housekeeping counters; bad ones refused, counted, nothing changed;
- two identical runs with faults give identical bytes.
"""

from __future__ import annotations

import binascii
import math
import struct

import pytest
from test_bus_ccsds import Bus, parse, telecommand

from sdf_rotation_ros import faults

MS = 1_000_000
S = 1_000_000_000
SET_FAULT_MID = 0x1891
# payload layouts of the ICD (bytes after the cfe7 secondary header)
LAYOUT = {0x0890: 28, 0x0891: 56, 0x0892: 48, 0x08A0: 40, 0x08B0: 64, 0x08B1: 24,
          0x08C0: 24, 0x08D0: 48}
INDEX = {"magnetometer": 3, "css_px": 4, "rw_b": 11, "ccsds_udp": 21}  # the ICD's order
CODE = {"none": 0, "off": 1, "garbage": 7, "derated": 9, "drop": 11, "delay": 12,
        "corrupt": 13}


def set_fault(index: int, code: int, values=(0.0, 0.0, 0.0, 0.0), order: str = "<",
              fc: int = 1) -> bytes:
    """SET_FAULT from the ICD: uint16 index, uint8 mode code, 5 spare, float64 value[4]."""
    return telecommand(fc, struct.pack(f"{order}HB5x4d", index, code, *values),
                       msg_id=SET_FAULT_MID)


def noop() -> bytes:
    return telecommand(0, b"")


def run(bus: Bus, steps: int, n: int = 1, before=None) -> list[list[bytes]]:
    """``steps`` emissions of ``n`` steps; the packets received after each."""
    out = []
    for k in range(steps):
        if before is not None:
            before(k)
        bus.step(n)
        out.append(bus.received())
    return out


def flat(chunks) -> list[bytes]:
    return [p for c in chunks for p in c]


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE, bit by bit (poly 0x1021, init 0xFFFF)."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def is_garbage(pkt: bytes) -> bool:
    """The ICD's rule: a packet 2 bytes longer than its id's layout, whose last 2 bytes
    are not the CRC of those before; a packet of the layout's length is clean."""
    p = parse(pkt)
    assert p["length"] + 7 == len(pkt)
    extra = len(p["payload"]) - LAYOUT[p["msg_id"]]
    assert extra in (0, 2), (hex(p["msg_id"]), extra)
    if extra == 0:
        return False
    assert struct.unpack(">H", pkt[-2:])[0] != crc16(pkt[:-2])
    return True


def within_3_sigma(k: int, n: int, p: float) -> bool:
    return abs(k - n * p) <= 3 * math.sqrt(n * p * (1 - p))


def is_subsequence(short: list, long: list) -> bool:
    it = iter(long)
    return all(any(x == y for y in it) for x in short)


@pytest.fixture
def pair():
    a, b = Bus(), Bus()
    yield a, b
    a.close()
    b.close()


# -- link faults out -------------------------------------------------------------------
def test_drop_out_loses_30_percent_within_3_sigma_reproducibly(pair):
    ref, bus = pair
    bus.sim.set_fault("ccsds_udp", "drop", [0.3])
    want = flat(run(ref, 300, 10))
    got = flat(run(bus, 300, 10))
    n = len(want)
    assert n > 1500
    lost = n - len(got)
    assert within_3_sigma(lost, n, 0.3), (lost, n)
    assert is_subsequence(got, want)
    assert bus.port.snapshot()["ccsds_udp_fault_dropped_out"] == lost
    assert bus.port.snapshot()["ccsds_udp_telemetry_sent"] == len(got)
    again = Bus()
    try:
        again.sim.set_fault("ccsds_udp", "drop", [0.3])
        assert flat(run(again, 300, 10)) == got
    finally:
        again.close()


def test_the_drop_pattern_starts_again_at_a_simulator_reset(bus_one):
    bus = bus_one
    start = bus.sim.config.start_time_ns
    bus.sim.set_fault("ccsds_udp", "drop", [0.3])
    first = [len(c) for c in run(bus, 100, 10)]
    bus.sim.reset(start)
    bus.sim.set_fault("ccsds_udp", "drop", [0.3])
    second = [len(c) for c in run(bus, 100, 10)]
    assert first == second and 0 < sum(first)


@pytest.fixture
def bus_one():
    b = Bus()
    yield b
    b.close()


def stamp_ns(pkt: bytes) -> int:
    """A packet's cFE time back on the 1 ms physics grid (subseconds are truncated)."""
    p = parse(pkt)
    return round((p["seconds"] + p["sub"] / 65536) * 1000) * MS


def test_delay_out_shifts_the_stream_by_exactly_its_simulation_time(pair):
    ref, bus = pair
    t_start = bus.sim.time_ns
    d = 50 * MS
    bus.sim.set_fault("ccsds_udp", "delay", [d / S])
    want = flat(run(ref, 250))
    got = run(bus, 250)
    # emission k ends at t_start + (k + 1) ms: it sends the packets due in that step
    for k, chunk in enumerate(got):
        lo, hi = t_start + k * MS, t_start + (k + 1) * MS
        due = [p for p in want if lo < stamp_ns(p) + d <= hi or (k == 0 and
                                                                  stamp_ns(p) + d <= hi)]
        assert chunk == due, k
    assert not flat(got[:48]) and flat(got[50:])
    held = len(want) - len(flat(got))
    assert held > 0
    assert bus.port.snapshot()["ccsds_udp_fault_delayed_out"] == len(want)
    assert bus.port.links.held("out") == held


def test_corrupt_out_flips_exactly_one_bit_per_packet(pair):
    ref, bus = pair
    bus.sim.set_fault("ccsds_udp", "corrupt", [1.0])
    want = flat(run(ref, 60, 10))
    got = flat(run(bus, 60, 10))
    assert len(got) == len(want) > 100
    positions = set()
    for a, b in zip(want, got, strict=True):
        diff = int.from_bytes(a, "big") ^ int.from_bytes(b, "big")
        assert len(a) == len(b) and diff.bit_count() == 1
        positions.add(diff.bit_length())
    assert len(positions) > 20  # the position is drawn, not fixed
    assert bus.port.snapshot()["ccsds_udp_fault_corrupted_out"] == len(got)


def test_corrupt_out_at_p_0_3_within_3_sigma(pair):
    ref, bus = pair
    bus.sim.set_fault("ccsds_udp", "corrupt", [0.3])
    want = flat(run(ref, 300, 10))
    got = flat(run(bus, 300, 10))
    flipped = sum(a != b for a, b in zip(want, got, strict=True))
    assert within_3_sigma(flipped, len(want), 0.3)
    assert bus.port.snapshot()["ccsds_udp_fault_corrupted_out"] == flipped


# -- link faults in --------------------------------------------------------------------
def test_drop_in_loses_30_percent_of_the_commands_reproducibly():
    patterns = []
    for _ in range(2):
        bus = Bus()
        try:
            bus.sim.set_fault("ccsds_udp", "drop", [0.3])
            taken = []

            def send(k, bus=bus):
                bus.send(noop())

            for k in range(1000):
                send(k)
                before = bus.port.command_count
                bus.step(1)
                taken.append(bus.port.command_count - before)
            snap = bus.port.snapshot()
            assert snap["ccsds_udp_fault_dropped_in"] == taken.count(0)
            assert snap["ccsds_udp_datagrams"] == sum(taken)  # a lost one never arrived
            patterns.append(taken)
        finally:
            bus.close()
    assert set(patterns[0]) == {0, 1}
    assert within_3_sigma(patterns[0].count(0), 1000, 0.3)
    assert patterns[0] == patterns[1]


def test_delay_in_takes_a_command_exactly_its_delay_later(bus_one):
    bus = bus_one
    bus.sim.set_fault("ccsds_udp", "delay", [0.02])
    bus.step(3)
    t0 = bus.sim.time_ns
    bus.send(noop())
    taken_at = None
    for _ in range(40):
        now = bus.sim.time_ns
        bus.step(1)
        if taken_at is None and bus.port.command_count == 1:
            taken_at = now
    assert taken_at == t0 + 20 * MS
    assert bus.port.snapshot()["ccsds_udp_fault_delayed_in"] == 1


def test_a_corrupted_telecommand_is_refused_and_counted(bus_one):
    bus = bus_one
    bus.sim.set_fault("ccsds_udp", "corrupt", [1.0])
    n = 60
    for k in range(n):
        bus.send(telecommand(2, struct.pack("<4d", 0.001, -0.001, 0.002, 0.0), seq=k))
        bus.step(1)
    snap = bus.port.snapshot()
    assert snap["ccsds_udp_fault_corrupted_in"] == n
    assert bus.port.command_count == 0 and bus.port.error_count == n
    kinds = ("bad_length", "bad_checksum", "unknown_id", "bad_function_code")
    assert sum(snap[f"ccsds_udp_{k}"] for k in kinds) == n
    assert snap["ccsds_udp_bad_checksum"] > 0
    assert bus.sim.held_motor_commands == (0.0,) * 4
    assert any(k == "ccsds_udp_bad_datagram" for k, _ in bus.logs)


# -- garbage -----------------------------------------------------------------------------
def test_garbage_sends_the_sensor_s_packets_with_a_wrong_pec_and_the_same_payload(pair):
    ref, bus = pair
    t = bus.sim.time_ns + 300 * MS
    bus.sim.set_fault("magnetometer", "garbage", t_ns=t)
    bus.sim.set_fault("css_px", "garbage", t_ns=t)
    want = flat(run(ref, 60, 10))
    got = flat(run(bus, 60, 10))
    assert len(got) == len(want)
    garbage = {}
    for a, b in zip(want, got, strict=True):
        pa, pb = parse(a), parse(b)
        assert not is_garbage(a)
        bad = is_garbage(b)
        late = stamp_ns(b) >= t
        assert bad == (late and pb["msg_id"] in (0x08C0, 0x08D0)), hex(pb["msg_id"])
        if bad:
            assert b[:4] == a[:4] and b[6:-2] == a[6:]
            assert pb["length"] == pa["length"] + 2
            garbage[pb["msg_id"]] = garbage.get(pb["msg_id"], 0) + 1
        else:
            assert a == b
    assert garbage[0x08C0] == garbage[0x08D0] == 4  # 10 Hz: at +0.3, 0.4, 0.5, 0.6 s
    assert bus.port.snapshot()["ccsds_udp_garbage_sent"] == sum(garbage.values())


# -- SET_FAULT ---------------------------------------------------------------------------
def hk(packets: list[bytes]) -> tuple[int, int, int]:
    """The latest housekeeping: command counter, error counter, rejected."""
    last = [parse(p)["payload"] for p in packets if parse(p)["msg_id"] == 0x0890][-1]
    cmd, err = last[0], last[1]
    (rejected,) = struct.unpack("<I", last[24:28])
    return cmd, err, rejected


def test_the_icd_s_indices_and_codes_are_the_fault_table_s(bus_one):
    order = faults.device_order(bus_one.sim.config)
    assert all(order[i] == name for name, i in INDEX.items())
    assert all(faults.MODE_CODES[m] == c for m, c in CODE.items())


def test_set_fault_turns_a_sensor_off_from_its_step(bus_one):
    bus = bus_one
    run(bus, 50)
    bus.send(set_fault(INDEX["magnetometer"], CODE["off"]))
    t = bus.sim.time_ns
    pkts = flat(run(bus, 1100))
    mags = [parse(p) for p in pkts if parse(p)["msg_id"] == 0x08C0]
    assert mags == []  # none from the poll time on (10 Hz: 11 were due)
    assert bus.sim.faults == {"magnetometer": faults.Fault("magnetometer", "off")}
    assert hk(pkts) == (1, 0, 0)
    assert bus.sim.take_fault_changes() == [(t, faults.Fault("magnetometer", "off"))]


def test_set_fault_derates_a_wheel_seen_in_the_wheel_telemetry(bus_one):
    bus = bus_one
    bus.send(set_fault(INDEX["rw_b"], CODE["derated"], (5e-4, 7.0, 8.0, 9.0), order="<"))
    bus.send(telecommand(2, struct.pack("<4d", 1e-3, 2e-3, -1e-3, 0.0)))
    pkts = flat(run(bus, 200))
    torques = [struct.unpack("<8d", parse(p)["payload"])[4:]
               for p in pkts if parse(p)["msg_id"] == 0x08B0]
    assert len(torques) == 21 and torques[0] == (0.0,) * 4  # the start, before any step
    assert all(tq == (1e-3, 5e-4, -1e-3, 0.0) for tq in torques[1:]), torques[:2]
    assert bus.sim.faults["rw_b"] == faults.Fault("rw_b", "derated", (5e-4,))  # 1 of 4
    assert hk(pkts) == (2, 0, 0)


def test_set_fault_on_the_link_drops_the_telemetry(bus_one):
    bus = bus_one
    assert flat(run(bus, 20))
    bus.send(set_fault(INDEX["ccsds_udp"], CODE["drop"], (1.0, 0.0, 0.0, 0.0)))
    bus.step(1)  # the poll takes it; this step's packets are lost already
    assert flat(run(bus, 100)) == []
    snap = bus.port.snapshot()
    assert snap["ccsds_udp_fault_dropped_out"] > 50 and snap["ccsds_udp_commands"] == 1
    bus.sim.set_fault("ccsds_udp", "none")
    assert flat(run(bus, 20))


def test_set_fault_in_big_endian_payloads():
    bus = Bus(**{"ccsds_udp.byte_order": "big"})
    try:
        bus.send(set_fault(INDEX["rw_b"], CODE["derated"], (5e-4, 0.0, 0.0, 0.0), order=">"))
        bus.step(1)
        assert bus.sim.faults["rw_b"].value == (5e-4,)
    finally:
        bus.close()


@pytest.mark.parametrize("datagram,kind,words", [
    (set_fault(999, CODE["off"]), "rejected", "device index 999"),
    (set_fault(INDEX["rw_b"], 200), "rejected", "unknown mode code 200"),
    (set_fault(INDEX["rw_b"], CODE["garbage"]), "rejected", "unknown mode 'garbage'"),
    (set_fault(INDEX["ccsds_udp"], CODE["drop"], (1.5, 0, 0, 0)), "rejected", "outside"),
    (set_fault(INDEX["magnetometer"], 3, (math.nan, 0, 0, 0)), "rejected", "not finite"),
    (set_fault(INDEX["rw_b"], CODE["derated"], (-1.0, 0, 0, 0)), "rejected", "outside"),
    (set_fault(INDEX["rw_b"], CODE["off"], fc=2), "bad_function_code", "function code 2"),
    (telecommand(1, bytes(39), msg_id=SET_FAULT_MID), "bad_length", "takes 40"),
])
def test_a_bad_set_fault_is_refused_counted_and_changes_nothing(bus_one, datagram, kind,
                                                                 words):
    bus = bus_one
    bus.send(datagram)
    pkts = flat(run(bus, 1001))
    assert bus.sim.faults == {} and bus.sim.take_fault_changes() == []
    snap = bus.port.snapshot()
    assert snap[f"ccsds_udp_{kind}"] == 1 and snap["ccsds_udp_command_errors"] == 1
    assert snap["ccsds_udp_commands"] == 0
    assert hk(pkts)[:2] == (0, 1) and hk(pkts)[2] == (kind == "rejected")
    assert any(words in text for _, text in bus.logs), bus.logs


# -- determinism ---------------------------------------------------------------------------
def test_two_identical_runs_with_faults_give_identical_bytes():
    streams = []
    for _ in range(2):
        bus = Bus()
        try:
            def before(k, bus=bus):
                if k == 0:
                    bus.sim.set_fault("ccsds_udp", "corrupt", [0.2])
                    bus.sim.set_fault("star_tracker", "garbage")
                if k == 30:
                    bus.send(set_fault(INDEX["ccsds_udp"], CODE["delay"], (0.013, 0, 0, 0)))
                if k == 60:
                    bus.sim.set_fault("ccsds_udp", "drop", [0.4])
                if k % 7 == 0:
                    bus.send(telecommand(2, struct.pack("<4d", 1e-4 * k, 0, 0, 0), seq=k))

            streams.append(flat(run(bus, 120, 10, before)))
            snap = bus.port.snapshot()
            assert all(snap[f"ccsds_udp_fault_{c}"] > 0 for c in (
                "corrupted_out", "delayed_out", "dropped_out"))
        finally:
            bus.close()
    assert len(streams[0]) > 300 and streams[0] == streams[1]


def test_the_pec_helper_is_the_icd_s_crc():
    from sdf_rotation_ros.buses import ccsds
    assert crc16(b"123456789") == 0x29B1 == binascii.crc_hqx(b"123456789", 0xFFFF)
    pkt = ccsds.encode_telemetry(0x08C0, 5, 3 * S, bytes(24), garbage=True)
    assert is_garbage(pkt)


def test_the_icd_s_mode_code_table_and_index_example_are_the_fault_table_s():
    import re
    from pathlib import Path

    from sdf_rotation_ros.config import build_config, load_params_file

    icd = (Path(__file__).resolve().parents[1] / "docs" / "reference" / "icd.md").read_text()
    rows = re.findall(r"^\| (\d+) \| `(\w+)` \| ([^|]+) \|", icd, re.M)
    assert {m: int(c) for c, m, _ in rows} == faults.MODE_CODES
    for _code, mode, classes in rows:
        for name, modes in (("sensor", faults.SENSOR_MODES), ("wheel", faults.WHEEL_MODES),
                            ("magnetorquer", faults.TORQUER_MODES),
                            ("point", faults.POINT_MODES), ("link", faults.LINK_MODES)):
            assert (name in classes or "every class" in classes) == (mode in modes), mode
    values = load_params_file(str(Path(__file__).resolve().parents[1] / "config"
                                  / "microsat.yaml"))
    values.update({"ccsds_udp.enabled": True,
                   "uart_devices": ["imu", "star_tracker", "wheels"]})
    order = faults.device_order(build_config(values))
    text = " ".join(icd.split("For `config/microsat.yaml`")[1].split("\n\n")[0].split())
    for i, name in ((0, "imu.gyro"), (1, "imu.accel"), (2, "star_tracker"), (3, "magnetometer"),
                    (4, "css_px"), (9, "css_mz"), (10, "rw_a"), (13, "rw_d"), (14, "mtq_x"),
                    (16, "mtq_z"), (21, "ccsds_udp"), (22, "uart.imu"),
                    (23, "uart.star_tracker"), (24, "uart.wheels")):
        assert order[i] == name and f"`{name}`" in text
    assert len(order) == 25 and order[17:21] == list(build_config(values).points)
