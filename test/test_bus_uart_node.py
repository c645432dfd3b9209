"""Device UARTs on the node: ``config/microsat.yaml`` with ``uart_devices: [imu,
star_tracker, wheels]``, master mode, paused, stepped through the harness.

What the ptys carry equals the offline Simulator's readings (float32 where the ICD says
so); a wheel torque command written on the ``wheels`` pty before a step request acts from
that step, and the run is bit for bit the run with the same command over ROS (states and
every UART byte). Pty writes reach the node asynchronously (the kernel's flip buffer):
before stepping, the test waits until the node has the bytes, the two deterministic ways
README.md gives users: the echo of a sync request (0x7F) written after the command, or
``/diagnostics`` counting them (``uart_wheels_bytes_in``). The symlinks go when the node
exits; a path that cannot be made, or that a running node holds, is refused at start-up,
exit code 2.
"""

from __future__ import annotations

import os
import stat
import struct
import termios
import time
from pathlib import Path

import pytest
import yaml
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

from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.ros.harness import Harness
from sdf_rotation_ros.simulator import ImuReading, Simulator, StarTrackerReading

from ros_helpers import DiagnosticsProbe, init_rclpy, start_sim
from startup_helpers import Case, run_all

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
NS = "/uart_t"
DEVICES = ("imu", "star_tracker", "wheels")
MODE = {"clock_mode": "master", "start_paused": True, "start_time": 2.0,
        "command_timing": "stamp", "uart_devices": list(DEVICES)}
START = 2_000_000_000
FRAME_BYTES = {"imu": 34, "star_tracker": 43, "wheels": 22}


def offline() -> Simulator:
    values = load_params_file(str(MICROSAT))
    values.update(MODE)
    sim = Simulator(build_config(values))
    sim.start(START)
    sim.record_invalid_readings(True)
    return sim


@pytest.fixture(scope="module")
def node(tmp_path_factory):
    init_rclpy()
    tmp = tmp_path_factory.mktemp("uart")
    paths = {n: str(tmp / "dev" / n) for n in DEVICES}
    params = {**MODE, **{f"uart.{n}.path": p for n, p in paths.items()}}
    sim = start_sim(tmp, params, extra=["--params-file", str(MICROSAT), "-r", f"__ns:={NS}"])
    try:
        harness = Harness(f"{NS}/attitude_sim")
        diag = DiagnosticsProbe("uart_diag_probe", NS)
        fds = {n: client(p) for n, p in paths.items()}
    except BaseException:
        sim.stop()
        raise
    try:
        yield harness, diag, fds, paths, sim
    finally:
        for fd in fds.values():
            os.close(fd)
        diag.destroy_node()
        harness.close()
        assert sim.stop() == 0, sim.output()
        assert "Traceback" not in sim.output()


def _restart(harness: Harness, fds: dict[str, int]) -> None:
    """Old bytes gone (the node is paused: nothing new comes), then a reset."""
    time.sleep(0.05)
    for fd in fds.values():
        termios.tcflush(fd, termios.TCIFLUSH)
    harness.reset()


def _read(fds: dict[str, int], want: dict[str, int], early: dict[str, bytes] | None = None
          ) -> dict[str, bytes]:
    """``want[name]`` frames from each pty, after ``early[name]`` read already (written
    before the step's answer; the pty hands them over asynchronously, so wait, bounded)."""
    got = {n: b"" for n in fds}
    got.update(early or {})
    end = time.monotonic() + 20.0
    while any(len(got[n]) < want[n] * FRAME_BYTES[n] for n in fds):
        assert time.monotonic() < end, {n: len(b) for n, b in got.items()}
        for n, fd in fds.items():
            got[n] += read_all(fd)
        time.sleep(0.001)
    time.sleep(0.05)
    for n, fd in fds.items():
        got[n] += read_all(fd)
        assert len(got[n]) == want[n] * FRAME_BYTES[n], n  # not one frame more
    return got


def uf_frame(f: tuple[int, bytes]) -> bytes:
    return frame(*f)


def _expect(sim: Simulator, n: int) -> tuple[list, list]:
    samples, readings = [], []
    for _ in range(n):
        samples += sim.step(1)
        readings += sim.take_readings()
    return samples, readings


def _wait_bytes_in(diag: DiagnosticsProbe, n: int) -> None:
    """Until the node's diagnostics count ``n`` bytes in on the wheels UART."""
    diag.wait_for(lambda: int(diag.diagnostics.get("uart_wheels_bytes_in", -1)) >= n, 20.0,
                  f"uart_wheels_bytes_in >= {n}")


def test_the_uart_frames_equal_the_offline_readings(node):
    harness, _, fds, _, _ = node
    _restart(harness, fds)
    sim = offline()
    samples = sim.step(0)
    readings = sim.take_readings()
    s, r = _expect(sim, 300)
    samples, readings = samples + s, readings + r
    harness.step(300)
    imu = [x for x in readings if isinstance(x, ImuReading)]
    tracker = [x for x in readings if isinstance(x, StarTrackerReading)]
    assert len(imu) == 61 and len(tracker) == 4 and len(samples) == 31
    got = _read(fds, {"imu": len(imu), "star_tracker": len(tracker), "wheels": len(samples)})
    for k, ((ftype, p), x) in enumerate(zip(parse(got["imu"]), imu, strict=True)):
        assert ftype == 0x01
        assert struct.unpack("<I6f", p) == (k, *(f32(a) for a in (*x.rate_M, *x.accel_M)))
    for k, ((ftype, p), x) in enumerate(zip(parse(got["star_tracker"]), tracker, strict=True)):
        w, qx, qy, qz = x.q_NB
        assert ftype == 0x02 and struct.unpack("<I4dB", p) == (k, qx, qy, qz, w, 1)
    for (ftype, p), smp in zip(parse(got["wheels"]), samples, strict=True):
        assert ftype == 0x03
        assert struct.unpack("<4f", p) == tuple(f32(v) for v in smp.wheels.speed_rad_s)


def test_a_torque_command_over_the_pty_acts_from_the_next_step_as_over_ros(node):
    harness, diag, fds, _, _ = node
    torques = {"rw_a": f32(0.0015), "rw_b": 0.0, "rw_c": f32(-0.0025), "rw_d": f32(3e-4)}
    want = {"imu": 61, "star_tracker": 4, "wheels": 31}  # the reset's and 300 steps'
    ref = offline()
    ref_samples = ref.step(0)
    s, _ = _expect(ref, 50)
    ref_samples += s
    t = ref.time_ns
    assert ref.wheel_command(t, "wheels/command", list(torques), list(torques.values()),
                             stamp_ns=t) is None
    s, _ = _expect(ref, 250)
    assert s[0].wheels.torque_Nm[0] == torques["rw_a"]  # from the first step on
    ref_samples += s
    runs = {}
    for via in ("uart", "ros", "uart_sync"):
        _restart(harness, fds)
        states = harness.step(50)
        if via == "uart":
            _wait_bytes_in(diag, 0)
            before = int(diag.diagnostics["uart_wheels_bytes_in"])
            os.write(fds["wheels"], torque_frame(list(torques.values())))
            _wait_bytes_in(diag, before + 22)  # the node has the bytes: now step
        elif via == "uart_sync":  # the fast way: a sync request after the command
            os.write(fds["wheels"], torque_frame(list(torques.values())) + sync_frame(7))
            early = {"wheels": b"".join(uf_frame(f) for f in wait_sync(fds["wheels"], 7))}
        else:
            harness.wheel_command(torques)
        states += harness.step(250)
        got = _read(fds, want, early if via == "uart_sync" else None)
        runs[via] = (states, got)
    assert runs["uart"] == runs["ros"]  # bit for bit: every state and every UART byte
    assert runs["uart_sync"] == runs["uart"]  # and with the sync instead of the wait
    states, got = runs["uart"]
    assert [(s.stamp_ns, s.q_NB, s.omega_B) for s in states] == \
        [(s.stamp_ns, s.q_NB, s.omega_B) for s in ref_samples[1:]]
    wheels = parse(got["wheels"])
    assert [struct.unpack("<4f", p) for _, p in wheels] == \
        [tuple(f32(v) for v in s.wheels.speed_rad_s) for s in ref_samples]
    diag.wait_for(lambda: int(diag.diagnostics.get("uart_wheels_commands", 0)) >= 2, 20.0,
                  "uart_wheels_commands")
    assert diag.diagnostics["uart_wheels_rejected"] == "0"
    assert int(diag.diagnostics["wheel_commands_accepted"]) >= 3


def test_bad_bytes_on_the_pty_are_counted_and_the_node_goes_on(node):
    harness, diag, fds, _, sim = node
    _restart(harness, fds)
    _wait_bytes_in(diag, 0)
    before = {k: int(diag.diagnostics[f"uart_wheels_{k}"]) for k in
              ("bytes_in", "bad_crc", "bad_header")}
    bad = bytearray(torque_frame([0.001, 0.0, 0.0, 0.0]))
    bad[-1] ^= 0x55
    junk = b"\x00\xff" * 100 + bytes(bad) + b"\xeb\x90\x01\x1c"
    os.write(fds["wheels"], junk)
    _wait_bytes_in(diag, before["bytes_in"] + len(junk))
    harness.step(10)  # the poll of this request takes them
    diag.wait_for(lambda: int(diag.diagnostics["uart_wheels_bad_header"])
                  > before["bad_header"], 20.0, "uart_wheels_bad_header")
    d = diag.diagnostics
    assert int(d["uart_wheels_bad_crc"]) == before["bad_crc"] + 1
    assert int(d["uart_wheels_bad_header"]) == before["bad_header"] + 1
    assert harness.state().stamp_ns == START + 10 * harness.step_ns
    assert "input frames refused" in sim.output()


def test_the_symlinks_go_when_the_node_exits_and_a_bad_path_is_one_line(node, tmp_path):
    _, _, _, paths, sim = node
    assert all(os.readlink(p).startswith("/dev/pts/") for p in paths.values())
    base = yaml.safe_dump({"/**": {"ros__parameters": {"uart_devices": ["imu"],
                                                       "uart.imu.path": "blocker/imu"}}})
    live = yaml.safe_dump({"/**": {"ros__parameters": {"uart_devices": ["imu"],
                                                       "uart.imu.path": paths["imu"]}}})
    args = ["--ros-args", "--params-file", str(MICROSAT), "--params-file", "p.yaml"]
    results = run_all([Case("uart_path_under_a_file", args,
                            files={"p.yaml": base, "blocker": ""}),
                       Case("uart_path_in_use", args, files={"p.yaml": live})], tmp_path)
    for name, words in (("uart_path_under_a_file", "cannot be made"),
                        ("uart_path_in_use", "is in use by another running node")):
        r = results[name]
        # one line: the buses open before the node logs the parameters set
        errors = r.lines
        assert r.code == 2 and len(errors) == 1, (r.code, r.stderr)
        assert errors[0].startswith("[attitude_sim] configuration error: parameter "
                                    "'uart.imu.path'") and words in errors[0], errors
        assert "Traceback" not in r.stderr and len(errors[0]) < 400
    assert os.readlink(paths["imu"]).startswith("/dev/pts/")  # the refused one left it
    assert sim.stop() == 0
    assert not any(os.path.lexists(p) for p in paths.values())
    assert crc(b"123456789") == 0x29B1


def test_the_default_run_dir_is_private_and_an_unsafe_one_is_exit_2(tmp_path):
    """The default links go under ``$XDG_RUNTIME_DIR`` when it is private, made 0700, and
    the start-up INFO line says where; a run directory others can open, or a user path in
    a directory others can write, is one line on stderr, exit 2 (issue 19)."""
    good = tmp_path / "xdg_good"
    good.mkdir(mode=0o700)
    opened = tmp_path / "xdg_opened"
    (opened / "sdf_rotation_ros").mkdir(parents=True)
    opened.chmod(0o700)
    (opened / "sdf_rotation_ros").chmod(0o777)  # made by someone else first
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    imu = {"uart_devices": ["imu"]}
    default = yaml.safe_dump({"/**": {"ros__parameters": imu}})
    in_shared = yaml.safe_dump({"/**": {"ros__parameters": {
        **imu, "uart.imu.path": str(shared / "imu")}}})
    args = ["--ros-args", "--params-file", str(MICROSAT), "--params-file", "p.yaml"]
    results = run_all([
        Case("uart_default_run_dir", args, env={"XDG_RUNTIME_DIR": str(good)},
             files={"p.yaml": default}, stop_after="attitude_sim ready"),
        Case("uart_run_dir_opened", args, env={"XDG_RUNTIME_DIR": str(opened)},
             files={"p.yaml": default}),
        Case("uart_path_in_a_shared_dir", args, files={"p.yaml": in_shared})], tmp_path)
    r = results["uart_default_run_dir"]
    run_dir = good / "sdf_rotation_ros" / "attitude_sim"
    assert r.code == 0, r.stderr
    line = next(x for x in r.lines if "uart_imu: " in x)
    assert line.startswith("[INFO]") and f"uart_imu: {run_dir / 'imu'} -> /dev/pts/" in line
    assert all(stat.S_IMODE(os.lstat(p).st_mode) == 0o700 for p in (run_dir.parent, run_dir))
    assert not os.path.lexists(run_dir / "imu")  # removed at exit
    for name, words in (("uart_run_dir_opened", f"{str(opened / 'sdf_rotation_ros')!r} has "
                                                "mode 0777"),
                        ("uart_path_in_a_shared_dir", f"{str(shared)!r} has mode 0777: "
                                                      "writable by other users")):
        r = results[name]
        errors = r.lines
        assert r.code == 2 and len(errors) == 1, (r.code, r.stderr)
        assert errors[0].startswith("[attitude_sim] configuration error: parameter "
                                    "'uart.imu.path'") and words in errors[0], errors
        assert "Traceback" not in r.stderr
    assert os.listdir(shared) == []
