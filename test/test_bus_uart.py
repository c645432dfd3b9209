"""Device UARTs over ptys without ROS: a Simulator and its UartPorts, a client on each
pty as flight software would open it.

Frames are checked with a decoder of this file's own (``struct`` and
``binascii.crc_hqx``, which with init 0xFFFF is CRC-16/CCITT-FALSE), not the package's:
sync, type, length, CRC and every payload field against the readings the Simulator gave
(float32 rounding where the ICD says float32). Then the receiver's resync and counting,
the 8N1 byte budget against an independent count of the overruns, clients that are absent,
close, reopen or write garbage, a wheel command over the pty against the same command
straight into the Simulator (bit for bit), the symlink's life, and pyserial as a client.
"""

from __future__ import annotations

import os
import random
import signal
import struct
import subprocess
import sys
import termios
import time
from fractions import Fraction
from pathlib import Path

import pytest
from uart_helpers import (
    client,
    crc,
    f32,
    frame,
    parse,
    read_all,
    sync_frame,
    torque_frame,
    wait_sync,
)

from sdf_rotation_ros.buses import open_buses
from sdf_rotation_ros.buses import uart_frames as uf
from sdf_rotation_ros.buses.uart import MAX_UNREAD_BYTES, UartPort
from sdf_rotation_ros.config import ConfigError, build_config, load_params_file
from sdf_rotation_ros.simulator import ImuReading, Simulator, StarTrackerReading

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
WHEELS = ("rw_a", "rw_b", "rw_c", "rw_d")


# -- set-up -----------------------------------------------------------------------------
def microsat(**overrides) -> Simulator:
    values = load_params_file(str(MICROSAT))
    # the fixed Sun (sun_direction) whatever the file's sun.model: the tracker sees stars
    values.update({"uart_devices": ["imu", "star_tracker", "wheels"], "sun.model": "fixed",
                   **overrides})
    sim = Simulator(build_config(values))
    sim.start(0)
    return sim


class Rig:
    """A Simulator, its ports (run_dir under the test's tmp dir) and a client per pty."""

    def __init__(self, tmp: Path, sim: Simulator | None = None, **overrides) -> None:
        self.sim = microsat(**overrides) if sim is None else sim
        self.warnings: list[tuple[str, str]] = []
        self.buses = open_buses(self.sim.config, self.sim,
                                lambda k, t: self.warnings.append((k, t)), str(tmp))
        self.ports = {p.device: p for p in self.buses.ports}
        self.fds = {n: client(p.path) for n, p in self.ports.items()}
        self.readings: list = []
        self.samples: list = []

    def step(self, n: int) -> None:
        """``n`` steps as the node takes them: poll, step, emit."""
        self.buses.poll(self.sim.time_ns)
        out = self.sim.step(n)
        readings = self.sim.take_readings()
        self.samples += out
        self.readings += readings
        self.buses.emit(out, readings)

    def read(self, name: str) -> bytes:
        return read_all(self.fds[name])

    def close(self) -> None:
        for fd in self.fds.values():
            os.close(fd)
        self.buses.close()


def poll_until(port: UartPort, sim: Simulator, done, what: str) -> None:
    """Poll (at the same simulation time: nothing steps) until ``done()``: pty writes
    reach the master asynchronously."""
    end = time.monotonic() + 10.0
    while not done():
        assert time.monotonic() < end, f"timed out waiting for {what}: {port.counters}"
        port.poll(sim.time_ns)
        time.sleep(0.0005)


@pytest.fixture
def rig(tmp_path):
    r = Rig(tmp_path)
    yield r
    r.close()


# -- frames -----------------------------------------------------------------------------
def test_crc16_ccitt_false_check_value_and_an_independent_crc():
    assert uf.crc16_ccitt_false(b"123456789") == 0x29B1 == crc(b"123456789")
    rng = random.Random(3)
    for n in (0, 1, 2, 17, 255, 1000):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert uf.crc16_ccitt_false(data) == crc(data)
    assert uf.encode_frame(0x10, b"\x01\x02") == frame(0x10, b"\x01\x02")


@pytest.mark.parametrize("order", ["little", "big"])
def test_frames_are_the_readings_byte_for_byte(tmp_path, order):
    r = Rig(tmp_path, **{"uart.byte_order": order})
    try:
        o = "<" if order == "little" else ">"
        r.step(0)
        for n in (1, 7, 150, 142):  # 300 steps in requests of any size
            r.step(n)
        imu = [x for x in r.readings if isinstance(x, ImuReading)]
        trackers = [x for x in r.readings if isinstance(x, StarTrackerReading)]
        assert len(imu) == 61 and len(trackers) == 4 and len(r.samples) == 31
        frames = parse(r.read("imu"))
        assert [f[0] for f in frames] == [0x01] * len(imu)
        for k, ((_, payload), x) in enumerate(zip(frames, imu, strict=True)):
            assert len(payload) == 28
            count, *v = struct.unpack(f"{o}I6f", payload)
            assert count == k
            assert v == [f32(a) for a in (*x.rate_M, *x.accel_M)]
        frames = parse(r.read("star_tracker"))
        assert len(frames) == len(trackers)
        for k, ((ftype, payload), x) in enumerate(zip(frames, trackers, strict=True)):
            assert ftype == 0x02 and len(payload) == 37
            count, qx, qy, qz, qw, valid = struct.unpack(f"{o}I4dB", payload)
            assert (count, valid) == (k, 1)
            assert (qw, qx, qy, qz) == x.q_NB  # float64: exact, body -> inertial
        frames = parse(r.read("wheels"))
        assert len(frames) == len(r.samples)
        for (ftype, payload), s in zip(frames, r.samples, strict=True):
            assert ftype == 0x03 and len(payload) == 16
            assert list(struct.unpack(f"{o}4f", payload)) == [f32(w) for w in
                                                              s.wheels.speed_rad_s]
        snap = r.buses.snapshot()
        assert snap["uart_imu_frames_sent"] == 61 and snap["uart_imu_bytes_out"] == 61 * 34
        assert snap["uart_imu_overruns"] == 0 and snap["uart_imu_blocked"] == 0
    finally:
        r.close()


def test_an_invalid_star_tracker_sample_is_sent_with_valid_0(tmp_path):
    # above max_rate from the start: no solution, but a frame says so
    r = Rig(tmp_path, **{"star_trackers.star_tracker.max_rate": 1e-4})
    try:
        r.step(250)
        frames = parse(r.read("star_tracker"))
        assert len(frames) == 3
        for k, (_, payload) in enumerate(frames):
            assert struct.unpack("<I4dB", payload) == (k, 0.0, 0.0, 0.0, 0.0, 0)
        assert r.sim.snapshot()["star_tracker_invalid_rate"] == 3
    finally:
        r.close()


def test_the_sample_count_starts_again_after_a_reset(rig):
    rig.step(20)
    rig.sim.reset(epoch_ns=0)
    rig.step(20)
    counts = [struct.unpack("<I", p[:4])[0] for _, p in parse(rig.read("imu"))]
    assert counts == [0, 1, 2, 3, 4] * 2


# -- the receiver -----------------------------------------------------------------------
def decoder() -> uf.FrameDecoder:
    return uf.FrameDecoder({0x10: 16}, timeout_ns=100)


GOOD = torque_frame([0.001, -0.002, 0.0, 1.5])


def test_the_decoder_resyncs_after_garbage_and_counts_each_class():
    d = decoder()
    assert d.feed(b"\x00\xeb\x01\x90garbage" + GOOD, 0) == [(0x10, GOOD[4:-2])]
    assert (d.frames, d.garbage_bytes, d.bad_crc, d.partial, d.bad_header) == (1, 11, 0, 0, 0)
    bad = bytearray(GOOD)
    bad[7] ^= 0x01  # one bit in the payload: CRC fails, no sync inside
    assert d.feed(bytes(bad) + GOOD, 0) == [(0x10, GOOD[4:-2])]
    assert (d.frames, d.bad_crc, d.partial) == (2, 1, 0)
    # a frame cut short by the next one: partial, and the next one is still found
    assert d.feed(GOOD[:9] + GOOD, 0) == [(0x10, GOOD[4:-2])]
    assert (d.frames, d.bad_crc, d.partial) == (3, 1, 1)
    # a header of another type or length: refused at once, not waited on
    assert d.feed(frame(0x01, b"\x00" * 28)[:4] + GOOD, 0) == [(0x10, GOOD[4:-2])]
    assert d.feed(frame(0x10, b"\x00" * 12) + GOOD, 0) == [(0x10, GOOD[4:-2])]
    assert (d.frames, d.bad_header) == (5, 2)
    assert d.last_bad[:4] == b"\xeb\x90\x10\x0c"


def test_the_decoder_takes_frames_split_anywhere_and_expires_a_stalled_one():
    d = decoder()
    stream = GOOD * 3
    got = []
    for i, b in enumerate(stream):  # byte by byte
        got += d.feed(bytes([b]), i)
    assert got == [(0x10, GOOD[4:-2])] * 3 and d.garbage_bytes == 0
    assert d.feed(GOOD[:10], 1000) == []
    assert d.expire(1099) == [] and d.partial == 0  # not yet timed out
    assert d.expire(1100) == [] and d.partial == 1
    assert d.feed(GOOD, 1200) == [(0x10, GOOD[4:-2])]  # and the rest was dropped
    assert d.garbage_bytes == 8  # the stalled frame's bytes after its sync word
    # a sync word split over two reads
    assert d.feed(b"\x55" + GOOD[:1], 0) == [] and d.feed(GOOD[1:], 0) == [(0x10, GOOD[4:-2])]


def test_random_bytes_leave_the_decoder_bounded_and_never_raise():
    d = decoder()
    rng = random.Random(7)
    for _ in range(200):
        chunk = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 400)))
        if rng.random() < 0.3:
            chunk += b"\xeb\x90\x10\x10"  # headers that wait for a payload
        d.feed(chunk, 0)
        assert len(d.buf) <= 22
    assert d.feed(b"\x00" * 30 + GOOD, 0)[-1] == (0x10, GOOD[4:-2])


# -- commands in ------------------------------------------------------------------------
def _wheels_state(sim: Simulator):
    w = sim.wheels()
    return sim.state(), w.speed_rad_s, w.angle_rad, w.torque_Nm


def test_a_wheel_command_over_the_pty_equals_the_simulator_command_bit_for_bit(tmp_path):
    torques = [f32(0.0015), f32(-0.0007), 0.0, f32(-0.0025)]  # rw_d beyond max: clipped
    r = Rig(tmp_path, command_timing="stamp")
    ref = microsat(command_timing="stamp")
    try:
        r.step(37)
        ref.step(37)
        port = r.ports["wheels"]
        os.write(r.fds["wheels"], torque_frame(torques))
        poll_until(port, r.sim, lambda: port.counters["commands"] == 1, "the command")
        t = ref.time_ns
        assert ref.wheel_command(t, "uart/wheels", WHEELS, torques, stamp_ns=t) is None
        for _ in range(5):
            r.step(20)
            ref.step(20)
            assert _wheels_state(r.sim) == _wheels_state(ref)
        speed = r.sim.wheels().speed_rad_s
        assert speed[0] > 0 > speed[1] and speed[3] < 0
        assert r.sim.wheels().torque_Nm == (torques[0], torques[1], 0.0, -0.002)
        snap = port.snapshot()
        assert snap["uart_wheels_bytes_in"] == 22 and snap["uart_wheels_frames_in"] == 1
        assert snap["uart_wheels_rejected"] == 0 and not r.warnings
    finally:
        r.close()


def test_a_command_written_before_a_poll_acts_from_the_next_step(rig):
    rig.step(10)
    port = rig.ports["wheels"]
    os.write(rig.fds["wheels"], torque_frame([f32(0.001), 0.0, 0.0, 0.0]))
    # wait until the node has counted the bytes (what the diagnostics show), then step
    end = time.monotonic() + 10
    while port.snapshot()["uart_wheels_bytes_in"] < 22:
        assert time.monotonic() < end
    assert port.counters["commands"] == 0  # read, not yet taken: the next poll takes it
    rig.step(1)
    assert rig.sim.wheels().torque_Nm == (f32(0.001), 0.0, 0.0, 0.0)


def test_a_command_followed_by_a_sync_acts_from_the_next_step_without_waiting(rig):
    # the lockstep loop of a flight software on the UART: command, sync, step
    port = rig.ports["wheels"]
    fd = rig.fds["wheels"]
    rig.step(0)  # the start-time publication: one wheels frame
    for k in range(20):
        torque = f32(5e-5 * (k + 1))
        os.write(fd, torque_frame([torque, 0.0, 0.0, 0.0]) + sync_frame(k))
        # the echo comes after the frames of the last step, and once the command is taken
        assert [f[0] for f in wait_sync(fd, k)] == [0x03]
        rig.step(1)  # one poll, no waiting: the command acts from this step
        assert rig.sim.wheels().torque_Nm[0] == torque, k
        rig.step(9)
    c = port.counters
    assert (c["commands"], c["syncs"], c["bad_header"], c["bad_crc"]) == (20, 20, 0, 0)
    # a sync on a sensor's UART is echoed too, and is no command
    imu = rig.fds["imu"]
    os.write(imu, sync_frame(0xDEADBEEF))
    assert {f[0] for f in wait_sync(imu, 0xDEADBEEF)} == {0x01}
    assert rig.ports["imu"].counters["syncs"] == 1


def test_the_reader_threads_end_at_close(tmp_path):
    r = Rig(tmp_path)
    threads = [p._thread for p in r.buses.ports]
    assert all(t.is_alive() for t in threads)
    r.close()
    assert not any(t.is_alive() for t in threads)


def test_bad_commands_are_counted_warned_about_and_change_nothing(rig):
    ref = microsat()
    ref.step(50)
    port = rig.ports["wheels"]
    fd = rig.fds["wheels"]
    bad = bytearray(GOOD)
    bad[-1] ^= 0xFF
    nan = torque_frame([float("nan"), 0.0, 0.0, 0.0])
    os.write(fd, bytes(bad) + nan + torque_frame([0.001, 0.0]) + b"\x00" * 5)
    poll_until(port, rig.sim, lambda: port.counters["bytes_in"] == 22 + 22 + 14 + 5, "bytes")
    port.poll(rig.sim.time_ns)
    c = port.counters
    assert (c["bad_crc"], c["bad_header"], c["commands"], c["rejected"]) == (1, 1, 1, 1)
    assert rig.sim.counters["rejected_non_finite"] == 1
    rig.step(50)
    assert _wheels_state(rig.sim) == _wheels_state(ref)  # as with no command at all
    assert rig.sim.wheels().torque_Nm == (0.0,) * 4
    keys = {k for k, _ in rig.warnings}
    assert keys == {"uart_wheels_input", "uart_wheels_rejected"}
    assert all("\n" not in t and len(t) < 400 for _, t in rig.warnings)


def test_64_kib_of_garbage_and_a_command_after_it(rig):
    port = rig.ports["wheels"]
    rng = random.Random(11)
    junk = bytes(rng.randrange(256) for _ in range(65536)).replace(b"\xeb", b"\xea")
    writer = subprocess.Popen(  # the kernel holds less than 64 KiB: write from elsewhere
        [sys.executable, "-c", "import os,sys; fd=os.open(sys.argv[1], os.O_WRONLY|os.O_NOCTTY);"
         "os.write(fd, sys.stdin.buffer.read()); os.close(fd)", port.path],
        stdin=subprocess.PIPE)
    writer.stdin.write(junk + torque_frame([0.0, 0.0, 0.001, 0.0]))
    writer.stdin.close()
    polls = 0
    end = time.monotonic() + 20
    while port.counters["commands"] < 1:
        assert time.monotonic() < end, port.counters
        rig.step(1)  # the node goes on stepping and sending meanwhile
        polls += 1
    assert writer.wait(10) == 0
    assert port.counters["garbage_bytes"] == 65536 and port.counters["bad_crc"] == 0
    assert polls >= 65536 // 16384  # read in bounded slices, one per poll
    assert [k for k, _ in rig.warnings] and {k for k, _ in rig.warnings} == {"uart_wheels_input"}
    rig.step(1)
    assert rig.sim.wheels().torque_Nm[2] == f32(0.001)


# -- the line budget --------------------------------------------------------------------
def _expected_overruns(stamps: list[int], frame_bytes: int, baud: int) -> int:
    """Frames due while the previous one is on the line (exact rational arithmetic)."""
    free = Fraction(0)
    overruns = 0
    for t in stamps:
        if free > t:
            overruns += 1
        else:
            free = Fraction(t) + Fraction(frame_bytes * 10 * 10**9, baud)
    return overruns


@pytest.mark.parametrize("baud", [68000, 67999, 9600])
def test_the_8n1_budget_counts_exact_overruns(tmp_path, baud):
    # IMU frames are 34 bytes at 200 Hz: 68000 baud carries exactly one per 5 ms
    r = Rig(tmp_path, **{"uart.imu.baud": baud})
    try:
        data = b""
        for _ in range(10):
            r.step(100)
            data += r.read("imu")  # a client that keeps up
        stamps = [x.stamp_ns for x in r.readings if isinstance(x, ImuReading)]
        want = _expected_overruns(stamps, 34, baud)
        frames = parse(data)
        c = r.ports["imu"].counters
        assert c["overruns"] == want and c["frames_sent"] == len(frames) == len(stamps) - want
        assert {68000: 0, 67999: 100, 9600: 175}[baud] == want
        # the sample count goes on through the dropped ones
        counts = [struct.unpack("<I", p[:4])[0] for _, p in frames]
        assert counts == sorted(counts) and counts[-1] <= len(stamps) - 1
    finally:
        r.close()


# -- clients: none, closing, reopening, not reading -------------------------------------
def test_no_client_and_a_client_that_does_not_read_never_block_the_node(tmp_path):
    sim = microsat()
    port = UartPort(sim.config.uarts[0], sim, lambda k, t: None, str(tmp_path))  # imu
    try:
        t0 = time.monotonic()
        for _ in range(100):  # 10 s of 200 Hz frames (68 kB), nobody reads
            port.poll(sim.time_ns)
            port.emit(sim.step(100), sim.take_readings())
        assert time.monotonic() - t0 < 60  # (it returns: a blocking write would hang)
        c = port.counters
        assert c["frames_sent"] + c["blocked"] == 2001 and c["frames_sent"] >= 4000 // 34
        # bounded (the pty would take ~18 kB): what the kernel still moves to the reader's
        # side is not yet counted as unread, so a little more than the bound goes out
        assert c["bytes_out"] <= 2 * MAX_UNREAD_BYTES
        fd = client(port.path)
        termios.tcflush(fd, termios.TCIFLUSH)  # what a late client should do
        assert read_all(fd) == b""
        port.emit(sim.step(10), sim.take_readings())
        frames = parse(read_all(fd))
        assert len(frames) == 2 and struct.unpack("<I", frames[0][1][:4])[0] == 2001
        os.close(fd)
    finally:
        port.close()


def test_open_close_reopen_and_garbage_never_stop_the_port(rig):
    port = rig.ports["wheels"]
    os.close(rig.fds.pop("wheels"))
    rng = random.Random(5)
    for i in range(30):
        rig.step(10)  # the node writes with no client at times
        if i % 3 == 0:
            continue
        fd = client(port.path)
        if i % 2:
            os.write(fd, bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200))))
        if i % 5 == 0:
            os.write(fd, GOOD[:9])  # half a frame, then gone
        os.close(fd)
    fd = client(port.path)
    termios.tcflush(fd, termios.TCIFLUSH)
    os.write(fd, torque_frame([0.0, 0.0, 0.0, -0.001]))
    poll_until(port, rig.sim, lambda: port.counters["commands"] >= 1, "the command")
    rig.step(10)
    assert rig.sim.wheels().torque_Nm[3] == f32(-0.001)
    frames = parse(read_all(fd))  # the stream is whole frames again
    assert [f[0] for f in frames] == [0x03]
    assert port.counters["io_errors"] == 0
    rig.fds["wheels"] = fd


def test_pyserial_reads_the_frames(rig):
    serial = pytest.importorskip("serial")
    with serial.Serial(rig.ports["imu"].path, baudrate=115200, timeout=2.0) as s:
        s.reset_input_buffer()
        rig.step(50)
        data = s.read(34 * 10)
    frames = parse(data)
    assert len(frames) == 10 and all(f[0] == 0x01 for f in frames)


# -- the symlink ------------------------------------------------------------------------
def test_the_symlink_is_made_under_the_run_dir_and_removed_at_close(tmp_path):
    sim = microsat()
    run_dir = tmp_path / "run" / "attitude_sim"  # made if missing
    buses = open_buses(sim.config, sim, lambda k, t: None, str(run_dir))
    links = {p.device: Path(p.path) for p in buses.ports}
    assert links == {n: run_dir / n for n in ("imu", "star_tracker", "wheels")}
    for p in buses.ports:
        assert os.readlink(p.path) == p.pty and p.pty.startswith("/dev/pts/")
        attrs = termios.tcgetattr(p._slave)
        assert not attrs[3] & (termios.ECHO | termios.ICANON | termios.ISIG)
        assert not attrs[1] & termios.OPOST and attrs[2] & termios.CS8
    buses.close()
    assert not any(p.exists() or p.is_symlink() for p in links.values())
    buses.close()  # again: nothing


def _config_one(path: str, name: str = "imu"):
    values = load_params_file(str(MICROSAT))
    values.update({"uart_devices": [name], f"uart.{name}.path": path})
    return build_config(values)


def test_a_stale_symlink_is_replaced_a_file_or_a_live_one_refused(tmp_path):
    path = tmp_path / "imu"
    cfg = _config_one(str(path))
    sim = Simulator(cfg)
    path.symlink_to("/dev/pts/9999")  # what a killed node leaves
    port = UartPort(cfg.uarts[0], sim, lambda k, t: None, "")
    assert os.readlink(path) == port.pty
    with pytest.raises(ConfigError, match="is in use by another running node"):
        UartPort(cfg.uarts[0], sim, lambda k, t: None, "")
    assert os.readlink(path) == port.pty  # untouched
    port.close()
    assert not path.is_symlink()
    path.write_text("mine")
    with pytest.raises(ConfigError, match="exists and is not a symlink to a pty") as e:
        UartPort(cfg.uarts[0], sim, lambda k, t: None, "")
    assert "\n" not in str(e.value) and path.read_text() == "mine"
    blocker = tmp_path / "file"
    blocker.write_text("")
    cfg = _config_one(str(blocker / "imu"))
    with pytest.raises(ConfigError, match=r"parameter 'uart.imu.path': .* cannot be made"):
        UartPort(cfg.uarts[0], Simulator(cfg), lambda k, t: None, "")


SCRIPT = """
import os, signal, sys
from sdf_rotation_ros.buses.uart import UartPort
from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.simulator import Simulator
v = load_params_file(sys.argv[1])
v.update({"uart_devices": ["imu"], "uart.imu.path": sys.argv[2]})
cfg = build_config(v)
port = UartPort(cfg.uarts[0], Simulator(cfg), lambda k, t: None, "")
print(port.pty, flush=True)
if sys.argv[3] == "kill":
    os.kill(os.getpid(), signal.SIGKILL)
"""


def test_the_symlink_goes_at_interpreter_exit_and_a_killed_owner_leaves_a_stale_one(tmp_path):
    path = tmp_path / "imu"
    for how in ("exit", "kill"):
        out = subprocess.run([sys.executable, "-c", SCRIPT, str(MICROSAT), str(path), how],
                             check=False, capture_output=True, text=True,
                             timeout=60)
        if how == "exit":
            assert out.returncode == 0, out.stderr
            assert not path.is_symlink()  # atexit removed it
        else:
            assert out.returncode == -signal.SIGKILL
            assert os.readlink(path) == out.stdout.strip()  # left behind, stale
    cfg = _config_one(str(path))
    port = UartPort(cfg.uarts[0], Simulator(cfg), lambda k, t: None, "")
    assert os.readlink(path) == port.pty  # replaced
    port.close()


# -- determinism ------------------------------------------------------------------------
def test_two_runs_give_identical_bytes(tmp_path):
    streams = []
    for k in range(2):
        r = Rig(tmp_path / str(k))
        try:
            r.step(0)
            r.step(33)
            port = r.ports["wheels"]
            os.write(r.fds["wheels"], torque_frame([0.001, 0.0, -0.001, 0.0]))
            poll_until(port, r.sim, lambda p=port: p.counters["commands"] == 1, "command")
            for n in (5, 100, 62):
                r.step(n)
            streams.append({n: r.read(n) for n in r.fds})
        finally:
            r.close()
    assert all(streams[0][n] for n in streams[0])
    assert streams[0] == streams[1]
