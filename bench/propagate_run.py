"""``propagate`` end to end against the bare core, in the same run.

    .venv/bin/python bench/propagate_run.py            # 1 h simulated, 3 repeats
    .venv/bin/python bench/propagate_run.py --quick    # 60 s simulated, smoke test

The case: the shipped spacecraft (full inertia tensor), physics 1 kHz, outputs (pose,
twist, net_wrench) at 10 Hz into an MCAP bag, a thruster command every second from a YAML
schedule. End to end = the ``propagate`` console script as a user runs it (start-up,
reading parameters and commands, integrating, writing the bag), wall time of the process.
Baseline = ``Propagator.step`` alone on the same body, in the same run. Memory: peak RSS
of the propagate process for the full duration and for a sixth of it with the same
schedule file (it must not grow with the duration).
Prints medians of the repeats. Target: ≥ 170 000 steps/s end to end (2× Basilisk's
86 000 steps/s for the bare dynamics here). No ROS communication, so no DDS settings.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # run from a plain checkout

from sdf_rotation_ros.config import build_config, default_values  # noqa: E402
from sdf_rotation_ros.core.propagator import Propagator  # noqa: E402

PROPAGATE = Path(sys.executable).with_name("propagate")
TARGET = 170_000


def write_inputs(folder: Path, duration_s: int) -> tuple[Path, Path]:
    params = folder / "params.yaml"
    params.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"publish_rate": 10.0}}}))
    names = ["thruster_yaw_pos", "thruster_yaw_neg", "thruster_pitch_pos", "thruster_pitch_neg"]
    schedule = [{"t": float(k), "frame_id": names[k % 4], "force": [0.2 * (k % 3), 0.0, 0.0]}
                for k in range(duration_s)]
    sched = folder / "commands.yaml"
    sched.write_text(yaml.safe_dump(schedule))
    return params, sched


def end_to_end(folder: Path, duration_s: int, schedule_s: int) -> tuple[float, float]:
    """(steps/s, peak RSS MiB) of one propagate process over ``duration_s``, with the
    schedule of ``schedule_s`` seconds (the same file for a short run: memory then
    compares durations, not schedule sizes)."""
    params, sched = write_inputs(folder, schedule_s)
    out = folder / f"bag_{time.monotonic_ns()}"
    t0 = time.perf_counter()
    proc = subprocess.Popen([str(PROPAGATE), "--params-file", str(params), "--commands",
                             str(sched), "--duration", str(duration_s), "--output", str(out),
                             "--quiet"])
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if status != 0:
        sys.exit(f"propagate failed with status {status}")
    return duration_s * 1000 / wall, usage.ru_maxrss / 1024


def core_rate(steps: int) -> float:
    cfg = build_config(default_values())
    prop = Propagator(cfg.inertia, cfg.q0_NB, cfg.omega0_B, dt=cfg.step_ns / 1e9,
                      max_angular_velocity=cfg.max_angular_velocity)
    prop.set_torque((0.01, 0.0, 0.05))
    t0 = time.perf_counter()
    prop.step(steps)
    return steps / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="60 s simulated, one repeat")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    duration = 60 if args.quick else 3600
    repeats = 1 if args.quick else args.repeats
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        e2e, core, rss = [], [], []
        for _ in range(repeats):
            rate, peak = end_to_end(folder, duration, duration)
            e2e.append(rate)
            rss.append(peak)
            core.append(core_rate(200_000 if not args.quick else 50_000))
        short_rate, short_rss = end_to_end(folder, max(10, duration // 6), duration)
    e, c = statistics.median(e2e), statistics.median(core)
    print(f"propagate, {duration} s simulated at 1 kHz (outputs 10 Hz, a command a second), "
          f"{repeats} repeat(s)")
    print("| measure | median | runs |")
    print("|---|---|---|")
    print(f"| end to end [steps/s] | {e:,.0f} | {', '.join(f'{x:,.0f}' for x in e2e)} |")
    print(f"| core Propagator.step [steps/s] | {c:,.0f} | {', '.join(f'{x:,.0f}' for x in core)} |")
    print(f"| end to end / core | {e / c:.2f} | |")
    print(f"| peak RSS, {duration} s [MiB] | {statistics.median(rss):.1f} | "
          f"{', '.join(f'{x:.1f}' for x in rss)} |")
    print(f"| peak RSS, {max(10, duration // 6)} s [MiB] | {short_rss:.1f} | "
          f"({short_rate:,.0f} steps/s) |")
    print(f"target ≥ {TARGET:,} steps/s end to end: {'met' if e >= TARGET else 'missed'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
