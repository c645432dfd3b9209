"""Issue 22's CCSDS/UDP packets from the node: ``config/microsat.yaml`` with the devices of
``bus_magnetics``, master mode, paused, stepped through the harness; telemetry received on
a socket of this test and decoded with ``struct``. A MAGNETORQUER_DIPOLE (fc 4) sent over
UDP before a step request acts from that step, and every magnetometer, coarse and fine
sun sensor and magnetorquer packet equals the offline Simulator given the same command
(bit for bit)."""

from __future__ import annotations

import re
import socket
import struct
from pathlib import Path

import yaml
from bus_magnetics import TORQUERS, magnetics
from test_bus_ccsds import parse, telecommand

from sdf_rotation_ros.config import build_config
from sdf_rotation_ros.models.magnetometer import MagnetometerReading
from sdf_rotation_ros.models.sun_sensor import SunSensorReading
from sdf_rotation_ros.ros.harness import Harness
from sdf_rotation_ros.simulator import Simulator

from ros_helpers import init_rclpy, start_sim

REPO = Path(__file__).resolve().parents[1]
MICROSAT = str(REPO / "config" / "microsat.yaml")
MODE = {"clock_mode": "master", "start_paused": True, "command_timing": "stamp",
        "ccsds_udp.enabled": True, "ccsds_udp.listen_port": 0}
DIPOLES = (1.5, -3.0, 0.25)  # [A m^2]
CFE_TICK_NS = 10**9 / 65536


def params() -> dict:
    """The whole parameter set (microsat.yaml with these devices instead of its own, the
    mode): the node refuses the parameters of devices that are not in their lists."""
    full = magnetics(MICROSAT, **MODE)
    lists = {"magnetometers": "magnetometer_names", "magnetorquers": "magnetorquer_names",
             "sun_sensors": "sun_sensor_names"}

    def kept(key: str) -> bool:
        prefix, _, rest = key.partition(".")
        return prefix not in lists or rest.partition(".")[0] in full[lists[prefix]]
    return {k: v for k, v in full.items() if v is not None and kept(k)}


def offline() -> tuple[list, list]:
    sim = Simulator(build_config(magnetics(MICROSAT, **MODE)))
    sim.record_invalid_readings(True)
    sim.start(sim.config.start_time_ns)
    samples = sim.step(50)
    t = sim.time_ns
    assert sim.magnetorquer_command(t, "x", TORQUERS, DIPOLES, t) is None
    samples += sim.step(150)
    return samples, sim.take_readings()


def test_fc4_over_udp_and_the_new_telemetry_equal_the_offline_simulator(tmp_path):
    init_rclpy()
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    rx.bind(("127.0.0.1", 0))
    extra = tmp_path / "magnetics.yaml"
    extra.write_text(yaml.safe_dump({"/**": {"ros__parameters": {
        **params(), "ccsds_udp.telemetry_port": rx.getsockname()[1]}}}))
    proc = start_sim(tmp_path, None, extra=["--params-file", str(extra), "-r",
                                            "__ns:=/ccsds_mag"])
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    harness = None
    try:
        harness = Harness("/ccsds_mag/attitude_sim")
        m = re.search(r"telecommands on 127\.0\.0\.1:(\d+)", proc.output())
        assert m, proc.output()
        harness.step(50)
        tx.sendto(telecommand(4, struct.pack("<3d", *DIPOLES)), ("127.0.0.1", int(m.group(1))))
        harness.step(150)
        end_ns = harness.time_ns
        pkts: list[dict] = []
        rx.settimeout(20.0)
        while True:  # up to the last truth packet, then what is queued behind it
            pkts.append(parse(rx.recv(70000)))
            p = pkts[-1]
            if p["msg_id"] == 0x0891 and p["seconds"] * 10**9 + p["sub"] * CFE_TICK_NS > \
                    end_ns - CFE_TICK_NS:
                break
        rx.settimeout(0.2)
        try:
            while True:
                pkts.append(parse(rx.recv(70000)))
        except TimeoutError:
            pass
    finally:
        if harness is not None:
            harness.close()
        code = proc.stop()
        rx.close()
        tx.close()
    assert code == 0 and "Traceback" not in proc.output(), proc.output()
    samples, readings = offline()

    def got(msg_id: int, fmt: str) -> list[tuple]:
        return [struct.unpack(fmt, p["payload"][:struct.calcsize(fmt)]) for p in pkts
                if p["msg_id"] == msg_id]

    mtq = got(0x08B1, "<3d")
    assert mtq == [s.magnetorquers.dipole_Am2 for s in samples] and len(mtq) == 21
    assert mtq[5] == (0.0,) * 3 and mtq[6] == DIPOLES  # from step 51 on
    for k, name in enumerate(("mag_a", "mag_b")):
        want = [r.b_S for r in readings if isinstance(r, MagnetometerReading) and r.name == name]
        assert got(0x08C0 + k, "<3d") == want and len(want) == {"mag_a": 3, "mag_b": 5}[name]
    for k, name in enumerate(("fss_sun", "fss_dark")):
        want = [(*(r.vector_S if r.valid else (0.0,) * 3), int(r.valid)) for r in readings
                if isinstance(r, SunSensorReading) and r.name == name]
        assert got(0x08D1 + k, "<3dB") == want and len(want) == 3
    coarse = got(0x08D0, "<2d")
    assert len(coarse) == 5 and coarse[-1] == tuple(
        next(r.output for r in reversed(readings) if getattr(r, "name", "") == n)
        for n in ("css_a", "css_b"))
