"""The batch kernel of issue 14 (core/kernel.py, core/kernel_numba.py) against the
single-body Simulator and propagate, across its two backends, and on the physics
(momentum conservation, convergence order); no ROS.

Measured here: both backends give the Simulator's bits (fastmath off, the single-body
operation order), so the comparisons are for equality; where numpy's vectorised sin/cos
could round differently from libm on another CPU (the gravity gradient), the numpy
backend is held to 1e-13 instead.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from sdf_rotation_ros import batch_runs
from sdf_rotation_ros.config import build_config, default_values, load_params_file
from sdf_rotation_ros.core import kernel
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.offline import run
from sdf_rotation_ros.schedule import Command, WheelCommand
from sdf_rotation_ros.simulator import Simulator

from reference import REPO

NEVER = 2**63 - 1
BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    not kernel.compiled_available(), reason="numba is not installed (pip install numba): "
    "the compiled backend is not tested"))]
FULL_I = [8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4]
N_STEPS = 10_000


def simulate(config, commands, wheel_cmds, n_steps):
    """The Simulator driven as propagate drives it (each command pushed at the first step
    at or after its time, stamped with it): final state, wheels, publications."""
    sim = Simulator(config)
    sim.start(0)
    samples = sim.step(0)
    i = k = 0
    while sim.step_index < n_steps:
        now = sim.time_ns
        while i < len(commands) and commands[i].t_ns <= now:
            c = commands[i]
            sim.command(c.t_ns, c.topic, c.frame_id, c.force, c.torque, stamp_ns=c.t_ns)
            i += 1
        while k < len(wheel_cmds) and wheel_cmds[k].t_ns <= now:
            c = wheel_cmds[k]
            sim.wheel_command(c.t_ns, c.topic, c.names, c.efforts, stamp_ns=c.t_ns)
            k += 1
        event = min(sim.next_command_event_ns(),
                    commands[i].t_ns if i < len(commands) else NEVER,
                    wheel_cmds[k].t_ns if k < len(wheel_cmds) else NEVER)
        n = min(max(1, -((now - event) // config.step_ns)), n_steps - sim.step_index)
        samples += sim.step(n)
    return sim, samples


def microsat(**overrides):
    values = load_params_file(str(REPO / "config" / "microsat.yaml"))
    values["wheels.rw_b.initial_speed"] = 628.0  # 0.3 rad/s below its limit: it reaches it
    values.update(overrides)
    return build_config(values)


def wrench(t_ns, torque):
    return Command(t_ns, "wrench", "body", (0.0, 0.0, 0.0), torque)


def wheels(t_ns, names, efforts):
    return WheelCommand(t_ns, "wheels", tuple(names), tuple(efforts))


# Three gyrostat runs with schedules of their own: torques (one off the step grid), motor
# torques (one above max_torque: clipped), rw_b driven into its speed limit; a wrench and
# wheel timeout in the second; no gravity gradient in the third.
GYRO_RUNS = [
    (microsat(),
     [wrench(1_000_000_500, (1e-4, -2e-4, 5e-5)), wrench(4_000_000_000, (0.0, 0.0, 0.0))],
     [wheels(400_000_000, ["rw_a"], [0.0015]),
      wheels(900_000_000, ["rw_b", "rw_c"], [0.002, -0.005]),
      wheels(6_000_000_000, ["rw_a", "rw_d"], [-0.001, 0.0007])]),
    (microsat(command_timeout=2.5, initial_angular_velocity=[0.01, -0.02, 0.015]),
     [wrench(2_300_000_000, (-3e-4, 1e-4, 2e-4))],
     [wheels(0, ["rw_b", "rw_d"], [0.0018, -0.0012]),
      wheels(5_000_000_001, ["rw_c"], [0.001])]),
    (microsat(disturbance_torques=[], initial_angular_velocity=[0.2, -0.1, 0.05]),
     [wrench(7_000_000_000, (2e-4, 0.0, -1e-4))],
     [wheels(100_000_000, ["rw_a", "rw_b", "rw_c", "rw_d"], [0.001, 0.001, -0.002, 0.0])]),
]


@pytest.fixture(scope="module")
def gyro_reference():
    return [simulate(c, w, wc, N_STEPS) for c, w, wc in GYRO_RUNS]


@pytest.fixture(scope="module")
def gyro_batch():
    configs = [c for c, _, _ in GYRO_RUNS]
    inputs = batch_runs.held_inputs(configs, [(w, wc) for _, w, wc in GYRO_RUNS], N_STEPS)
    return batch_runs.batch_model(configs), batch_runs.initial_state(configs), inputs


_results: dict = {}


def gyro_result(gyro_batch, backend):
    if backend not in _results:
        model, (q0, w0, s0), inputs = gyro_batch
        _results[backend] = kernel.run_batch(model, q0, w0, s0, inputs, N_STEPS,
                                             sample_every=GYRO_RUNS[0][0].steps_per_publish,
                                             backend=backend)
    return _results[backend]


@pytest.mark.parametrize("backend", BACKENDS)
def test_kernel_gives_the_simulators_bits_with_wheels_speed_limit_and_gravity_gradient(
        gyro_batch, gyro_reference, backend):
    res = gyro_result(gyro_batch, backend)
    assert res.backend == backend
    tol = 0.0 if backend == "numba" else 1e-13  # numpy: its sin/cos, see the module text
    for r, (sim, samples) in enumerate(gyro_reference):
        q, w = sim.state()
        wh = sim.wheels()
        assert quat.angle_between(q, res.q_NB[r]) <= max(tol, 1e-15)
        assert np.abs(np.array(w) - res.omega_B[r]).max() <= tol
        assert np.abs(np.array(wh.speed_rad_s) - res.wheel_speed[r]).max() <= tol * 1e3
        if backend == "numba":
            assert tuple(res.q_NB[r]) == q and tuple(res.omega_B[r]) == w
            assert tuple(res.wheel_speed[r]) == wh.speed_rad_s
        # the samples are the publications' states (every steps_per_publish steps)
        assert len(samples) == len(res.sample_steps) == N_STEPS // 10 + 1
        assert np.abs(np.array([s.q_NB for s in samples]) - res.q_samples[r]).max() <= tol
        assert np.abs(np.array([s.omega_B for s in samples])
                      - res.omega_samples[r]).max() <= tol
        assert np.abs(np.array([s.wheels.speed_rad_s for s in samples])
                      - res.wheel_speed_samples[r]).max() <= tol * 1e3
        counters = sim.snapshot()
        names = GYRO_RUNS[r][0].wheel_names
        assert list(res.speed_limited[r]) == [counters[f"{n}_speed_limited"] for n in names]
        assert res.fault_step[r] == -1
    # the scenario did what it says: rw_b reached its limit and was cut in the first run
    assert res.speed_limited[0][1] > 1000
    assert abs(res.wheel_speed[0][1]) == pytest.approx(628.3, abs=0.05)


def test_numba_and_numpy_backends_agree(gyro_batch):
    if not kernel.compiled_available():
        pytest.skip("numba is not installed: only the numpy backend exists")
    a, b = gyro_result(gyro_batch, "numba"), gyro_result(gyro_batch, "numpy")
    for name in ("q_NB", "omega_B", "q_samples", "omega_samples"):
        assert np.abs(getattr(a, name) - getattr(b, name)).max() <= 1e-13, name
    assert np.abs(a.wheel_speed - b.wheel_speed).max() <= 1e-10
    assert (a.speed_limited == b.speed_limited).all()


RIGID_VALUES = {"inertia": FULL_I, "initial_angular_velocity": [0.3, -0.2, 0.5],
                "physics_rate": 1000.0, "publish_rate": 100.0, "command_timeout": 2.5}
RIGID_SCHEDULES = [
    [Command(1_000_000_500, "wrench", "", (0.0, 0.0, 0.0), (0.1, -0.2, 0.05)),
     Command(5_000_000_000, "wrench", "", (0.0, 0.0, 0.0), (-0.1, 0.0, 0.3))],
    [Command(0, "wrench", "", (0.0, 0.0, 0.0), (0.0, 0.05, 0.0))],
]


@pytest.mark.parametrize("backend", BACKENDS)
def test_rigid_kernel_reproduces_propagate_bit_for_bit(backend):
    v0 = {**default_values(), **RIGID_VALUES}
    configs = [build_config(v0), build_config({**v0, "inertia": [2.0, 0, 0, 0, 3.0, 0, 0, 0, 4.0],
                                               "command_timeout": 0.0})]
    inputs = batch_runs.held_inputs(configs, [(s, []) for s in RIGID_SCHEDULES], N_STEPS)
    model = batch_runs.batch_model(configs)
    assert not model.gyrostat
    q0, w0, s0 = batch_runs.initial_state(configs)
    res = kernel.run_batch(model, q0, w0, s0, inputs, N_STEPS, sample_every=10,
                           backend=backend)
    for r, (config, schedule) in enumerate(zip(configs, RIGID_SCHEDULES, strict=True)):
        summary = run(config, schedule, N_STEPS * config.step_ns / 1e9)
        assert summary.steps == N_STEPS
        assert tuple(res.q_NB[r]) == summary.q_NB
        assert tuple(res.omega_B[r]) == summary.omega_B
        _, samples = simulate(config, schedule, [], N_STEPS)
        assert (np.array([s.q_NB for s in samples]) == res.q_samples[r]).all()
        assert (np.array([s.omega_B for s in samples]) == res.omega_samples[r]).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_torque_free_runs_conserve_the_total_angular_momentum(backend):
    """Motor torques are internal: with no external torque and no gravity gradient the
    inertial momentum of body and wheels stays put, through clipping and the speed cut."""
    config = microsat(disturbance_torques=[], initial_angular_velocity=[0.3, -0.2, 0.4])
    schedule = ([], [wheels(0, ["rw_a", "rw_b", "rw_c"], [0.0015, 0.003, -0.002]),
                     wheels(3_000_000_000, ["rw_d"], [-0.001])])
    inputs = batch_runs.held_inputs([config], [schedule], 4000)
    model = batch_runs.batch_model([config])
    q0, w0, s0 = batch_runs.initial_state([config])
    res = kernel.run_batch(model, q0, w0, s0, inputs, 4000, sample_every=400,
                           backend=backend)
    h = kernel.momentum_N(model, res.q_samples, res.omega_samples,
                          res.wheel_speed_samples)[0]
    h0 = h[0]
    assert np.abs(h - h0).max() / np.linalg.norm(h0) < 1e-10
    assert res.speed_limited[0][1] > 0  # rw_b reached its limit on the way
    # the wheels took up momentum: the body's own changed by far more than the bound
    hb = np.einsum("ij,sj->si", model.inertia_B[0], res.omega_samples[0])
    assert np.abs(hb[-1] - hb[0]).max() / np.linalg.norm(h0) > 1e-3


def _final_error(model, backend, dt, t_end, reference):
    m = replace(model, dt=dt)
    n = round(t_end / dt)
    # motor torques that keep the wheels below their speed limit (the cut is a
    # discontinuity: first order in dt)
    inputs = kernel.BatchInputs(np.zeros((1, 1), dtype=np.int64),
                                np.array([[[2e-4, -1e-4, 3e-4]]]),
                                np.array([[[0.0005, -0.0003, 0.0002, 0.0]]]))
    q0 = np.array([quat.from_axis_angle((1.0, 2.0, 3.0), 0.7)])
    w0, s0 = np.array([[0.4, -0.3, 0.5]]), np.array([[50.0, -20.0, 10.0, 0.0]])
    res = kernel.run_batch(m, q0, w0, s0, inputs, n, backend=backend)
    y = np.concatenate([res.q_NB[0], res.omega_B[0], res.wheel_speed[0] * 1e-3])
    return y if reference is None else np.abs(y - reference).max()


@pytest.mark.parametrize("backend", BACKENDS)
def test_convergence_order_is_four(backend):
    """Halving dt divides the error by ~16 (RK4 with the gravity gradient at its stage
    times): a first-order scheme (2) or a stage at the wrong time (2-3) fails."""
    model = batch_runs.batch_model([microsat()])
    ref = _final_error(model, backend, 0.00625, 20.0, None)
    e1 = _final_error(model, backend, 0.1, 20.0, ref)
    e2 = _final_error(model, backend, 0.05, 20.0, ref)
    order = math.log2(e1 / e2)
    assert 3.6 < order < 4.4, (e1, e2, order)


@pytest.mark.parametrize("gyrostat", [True, False], ids=["gyrostat", "rigid"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_the_state_envelope_stops_a_run_where_the_simulator_stops(backend, gyrostat):
    overrides = {"max_angular_velocity": 0.05, "max_torque": 1.0}
    config = (microsat(**overrides) if gyrostat else
              build_config({**default_values(), "inertia": FULL_I, **overrides,
                            "physics_rate": 1000.0, "publish_rate": 100.0}))
    schedule = ([wrench(0, (0.5, 0.0, 0.0))], [])  # 0.06-0.12 rad/s² about x: out in 1 s
    sim, _ = simulate(config, *schedule, 2000)
    assert sim.fault is not None
    inputs = batch_runs.held_inputs([config], [schedule], 2000)
    q0, w0, s0 = batch_runs.initial_state([config])
    res = kernel.run_batch(batch_runs.batch_model([config]), q0, w0, s0, inputs, 2000,
                           sample_every=500, backend=backend)
    assert res.fault_step[0] == sim.physics_steps
    q, w = sim.state()
    assert tuple(res.q_NB[0]) == q and tuple(res.omega_B[0]) == w
    assert (res.q_samples[0, -1] == res.q_NB[0]).all()  # held after the stop


def test_held_inputs_resolve_timing_timeouts_and_rejections_as_the_simulator():
    config = microsat(command_timeout=2.5, max_torque=1.0)  # 1 kHz
    commands = [wrench(1_000_000_500, (1e-4, 0.0, 0.0)),  # acts from step 1001
                wrench(1_500_000_000, (5.0, 0.0, 0.0)),  # above max_torque: rejected
                wrench(2_000_000_000, (0.0, 2e-4, 0.0))]  # times out at 4.5 s
    wheel_cmds = [wheels(200_000_000, ["rw_c"], [0.001]),  # times out at 2.7 s
                  wheels(300_000_000, ["rw_x"], [0.001])]  # unknown wheel: rejected
    inp = batch_runs.held_inputs([config], [(commands, wheel_cmds)], 6000)
    assert inp.event_step[0].tolist() == [0, 200, 1001, 2000, 2700, 4500]
    assert inp.torque_B[0].tolist() == [[0, 0, 0], [0, 0, 0], [1e-4, 0, 0], [0, 2e-4, 0],
                                        [0, 2e-4, 0], [0, 0, 0]]
    assert inp.motor_Nm[0, :, 2].tolist() == [0, 0.001, 0.001, 0.001, 0, 0]
    assert inp.rejected.tolist() == [2]
    # and what the kernel makes of them is the Simulator's run
    sim, _ = simulate(config, commands, wheel_cmds, 6000)
    q0, w0, s0 = batch_runs.initial_state([config])
    res = kernel.run_batch(batch_runs.batch_model([config]), q0, w0, s0, inp, 6000)
    assert quat.angle_between(sim.state()[0], res.q_NB[0]) < 1e-13
    assert sim.counters["rejected_over_limit"] == sim.counters["rejected_unknown_wheel"] == 1


@pytest.mark.parametrize(("change", "named"), [
    ({"integrator": "euler"}, "euler"),
    ({"wheels.rw_a.viscous_friction": 1e-6}, "friction"),
    ({"physics_rate": 500.0}, "physics step"),
    ({"wheel_names": ["rw_a"]}, "wheels"),
])
def test_what_the_kernel_cannot_run_is_a_value_error_naming_it(change, named):
    values = load_params_file(str(REPO / "config" / "microsat.yaml"))
    if "wheel_names" in change:
        values = {k: v for k, v in values.items() if not k.startswith("wheels.")
                  or k.startswith("wheels.rw_a.")}
    values.update(change)
    with pytest.raises(ValueError, match=named):
        batch_runs.batch_model([microsat(), build_config(values)])


def test_a_batch_mixing_rigid_bodies_and_gyrostats_is_a_value_error():
    values = {**default_values(), **RIGID_VALUES}
    rigid = build_config(values)
    with_gg = build_config({**values, "orbit.radius": 6_878_137.0,
                            "disturbance_torques": ["gravity_gradient"]})
    with pytest.raises(ValueError, match="mixes plain rigid bodies"):
        batch_runs.batch_model([rigid, with_gg])
    batch_runs.batch_model([with_gg, with_gg])  # a gyrostat without wheels runs


def test_benchmark_runs_and_its_backends_agree():
    env = {**os.environ}
    res = subprocess.run([sys.executable, str(REPO / "bench" / "kernel.py"), "--quick"],
                         check=False, capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    for row in ("rigid      kernel numpy", "BatchPropagator", "wheels+gg", "Sim microsat",
                "RESULT"):
        assert row in res.stdout, res.stdout
    if kernel.compiled_available():
        assert "check: numba and numpy backends agree" in res.stdout


@pytest.mark.skipif(not kernel.compiled_available(), reason="numba is not installed")
def test_the_compiled_backend_runs_from_a_read_only_install(tmp_path):
    """No writable cache location (numba's locators refused, as on a read-only install
    with a read-only home): kernel_numba compiles without a cache and gives the bits."""
    script = tmp_path / "ro.py"
    script.write_text(
        "from numba.core import caching\n"
        "def refuse(self):\n"
        "    raise PermissionError('read-only')\n"
        "caching._CacheLocator.ensure_cache_path = refuse\n"
        "import numpy as np\n"
        "from sdf_rotation_ros.config import build_config, default_values\n"
        "from sdf_rotation_ros import batch_runs\n"
        "from sdf_rotation_ros.core import kernel, kernel_numba\n"
        "assert type(kernel_numba.run_rigid._cache).__name__ == 'NullCache'\n"
        "cfg = build_config(default_values())\n"
        "m = batch_runs.batch_model([cfg])\n"
        "q0, w0, s0 = batch_runs.initial_state([cfg])\n"
        "inp = kernel.BatchInputs(np.zeros((1, 1), dtype=np.int64),\n"
        "                         np.array([[[0.1, 0.0, 0.0]]]), np.zeros((1, 1, 0)))\n"
        "a = kernel.run_batch(m, q0, w0, s0, inp, 100, backend='numba')\n"
        "b = kernel.run_batch(m, q0, w0, s0, inp, 100, backend='numpy')\n"
        "assert (a.q_NB == b.q_NB).all() and a.backend == 'numba'\n"
        "print('read-only ok')\n")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    res = subprocess.run([sys.executable, "-B", str(script)], check=False,
                         capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "read-only ok" in res.stdout
