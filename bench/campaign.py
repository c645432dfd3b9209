"""A Monte Carlo campaign on the embedded LocalCluster against ``--workers 0``, same run.

    .venv/bin/python bench/campaign.py                         # 1000 runs x 600 s, 100 Hz
    .venv/bin/python bench/campaign.py --runs 40 --duration 60 --repeats 3   # a minute
    .venv/bin/python bench/campaign.py --runs 4 --duration 2 --repeats 1     # smoke test

The case (the issue's): the shipped spacecraft (full inertia tensor) at physics 100 Hz,
publications 10 Hz, metric samples at 10 Hz, a thruster command schedule; dispersed
inertia (6 entries, 2 %), initial rate, initial attitude (up to 0.1 rad), command scale
and times. Each repeat runs the campaign through ``montecarlo.main`` (as the command
line runs it: cluster start and stop included, figures off) with ``--workers 2`` and, as the
baseline, ``--workers 0`` (in this process), each into a fresh output directory.
Prints wall times, runs/s and the speed-up (medians of the repeats); target >= 1.7x on 2
cores. Checks that both give the same rows bit for bit (exit 1 otherwise). With the
compiled kernel (``core.kernel``; its numpy backend without numba) it also runs the
campaign compiled, in this process and on the cluster, and prints the largest
differences of its rows (final states, metrics, drifts) from the single-body RK4's.
No ROS communication; Dask on 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import math
import statistics
import struct
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # run from a plain checkout

from sdf_rotation_ros.core import quaternion as quat  # noqa: E402
from sdf_rotation_ros.montecarlo.store import read_runs  # noqa: E402
from sdf_rotation_ros.tools import montecarlo  # noqa: E402

TARGET = 1.7
NAMES = ["thruster_yaw_pos", "thruster_yaw_neg", "thruster_pitch_pos", "thruster_pitch_neg"]


def write_campaign(folder: Path, runs: int, duration: float) -> Path:
    (folder / "params.yaml").write_text(yaml.safe_dump({"/**": {"ros__parameters": {
        "physics_rate": 100.0, "publish_rate": 10.0}}}))
    n = max(1, int(duration // 10))
    schedule = [{"t": float(10 * k), "frame_id": NAMES[k % 4], "force": [0.2 * (k % 3), 0.0,
                                                                         0.0]}
                for k in range(n)]
    (folder / "commands.yaml").write_text(yaml.safe_dump(schedule))
    campaign = {
        "params_file": "params.yaml", "commands": "commands.yaml", "duration": duration,
        "runs": runs, "seed": 14, "sample_rate": 10.0,
        "target_orientation": [0.0, 0.0, 0.0, 1.0], "propagator": "simulator",
        "dispersions": [
            {"parameter": "inertia", "distribution": "normal", "sigma": 0.02,
             "relative": True},
            {"parameter": "initial_angular_velocity", "distribution": "normal",
             "sigma": [0.01, 0.01, 0.01]},
            {"parameter": "initial_orientation", "distribution": "random_rotation",
             "max_angle": 0.1},
            {"parameter": "commands.scale", "distribution": "normal", "sigma": 0.05},
            {"parameter": "commands.time", "distribution": "uniform", "low": -0.01,
             "high": 0.01},
        ]}
    path = folder / "campaign.yaml"
    path.write_text(yaml.safe_dump(campaign))
    return path


def timed(argv: list[str]) -> float:
    t0 = time.perf_counter()
    code = montecarlo.main([*argv, "--quiet", "--no-figures"])  # the runs, not matplotlib
    if code != 0:
        sys.exit(f"montecarlo {' '.join(argv)} exited {code}")
    return time.perf_counter() - t0


def _bits(rows: list[dict]) -> list[dict]:
    return [{k: struct.pack("<d", v) if isinstance(v, float) else v for k, v in r.items()}
            for r in rows]


def compiled_accuracy(campaign: Path, folder: Path, reference: list[dict],
                      workers: int) -> list[str]:
    """The campaign with ``--propagator compiled`` in this process and on the cluster:
    wall times, and the largest differences of its rows from the single-body RK4's."""
    try:
        from sdf_rotation_ros.core import kernel
    except ImportError:
        return ["compiled kernel: sdf_rotation_ros.core.kernel not available (skipped)"]
    backend = "numba" if kernel.compiled_available() else "numpy (no numba)"
    out, lines = folder / "compiled", []
    wall = timed([str(campaign), "--workers", "0", "--propagator", "compiled", "--output",
                  str(out)])
    wall_c = timed([str(campaign), "--workers", str(workers), "--propagator", "compiled",
                    "--output", str(folder / "compiled_cluster")])
    rows = read_runs(out / "runs.parquet")
    dq = dw = dm = dd = 0.0
    final = [f"final_q{x}" for x in "xyzw"] + [f"final_w{x}_rad_s" for x in "xyz"]
    same = sum(_bits([{k: a[k] for k in final}]) == _bits([{k: b[k] for k in final}])
               for a, b in zip(reference, rows, strict=True))
    for a, b in zip(reference, rows, strict=True):
        qa = quat.from_xyzw([a[f"final_q{x}"] for x in "xyzw"])
        qb = quat.from_xyzw([b[f"final_q{x}"] for x in "xyzw"])
        dq = max(dq, quat.angle_between(qa, qb))
        dw = max(dw, *(abs(a[k] - b[k]) for k in final[4:]))
        dm = max(dm, *(abs(a[k] - b[k]) for k in ("max_rate_rad_s", "pointing_error_max_rad",
                                                  "pointing_error_mean_rad")))
        dd = max(dd, *(abs(a[k] - b[k]) for k in ("energy_drift", "momentum_drift")
                       if not (math.isnan(a[k]) and math.isnan(b[k]))))
    props = sorted({r["propagator"] for r in rows})
    lines.append(f"compiled kernel, backend {backend} (rows: {', '.join(props)}): "
                 f"--workers 0 {wall:.2f} s, {len(rows) / wall:.2f} runs/s; LocalCluster "
                 f"{workers} workers {wall_c:.2f} s, {len(rows) / wall_c:.2f} runs/s "
                 "(one run each)")
    lines.append(f"compiled vs single-body RK4, same runs: max attitude difference {dq:.3e} "
                 f"rad, max rate difference {dw:.3e} rad/s, max metric difference {dm:.3e}, "
                 f"max drift-metric difference {dd:.3e}; final states bit for bit in "
                 f"{same} of {len(rows)} runs")
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=600.0, help="[s] per run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    steps = args.runs * round(args.duration * 100)
    print(f"campaign: {args.runs} runs x {args.duration:g} s at 100 Hz = {steps:.3g} physics "
          f"steps; LocalCluster of {args.workers} workers vs --workers 0; "
          f"{args.repeats} repeats")
    cluster, single = [], []
    ok = True
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as tmp:
        folder = Path(tmp)
        campaign = write_campaign(folder, args.runs, args.duration)
        reference = None
        for k in range(args.repeats):
            a, b = folder / f"cluster{k}", folder / f"single{k}"
            cluster.append(timed([str(campaign), "--workers", str(args.workers),
                                  "--output", str(a)]))
            single.append(timed([str(campaign), "--workers", "0", "--output", str(b)]))
            ra, rb = read_runs(a / "runs.parquet"), read_runs(b / "runs.parquet")
            ok = ok and _bits(ra) == _bits(rb) and len(ra) == args.runs
            reference = rb
            print(f"  repeat {k + 1}: LocalCluster {cluster[-1]:.2f} s, --workers 0 "
                  f"{single[-1]:.2f} s")
        tc, ts = statistics.median(cluster), statistics.median(single)
        print(f"{'':32} {'wall [s]':>10} {'runs/s':>10}")
        print(f"{f'LocalCluster, {args.workers} workers':32} {tc:10.2f} {args.runs / tc:10.2f}")
        print(f"{'--workers 0 (baseline)':32} {ts:10.2f} {args.runs / ts:10.2f}")
        print(f"speed-up: {ts / tc:.2f}x (target >= {TARGET}x on 2 cores; cluster start and "
              "stop included)")
        print(f"physics steps/s per run stream (--workers 0): {steps / ts:.3g}")
        print("rows: LocalCluster and --workers 0 identical bit for bit" if ok
              else "rows: FAILED: LocalCluster and --workers 0 differ")
        for line in compiled_accuracy(campaign, folder, reference or [], args.workers):
            print(line)
    return 0 if ok and math.isfinite(tc) else 1


if __name__ == "__main__":
    sys.exit(main())
