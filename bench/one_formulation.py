"""Issue 20's table: the single-body path through the compiled formulas (core/formulas.py)
against the code before it, measured side by side in one run.

    .venv/bin/python bench/one_formulation.py                 # the table, medians of 3
    .venv/bin/python bench/one_formulation.py --quick         # smoke test (small runs)
    .venv/bin/python bench/one_formulation.py --profile       # + where propagate's time goes
    .venv/bin/python bench/one_formulation.py --baseline ''   # no baseline column

Rows (each in a child process of its own, so that imports and caches are a start's):

1. Simulator alone, ``config/microsat.yaml`` (gravity gradient, 4 wheels, IMU 200 Hz,
   star tracker 10 Hz), physics 1 kHz, publications 100 Hz returned as Samples, no
   output written: ``Simulator.step`` of ``--steps`` steps (readings taken at the end);
2. the same spacecraft with no devices (``wheel_names``, IMUs, star trackers,
   disturbance torques and the orbit removed: the plain rigid body);
3. the microsat gyrostat alone (``GyrostatPropagator`` of its configuration: 4 wheels,
   gravity gradient), stepped without and with a held magnetorquer dipole in a tilted
   dipole field (issue 22: ``field_N`` evaluated once a step, numpy, plus ``m × B_B`` at
   every stage): this tree's columns only (the baseline has no magnetorquers);
4. ``propagate`` end to end (``python -m sdf_rotation_ros.tools.propagate``: start-up,
   reading, integrating, every output into an MCAP bag), microsat, ``--duration``
   simulated seconds at 1 kHz, a wheel command a second; wall time of the process.

Columns: this tree (numba), this tree interpreted (``SDF_ROTATION_INTERPRETED=1``, rows
1-2 only, fewer steps) and ``--baseline`` (default ``main``; extracted with ``git archive``
into a temporary folder and run with this venv: the hand-unrolled code). Medians of
``--repeats`` runs, interleaved, [physics steps/s]. ``--profile``: cProfile of one
``propagate`` run of this tree, in process, by module. Nothing asserts a time.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from devices import before_tree, write_schedule
from profiles import print_module_table, self_time_by_module

REPO = Path(__file__).resolve().parent.parent
MICROSAT = REPO / "config" / "microsat.yaml"
TARGETS = {"all microsat devices": 1_000_000, "no devices": 2_000_000,
           "propagate microsat, bag": 200_000}

CHILD = r"""
import json, statistics, sys, time
from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.simulator import Simulator
params, steps, repeats = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
full = load_params_file(params)
none = {**full, "wheel_names": [], "imu_names": [], "star_tracker_names": [],
        "disturbance_torques": [], "orbit.radius": 0.0, "magnetorquer_names": [],
        "magnetometer_names": [], "sun_sensor_names": [], "magnetic_field.model": "none",
        "sun.model": "fixed"}
out = {}
for name, values in (("all microsat devices", full), ("no devices", none)):
    cfg = build_config(values)
    Simulator(cfg).step(10)  # warm: the compiled code loaded
    times = []
    for _ in range(repeats):
        sim = Simulator(cfg)
        sim.start(0)
        t0 = time.perf_counter()
        sim.step(steps)
        sim.take_readings()
        times.append(time.perf_counter() - t0)
    out[name] = steps / statistics.median(times)
print("RATES " + json.dumps(out))
"""


MAG_CHILD = r"""
import json, math, statistics, sys, time
import numpy as np
from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.simulator import _gyrostat_propagator
params, steps, repeats = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
cfg = build_config(load_params_file(params))
n = 1.1e-3  # [rad/s], a LEO orbit's rate
mhat = np.array([math.sin(0.17), 0.0, -math.cos(0.17)])

def field_N(t):  # a tilted dipole at a polar circular orbit's position, ~2.3e-5 T
    u = n * np.asarray(t)
    r = np.column_stack([np.cos(u), np.zeros_like(u), np.sin(u)])
    return 2.3e-5 * (3.0 * (r @ mhat)[:, None] * r - mhat)

out = {}
for name, dipole in (("without", (0.0, 0.0, 0.0)), ("with", (0.2, -0.1, 0.15))):
    times = []
    for _ in range(repeats + 1):
        prop = _gyrostat_propagator(cfg)
        prop.field_N = field_N
        prop.set_dipole(dipole)
        prop.set_motor_commands([0.001] * prop.n)
        prop.step(10)
        t0 = time.perf_counter()
        prop.step(steps)
        times.append(time.perf_counter() - t0)
    out[name] = steps / statistics.median(times[1:])
print("RATES " + json.dumps(out))
"""


def _child_rates(child: str, pythonpath: Path, steps: int, repeats: int,
                 extra_env: dict | None) -> dict[str, float]:
    """The RATES line of the benchmark child ``child`` run on the microsat with
    ``pythonpath``; exits with the child's error when it has none."""
    env = {**os.environ, "PYTHONPATH": str(pythonpath), **(extra_env or {})}
    # cwd: not a source tree (python -c puts the working directory first on sys.path)
    res = subprocess.run([sys.executable, "-c", child, str(MICROSAT), str(steps),
                          str(repeats)], check=False, capture_output=True, text=True,
                         env=env, timeout=3600, cwd=tempfile.gettempdir())
    for line in res.stdout.splitlines():
        if line.startswith("RATES "):
            return json.loads(line[6:])
    sys.exit(f"benchmark child failed ({res.returncode}): {res.stderr.strip()[-2000:]}")


def mag_rates(steps: int, repeats: int, extra_env: dict | None = None) -> dict[str, float]:
    """Row 3: steps/s of the microsat gyrostat without and with a held dipole."""
    return _child_rates(MAG_CHILD, REPO, steps, repeats, extra_env)


def sim_rates(pythonpath: Path, steps: int, repeats: int, extra_env: dict | None = None
              ) -> dict[str, float]:
    return _child_rates(CHILD, pythonpath, steps, repeats, extra_env)


def end_to_end(pythonpath: Path, folder: Path, schedule: Path, duration_s: int) -> float:
    """Physics steps/s of one propagate process (microsat, ``duration_s`` at 1 kHz, every
    output into an MCAP bag), the package imported from ``pythonpath``."""
    out = folder / f"bag_{time.monotonic_ns()}"
    env = {**os.environ, "PYTHONPATH": str(pythonpath)}
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "sdf_rotation_ros.tools.propagate",
                          "--params-file", str(MICROSAT), "--commands", str(schedule),
                          "--duration", str(duration_s), "--output", str(out), "--quiet"],
                         check=False, capture_output=True, text=True, env=env, cwd=folder)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        sys.exit(f"propagate failed ({res.returncode}): {res.stderr.strip()[-2000:]}")
    subprocess.run(["rm", "-rf", str(out)], check=False)
    return duration_s * 1000 / wall


def profile_propagate(folder: Path, schedule: Path, duration: int) -> None:
    """cProfile of one propagate run of this tree, in process: time by module."""
    import cProfile
    import pstats

    sys.path.insert(0, str(REPO))  # this tree, not whatever the venv installed
    from sdf_rotation_ros.tools import propagate

    out = folder / "profiled_bag"
    argv = ["--params-file", str(MICROSAT), "--commands", str(schedule), "--duration",
            str(duration), "--output", str(out), "--quiet"]
    pr = cProfile.Profile()
    pr.enable()
    try:
        propagate.main(argv)
    except SystemExit:
        pass
    pr.disable()
    stats = pstats.Stats(pr)
    by_module, total = self_time_by_module(stats)
    print(f"\npropagate profile ({duration} s simulated, self time by module, "
          f"total {total:.2f} s under cProfile)")
    print_module_table(by_module, total, 16)
    print("\ntop functions by self time:")
    stats.sort_stats("tottime").print_stats(15)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="main", help="git revision of the baseline "
                    "('' for none)")
    ap.add_argument("--steps", type=int, default=200_000, help="Simulator steps per run")
    ap.add_argument("--baseline-steps", type=int, default=20_000,
                    help="Simulator steps per run of the baseline and interpreted columns")
    ap.add_argument("--duration", type=int, default=3600, help="propagate: simulated s")
    ap.add_argument("--baseline-duration", type=int, default=600,
                    help="propagate of the baseline: simulated s")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="small runs, one repeat")
    ap.add_argument("--profile", action="store_true", help="profile one propagate run")
    args = ap.parse_args()
    if args.quick:
        args.steps, args.baseline_steps, args.repeats = 5_000, 2_000, 1
        args.duration = args.baseline_duration = 5
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        tree = before_tree(args.baseline, folder) if args.baseline else None
        sim: dict[str, list[dict]] = {"numba": [], "interpreted": [], "baseline": []}
        for _ in range(1 if args.quick else 2):  # interleaved rounds
            sim["numba"].append(sim_rates(REPO, args.steps, args.repeats))
            sim["interpreted"].append(sim_rates(REPO, args.baseline_steps, args.repeats,
                                                {"SDF_ROTATION_INTERPRETED": "1"}))
            if tree is not None:
                sim["baseline"].append(sim_rates(tree, args.baseline_steps, args.repeats))
        schedule = write_schedule(folder, True, max(args.duration, args.baseline_duration))
        prop: dict[str, list[float]] = {"numba": [], "baseline": []}
        for _ in range(args.repeats):
            prop["numba"].append(end_to_end(REPO, folder, schedule, args.duration))
            if tree is not None:
                prop["baseline"].append(end_to_end(tree, folder, schedule,
                                                   args.baseline_duration))
        print(f"\nSimulator alone: {args.steps} steps a run (baseline and interpreted: "
              f"{args.baseline_steps}), median of {args.repeats}, best of the rounds; "
              f"propagate: {args.duration} s simulated (baseline {args.baseline_duration} s),"
              f" median of {args.repeats}; baseline = {args.baseline or 'none'}")
        print("| measure | this tree (numba) | interpreted | baseline | target |")
        print("|---|---|---|---|---|")
        for name in ("all microsat devices", "no devices"):
            row = [max(r[name] for r in sim[c]) if sim[c] else None
                   for c in ("numba", "interpreted", "baseline")]
            cells = [f"{v:,.0f}" if v is not None else "-" for v in row]
            print(f"| Simulator alone, {name} | {' | '.join(cells)} | "
                  f"≥ {TARGETS[name]:,} |")
        mag = mag_rates(args.steps, args.repeats)
        mag_slow = mag_rates(args.baseline_steps, args.repeats,
                             {"SDF_ROTATION_INTERPRETED": "1"})
        for name in ("without", "with"):
            print(f"| microsat gyrostat, {name} a magnetorquer dipole | {mag[name]:,.0f} | "
                  f"{mag_slow[name]:,.0f} | - | - |")
        med = {c: statistics.median(v) if v else None for c, v in prop.items()}
        cells = [f"{med['numba']:,.0f}", "-",
                 f"{med['baseline']:,.0f}" if med["baseline"] else "-"]
        print(f"| propagate microsat, bag | {' | '.join(cells)} | "
              f"≥ {TARGETS['propagate microsat, bag']:,} |")
        print("propagate runs:", {c: [round(x) for x in v] for c, v in prop.items()})
        if args.profile:
            profile_propagate(folder, schedule, min(args.duration, 600))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
