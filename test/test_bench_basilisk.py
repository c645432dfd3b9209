"""bench/basilisk.py's own side, without Basilisk (CI has no bsk): the parameter file it
writes, the numbers it hands the Basilisk child, our two runs (propagate writing its bag,
the Simulator alone) for 2 s, and the frame conventions of its comparison."""

import importlib.util
import math
import subprocess
import sys

import pytest

from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.core import quaternion as quat

from reference import REPO

_spec = importlib.util.spec_from_file_location("bench_basilisk", REPO / "bench" / "basilisk.py")
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def test_the_scenario_is_the_microsat_without_sensors(tmp_path):
    params, schedule = bench.write_inputs(tmp_path)
    cfg = build_config(load_params_file(str(params)))
    full = build_config(load_params_file(str(REPO / "config" / "microsat.yaml")))
    assert cfg.inertia.matrix == full.inertia.matrix
    assert cfg.wheels == full.wheels and len(cfg.wheels) == 4
    assert cfg.orbit == full.orbit and cfg.disturbance_torques == ("gravity_gradient",)
    assert (cfg.q0_NB, cfg.omega0_B) == (full.q0_NB, full.omega0_B)
    assert (cfg.integrator, cfg.step_ns) == ("rk4", 1_000_000)
    assert not (cfg.imus or cfg.star_trackers or cfg.magnetometers or cfg.sun_sensors
                or cfg.magnetorquers)
    assert (cfg.magnetic_field_model, cfg.sun_model) == ("none", "fixed")
    no_gg = build_config(load_params_file(str(bench.write_inputs(tmp_path, False)[0])))
    assert no_gg.disturbance_torques == () and no_gg.wheels == cfg.wheels
    assert "rw_a: 4.0e-05" in schedule.read_text()


def test_the_basilisk_child_gets_our_initial_state_and_orbit(tmp_path):
    params, _ = bench.write_inputs(tmp_path)
    s = bench.scenario_numbers(params)
    cfg = build_config(load_params_file(str(params)))
    # C_BN = R(q_NB)ᵀ, orthonormal
    r = quat.to_rotation_matrix(cfg.q0_NB)
    assert s["dcm_BN0"] == [[r[k][i] for k in range(3)] for i in range(3)]
    # the circular orbit's position and velocity at t = 0
    assert math.isclose(bench._norm(s["r0_N"]), cfg.orbit.radius, rel_tol=1e-15)
    assert math.isclose(bench._norm(s["v0_N"]), math.sqrt(cfg.orbit.mu / cfg.orbit.radius),
                        rel_tol=1e-15)
    assert abs(sum(a * b for a, b in zip(s["r0_N"], s["v0_N"], strict=True))) < 1e-6
    assert s["r0_N"] == pytest.approx(list(cfg.orbit.position_N(0.0)), abs=1e-8)
    assert s["motor"] == [bench.TORQUE, 0.0, 0.0, 0.0]
    assert [w["Js"] for w in s["wheels"]] == [4.77e-5] * 4
    assert s["mu"] == 3.986004418e14 and s["dt_ns"] == 1_000_000


def test_frame_conventions_of_the_comparison():
    # a body turned +theta about z from the inertial frame: q_NB = (cos θ/2, 0, 0, sin θ/2);
    # Schaub's [BN] = M3(θ) and σ_BN = tan(θ/4) ẑ
    theta = 0.7
    q = (math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))
    c, s = math.cos(theta), math.sin(theta)
    m3 = [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]
    assert [v for row in bench.dcm_BN_of(q) for v in row] == pytest.approx(
        [v for row in m3 for v in row], abs=1e-15)
    assert bench.mrp_of(q) == pytest.approx([0.0, 0.0, math.tan(theta / 4)], abs=1e-15)
    assert bench.mrp_of([-x for x in q]) == pytest.approx(bench.mrp_of(q), abs=1e-15)
    # small angles to rounding (acos of the trace would give 0 or ~1e-8)
    identity = bench.dcm_BN_of((1.0, 0.0, 0.0, 0.0))
    tiny = bench.dcm_BN_of((math.cos(5e-13), 0.0, math.sin(5e-13), 0.0))
    assert math.isclose(bench.angle_between_dcms(tiny, identity), 1e-12, rel_tol=1e-3)
    assert bench.angle_between_dcms(identity, m3) == pytest.approx(theta, abs=1e-15)


def test_our_side_runs_and_conserves_momentum_without_gravity_gradient(tmp_path):
    # 2 s: the Simulator child with gravity gradient off conserves R_NB H_B (the motor
    # torque is internal); propagate's bag ends in the Simulator's state (same code path)
    params, schedule = bench.write_inputs(tmp_path, gravity_gradient=False)
    sim = bench.run_simulator(params, 2.0)
    assert sim["fault"] is None and sim["t"] == 2.0
    h0 = bench._norm(sim["H0_N"])
    assert bench._diff(sim["H_N"], sim["H0_N"]) <= 1e-9 * h0
    j = 4.77e-5
    assert 0.0 < sim["speeds"][0] < 2.0 * bench.TORQUE / j * 2.0  # spun up by the motor
    assert sim["physics_cpu"] > 0.0 and sim["cpu"] >= sim["physics_cpu"]
    run = bench.run_propagate(params, schedule, 2.0, tmp_path / "bag")
    assert run["cpu"] > 0.0
    last = bench.bag_final_state(tmp_path / "bag")
    assert last["t"] == 2.0
    # the last publication is the Simulator's final state, bit for bit
    assert (last["q_NB"], last["omega_B"], last["speeds"]) == (sim["q_NB"], sim["omega_B"],
                                                               sim["speeds"])
    assert sorted(last["poses"]) == [0.0]
    assert last["messages"] >= 5 * 201  # pose, twist, attitude_lvlh, wheels/state, /tf


def test_without_basilisk_it_says_how_to_make_it_and_exits_2(tmp_path):
    res = subprocess.run([sys.executable, str(REPO / "bench" / "basilisk.py"), "--bsk-python",
                          str(tmp_path / "no-python"), "--quick"], check=False,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 1 and "pip install bsk==2.12.1" in lines[0], res.stdout
