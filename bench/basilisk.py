"""Issue 20's last row: ``propagate`` CPU time against Basilisk 2.12 on the same scenario,
measured in one run, with a cross-check of the physics.

    .venv/bin/python bench/basilisk.py                  # 600 s at 1 ms, medians of 3
    .venv/bin/python bench/basilisk.py --quick          # 20 s, one repeat (smoke test)
    .venv/bin/python bench/basilisk.py --bsk-python /tmp/bsk-venv/bin/python --repeats 5
    .venv/bin/python bench/basilisk.py --breakdown --profile   # + where each side's time goes

Basilisk is not a dependency of this package: it runs in a child process of an
interpreter of its own (``--bsk-python``, default :data:`BSK_PYTHON`), made with::

    python3.11 -m venv /tmp/bsk-venv && /tmp/bsk-venv/bin/pip install bsk==2.12.1

The scenario (:func:`scenario_tree`): ``config/microsat.yaml``'s inertia (about the CoM,
body frame, wheels locked), its four wheels (axes, spin inertia, initial speeds, max torque
and speed as there), gravity gradient on its 500 km circular orbit (its μ, inclination,
RAAN, argument of latitude), its initial attitude and rate; physics 1 kHz, RK4; no
sensors, no magnetic field, the fixed Sun; a constant motor torque of :data:`TORQUE` on
``rw_a`` from t = 0 (the same in both), ``--duration`` simulated seconds.

Ours, each in a child process of its own:

- end to end: the ``propagate`` console script on that parameter file and a one-row
  schedule, writing its bag as a user's run does (``--output``, MCAP: pose, twist,
  net_wrench, attitude_lvlh, wheels/state and /tf at 100 Hz, /tf_static once); CPU time
  of the process (user + system, from ``wait4``), start-up and imports included;
- physics only: ``Simulator`` of the same configuration stepped ``duration × 1000`` steps
  (``Simulator.step`` in chunks of 1000; its 100 Hz samples built and dropped):
  ``time.process_time`` around the stepping, and the child's CPU as a whole;
- where the rest goes: ``propagate`` without ``--output`` and ``propagate`` of 1 ms
  (start-up and shut-down), the differences of the rows; ``--profile``: cProfile of one
  ``propagate`` run (at most 120 s), in process, self time by module.

Basilisk (:data:`BSK_CHILD`): ``spacecraft.Spacecraft`` (hub at the CoM, the same inertia,
attitude and rate, ``svIntegratorRK4``, its default), ``reactionWheelStateEffector`` with
the four wheels (``BalancedWheels``: their inertia is taken to be in the hub's, so the hub
inertia is the locked-wheel one, as ours), ``GravityGradientEffector`` (on Earth's μ) and a
point-mass Earth (``gravityEffector``, the same μ) so the translation is integrated from
the circular orbit's position and velocity at t = 0; one task at 1 ms; the state
(``scStateOutMsg``) and the wheel speeds (``rwSpeedOutMsg``) recorded at 10 Hz.
``time.process_time`` around ``ExecuteSimulation`` and the child's CPU as a whole
(``wait4``: its imports, set-up and ``InitializeSimulation`` included). ``--breakdown``:
``ExecuteSimulation`` without the gravity gradient, and without it and the wheels.

Cross-check: the final attitude (the angle of ``C_BN,bsk C_BN,oursᵀ``, Basilisk's
``sigma_BN`` through ``RigidBodyKinematics.MRP2C``, ours ``q_NB`` scalar first body →
inertial, so ``C_BN = R(q_NB)ᵀ``), body rate and wheel speeds after ``--duration``, and the
attitude along the run at every 10 s (Basilisk's 10 Hz log against our bag's ``pose``).
For scale, our run without the gravity gradient against Basilisk's with it. Each side
runs once untimed first (1 s: numba's on-disk cache, the file cache); repeats are
interleaved (Basilisk, propagate, Simulator, propagate without output, of 1 ms, again);
medians printed. Nothing asserts a time. ``test/test_bench_basilisk.py`` runs our side
briefly (no Basilisk).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from profiles import print_module_table, self_time_by_module

REPO = Path(__file__).resolve().parent.parent
MICROSAT = REPO / "config" / "microsat.yaml"
PROPAGATE = Path(sys.executable).with_name("propagate")
BSK_PYTHON = "/tmp/bsk-venv/bin/python"
BSK_HOWTO = ("python3.11 -m venv /tmp/bsk-venv && /tmp/bsk-venv/bin/pip install bsk==2.12.1 "
             "(or pass --bsk-python)")
TORQUE = 4.0e-5  # [N m] on rw_a: 503 rad/s after 600 s, under its 628.3 rad/s limit
TORQUE_WHEEL = "rw_a"
TARGET_RATIO = 0.1
LOG_PERIOD_S = 0.1  # Basilisk's recorders: 10 Hz
COMPARE_EVERY_S = 10.0
SENSORS = ("imu_names", "star_tracker_names", "magnetometer_names", "sun_sensor_names",
           "magnetorquer_names")
SENSOR_SECTIONS = ("imus", "star_trackers", "magnetometers", "sun_sensors", "magnetorquers")


# -- our side -------------------------------------------------------------------------------

def scenario_tree() -> dict:
    """``config/microsat.yaml``'s ``ros__parameters`` without its sensors and torquers, no
    magnetic field, the fixed Sun (the rest as there: inertia, wheels, orbit, gravity
    gradient, RK4 at 1 kHz, publications at 100 Hz)."""
    params = yaml.safe_load(MICROSAT.read_text())["/**"]["ros__parameters"]
    for name in SENSORS:
        params[name] = []
    for name in SENSOR_SECTIONS:
        params.pop(name, None)
    params["magnetic_field"] = {"model": "none"}
    params["sun"] = {"model": "fixed"}
    params["integrator"] = "rk4"
    params["physics_rate"] = 1000.0
    return params


def write_inputs(folder: Path, gravity_gradient: bool = True, torque: float = TORQUE
                 ) -> tuple[Path, Path]:
    """The parameter file and the schedule (``torque`` on ``rw_a`` from t = 0) in
    ``folder``; ``gravity_gradient`` False drops the disturbance torque (for the tests'
    momentum check)."""
    params = scenario_tree()
    if not gravity_gradient:
        params["disturbance_torques"] = []
    path = folder / ("basilisk_scenario.yaml" if gravity_gradient
                     else "basilisk_scenario_no_gg.yaml")
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}, sort_keys=False))
    schedule = folder / "basilisk_schedule.yaml"
    schedule.write_text(yaml.safe_dump([{"t": 0.0, "wheels": {TORQUE_WHEEL: float(torque)}}]))
    return path, schedule


def scenario_numbers(params: Path, torque: float = TORQUE) -> dict:
    """The scenario as plain numbers for the Basilisk child, from our validated
    configuration of ``params`` (so both sides start from the same values)."""
    sys.path.insert(0, str(REPO))
    from sdf_rotation_ros.config import build_config, load_params_file
    from sdf_rotation_ros.core import quaternion as quat

    cfg = build_config(load_params_file(str(params)))
    orbit = cfg.orbit
    r_hat, v_hat, _ = orbit._axes(0.0)
    speed = math.sqrt(orbit.mu / orbit.radius)
    return {
        "inertia": [list(row) for row in cfg.inertia.matrix],
        "dcm_BN0": [list(col) for col in zip(*quat.to_rotation_matrix(cfg.q0_NB),
                                             strict=True)],
        "q0_NB": list(cfg.q0_NB),
        "omega0_B": list(cfg.omega0_B),
        "mass": cfg.mass or 50.0,
        "mu": orbit.mu,
        "r0_N": [orbit.radius * c for c in r_hat],
        "v0_N": [speed * c for c in v_hat],
        "gravity_gradient": "gravity_gradient" in cfg.disturbance_torques,
        "wheels": [{"axis": list(w.unit_axis_B), "Js": w.spin_inertia,
                    "u_max": w.max_torque, "Omega_max": w.max_speed,
                    "Omega0": w.initial_speed} for w in cfg.wheels],
        "motor": [float(torque) if w.name == TORQUE_WHEEL else 0.0 for w in cfg.wheels],
        "dt_ns": cfg.step_ns,
    }


def _child_cpu(argv: list[str], env: dict | None = None, cwd: str | None = None
               ) -> tuple[float, float, str, str, int]:
    """Run ``argv``; (CPU s of the process (user + system), wall s, stdout, stderr, rc)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(argv, stdout=out, stderr=err, env=env, cwd=cwd, text=True)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - t0
        out.seek(0)
        err.seek(0)
        return (usage.ru_utime + usage.ru_stime, wall, out.read(), err.read(),
                proc.returncode)


def _env() -> dict:
    """This tree's package first (the venv's may be an editable install of another)."""
    return {**os.environ, "PYTHONPATH": str(REPO)}


def run_propagate(params: Path, schedule: Path, duration: float, out: Path | None) -> dict:
    """One ``propagate`` process writing its bag to ``out`` (None: no output): {cpu, wall}."""
    cpu, wall, _, err, rc = _child_cpu(
        [str(PROPAGATE), "--params-file", str(params), "--commands", str(schedule),
         "--duration", repr(float(duration)), *(["--output", str(out)] if out else []),
         "--quiet"], env=_env(), cwd=str(params.parent))
    if rc != 0:
        sys.exit(f"propagate failed ({rc}): {err.strip()[-2000:]}")
    return {"cpu": cpu, "wall": wall}


def bag_final_state(bag: Path) -> dict:
    """The last pose, twist and wheels/state of a propagate bag, and the poses at every
    :data:`COMPARE_EVERY_S` (t [s] → q_NB scalar first)."""
    sys.path.insert(0, str(REPO))
    from sdf_rotation_ros.bags import read_messages
    from sdf_rotation_ros.bags.reader import read_joint_states

    poses: dict[int, list[float]] = {}
    last: dict[str, object] = {}
    every_ns = round(COMPARE_EVERY_S * 1e9)
    for m in read_messages(bag, ["/pose", "/twist"]):
        stamp = m.msg.header.stamp.sec * 10**9 + m.msg.header.stamp.nanosec
        if m.topic == "/pose":
            o = m.msg.pose.orientation
            q = [o.w, o.x, o.y, o.z]
            last["q_NB"], last["t"] = q, stamp / 1e9
            if stamp % every_ns == 0:
                poses[stamp] = q
        else:
            a = m.msg.twist.angular
            last["omega_B"] = [a.x, a.y, a.z]
    for rec in read_joint_states(bag, ["/wheels/state"]):
        last["speeds"] = list(rec.velocity)
    last["poses"] = {ns / 1e9: q for ns, q in sorted(poses.items())}
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    last["messages"] = meta["rosbag2_bagfile_information"]["message_count"]
    return last


SIM_CHILD = r"""
import json, sys, time
c0 = time.process_time()
from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.simulator import Simulator
params, steps, wheel, torque = sys.argv[1], int(sys.argv[2]), sys.argv[3], float(sys.argv[4])
sim = Simulator(build_config(load_params_file(params)))
if torque:
    assert sim.wheel_command(0, "wheels/command", [wheel], [torque]) is None
h0 = sim.angular_momentum_N()
p0 = time.process_time()
left = steps
while left:
    n = min(left, 1000)
    sim.step(n)
    left -= n
p1 = time.process_time()
q, w = sim.state()
out = {"physics_cpu": p1 - p0, "child_cpu_in": p1 - c0, "t": sim.time_ns / 1e9,
       "q_NB": list(q), "omega_B": list(w), "speeds": list(sim.wheels().speed_rad_s),
       "H0_N": list(h0), "H_N": list(sim.angular_momentum_N()), "fault": sim.fault}
print("SIM " + json.dumps(out), flush=True)
"""


def run_simulator(params: Path, duration: float, torque: float = TORQUE) -> dict:
    """The Simulator alone in a child process: the SIM_CHILD's numbers + {cpu, wall} of
    the whole child."""
    steps = round(duration * 1000)
    cpu, wall, out, err, rc = _child_cpu(
        [sys.executable, "-c", SIM_CHILD, str(params), str(steps), TORQUE_WHEEL, repr(torque)],
        env=_env(), cwd=tempfile.gettempdir())
    line = next((ln for ln in out.splitlines() if ln.startswith("SIM ")), None)
    if rc != 0 or line is None:
        sys.exit(f"Simulator child failed ({rc}): {err.strip()[-2000:]}")
    return {**json.loads(line[4:]), "cpu": cpu, "wall": wall}


# -- Basilisk's side ------------------------------------------------------------------------

BSK_CHILD = r"""
import json, sys, time
c0 = time.process_time()
import numpy as np
from Basilisk.architecture import messaging
from Basilisk.simulation import (GravityGradientEffector, reactionWheelStateEffector,
                                 spacecraft)
from Basilisk.utilities import RigidBodyKinematics as rbk
from Basilisk.utilities import SimulationBaseClass, macros, simIncludeGravBody, simIncludeRW

s = json.loads(sys.argv[1])
duration_ns, log_ns = int(sys.argv[2]), int(sys.argv[3])
sim = SimulationBaseClass.SimBaseClass()
proc = sim.CreateNewProcess("dyn")
proc.addTask(sim.CreateNewTask("dynTask", s["dt_ns"]))

sc = spacecraft.Spacecraft()
sc.ModelTag = "microsat"
sc.hub.mHub = s["mass"]
sc.hub.r_BcB_B = [[0.0], [0.0], [0.0]]  # B at the centre of mass
sc.hub.IHubPntBc_B = s["inertia"]  # BalancedWheels add no inertia: the locked-wheel one
sc.hub.sigma_BNInit = [[c] for c in rbk.C2MRP(np.array(s["dcm_BN0"]))]
sc.hub.omega_BN_BInit = [[c] for c in s["omega0_B"]]
sc.hub.r_CN_NInit = [[c] for c in s["r0_N"]]
sc.hub.v_CN_NInit = [[c] for c in s["v0_N"]]
sim.AddModelToTask("dynTask", sc, 1)

grav = simIncludeGravBody.gravBodyFactory()
earth = grav.createEarth()
earth.isCentralBody = True
earth.mu = s["mu"]  # ours (createEarth's is 3.986004415e14)
grav.addBodiesTo(sc)

if s["wheels"]:
    factory = simIncludeRW.rwFactory()
    for w in s["wheels"]:
        factory.create("custom", w["axis"], Js=float(w["Js"]), u_max=float(w["u_max"]),
                       Omega_max=float(w["Omega_max"]) / macros.RPM,
                       Omega=float(w["Omega0"]) / macros.RPM,
                       RWModel=messaging.BalancedWheels)
    rws = reactionWheelStateEffector.ReactionWheelStateEffector()
    factory.addToSpacecraft("wheels", rws, sc)
    sim.AddModelToTask("dynTask", rws, 2)
    cmd = messaging.ArrayMotorTorqueMsgPayload()
    cmd.motorTorque = list(s["motor"])
    cmd_msg = messaging.ArrayMotorTorqueMsg().write(cmd)
    rws.rwMotorCmdInMsg.subscribeTo(cmd_msg)

if s["gravity_gradient"]:
    gg = GravityGradientEffector.GravityGradientEffector()
    gg.ModelTag = "gg"
    gg.addPlanetName(earth.planetName)
    sc.addDynamicEffector(gg)
    sim.AddModelToTask("dynTask", gg, 3)

state_log = sc.scStateOutMsg.recorder(log_ns)
sim.AddModelToTask("dynTask", state_log)
if s["wheels"]:
    speed_log = rws.rwSpeedOutMsg.recorder(log_ns)
    sim.AddModelToTask("dynTask", speed_log)
sim.InitializeSimulation()
sim.ConfigureStopTime(duration_ns)
w0 = time.perf_counter()
p0 = time.process_time()
sim.ExecuteSimulation()
p1 = time.process_time()
w1 = time.perf_counter()
t = np.asarray(state_log.times())
sigma = np.asarray(state_log.sigma_BN)
n = len(s["wheels"])
every = int(round(float(sys.argv[4]) * 1e9))
poses = [[float(ti) / 1e9, rbk.MRP2C(sg).tolist()] for ti, sg in zip(t, sigma)
         if int(ti) % every == 0]
out = {"exec_cpu": p1 - p0, "exec_wall": w1 - w0, "child_cpu_in": p1 - c0,
       "t": float(t[-1]) / 1e9, "sigma_BN": sigma[-1].tolist(),
       "dcm_BN": rbk.MRP2C(sigma[-1]).tolist(),
       "omega_B": np.asarray(state_log.omega_BN_B)[-1].tolist(),
       "speeds": np.asarray(speed_log.wheelSpeeds)[-1][:n].tolist() if n else [],
       "r_N": np.asarray(state_log.r_BN_N)[-1].tolist(), "records": len(t),
       "dcm_BN_of_sigma0": rbk.MRP2C(rbk.C2MRP(np.array(s["dcm_BN0"]))).tolist(),
       "ep_of_dcm0": rbk.C2EP(np.array(s["dcm_BN0"])).tolist(), "poses": poses}
print("BSK " + json.dumps(out), flush=True)
"""


def bsk_usable(python: str) -> bool:
    """Whether ``python`` exists and imports Basilisk."""
    if not Path(python).exists():
        return False
    res = subprocess.run([python, "-c", "import Basilisk"], check=False, capture_output=True,
                         timeout=120)
    return res.returncode == 0


def bsk_version(python: str) -> str:
    res = subprocess.run([python, "-c", "import importlib.metadata as m; "
                          "print(m.version('bsk'))"], check=False, capture_output=True,
                         text=True, timeout=120)
    return res.stdout.strip() or "?"


def run_basilisk(python: str, numbers: dict, duration: float) -> dict:
    """One Basilisk child: the BSK_CHILD's numbers + {cpu, wall} of the whole child."""
    cpu, wall, out, err, rc = _child_cpu(
        [python, "-c", BSK_CHILD, json.dumps(numbers), str(round(duration * 1e9)),
         str(round(LOG_PERIOD_S * 1e9)), repr(COMPARE_EVERY_S)], cwd=tempfile.gettempdir())
    line = next((ln for ln in out.splitlines() if ln.startswith("BSK ")), None)
    if rc != 0 or line is None:
        sys.exit(f"Basilisk child failed ({rc}): {err.strip()[-2000:]}")
    return {**json.loads(line[4:]), "cpu": cpu, "wall": wall}


# -- comparison -----------------------------------------------------------------------------

def dcm_BN_of(q_NB: list[float]) -> list[list[float]]:
    """``C_BN = R(q_NB)ᵀ`` (rows), q scalar first body → inertial."""
    sys.path.insert(0, str(REPO))
    from sdf_rotation_ros.core import quaternion as quat

    return [list(col) for col in zip(*quat.to_rotation_matrix(q_NB), strict=True)]


def angle_between_dcms(a: list[list[float]], b: list[list[float]]) -> float:
    """Principal angle [rad] of ``M = a bᵀ``: atan2 of its skew part's norm (sin θ) and
    (tr M − 1) / 2 (cos θ), exact to rounding at small angles (acos is not)."""
    m = [[sum(a[i][k] * b[j][k] for k in range(3)) for j in range(3)] for i in range(3)]
    s = 0.5 * _norm([m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]])
    return math.atan2(s, 0.5 * (m[0][0] + m[1][1] + m[2][2] - 1.0))


def mrp_of(q_NB: list[float]) -> list[float]:
    """``sigma_BN`` of our q_NB: Schaub's Euler parameters of [BN] equal q_NB's numbers
    (his [BN](β) is the transpose of the Hamilton R(q)), so σ = q_v / (1 + q_w), the
    short set (q_w ≥ 0)."""
    w, x, y, z = q_NB if q_NB[0] >= 0 else [-c for c in q_NB]
    return [x / (1 + w), y / (1 + w), z / (1 + w)]


def _norm(v: list[float]) -> float:
    return math.sqrt(sum(c * c for c in v))


def _diff(a: list[float], b: list[float]) -> float:
    return _norm([x - y for x, y in zip(a, b, strict=True)])


def agreement(ours: dict, bsk: dict) -> dict:
    """Differences at the end (attitude angle, |Δω|, max |ΔΩ|) and the largest attitude
    difference along the run (at every COMPARE_EVERY_S both have)."""
    theirs = {round(t * 1e9): dcm for t, dcm in bsk["poses"]}
    along = [angle_between_dcms(dcm_BN_of(q), theirs[round(t * 1e9)])
             for t, q in ours.get("poses", {}).items() if round(t * 1e9) in theirs]
    return {
        "attitude_rad": angle_between_dcms(dcm_BN_of(ours["q_NB"]), bsk["dcm_BN"]),
        "sigma_diff": _diff(mrp_of(ours["q_NB"]), bsk["sigma_BN"]),
        "omega_rad_s": _diff(ours["omega_B"], bsk["omega_B"]),
        "omega_norm": _norm(bsk["omega_B"]),
        "speed_rad_s": max(abs(a - b) for a, b in zip(ours["speeds"], bsk["speeds"],
                                                      strict=True)),
        "speed_max": max(abs(c) for c in bsk["speeds"]),
        "along_max_rad": max(along) if along else float("nan"),
        "along_n": len(along),
    }


def _median(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def basilisk_breakdown(python: str, numbers: dict, duration: float) -> None:
    """``ExecuteSimulation`` CPU of Basilisk without parts of the scenario, one run each."""
    cases = [("all (hub, point-mass Earth, 4 wheels, gravity gradient)", numbers),
             ("without the gravity gradient", {**numbers, "gravity_gradient": False}),
             ("without the gravity gradient and the wheels",
              {**numbers, "gravity_gradient": False, "wheels": [], "motor": []})]
    print(f"\nBasilisk's ExecuteSimulation by part, {duration:g} s, one run each")
    print("| case | CPU [s] | µs per step |")
    print("|---|---|---|")
    for name, nums in cases:
        cpu = run_basilisk(python, nums, duration)["exec_cpu"]
        print(f"| {name} | {cpu:.2f} | {cpu / (duration * 1000) * 1e6:.1f} |")


def profile_propagate(params: Path, schedule: Path, duration: float, folder: Path) -> None:
    """cProfile of one propagate run of this tree, in process: self time by module."""
    import cProfile
    import pstats

    sys.path.insert(0, str(REPO))
    from sdf_rotation_ros.tools import propagate

    pr = cProfile.Profile()
    pr.enable()
    try:
        propagate.main(["--params-file", str(params), "--commands", str(schedule),
                        "--duration", repr(float(duration)), "--output",
                        str(folder / "profiled_bag"), "--quiet"])
    except SystemExit:
        pass
    pr.disable()
    by_module, total = self_time_by_module(pstats.Stats(pr))
    print(f"\npropagate under cProfile ({duration:g} s simulated, self time by module, total "
          f"{total:.2f} s under cProfile)")
    print_module_table(by_module, total, 12)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bsk-python", default=BSK_PYTHON, help="an interpreter that imports "
                    f"Basilisk (default {BSK_PYTHON})")
    ap.add_argument("--duration", type=float, default=600.0, help="simulated s (default 600)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="20 s simulated, one repeat")
    ap.add_argument("--breakdown", action="store_true", help="also Basilisk without the "
                    "gravity gradient, and without it and the wheels (one run each)")
    ap.add_argument("--profile", action="store_true", help="also cProfile one propagate run "
                    "(at most 120 s simulated)")
    args = ap.parse_args()
    if args.quick:
        args.duration, args.repeats = 20.0, 1
    if not bsk_usable(args.bsk_python):
        print(f"no Basilisk at {args.bsk_python}: make it with {BSK_HOWTO}")
        return 2
    version = bsk_version(args.bsk_python)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        params, schedule = write_inputs(folder)
        numbers = scenario_numbers(params)
        runs: dict[str, list[dict]] = {k: [] for k in ("bsk", "propagate", "sim", "no_output",
                                                       "startup")}
        last_bag = folder / "bag_last"
        # warm-up, untimed: numba's on-disk cache of this tree, the OS's file cache
        run_basilisk(args.bsk_python, numbers, 1.0)
        run_propagate(params, schedule, 1.0, folder / "bag_warm")
        run_simulator(params, 1.0)
        for k in range(args.repeats):  # interleaved: a load change hits every side alike
            runs["bsk"].append(run_basilisk(args.bsk_python, numbers, args.duration))
            bag = folder / f"bag_{k}"
            runs["propagate"].append(run_propagate(params, schedule, args.duration, bag))
            if k < args.repeats - 1:
                subprocess.run(["rm", "-rf", str(bag)], check=False)
            else:
                bag.rename(last_bag)
            runs["sim"].append(run_simulator(params, args.duration))
            runs["no_output"].append(run_propagate(params, schedule, args.duration, None))
            runs["startup"].append(run_propagate(params, schedule, 0.001,
                                                 folder / f"bag_startup_{k}"))
        final_bag = bag_final_state(last_bag)
        # for scale: how far ours is from Basilisk without the gravity gradient
        no_gg, _ = write_inputs(folder, gravity_gradient=False)
        sim_no_gg = run_simulator(no_gg, args.duration)
        sim, bsk = runs["sim"][-1], runs["bsk"][-1]
        r_ours = circular_position(params, bsk["t"])
        if args.breakdown:
            basilisk_breakdown(args.bsk_python, numbers, args.duration)
        if args.profile:
            profile_propagate(params, schedule, min(args.duration, 120.0), folder)
    med = {"bsk_exec": _median(runs["bsk"], "exec_cpu"), "bsk_child": _median(runs["bsk"], "cpu"),
           "prop": _median(runs["propagate"], "cpu"),
           "sim_phys": _median(runs["sim"], "physics_cpu"),
           "sim_child": _median(runs["sim"], "cpu"),
           "no_output": _median(runs["no_output"], "cpu"),
           "startup": _median(runs["startup"], "cpu")}
    steps = round(args.duration * 1000)
    print(f"\nScenario: microsat inertia, 4 wheels (BalancedWheels), gravity gradient, "
          f"{args.duration:g} s at dt 1 ms ({steps} steps), RK4, {TORQUE:g} N m on "
          f"{TORQUE_WHEEL}; Basilisk {version}; CPU s (user + system), medians of "
          f"{args.repeats}, interleaved")
    print("| measure | ours [CPU s] | Basilisk [CPU s] | ours / Basilisk | target |")
    print("|---|---|---|---|---|")
    print(f"| end to end (propagate writing its bag / the whole Basilisk child) | "
          f"{med['prop']:.2f} | {med['bsk_child']:.2f} | "
          f"{med['prop'] / med['bsk_child']:.2f}× | ≤ {TARGET_RATIO}× |")
    print(f"| physics only (Simulator.step / ExecuteSimulation) | {med['sim_phys']:.2f} | "
          f"{med['bsk_exec']:.2f} | {med['sim_phys'] / med['bsk_exec']:.2f}× | - |")
    print(f"| start-up and shut-down (propagate of 1 ms / the child less ExecuteSimulation) "
          f"| {med['startup']:.2f} | {med['bsk_child'] - med['bsk_exec']:.2f} | - | - |")
    print(f"| propagate without --output | {med['no_output']:.2f} | - | - | - |")
    print(f"| the Simulator child, whole | {med['sim_child']:.2f} | - | - | - |")
    print(f"ours, by difference: start-up {med['startup']:.2f} s, physics "
          f"{med['sim_phys']:.2f} s, the rest of propagate without output "
          f"{med['no_output'] - med['startup'] - med['sim_phys']:.2f} s, writing the bag "
          f"{med['prop'] - med['no_output']:.2f} s")
    print("runs [CPU s]: " + json.dumps({
        "Basilisk child": [round(r["cpu"], 3) for r in runs["bsk"]],
        "Basilisk ExecuteSimulation": [round(r["exec_cpu"], 3) for r in runs["bsk"]],
        "propagate": [round(r["cpu"], 3) for r in runs["propagate"]],
        "propagate, no output": [round(r["cpu"], 3) for r in runs["no_output"]],
        "propagate, 1 ms": [round(r["cpu"], 3) for r in runs["startup"]],
        "Simulator.step": [round(r["physics_cpu"], 3) for r in runs["sim"]],
        "Simulator child": [round(r["cpu"], 3) for r in runs["sim"]]}))
    print(f"steps/s of the physics: ours {steps / med['sim_phys']:,.0f}, Basilisk "
          f"{steps / med['bsk_exec']:,.0f}")

    # conventions: Basilisk's [BN] of our initial q_NB, and its EP of it, against ours
    c0 = angle_between_dcms(bsk["dcm_BN_of_sigma0"], numbers["dcm_BN0"])
    ep_q = max(abs(a - b) for a, b in zip(bsk["ep_of_dcm0"], numbers["q0_NB"], strict=True))
    print(f"\nconventions: initial C_BN through sigma_BN and back: {c0:.1e} rad; "
          f"C2EP(C_BN(0)) − q_NB(0): {ep_q:.1e} (Schaub's β_BN = our q_NB)")
    for name, ours in (("Simulator", {**sim, "poses": final_bag["poses"]}),
                       ("propagate's bag", final_bag)):
        a = agreement(ours, bsk)
        print(f"after {ours['t']:g} s, {name} against Basilisk ({bsk['t']:g} s): attitude "
              f"{a['attitude_rad']:.2e} rad, |Δσ_BN| {a['sigma_diff']:.2e}, |Δω| "
              f"{a['omega_rad_s']:.2e} rad/s (|ω| {a['omega_norm']:.2e}), max |ΔΩ| "
              f"{a['speed_rad_s']:.2e} rad/s (max |Ω| {a['speed_max']:.1f}); along the run "
              f"(every {COMPARE_EVERY_S:g} s, {a['along_n']} times): max attitude "
              f"{a['along_max_rad']:.2e} rad")
    same = all(final_bag[k] == sim[k] for k in ("q_NB", "omega_B", "speeds"))
    print(f"propagate's bag ({final_bag['messages']} messages) ends in the Simulator's final "
          f"state bit for bit: {same}")
    scale = agreement(sim_no_gg, bsk)
    print(f"for scale, ours without the gravity gradient against Basilisk with it: attitude "
          f"{scale['attitude_rad']:.2e} rad, |Δω| {scale['omega_rad_s']:.2e} rad/s, max "
          f"|ΔΩ| {scale['speed_rad_s']:.2e} rad/s")
    print(f"final state, ours (Simulator): q_NB {sim['q_NB']}, omega_B {sim['omega_B']}, "
          f"speeds {sim['speeds']}")
    print(f"final state, Basilisk: sigma_BN {bsk['sigma_BN']} (ours as σ: "
          f"{mrp_of(sim['q_NB'])}), omega_BN_B {bsk['omega_B']}, speeds {bsk['speeds']}")
    print(f"Basilisk recorded {bsk['records']} states and wheel speeds ({1 / LOG_PERIOD_S:g} Hz)")
    print(f"orbit: Basilisk's |r| at the end − R: {_norm(bsk['r_N']) - _norm(numbers['r0_N']):.3e}"
          f" m; its position against our circular orbit's: "
          f"{_diff(bsk['r_N'], r_ours):.3e} m")
    return 0


def circular_position(params: Path, t_s: float) -> list[float]:
    """Our circular orbit's position [m] at ``t_s``."""
    sys.path.insert(0, str(REPO))
    from sdf_rotation_ros.config import build_config, load_params_file

    return list(build_config(load_params_file(str(params))).orbit.position_N(t_s))


if __name__ == "__main__":
    raise SystemExit(main())
