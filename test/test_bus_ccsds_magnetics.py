"""Issue 22's CCSDS/UDP packets without ROS, on real loopback sockets: a Simulator with
the devices of ``bus_magnetics`` (two magnetometers, two coarse sun sensors at 10 and
20 Hz, a fine sun sensor on the Sun and one away from it, three magnetorquers) and its
:class:`CcsdsUdpPort`, decoded with this directory's ``struct`` decoder (the ICD, not the
package's unpacker):

- ``0x08C0 + k`` (B_S [T], 3 float64), ``0x08D1 + k`` (unit vector, valid, 7 spare),
  ``0x08D0`` (every coarse sensor's latest output at each instant one samples) and
  ``0x08B1`` (the applied dipoles, every publication) against the readings and samples
  of an independent run, in both byte orders;
- telecommand fc 4 MAGNETORQUER_DIPOLE moves the spacecraft exactly as the same
  ``Simulator.magnetorquer_command`` does (clipping included); a wrong length, NaN and
  inf are refused, counted in housekeeping, and change nothing;
- the telemetry id blocks are disjoint and config's device limits fit them.
"""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from bus_magnetics import MAX_DIPOLE, TORQUERS, magnetics
from test_bus_ccsds import Bus as CcsdsBus
from test_bus_ccsds import parse, telecommand

from sdf_rotation_ros import config as config_module
from sdf_rotation_ros.buses import ccsds
from sdf_rotation_ros.config import ConfigError, build_config
from sdf_rotation_ros.models.magnetometer import MagnetometerReading
from sdf_rotation_ros.models.sun_sensor import SunSensorReading
from sdf_rotation_ros.simulator import Simulator

REPO = Path(__file__).resolve().parents[1]
MICROSAT = str(REPO / "config" / "microsat.yaml")
CFE_TICK_NS = 10**9 / 65536
MAGS = ("mag_a", "mag_b")
COARSE = ("css_a", "css_b")  # sun_sensor_names order of the coarse ones
FINE = ("fss_sun", "fss_dark")


def config(**extra):
    return build_config(magnetics(MICROSAT, **{"ccsds_udp.enabled": True,
                                               "ccsds_udp.listen_port": 0, **extra}))


class Bus(CcsdsBus):
    """test_bus_ccsds's Bus (the simulator, its port, a telemetry receiver and a command
    sender on 127.0.0.1) on this file's config; :meth:`received` parses the packets."""

    make_config = staticmethod(config)

    def received(self) -> list[dict]:
        return [parse(data) for data in super().received()]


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


def stamp_ok(p: dict, t_ns: int) -> bool:
    """The packet's cFE time is ``t_ns`` truncated to 2^-16 s."""
    return 0 <= t_ns - (p["seconds"] * 10**9 + p["sub"] * CFE_TICK_NS) < CFE_TICK_NS


def by_name(readings, cls, name):
    return [r for r in readings if isinstance(r, cls) and r.name == name]


# -- telemetry ---------------------------------------------------------------------------
@pytest.mark.parametrize("order", ["little", "big"])
def test_new_telemetry_is_the_readings_and_samples_of_an_independent_run(order):
    b = Bus(**{"ccsds_udp.byte_order": order})
    try:
        samples, readings = b.step(1100)
        pkts = b.received()
    finally:
        b.close()
    ref = offline()
    assert samples == ref.step(1100) and readings == ref.take_readings()
    o = "<" if order == "little" else ">"
    ids: dict[int, list[dict]] = {}
    for p in pkts:
        ids.setdefault(p["msg_id"], []).append(p)

    for k, name in enumerate(MAGS):  # 0x08C0 + k: float64 B[3] [T, sensor axes], 24 bytes
        want = by_name(readings, MagnetometerReading, name)
        got = ids[0x08C0 + k]
        assert len(got) == len(want) == {"mag_a": 12, "mag_b": 23}[name]  # 1 + 1.1 s x rate
        for p, r in zip(got, want, strict=True):
            assert len(p["payload"]) == 24 and stamp_ok(p, r.stamp_ns)
            assert struct.unpack(o + "3d", p["payload"]) == r.b_S
            assert 1e-6 < max(abs(c) for c in r.b_S) < 1e-4  # a field in tesla
    for k, name in enumerate(FINE):  # 0x08D1 + k: 3 float64, uint8 valid, 7 spare
        want = by_name(readings, SunSensorReading, name)
        got = ids[0x08D1 + k]
        assert len(got) == len(want) == 12
        for p, r in zip(got, want, strict=True):
            assert len(p["payload"]) == 32 and stamp_ok(p, r.stamp_ns)
            *v, valid = struct.unpack(o + "3dB", p["payload"][:25])
            assert p["payload"][25:] == bytes(7)
            assert valid == int(r.valid) == {"fss_sun": 1, "fss_dark": 0}[name]
            assert tuple(v) == (r.vector_S if r.valid else (0.0, 0.0, 0.0))
        if name == "fss_sun":
            assert all(abs(sum(c * c for c in r.vector_S) - 1.0) < 1e-12 for r in want)

    # 0x08D0: at each instant a coarse sensor samples, every coarse sensor's latest output
    # (css_a at 10 Hz is held at css_b's 20 Hz instants between its own)
    coarse = [r for r in readings if isinstance(r, SunSensorReading) and r.kind == "coarse"]
    latest = dict.fromkeys(COARSE, 0.0)
    want_coarse = []
    for t in sorted({r.stamp_ns for r in coarse}):
        for r in coarse:
            if r.stamp_ns == t:
                latest[r.name] = r.output
        want_coarse.append((t, tuple(latest[n] for n in COARSE)))
    got = ids[0x08D0]
    assert len(got) == len(want_coarse) == 23  # css_b's instants, css_a's among them
    for p, (t, outputs) in zip(got, want_coarse, strict=True):
        assert len(p["payload"]) == 16 and stamp_ok(p, t)
        assert struct.unpack(o + "2d", p["payload"]) == outputs
    assert len({v[0] for _, v in want_coarse}) == 12 and min(v[0] for _, v in want_coarse) > 0.5

    mtq = ids[0x08B1]  # every publication: float64 applied dipole per torquer
    assert len(mtq) == len(samples) == 111
    for p, s in zip(mtq, samples, strict=True):
        assert stamp_ok(p, s.stamp_ns) and len(p["payload"]) == 24
        assert struct.unpack(o + "3d", p["payload"]) == s.magnetorquers.dipole_Am2 == (0.0,) * 3

    # at one stamp: sensors (the coarse packet after the last), truth, wheels,
    # magnetorquers, housekeeping
    at = [p["msg_id"] for p in pkts if p["seconds"] == 3 and p["sub"] == 0]
    assert at[-7:] == [0x08D1, 0x08D2, 0x08D0, 0x0891, 0x08B0, 0x08B1, 0x0890], at


def test_coarse_outputs_are_held_and_cleared_when_time_goes_back(bus):
    """Readings made here, straight into the port: css_b alone at an instant carries
    css_a's last output; after the stamps go back (a reset) nothing older is carried."""
    def css(name, t, out):
        return SunSensorReading(name, t, "coarse", out, (0.0, 0.0, 0.0), True, "")
    bus.port.emit([], [css("css_a", 100, 0.25), css("css_b", 100, 0.5)])
    bus.port.emit([], [css("css_b", 150, 0.75),
                       MagnetometerReading("mag_b", 150, (1e-5, -2e-5, 3e-5)),
                       css("css_a", 200, 0.125)])
    bus.port.emit([], [css("css_b", 50, 1.0)])
    pkts = bus.received()
    coarse = [(p["sub"], struct.unpack("<2d", p["payload"])) for p in pkts
              if p["msg_id"] == 0x08D0]
    assert [c[1] for c in coarse] == [(0.25, 0.5), (0.25, 0.75), (0.125, 0.75), (0.0, 1.0)]
    mag = [p for p in pkts if p["msg_id"] == 0x08C1]
    assert len(mag) == 1 and struct.unpack("<3d", mag[0]["payload"]) == (1e-5, -2e-5, 3e-5)
    # the coarse packet of 150 ns follows that instant's last reading (the magnetometer)
    assert [p["msg_id"] for p in pkts] == [0x08D0, 0x08C1, 0x08D0, 0x08D0, 0x08D0]


# -- telecommand fc 4 --------------------------------------------------------------------
def hk(bus: Bus) -> tuple:
    h = [p for p in bus.received() if p["msg_id"] == 0x0890]
    return struct.unpack("<BBH6I", h[-1]["payload"])


def test_fc4_dipoles_equal_the_simulator_call_bit_for_bit(bus):
    ref = offline()
    idle = offline()
    bus.step(50)
    ref.step(50)
    idle.step(50)
    dipoles = (0.5, -2.0, 2 * MAX_DIPOLE)  # mtq_z beyond max_dipole: clipped
    bus.send(telecommand(4, struct.pack("<3d", *dipoles)))
    t = ref.time_ns
    assert ref.magnetorquer_command(t, "x", TORQUERS, dipoles, t) is None
    got, _ = bus.step(300)
    want = ref.step(300)
    assert [(s.q_NB, s.omega_B, s.magnetorquers) for s in got] == \
        [(s.q_NB, s.omega_B, s.magnetorquers) for s in want]
    assert got[-1].magnetorquers.dipole_Am2 == (0.5, -2.0, MAX_DIPOLE)
    assert got[-1].omega_B != idle.step(300)[-1].omega_B  # the torque m x B acted
    mtq = [struct.unpack("<3d", p["payload"]) for p in bus.received() if p["msg_id"] == 0x08B1]
    assert mtq[-1] == (0.5, -2.0, MAX_DIPOLE)
    snap = bus.port.snapshot()
    assert snap["ccsds_udp_commands"] == 1 and snap["ccsds_udp_command_errors"] == 0
    assert bus.sim.counters["magnetorquer_commands_accepted"] == 1
    assert bus.sim.snapshot()["mtq_z_dipole_clipped"] >= 1


def test_bad_fc4_lengths_and_values_are_refused_counted_and_change_nothing(bus):
    ref = offline()
    bus.send(telecommand(4, struct.pack("<2d", 0.1, 0.2)))  # two torquers' worth
    bus.send(telecommand(4, struct.pack("<4d", 0.1, 0.2, 0.3, 0.4), seq=1))
    bus.send(telecommand(4, struct.pack("<3d", 0.1, float("nan"), 0.0), seq=2))
    bus.send(telecommand(4, struct.pack("<3d", float("inf"), 0.0, 0.0), seq=3))
    got, _ = bus.step(1000)
    want = ref.step(1000)
    assert [(s.q_NB, s.omega_B, s.magnetorquers) for s in got] == \
        [(s.q_NB, s.omega_B, s.magnetorquers) for s in want]
    assert got[-1].magnetorquers.dipole_Am2 == (0.0, 0.0, 0.0)
    # housekeeping: commands 0, errors 4; datagrams 4, bad length 2, ..., rejected 2
    assert hk(bus) == (0, 4, 0, 4, 2, 0, 0, 0, 2)
    assert bus.sim.counters["rejected_non_finite"] == 2
    assert bus.sim.counters["magnetorquer_commands_rejected"] == 2
    lines = [t for k, t in bus.logs]
    assert any("function code 4 takes 24 payload bytes, got 16" in t for t in lines)
    assert all("\n" not in t and len(t) < 400 for t in lines)


def test_fc4_without_magnetorquers_is_a_bad_function_code():
    b = Bus(magnetorquer_names=[])
    try:
        b.send(telecommand(4, struct.pack("<3d", 0.1, 0.2, 0.3)))
        b.step(10)
        assert hk(b)[3:] == (1, 0, 0, 0, 1, 0)
        assert not [p for p in b.received() if p["msg_id"] == 0x08B1]
    finally:
        b.close()


# -- the id blocks -----------------------------------------------------------------------
def test_the_telemetry_id_blocks_are_disjoint_and_fit_config_s_limits():
    limits = config_module.MAX_DEVICES
    blocks = {"hk": (0x0890, 1), "truth": (0x0891, 1), "imu": (0x0892, ccsds.MAX_IMUS),
              "tracker": (0x08A0, ccsds.MAX_TRACKERS), "wheels": (0x08B0, 1),
              "torquers": (0x08B1, 1), "mag": (0x08C0, ccsds.MAX_MAGNETOMETERS),
              "coarse": (0x08D0, 1), "fine": (0x08D1, ccsds.MAX_FINE_SUN_SENSORS)}
    used: dict[int, str] = {}
    for name, (first, n) in blocks.items():
        for i in range(first, first + n):
            assert i not in used, (name, used.get(i))
            used[i] = name
    assert max(used) == 0x08DF
    assert (ccsds.MAGNETOMETER_MID, ccsds.COARSE_SUN_MID, ccsds.FINE_SUN_MID,
            ccsds.MAGNETORQUERS_MID, ccsds.FC_MAGNETORQUER_DIPOLE) == (
                0x08C0, 0x08D0, 0x08D1, 0x08B1, 4)
    assert limits["magnetometer_names"] == ccsds.MAX_MAGNETOMETERS == 16
    assert config_module.MAX_FINE_SUN_SENSORS == ccsds.MAX_FINE_SUN_SENSORS == 15


@pytest.mark.parametrize("what", ["magnetometers", "fine sun sensors"])
def test_more_devices_than_ids_is_a_one_line_start_up_error(what):
    if what == "magnetometers":
        names = [f"m{k}" for k in range(17)]
        extra = {"magnetometer_names": names, **{f"magnetometers.{n}.rate": 10.0 for n in names},
                 **{f"magnetometers.{n}.seed": k for k, n in enumerate(names)}}
        key = "magnetometer_names"
    else:
        names = [f"f{k}" for k in range(16)]
        extra = {"sun_sensor_names": names, **{f"sun_sensors.{n}.rate": 10.0 for n in names},
                 **{f"sun_sensors.{n}.type": "fine" for n in names},
                 **{f"sun_sensors.{n}.seed": k for k, n in enumerate(names)}}
        key = "sun_sensor_names"
    with pytest.raises(ConfigError) as info:
        config(**extra)
    assert "\n" not in str(info.value) and key in str(info.value)
