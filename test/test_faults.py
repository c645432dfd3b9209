"""Fault injection in the Simulator (issue 23), no ROS: the fault table and its refusals,
and every sensor and actuator mode against its definition, each faulted run compared with
an unfaulted one of the same configuration (``config/microsat.yaml`` with
``examples/microsat_unloading.yaml``: 10 Hz physics, an IMU at 10 Hz, a star tracker, a
magnetometer and six coarse cells at 1 Hz, four wheels, three magnetorquers, four
thrusters)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sdf_rotation_ros import faults
from sdf_rotation_ros.config import build_config, load_params_files
from sdf_rotation_ros.faults import FaultError
from sdf_rotation_ros.simulator import Simulator

REPO = Path(__file__).resolve().parents[1]
FILES = [str(REPO / "config" / "microsat.yaml"), str(REPO / "examples" / "microsat_unloading.yaml")]
S = 1_000_000_000


def config(**overrides):
    return build_config({**load_params_files(FILES), **overrides})


def sim(**overrides) -> Simulator:
    s = Simulator(config(**overrides))
    s.start(0)
    return s


def readings_of(s: Simulator, name: str, seconds: float, chunk: int = 7) -> list:
    """Step ``seconds`` in odd chunks of steps, the readings of ``name``."""
    out = []
    steps = round(seconds * 10)
    while steps > 0:
        n = min(chunk, steps)
        s.step(n)
        steps -= n
        out += [r for r in s.take_readings() if r.name == name]
    return out


# -- the table ---------------------------------------------------------------------------
def test_the_device_order_is_the_documented_one():
    assert faults.device_order(config()) == [
        "imu.gyro", "imu.accel", "star_tracker", "magnetometer", "css_px", "css_mx",
        "css_py", "css_my", "css_pz", "css_mz", "rw_a", "rw_b", "rw_c", "rw_d", "mtq_x",
        "mtq_y", "mtq_z", "thruster_yaw_pos", "thruster_yaw_neg", "thruster_pitch_neg",
        "thruster_pitch_pos"]
    with_bus = config(**{"ccsds_udp.enabled": True})
    assert faults.device_order(with_bus)[-1] == "ccsds_udp"


@pytest.mark.parametrize("device,mode,value,words", [
    ("rw_e", "off", [], "unknown fault device"),
    ("rw_a", "bias", [1.0], "unknown mode 'bias' for a wheel"),
    ("imu.gyro", "seized", [1.0], "unknown mode"),
    ("imu.gyro", "bias", [1.0, 2.0], "needs 3 numbers, got 2"),
    ("css_px", "bias", [1.0, 2.0, 3.0], "needs 1 number, got 3"),
    ("magnetometer", "intermittent", [1.5], "outside [0, 1]"),
    ("magnetometer", "intermittent", [math.nan], "not finite"),
    ("star_tracker", "delayed", [math.inf], "not finite"),
    ("star_tracker", "delayed", [-1.0], "outside"),
    ("rw_a", "seized", [0.0], "outside"),
    ("rw_a", "off", [1.0], "takes no value"),
    ("mtq_x", "stuck", ["x"], "not a list of numbers"),
    ("imu.gyro", True, [], "write the mode in quotes"),
    ("imu.gyro", 3, [], "expected a string"),
])
def test_bad_faults_are_refused_in_one_line_and_change_nothing(device, mode, value, words):
    s = sim()
    s.step(10)
    before = s.snapshot()["faults_set"] if "faults_set" in s.snapshot() else 0
    with pytest.raises(FaultError) as exc:
        s.set_fault(device, mode, value)
    assert words in str(exc.value) and "\n" not in str(exc.value)
    assert s.faults == {} and s.counters["faults_rejected"] == 1
    assert s.counters.get("faults_set", 0) == before


def test_yaml_s_boolean_off_is_off():
    assert faults.check(config(), "rw_a", False).mode == "off"


# -- sensors -----------------------------------------------------------------------------
def test_off_drops_the_sensor_from_its_step_and_nothing_else_changes():
    ref, s = sim(), sim()
    s.set_fault("magnetometer", "off", (), t_ns=round(20.05 * S))  # acts from 20.1 s
    a, b = readings_of(ref, "magnetometer", 40), readings_of(s, "magnetometer", 40)
    assert [r for r in a if r.stamp_ns < 20.1 * S] == b
    assert len(a) == 41 and len(b) == 21
    assert s.snapshot()["magnetometer_fault_dropped"] == 20
    assert ref.state() == s.state()


def test_stuck_repeats_the_last_output_exactly_with_fresh_stamps():
    ref, s = sim(), sim()
    s.set_fault("star_tracker", "stuck", (), t_ns=10 * S)
    a, b = readings_of(ref, "star_tracker", 30), readings_of(s, "star_tracker", 30)
    last = [r for r in a if r.stamp_ns < 10 * S][-1]
    assert [r.stamp_ns for r in a] == [r.stamp_ns for r in b]
    for ra, rb in zip(a, b, strict=True):
        if ra.stamp_ns < 10 * S:
            assert rb == ra
        else:
            assert (rb.q_NB, rb.covariance_N) == (last.q_NB, last.covariance_N)
    assert a[-1].q_NB != last.q_NB  # the true attitude moved on


def test_bias_adds_exactly_to_a_gyro_a_magnetometer_and_a_coarse_cell():
    ref, s = sim(), sim()
    s.set_fault("imu.gyro", "bias", (1e-3, -2e-3, 3e-3))
    s.set_fault("magnetometer", "bias", (1e-6, 0.0, -1e-6))
    s.set_fault("css_px", "bias", (0.25,))
    ref.step(50)
    s.step(50)
    a, b = ref.take_readings(), s.take_readings()
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        if ra.name == "imu":
            assert rb.rate_M == tuple(x + d for x, d in zip(ra.rate_M, (1e-3, -2e-3, 3e-3),
                                                            strict=True))
            assert rb.accel_M == ra.accel_M
        elif ra.name == "magnetometer":
            assert rb.b_S == tuple(x + d for x, d in zip(ra.b_S, (1e-6, 0.0, -1e-6),
                                                         strict=True))
        elif ra.name == "css_px":
            assert rb.output == ra.output + 0.25
        else:
            assert rb == ra


def test_a_star_tracker_bias_turns_the_attitude_by_its_rotation_vector():
    ref, s = sim(), sim()
    b = (2e-4, -1e-4, 5e-4)
    s.set_fault("star_tracker", "bias", b)
    a, c = readings_of(ref, "star_tracker", 5), readings_of(s, "star_tracker", 5)
    for ra, rc in zip(a, c, strict=True):
        w, x, y, z = ra.q_NB
        conj = (w, -x, -y, -z)
        d = _mul(conj, rc.q_NB)  # q_ref* ⊗ q_faulted: the turn in body axes
        angle = 2.0 * math.atan2(math.sqrt(d[1] ** 2 + d[2] ** 2 + d[3] ** 2), abs(d[0]))
        assert angle == pytest.approx(math.sqrt(sum(v * v for v in b)), rel=1e-9)


def _mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def test_intermittent_drops_at_its_rate_reproducibly_however_the_steps_are_cut():
    runs = []
    for chunk in (1, 37, 10_000):
        s = sim()
        s.set_fault("imu.gyro", "intermittent", (0.3,))
        got = readings_of(s, "imu", 1000, chunk)
        runs.append([(r.stamp_ns, r.gyro_valid) for r in got])
    assert runs[0] == runs[1] == runs[2]
    n = len(runs[0])
    dropped = sum(1 for _, ok in runs[0] if not ok)
    assert n == 10_001
    sigma = math.sqrt(n * 0.3 * 0.7)
    assert abs(dropped - 0.3 * n) < 3 * sigma, dropped


def test_an_imu_channel_off_keeps_the_other_and_both_off_drop_the_reading():
    ref, s = sim(), sim()
    s.set_fault("imu.gyro", "off")
    a, b = readings_of(ref, "imu", 2), readings_of(s, "imu", 2)
    assert [r.accel_M for r in a] == [r.accel_M for r in b]
    assert all(r.rate_M == (0.0, 0.0, 0.0) and not r.gyro_valid and r.accel_valid for r in b)
    s.set_fault("imu.accel", "off")
    assert readings_of(s, "imu", 2) == []


def test_delayed_readings_come_late_stamped_with_their_measurement_time():
    ref, s = sim(), sim()
    s.set_fault("magnetometer", "delayed", (2.5,))
    out = []
    for _ in range(20):
        s.step(10)
        out += [(s.time_ns, r) for r in s.take_readings() if r.name == "magnetometer"]
    a = readings_of(ref, "magnetometer", 20)
    assert [r for _, r in out] == [r for r in a if r.stamp_ns + 2.5 * S <= 20 * S]
    for t_out, r in out:
        assert r.stamp_ns + 2.5 * S <= t_out < r.stamp_ns + 2.5 * S + S  # the next call


def test_garbage_changes_no_reading_and_is_told_to_the_buses():
    ref, s = sim(), sim()
    s.set_fault("magnetometer", "garbage", t_ns=5 * S)
    assert readings_of(ref, "magnetometer", 10) == readings_of(s, "magnetometer", 10)
    assert not s.garbage("magnetometer", 4 * S) and s.garbage("magnetometer", 5 * S)
    assert not s.garbage("star_tracker", 5 * S)


# -- actuators ---------------------------------------------------------------------------
def wheel_run(mode, value=(), t_fault=3 * S, seconds=10, **overrides):
    s = sim(**overrides)
    s.set_fault("rw_b", mode, value, t_ns=t_fault)
    out = []
    for k in range(seconds):
        s.wheel_command(k * S, "wheels/command", ["rw_a", "rw_b"],
                        [1e-3 * (k + 1) / seconds, 1.5e-3 * (1 if k % 2 else -1)])
        out += s.step(10)
    return s, out


def test_a_wheel_off_coasts_and_a_stuck_one_holds_its_torque():
    _, off = wheel_run("off")
    _, stuck = wheel_run("stuck")
    for p in off:
        if p.stamp_ns > 3 * S:
            assert p.wheels.torque_Nm[1] == 0.0
    held = [p.wheels.torque_Nm[1] for p in stuck if p.stamp_ns > 3 * S]
    before = [p.wheels.torque_Nm[1] for p in stuck if p.stamp_ns <= 3 * S]
    assert len(set(held)) == 1 and held[0] == before[-1] and abs(held[0]) == 1.5e-3
    # the commands kept coming: without the fault the torque alternates
    _, free = wheel_run("none")
    assert len({p.wheels.torque_Nm[1] for p in free if p.stamp_ns > 3 * S}) == 2


def test_a_derated_wheel_gives_at_most_its_new_torque():
    _, der = wheel_run("derated", (5e-4,))
    for p in der:
        assert abs(p.wheels.torque_Nm[1]) <= (5e-4 if p.stamp_ns > 3 * S else 2e-3)
    assert {abs(p.wheels.torque_Nm[1]) for p in der if p.stamp_ns > 3 * S} == {5e-4}


def test_a_seized_wheel_stops_in_its_time_and_the_total_momentum_is_kept():
    s = sim(**{"wheels.rw_b.initial_speed": 300.0, "disturbance_torques": [],
               "initial_angular_velocity": [0.01, -0.02, 0.015],  # torque-free
               "physics_rate": 100.0})
    h0 = np.array(s.angular_momentum_N())
    s.set_fault("rw_b", "seized", (5.0,), t_ns=2 * S)
    speeds, dh = [], 0.0
    for _ in range(120):  # 12 s
        s.step(10)
        speeds.append((s.time_ns, s.wheels().speed_rad_s[1]))
        dh = max(dh, float(np.linalg.norm(np.array(s.angular_momentum_N()) - h0)))
    assert dh < 1e-10 * float(np.linalg.norm(h0)) + 1e-15, dh
    stopped = [t for t, w in speeds if w == 0.0]
    assert stopped and all(w == 0.0 for t, w in speeds if t >= stopped[0])
    assert 6.9 * S <= stopped[0] <= 7.1 * S  # 300 rad/s stopped in 5 s from 2 s
    mid = dict(speeds)[round(4.5 * S)]
    assert mid == pytest.approx(150.0, rel=0.02)  # a constant deceleration
    assert s.faults["rw_b"].mode == "seized"


def test_magnetorquer_off_stuck_and_reversed():
    def run(mode):
        s = sim()
        s.set_fault("mtq_y", mode, t_ns=2 * S)
        out = []
        for k in range(6):
            s.magnetorquer_command(k * S, "magnetorquers/command", ["mtq_x", "mtq_y"],
                                   [1.0, 0.5 * (k + 1)])
            out += s.step(10)
        return [(p.stamp_ns, p.magnetorquers.dipole_Am2) for p in out if p.stamp_ns > 0]

    free, off, stuck, rev = run("none"), run("off"), run("stuck"), run("reversed")
    for (t, f), (_, o), (_, st), (_, r) in zip(free, off, stuck, rev, strict=True):
        assert o[0] == st[0] == r[0] == f[0] == 1.0
        if t > 2 * S:
            assert o[1] == 0.0 and st[1] == 1.0 and r[1] == -f[1]  # stuck at k = 1's 1.0
        else:
            assert o[1] == st[1] == r[1] == f[1]


def test_a_stuck_thruster_holds_its_wrench_through_the_timeout_and_an_off_one_gives_none():
    def run(mode):
        s = sim(command_timeout=0.5, publish_rate=10.0)
        s.set_fault("thruster_yaw_pos", mode, t_ns=round(0.2 * S))
        s.command(0, "wrench", "thruster_yaw_pos", (0.1, 0.0, 0.0), (0.0, 0.0, 0.0))
        return [p.wrench for p in s.step(30)]

    free, stuck, off = run("none"), run("stuck"), run("off")
    assert free[1].force_B != (0.0, 0.0, 0.0) and free[6].force_B == (0.0, 0.0, 0.0)
    assert all(w == free[1] for w in stuck[1:])  # through the 0.5 s timeout
    assert all(w.force_B == (0.0, 0.0, 0.0) for w in off[3:])  # from 0.2 s


# -- reset, changes ----------------------------------------------------------------------
def test_changes_are_reported_at_their_step_and_a_reset_clears_every_fault():
    s = sim(**{"wheels.rw_b.initial_speed": 100.0})
    s.set_fault("rw_b", "seized", (1.0,), t_ns=round(0.25 * S))  # acts from 0.3 s
    s.set_fault("magnetometer", "off", t_ns=S)
    s.step(20)
    s.take_readings()
    changes = s.take_fault_changes()
    assert [(t, f.device, f.mode) for t, f in changes] == [
        (round(0.3 * S), "rw_b", "seized"), (S, "magnetometer", "off")]
    s.reset(0)
    assert s.faults == {}
    assert sorted((t, f.device, f.mode) for t, f in s.take_fault_changes()) == [
        (0, "magnetometer", "none"), (0, "rw_b", "none")]
    ref = sim(**{"wheels.rw_b.initial_speed": 100.0})
    assert [p.wheels for p in s.step(20)] == [p.wheels for p in ref.step(20)]
    assert readings_of(s, "magnetometer", 3) == readings_of(ref, "magnetometer", 3)


def test_noise_multiplies_every_noise_sigma_of_the_gyro_and_the_magnetometer():
    """errors(k) = k errors(1) for the noise terms (white, Gauss–Markov bias) when the
    fault is on from the first sample (from a later one the bias's memory mixes both):
    the truth from the same configuration without noise, quantisation off in all runs."""
    quiet = {"imus.imu.gyro.resolution": 0.0, "magnetometers.magnetometer.resolution": 0.0}
    none = {**quiet, "imus.imu.gyro.angle_random_walk": 0.0, "imus.imu.gyro.bias_sigma": 0.0,
            "magnetometers.magnetometer.noise": 0.0}
    truth, ref, s = sim(**none), sim(**quiet), sim(**quiet)
    s.set_fault("imu.gyro", "noise", (3.5,))
    s.set_fault("magnetometer", "noise", (0.25,))
    t, a, b = (readings_of(x, n, 6) for x, n in ((truth, "imu"), (ref, "imu"), (s, "imu")))
    for rt, ra, rb in zip(t, a, b, strict=True):
        np.testing.assert_allclose(np.subtract(rb.rate_M, rt.rate_M),
                                   3.5 * np.subtract(ra.rate_M, rt.rate_M), rtol=1e-9,
                                   atol=1e-18)
        assert rb.accel_M == ra.accel_M
    t, a, b = (readings_of(x, "magnetometer", 6) for x in (truth, ref, s))
    for rt, ra, rb in zip(t, a, b, strict=True):
        np.testing.assert_allclose(np.subtract(rb.b_S, rt.b_S),
                                   0.25 * np.subtract(ra.b_S, rt.b_S), rtol=1e-7, atol=1e-20)
    assert np.any(np.subtract(a[-1].b_S, t[-1].b_S) != 0.0)


def test_no_fault_leaves_every_output_bit_for_bit():
    """A run with faults set on other devices and cleared again changes nothing else."""
    ref, s = sim(), sim()
    s.set_fault("mtq_z", "off", t_ns=S)
    s.set_fault("mtq_z", "none", t_ns=2 * S)
    for x in (ref, s):
        x.magnetorquer_command(0, "magnetorquers/command", ["mtq_x"], [0.5])
    assert ref.step(50) == s.step(50)
    assert ref.take_readings() == s.take_readings()
