"""What issue 22's magnetics layer (field, ephemeris Sun and eclipse, magnetometer,
magnetorquers, sun sensors) costs: the ROS-free Simulator's steps/s and the node's CPU per
simulated second with ``config/cubesat_3u.yaml`` and ``config/microsat.yaml``, against the
same spacecraft with no devices, in one run.

    .venv/bin/python bench/magnetics.py            # both parts (about 5 min on 2 cores)
    .venv/bin/python bench/magnetics.py --quick    # tiny sizes, one round (smoke test)
    .venv/bin/python bench/magnetics.py --only sim # part 1 only (or --only node)

Cases per spacecraft, each built from its YAML file (same inertia, rates and initial
state in every case):

- ``no devices``: no wheels, IMU, star tracker, magnetometer, magnetorquer or sun sensor,
  no orbit (so no gravity gradient), no field model, the fixed Sun: the baseline;
- ``without issue 22``: the file without its magnetometer, magnetorquers, sun sensors,
  field model and ephemeris Sun (issue 12's layer: wheels, IMU, star tracker, gravity
  gradient);
- ``full``: the file as shipped (IGRF, ephemeris Sun and eclipse, every device), the
  torquers idle;
- ``full, dipole held`` (part 1 only): the same with every torquer held at half its
  ``max_dipole`` from t = 0, so m × B acts at every integrator stage.

Part 1 (``sim``): the Simulator alone, ``--steps`` physics steps a run, one publication
period at a time with the readings taken after each, as the node drains them
(``--drain-every N``: after every N periods; batched, the sensors are cheaper), median
of 3 runs per round, rounds interleaved across the cases (a change of machine load hits
every case alike), best round kept; steps/s and the time per step as a ratio to that
spacecraft's ``no devices``.

Part 2 (``node``): ``attitude_sim``'s node built from each case's parameter file
(``clock_mode: master``, ``real_time_factor: 0``, paused, a namespace of its own), in a
child process, stepped through its fast path (``run_steps`` of one publication period:
physics, every publication, ``/clock``, /tf) for ``--node-seconds`` simulated seconds with
nobody subscribed; the child's process CPU time (every thread, ``time.process_time``) per
simulated second, as ``bench/devices.py --node`` measures it; median over ``--repeats``
rounds, interleaved; ratio to that spacecraft's ``no devices``. DDS on loopback
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) in ``NODE_TIMING_DOMAIN`` (default 60 + pid %
40), set below before anything imports rclpy; the main process never imports rclpy.

Prints medians and ratios; no target (issue 22 sets none). Nothing asserts a time.
"""

from __future__ import annotations

import os

# DDS on loopback only, in this run's own domain, before anything can import rclpy; the
# node children inherit both.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("NODE_TIMING_DOMAIN", str(60 + os.getpid() % 40))
os.environ["ROS_DOMAIN_ID"] = os.environ["NODE_TIMING_DOMAIN"]

import argparse
import copy
import json
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parent.parent
CRAFT = {"microsat": REPO / "config" / "microsat.yaml",
         "cubesat_3u": REPO / "config" / "cubesat_3u.yaml"}
# Parameter groups of each device kind (the list of names and the per-device sections).
ISSUE12 = ("wheel_names", "wheels", "imu_names", "imus", "star_tracker_names",
           "star_trackers")
ISSUE22 = ("magnetometer_names", "magnetometers", "magnetorquer_names", "magnetorquers",
           "sun_sensor_names", "sun_sensors", "magnetic_field", "sun")
ENVIRONMENT = ("orbit", "disturbance_torques")
NO_DEVICES, WITHOUT_22, FULL, HELD = ("no devices", "without issue 22", "full",
                                      "full, dipole held")


def _params(doc: dict[str, Any]) -> dict[str, Any]:
    return doc["/**"]["ros__parameters"]


def _without(doc: dict[str, Any], keys: tuple[str, ...]) -> dict[str, Any]:
    out = copy.deepcopy(doc)
    for key in keys:
        _params(out).pop(key, None)
    return out


def case_files(folder: Path) -> dict[tuple[str, str], Path]:
    """Parameter files of every (spacecraft, case) but the held dipole, in ``folder``."""
    files: dict[tuple[str, str], Path] = {}
    for craft, path in CRAFT.items():
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
        docs = {NO_DEVICES: _without(doc, ISSUE12 + ISSUE22 + ENVIRONMENT),
                WITHOUT_22: _without(doc, ISSUE22), FULL: doc}
        for case, d in docs.items():
            out = folder / f"{craft}_{case.replace(' ', '_')}.yaml"
            out.write_text(yaml.safe_dump(d, sort_keys=False), encoding="utf-8")
            files[(craft, case)] = out
    return files


# ---- part 1: the Simulator alone ------------------------------------------------------

def sim_rate(params: Path, steps: int, hold: bool, drain: int = 1) -> float:
    """Physics steps/s of one Simulator run of ``steps`` steps (start-up not timed)."""
    from sdf_rotation_ros.config import build_config, load_params_file
    from sdf_rotation_ros.simulator import Simulator

    cfg = build_config(load_params_file(str(params)))
    sim = Simulator(cfg)
    sim.start(0)
    if hold:
        names = [m.name for m in cfg.magnetorquers]
        rejected = sim.magnetorquer_command(0, "magnetorquers/command", names,
                                            [0.5 * m.max_dipole for m in cfg.magnetorquers])
        if rejected is not None:
            sys.exit(f"magnetorquer command rejected: {rejected}")
    chunk = sim.steps_per_publish * drain  # the node's emit (drain 1): a period, readings
    t0 = time.perf_counter()
    done = 0
    while done < steps:
        n = min(chunk, steps - done)
        sim.step(n)
        sim.take_readings()
        done += n
    return steps / (time.perf_counter() - t0)


def sim_part(files: dict[tuple[str, str], Path], steps: int, rounds: int, runs: int,
             drain: int) -> None:
    cases = [(craft, case, files[(craft, FULL if case == HELD else case)], case == HELD)
             for craft in CRAFT for case in (NO_DEVICES, WITHOUT_22, FULL, HELD)]
    for _, _, path, hold in cases:  # warm-up (numba cache load, IGRF coefficients)
        sim_rate(path, min(steps, 1000), hold, drain)
    best: dict[tuple[str, str], list[float]] = {}
    for _ in range(rounds):  # interleaved: a load change hits every case alike
        for craft, case, path, hold in cases:
            med = statistics.median(sim_rate(path, steps, hold, drain)
                                    for _ in range(runs))
            best.setdefault((craft, case), []).append(med)
    print(f"\n1. Simulator alone, {steps} physics steps a run, readings taken every "
          f"{drain} publication period(s), median of {runs}, best of {rounds} interleaved "
          f"round(s); load {os.getloadavg()[0]:.2f}")
    print("| spacecraft | case | steps/s (best) | rounds | time per step / no devices |")
    print("|---|---|---|---|---|")
    for (craft, case), rates in best.items():
        base = max(best[(craft, NO_DEVICES)])
        print(f"| {craft} | {case} | {max(rates):,.0f} | "
              f"{', '.join(f'{r:,.0f}' for r in rates)} | {base / max(rates):.2f} |")


# ---- part 2: the node's CPU per simulated second --------------------------------------

def run_node_cpu(params: str, seconds: float) -> int:
    """Child role: the node's process CPU per simulated second (prints ``NODE {json}``),
    measured as bench/devices.py measures it (its child role, imported: one measurement)."""
    if (os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST"
            or os.environ.get("ROS_DOMAIN_ID") != os.environ.get("NODE_TIMING_DOMAIN")):
        raise SystemExit("magnetics: DDS environment not set up; refusing to start rclpy")
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from devices import run_node_cpu as devices_node_cpu

    return devices_node_cpu(params, seconds)


def node_cpu(params: Path, seconds: float) -> float:
    res = subprocess.run([sys.executable, __file__, "--role", "node", "--params", str(params),
                          "--node-seconds", str(seconds)], check=False, capture_output=True,
                         text=True, timeout=900)
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("NODE ")), None)
    if res.returncode != 0 or line is None:
        sys.exit(f"node child failed ({res.returncode}) with {params.name}: "
                 f"{res.stderr.strip()[-500:]}")
    return json.loads(line[5:])["cpu_per_sim_s"]


def node_part(files: dict[tuple[str, str], Path], seconds: float, repeats: int) -> None:
    cpu: dict[tuple[str, str], list[float]] = {key: [] for key in files}
    for _ in range(repeats):  # interleaved
        for key, path in files.items():
            cpu[key].append(node_cpu(path, seconds))
    print(f"\n2. node (master, factor 0, fast path, nobody subscribed), {seconds:g} s "
          f"simulated a run, {repeats} interleaved round(s); ROS_DOMAIN_ID "
          f"{os.environ['ROS_DOMAIN_ID']} (loopback); load {os.getloadavg()[0]:.2f}")
    print("| spacecraft | case | node CPU [s per simulated s] (median) | runs | / no devices |")
    print("|---|---|---|---|---|")
    med = {k: statistics.median(v) for k, v in cpu.items()}
    for (craft, case), runs in cpu.items():
        print(f"| {craft} | {case} | {med[(craft, case)]:.4f} | "
              f"{', '.join(f'{x:.4f}' for x in runs)} | "
              f"{med[(craft, case)] / med[(craft, NO_DEVICES)]:.2f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes, one round")
    ap.add_argument("--only", choices=["sim", "node"], help="one part only")
    ap.add_argument("--steps", type=int, help="physics steps a Simulator run "
                    "(default 20000, --quick 500)")
    ap.add_argument("--rounds", type=int, default=2, help="Simulator rounds (default 2)")
    ap.add_argument("--drain-every", type=int, default=1, help="Simulator: take the "
                    "readings every N publication periods (default 1, as the node)")
    ap.add_argument("--repeats", type=int, default=3, help="node rounds (default 3)")
    ap.add_argument("--node-seconds", type=float, help="simulated s a node run "
                    "(default 30, --quick 1)")
    ap.add_argument("--role", choices=["node"], help=argparse.SUPPRESS)
    ap.add_argument("--params", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == "node":
        return run_node_cpu(args.params, args.node_seconds)
    steps = args.steps or (500 if args.quick else 20_000)
    rounds, runs = (1, 1) if args.quick else (args.rounds, 3)
    repeats = 1 if args.quick else args.repeats
    seconds = args.node_seconds or (1.0 if args.quick else 30.0)
    print(f"{sys.version.split()[0]}, {os.cpu_count()} CPUs, load "
          f"{os.getloadavg()[0]:.2f}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    parts: list[Callable[[], None]] = []
    with tempfile.TemporaryDirectory() as tmp:
        files = case_files(Path(tmp))
        if args.only in (None, "sim"):
            parts.append(lambda: sim_part(files, steps, rounds, runs,
                                          max(1, args.drain_every)))
        if args.only in (None, "node"):
            parts.append(lambda: node_part(files, seconds, repeats))
        for part in parts:
            part()
    return 0


if __name__ == "__main__":
    sys.exit(main())
