"""The in-process lockstep (``sdf_rotation_ros.buses.lockstep.BusLockstep``) and what it
reads its configuration with: several parameter files layered as ``--params-file`` given
several times (``config.load_params_files``) and ``name:=value`` overrides as rcl reads
them (``config.parse_assignments``). The examples' full-length runs on it are
test_fsw_in_process.py; its equality with the node, test_fsw_sun_acquisition.py."""

from __future__ import annotations

import socket
import struct
from pathlib import Path

import pytest

from sdf_rotation_ros.buses.lockstep import BusLockstep
from sdf_rotation_ros.config import (
    ConfigError,
    build_config,
    load_params_file,
    load_params_files,
    parse_assignments,
)
from sdf_rotation_ros.simulator import Simulator

REPO = Path(__file__).resolve().parents[1]
MICROSAT = str(REPO / "config" / "microsat.yaml")
UNLOADING = str(REPO / "examples" / "microsat_unloading.yaml")
CUBESAT = str(REPO / "examples" / "cubesat_3u_magnetics.yaml")
TRUTH_MID = 0x0891


def test_later_files_win_and_the_rest_is_kept():
    both = load_params_files([MICROSAT, UNLOADING])
    first = load_params_file(MICROSAT)
    assert first["physics_rate"] == 1000.0 and both["physics_rate"] == 10.0  # the second's
    assert both["inertia"] == first["inertia"]  # only in the first
    assert both["sun_sensors.css_px.rate"] == 1.0 and first["sun_sensors.css_px.rate"] == 10.0
    assert load_params_files([MICROSAT]) == first


def test_an_unknown_name_is_refused_with_the_file_it_is_in(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    physics_rat: 10.0\n")
    with pytest.raises(ConfigError) as exc:
        load_params_files([MICROSAT, str(bad)])
    text = str(exc.value)
    assert "physics_rat" in text and str(bad) in text and MICROSAT not in text
    assert "\n" not in text


def test_assignments_are_read_as_rcl_reads_them():
    got = parse_assignments(["a:=1e-05", "b:=[1.0, 2e3]", "c:=true", "d:=text", "e:=3"])
    assert got == {"a": 1e-05, "b": [1.0, 2000.0], "c": True, "d": "text", "e": 3}
    assert isinstance(got["a"], float) and isinstance(got["e"], int)
    for bad in ("no_separator", ":=1.0", "x:=[1, "):
        with pytest.raises(ConfigError):
            parse_assignments([bad])


def test_the_lockstep_steps_the_simulator_and_sends_what_is_due_before_it_returns():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    overrides = {"ccsds_udp.enabled": True, "ccsds_udp.listen_port": 0,
                 "ccsds_udp.telemetry_port": rx.getsockname()[1]}
    reference = Simulator(build_config({**load_params_files([CUBESAT]), **overrides}))
    reference.start(reference.config.start_time_ns)
    expected = reference.step(0) + reference.step(10) + reference.step(25)
    try:
        with BusLockstep.from_files([CUBESAT], overrides) as sim:
            assert sim.step_ns == 100_000_000 and sim.time_ns == 0
            got = sim.step(10) + sim.step(25)
            assert sim.time_ns == 3_500_000_000
            truth = []
            while True:
                try:
                    data = rx.recv(65536)
                except BlockingIOError:
                    break
                if struct.unpack(">H", data[:2])[0] & 0x07FF == TRUTH_MID & 0x07FF:
                    truth.append(struct.unpack("<7d", data[16:72]))
            assert sim.dropped_non_finite == 0
            assert sim.port("ccsds_udp").listen_port > 0
            with pytest.raises(KeyError):
                sim.port("no_such_bus")
    finally:
        rx.close()
    # the samples are the plain Simulator's, bit for bit; the truth packets are them
    assert [(s.stamp_ns, s.q_NB, s.omega_B) for s in got] == [
        (s.stamp_ns, s.q_NB, s.omega_B) for s in expected[1:]]
    assert len(truth) == len(expected) == 4  # t = 0 (sent at the start), 1, 2, 3 s
    for (x, y, z, w, *omega), s in zip(truth, expected, strict=True):
        assert (w, x, y, z) == tuple(s.q_NB) and tuple(omega) == tuple(s.omega_B)
