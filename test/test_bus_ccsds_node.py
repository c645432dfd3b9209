"""The CCSDS/UDP bus in the node: ``config/microsat.yaml``, master mode, paused, stepped
through the harness, ``ccsds_udp.enabled`` with the command port chosen by the OS
(``listen_port: 0``, read from the start-up log line) and the telemetry port of a socket
bound here first.

- telemetry decoded with the ROS-free test's decoder equals the ROS states and the
  offline Simulator bit for bit; a UDP WHEEL_TORQUE sent before a step acts from that
  step, exactly as the same command over ROS does after a ResetSimulation;
- a second node, run through the same script, sends identical bytes;
- a flood of garbage while stepping does not stop the stepping and is counted (in the
  housekeeping packet and in ``/diagnostics``);
- a command port in use: exit 2, one line on stderr.
"""

from __future__ import annotations

import re
import socket
import struct
import threading
import time
from pathlib import Path

import pytest
import yaml
from test_bus_ccsds import WHEELS, parse, telecommand

from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.ros.harness import Harness
from sdf_rotation_ros.simulator import Simulator

from ros_helpers import DiagnosticsProbe, init_rclpy, start_sim
from startup_helpers import Case, run_all

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
MODE = {"clock_mode": "master", "start_paused": True, "start_time": 2.0,
        "command_timing": "stamp", "ccsds_udp.enabled": True, "ccsds_udp.listen_port": 0}
START = 2_000_000_000
TORQUES = (0.0015, -0.001, 0.0005, -0.00025)  # [N m], within the wheels' 2 mN m
CFE_TICK_NS = 10**9 / 65536


class Node:
    """One node with the bus on, its harness and a telemetry receiver."""

    def __init__(self, tmp: Path, ns: str) -> None:
        self.rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.rx.bind(("127.0.0.1", 0))
        params = tmp / "ccsds.yaml"  # after microsat.yaml: these win
        params.write_text(yaml.safe_dump({"/**": {"ros__parameters": {
            **MODE, "ccsds_udp.telemetry_port": self.rx.getsockname()[1]}}}))
        self.proc = start_sim(tmp, None, extra=["--params-file", str(MICROSAT),
                                                "--params-file", str(params), "-r",
                                                f"__ns:={ns}"])
        try:
            self.harness = Harness(f"{ns}/attitude_sim")
            m = re.search(r"telecommands on 127\.0\.0\.1:(\d+)", self.proc.output())
            assert m, self.proc.output()
            self.cmd = ("127.0.0.1", int(m.group(1)))
        except BaseException:
            self.proc.stop()
            raise
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def step(self, n: int) -> tuple[list, list[bytes]]:
        """``n`` steps: the harness's states and the packets sent in them (all of them are
        on the socket when the step returns; read up to the last truth packet)."""
        states = self.harness.step(n)
        t1 = self.harness.time_ns
        pkts: list[bytes] = []
        self.rx.settimeout(20.0)
        while True:
            pkts.append(self.rx.recv(70000))
            p = parse(pkts[-1])
            if p["msg_id"] == 0x0891 and p["seconds"] * 10**9 + p["sub"] * CFE_TICK_NS > \
                    t1 - CFE_TICK_NS:
                break
        self.rx.settimeout(0.0)
        try:
            while True:  # wheels and housekeeping of the same stamp
                pkts.append(self.rx.recv(70000))
        except BlockingIOError:
            pass
        return states, pkts

    def script(self, over_udp: bool) -> tuple[list, list[bytes]]:
        """The run both nodes make: 50 steps, the wheel command, 150 steps."""
        s1, p1 = self.step(50)
        if over_udp:
            self.tx.sendto(telecommand(2, struct.pack("<4d", *TORQUES)), self.cmd)
        else:
            self.harness.wheel_command(dict(zip(WHEELS, TORQUES, strict=True)))
        s2, p2 = self.step(150)
        return s1 + s2, p1 + p2

    def close(self) -> None:
        self.harness.close()
        code = self.proc.stop()
        self.rx.close()
        self.tx.close()
        assert code == 0, self.proc.output()
        assert "Traceback" not in self.proc.output()


@pytest.fixture(scope="module")
def node(tmp_path_factory):
    init_rclpy()
    n = Node(tmp_path_factory.mktemp("ccsds_a"), "/ccsds_a")
    yield n
    n.close()


def offline_script() -> tuple[list, list]:
    values = load_params_file(str(MICROSAT))
    values.update(MODE)
    sim = Simulator(build_config(values))
    sim.record_invalid_readings(True)
    sim.start(START)
    samples = sim.step(50)
    t = sim.time_ns
    assert sim.wheel_command(t, "x", WHEELS, TORQUES, t) is None
    samples += sim.step(150)
    return samples, sim.take_readings()


def payloads(pkts: list[bytes], msg_id: int) -> list[bytes]:
    return [parse(p)["payload"] for p in pkts if parse(p)["msg_id"] == msg_id]


RUNS: dict[str, list[bytes]] = {}


def test_telemetry_equals_ros_and_offline_and_udp_command_acts_from_that_step(node):
    states, pkts = node.script(over_udp=True)
    RUNS["udp"] = pkts
    samples, readings = offline_script()
    truth = [struct.unpack("<7d", b) for b in payloads(pkts, 0x0891)]
    # the start publication (2 s, the initial state) first, then the 20 of the steps
    assert len(truth) == len(samples) == 21 and len(states) == 20
    x, y, z, w, *_ = truth[0]
    assert samples[0].stamp_ns == START and (w, x, y, z) == node.harness.config.q0_NB
    for (x, y, z, w, *omega), st, s in zip(truth[1:], states, samples[1:], strict=True):
        assert (w, x, y, z) == st.q_NB == s.q_NB
        assert tuple(omega) == st.omega_B == s.omega_B
    for (x, y, z, w, *omega), s in zip(truth, samples, strict=True):
        assert (w, x, y, z) == s.q_NB and tuple(omega) == s.omega_B
    wheels = [struct.unpack("<8d", b) for b in payloads(pkts, 0x08B0)]
    assert [w[:4] for w in wheels] == [s.wheels.speed_rad_s for s in samples]
    assert [w[4:] for w in wheels] == [s.wheels.torque_Nm for s in samples]
    # the torque acts from step 51 (the first publication after it, 2.06 s, has it)
    assert wheels[5][4:] == (0.0,) * 4 and wheels[6][4:] == TORQUES
    imu = [struct.unpack("<6d", b) for b in payloads(pkts, 0x0892)]
    want = [(*r.rate_M, *r.accel_M) for r in readings if r.name == "imu"]
    assert imu == want and len(imu) == 41  # 2.0 s to 2.2 s at 200 Hz
    hk = [struct.unpack("<BBH6I", b) for b in payloads(pkts, 0x0890)]
    assert hk == [(0,) * 9]  # with the start publication at 2 s, before the command


def test_the_start_up_line_is_info_not_a_warning(node):
    """The bus's normal start-up line is information (issue 19), and said once."""
    lines = [x for x in node.proc.output().splitlines() if "ccsds_udp: telecommands on" in x]
    assert len(lines) == 1 and lines[0].startswith("[INFO]"), lines


def test_the_same_command_over_ros_gives_the_same_telemetry(node):
    node.harness.reset()
    _, pkts = node.script(over_udp=False)
    for mid in (0x0891, 0x08B0, 0x0892, 0x08A0):
        assert payloads(pkts, mid) == payloads(RUNS["udp"], mid), hex(mid)
    # sequence counts ran on across the reset
    assert parse(pkts[0])["seq"] > parse(RUNS["udp"][0])["seq"]


def test_two_stepped_runs_give_identical_bytes_and_a_flood_does_not_stop_stepping(
        node, tmp_path_factory):
    second = Node(tmp_path_factory.mktemp("ccsds_b"), "/ccsds_b")
    try:
        _, pkts = second.script(over_udp=True)
        assert pkts == RUNS["udp"]  # every byte: headers, counts, times, payloads
        stop = threading.Event()
        sent = [0]

        def flood() -> None:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            garbage = [b"", b"\x18\x90\xc0\x00", bytes(range(200)), b"\xff" * 1400]
            end = time.monotonic() + 30.0  # bounded whatever happens
            while not stop.is_set() and time.monotonic() < end:
                s.sendto(garbage[sent[0] % 4], second.cmd)
                sent[0] += 1
            s.close()

        t = threading.Thread(target=flood, daemon=True)
        t.start()
        try:
            while sent[0] < 1000:
                time.sleep(0.01)
            states, flooded = [], []
            for _ in range(60):  # 1.2 s of simulation time: housekeeping at 3 s
                st, p = second.step(20)
                states += st
                flooded += p
        finally:
            stop.set()
            t.join()
        assert len(states) == 120
        hk = [struct.unpack("<BBH6I", b) for b in payloads(flooded, 0x0890)]
        assert len(hk) == 1
        cmd, err, _, datagrams, bad_length, *_ = hk[0]
        assert datagrams > 1000 and bad_length > 0 and cmd == 1  # the earlier command
        assert err == datagrams - 1 & 0xFF  # every garbage datagram is an error
        assert "bad datagram" in second.proc.output()
        # the port's counters are in /diagnostics, with the port the OS chose
        probe = DiagnosticsProbe("ccsds_diag_probe", "/ccsds_b")
        try:
            probe.wait_for(lambda: int(probe.diagnostics.get("ccsds_udp_datagrams", 0))
                           >= datagrams, 20.0, "the bus counters in /diagnostics")
            d = probe.diagnostics
            assert int(d["ccsds_udp_listen_port"]) == second.cmd[1]
            assert int(d["ccsds_udp_commands"]) == 1
            assert int(d["ccsds_udp_bad_length"]) >= bad_length
            assert int(d["ccsds_udp_telemetry_sent"]) >= len(pkts) + len(flooded)
        finally:
            probe.destroy_node()
    finally:
        second.close()


def test_command_port_in_use_is_exit_2_one_line(tmp_path):
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    try:
        port = taken.getsockname()[1]
        case = Case("in_use", ["--ros-args", "-p", "ccsds_udp.enabled:=true",
                               "-p", f"ccsds_udp.listen_port:={port}"])
        result = run_all([case], tmp_path)["in_use"]
    finally:
        taken.close()
    assert result.code == 2, result.stderr
    assert "Traceback" not in result.stderr
    # one line: the buses open before the node logs the parameters set
    errors = result.lines
    assert len(errors) == 1, result.stderr
    assert errors[0].startswith("[attitude_sim] configuration error: ccsds_udp: ")
    assert "in use" in errors[0] and str(port) in errors[0], result.stderr
