"""Issue 22's device UARTs without ROS: a Simulator with the devices of ``bus_magnetics``
and a UART for a magnetometer, a coarse and two fine sun sensors and the magnetorquers,
a client on each pty; frames decoded with ``uart_helpers`` (``struct`` and
``binascii.crc_hqx``: not the package's decoder or CRC):

- 0x04 magnetometer (uint32 count, float32 B[3] [T]) and 0x05 sun sensor (coarse: uint32
  count, float32 output, uint8 valid, L = 9; fine: uint32 count, float32 vector[3],
  uint8 valid, L = 17, invalid samples with zeros and valid 0) against the readings,
  float32-rounded, in both byte orders;
- 0x11 dipole command in on the ``magnetorquers`` UART acts from the next step exactly as
  ``Simulator.magnetorquer_command`` does; a wrong length, another type and NaN are
  refused and counted; that UART sends nothing but sync echoes;
- ``uart_devices`` accepts the new names, refuses ``magnetorquers`` without torquers.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import pytest
from bus_magnetics import TORQUERS, magnetics
from test_bus_uart import Rig as UartRig
from test_bus_uart import poll_until
from uart_helpers import f32, frame, parse, read_all, sync_frame, wait_sync

from sdf_rotation_ros.config import ConfigError, build_config
from sdf_rotation_ros.models.magnetometer import MagnetometerReading
from sdf_rotation_ros.models.sun_sensor import SunSensorReading
from sdf_rotation_ros.simulator import Simulator

REPO = Path(__file__).resolve().parents[1]
MICROSAT = str(REPO / "config" / "microsat.yaml")
UARTS = ["mag_b", "css_a", "fss_sun", "fss_dark", "magnetorquers"]


def sim_of(**extra) -> Simulator:
    sim = Simulator(build_config(magnetics(MICROSAT, uart_devices=UARTS, **extra)))
    sim.start(sim.config.start_time_ns)
    return sim


class Rig(UartRig):
    """test_bus_uart's Rig (a Simulator, its UART ports under ``tmp``, a client on each
    pty) on :func:`sim_of`'s simulator."""

    def __init__(self, tmp: Path, **extra) -> None:
        super().__init__(tmp, sim_of(**extra))


@pytest.fixture
def rig(tmp_path):
    r = Rig(tmp_path)
    yield r
    r.close()


def dipole_frame(dipoles, order: str = "<") -> bytes:
    return frame(0x11, struct.pack(f"{order}{len(dipoles)}f", *dipoles))


@pytest.mark.parametrize("order", ["little", "big"])
def test_sensor_frames_are_the_readings_byte_for_byte(tmp_path, order):
    r = Rig(tmp_path, **{"uart.byte_order": order})
    o = "<" if order == "little" else ">"
    try:
        for n in (0, 1, 149, 350):  # 500 steps at 1 kHz in requests of any size
            r.step(n)
        mags = [x for x in r.readings if isinstance(x, MagnetometerReading) and x.name == "mag_b"]
        frames = parse(read_all(r.fds["mag_b"]))
        assert len(frames) == len(mags) == 11  # 20 Hz over 0.5 s and the start
        for k, ((ftype, payload), x) in enumerate(zip(frames, mags, strict=True)):
            assert ftype == 0x04 and len(payload) == 16
            count, *b = struct.unpack(f"{o}I3f", payload)
            assert count == k and b == [f32(c) for c in x.b_S]
            assert 1e-6 < max(abs(c) for c in b) < 1e-4
        css = [x for x in r.readings if isinstance(x, SunSensorReading) and x.name == "css_a"]
        frames = parse(read_all(r.fds["css_a"]))
        assert len(frames) == len(css) == 6  # 10 Hz
        for k, ((ftype, payload), x) in enumerate(zip(frames, css, strict=True)):
            assert ftype == 0x05 and len(payload) == 9
            assert struct.unpack(f"{o}IfB", payload) == (k, f32(x.output), 1)
            assert x.output > 0.1  # it sees the Sun
        for name, valid in (("fss_sun", 1), ("fss_dark", 0)):
            fine = [x for x in r.readings if isinstance(x, SunSensorReading) and x.name == name]
            frames = parse(read_all(r.fds[name]))
            assert len(frames) == len(fine) == 6  # 10 Hz, invalid samples included
            for k, ((ftype, payload), x) in enumerate(zip(frames, fine, strict=True)):
                assert ftype == 0x05 and len(payload) == 17
                count, *v, ok = struct.unpack(f"{o}I3fB", payload)
                assert (count, ok, x.valid) == (k, valid, bool(valid))
                assert v == ([f32(c) for c in x.vector_S] if valid else [0.0] * 3)
        assert read_all(r.fds["magnetorquers"]) == b""  # a command-only UART
        snap = r.buses.snapshot()
        assert snap["uart_mag_b_frames_sent"] == 11 and snap["uart_mag_b_bytes_out"] == 11 * 22
        assert snap["uart_fss_dark_bytes_out"] == 6 * 23 and snap["uart_css_a_overruns"] == 0
        assert snap["uart_magnetorquers_frames_sent"] == 0
    finally:
        r.close()


def test_a_dipole_command_over_the_pty_equals_the_simulator_command_bit_for_bit(tmp_path):
    dipoles = [f32(0.3), f32(-1.7), 25.0]  # mtq_z beyond its 10 A m^2: clipped
    r = Rig(tmp_path, command_timing="stamp")
    ref = sim_of(command_timing="stamp")
    idle = sim_of(command_timing="stamp")
    try:
        r.step(40)
        ref.step(40)
        idle.step(40)
        port = r.ports["magnetorquers"]
        os.write(r.fds["magnetorquers"], dipole_frame(dipoles))
        poll_until(port, r.sim, lambda: port.counters["commands"] == 1, "the command")
        t = ref.time_ns
        assert ref.magnetorquer_command(t, "uart/magnetorquers", TORQUERS, dipoles,
                                        stamp_ns=t) is None
        for _ in range(5):
            r.step(40)
            got = r.samples[-1]
            want = ref.step(40)[-1]
            assert (got.q_NB, got.omega_B, got.magnetorquers) == \
                (want.q_NB, want.omega_B, want.magnetorquers)
        assert r.samples[-1].magnetorquers.dipole_Am2 == (dipoles[0], dipoles[1], 10.0)
        assert r.samples[-1].omega_B != idle.step(200)[-1].omega_B  # m x B acted
        snap = port.snapshot()
        assert snap["uart_magnetorquers_bytes_in"] == 18
        assert snap["uart_magnetorquers_rejected"] == 0
        assert r.sim.counters["magnetorquer_commands_accepted"] == 1 and not r.warnings
    finally:
        r.close()


def test_bad_dipole_frames_are_counted_and_change_nothing(rig):
    ref = sim_of()
    ref.step(50)
    port = rig.ports["magnetorquers"]
    bad_crc = bytearray(dipole_frame([0.1, 0.2, 0.3]))
    bad_crc[-1] ^= 0xFF
    data = (bytes(bad_crc) + dipole_frame([0.1, 0.2])  # wrong length: bad header
            + frame(0x10, struct.pack("<3f", 0.1, 0.2, 0.3))  # a wheel frame: bad header
            + dipole_frame([0.1, float("nan"), 0.0]))  # taken, refused by the Simulator
    os.write(rig.fds["magnetorquers"], data)
    poll_until(port, rig.sim, lambda: port.counters["bytes_in"] == len(data), "bytes")
    port.poll(rig.sim.time_ns)
    c = port.counters
    assert (c["bad_crc"], c["bad_header"], c["commands"], c["rejected"]) == (1, 2, 1, 1)
    assert rig.sim.counters["rejected_non_finite"] == 1
    assert rig.sim.counters["magnetorquer_commands_rejected"] == 1
    rig.step(50)
    assert rig.sim.state() == ref.state()
    assert rig.samples[-1].magnetorquers.dipole_Am2 == (0.0, 0.0, 0.0)
    assert {k for k, _ in rig.warnings} == {"uart_magnetorquers_input",
                                            "uart_magnetorquers_rejected"}
    assert all("\n" not in t and len(t) < 400 for _, t in rig.warnings)


def test_the_magnetorquers_uart_echoes_a_sync_after_the_command(rig):
    fd = rig.fds["magnetorquers"]
    rig.step(0)  # the start-time publication
    os.write(fd, dipole_frame([f32(0.25), 0.0, 0.0]) + sync_frame(42))
    assert wait_sync(fd, 42) == []  # nothing else on that line
    rig.step(10)  # one poll, no waiting: the command acts in this request
    assert len(rig.samples) == 2
    assert rig.samples[-1].magnetorquers.dipole_Am2 == (f32(0.25), 0.0, 0.0)


def test_uart_devices_names_the_new_devices_and_refuses_a_missing_set():
    with pytest.raises(ConfigError) as info:
        build_config(magnetics(MICROSAT, magnetorquer_names=[], uart_devices=["magnetorquers"]))
    msg = str(info.value)
    assert "\n" not in msg and "'uart_devices'" in msg and "magnetorquers" in msg
    cfg = build_config(magnetics(MICROSAT, uart_devices=UARTS))
    assert [u.name for u in cfg.uarts] == UARTS
    with pytest.raises(ConfigError, match="both a sensor's name and the magnetorquers' UART"):
        build_config(magnetics(MICROSAT, uart_devices=["magnetorquers"],
                               magnetometer_names=["magnetorquers"],
                               **{"magnetometers.magnetorquers.rate": 10.0}))
