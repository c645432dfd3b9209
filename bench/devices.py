"""``propagate`` with every device against the same with none, in the same run (issue 12).

    .venv/bin/python bench/devices.py             # 1 h simulated at 1 kHz, median of 3
    .venv/bin/python bench/devices.py --quick     # 20 s simulated, one repeat (smoke test)
    .venv/bin/python bench/devices.py --duration 300 --before ''   # no "before" column
    .venv/bin/python bench/devices.py --node       # also part b: node CPU per simulated s

Cases, each the ``propagate`` console script end to end as a user runs it (start-up,
reading parameters and commands, integrating, writing every output into an MCAP bag;
wall time of the process), physics 1 kHz, publications 100 Hz:

- ``devices``: ``config/microsat.yaml`` (gravity gradient on a 500 km orbit, four
  reaction wheels, an IMU at 200 Hz, a star tracker at 10 Hz, /tf): the bag gets pose,
  twist, net_wrench, attitude_lvlh, wheels/state, imu, star_tracker, /tf and /tf_static;
  a wheel command a second from a YAML schedule (±0.5 mN m on two wheels);
- ``no devices``: ``config/attitude_sim.yaml`` (a plain rigid body): pose, twist,
  net_wrench and /tf; a body torque command a second;
- ``no devices, before``: the same run with the ``propagate`` of ``--before`` (default
  :data:`BEFORE`, the last commit before propagate learned devices), extracted with
  ``git archive`` into a temporary folder and run with this venv: the cost the device
  layer added to a run without devices.

Prints medians of the repeats [physics steps/s]. Targets (issue 12): ≥ 100 000 steps/s
with all devices; no devices within 5 % of before.

Node CPU (``--node``, part b): the node as ``attitude_sim`` builds it from each
parameter file (``clock_mode: master``, ``real_time_factor: 0``, paused, in a namespace of
its own), in a child process of its own, stepped through its fast path
(``run_steps`` of one publication period: physics, every publication, ``/clock``) for
``--node-seconds`` simulated seconds with nobody subscribed; the child's CPU time
(``time.process_time``) per simulated second, median of the repeats, devices against none.
This is the node's own cost per simulated second (``bench/sim_control.py`` part 3 measures
the no-device fast path the same way); DDS delivery to subscribers is not in it. DDS on
loopback, in ``ROS_DOMAIN_ID`` (default 61 when unset). Target (issue 12): ≤ 1.5×.
Nothing asserts a time.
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

import yaml

REPO = Path(__file__).resolve().parent.parent
PROPAGATE = Path(sys.executable).with_name("propagate")
BEFORE = "ce7b913"  # "Devices over ROS: …": the node had devices, propagate did not yet
TARGET_DEVICES = 100_000
TARGET_NO_DEVICES_LOSS = 0.05


def write_schedule(folder: Path, devices: bool, duration_s: int) -> Path:
    """A command a second: wheel motor torques (devices) or a body torque (none)."""
    if devices:
        rows = [{"t": float(k), "wheels": {"rw_a": 0.0005 * (-1) ** k,
                                           "rw_b": -0.0005 * (-1) ** k}}
                for k in range(duration_s)]
    else:
        rows = [{"t": float(k), "frame_id": "body", "torque": [0.0, 0.0, 0.001 * (k % 2)]}
                for k in range(duration_s)]
    path = folder / ("wheels.yaml" if devices else "torques.yaml")
    path.write_text(yaml.safe_dump(rows))
    return path


def end_to_end(argv0: list[str], folder: Path, params: Path, schedule: Path,
               duration_s: int, env: dict[str, str] | None = None) -> float:
    """Physics steps/s of one propagate process over ``duration_s`` at 1 kHz."""
    out = folder / f"bag_{time.monotonic_ns()}"
    t0 = time.perf_counter()
    res = subprocess.run([*argv0, "--params-file", str(params), "--commands", str(schedule),
                          "--duration", str(duration_s), "--output", str(out), "--quiet"],
                         check=False, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        sys.exit(f"propagate failed ({res.returncode}): {res.stderr.strip()}")
    subprocess.run(["rm", "-rf", str(out)], check=False)
    return duration_s * 1000 / wall


def before_tree(rev: str, folder: Path) -> Path | None:
    """The package of commit ``rev`` in ``folder`` (``git archive``), or None."""
    tree = folder / "before"
    tree.mkdir()
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, "sdf_rotation_ros"],
                             check=False, capture_output=True)
    if archive.returncode != 0:
        print(f"(no 'before' column: git archive {rev}: "
              f"{archive.stderr.decode().strip()})", file=sys.stderr)
        return None
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive.stdout, check=True)
    return tree


def run_node_cpu(params: str, seconds: float) -> int:
    """Child role: the node's CPU per simulated second (prints ``NODE {json}``)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from sdf_rotation_ros.ros.attitude_sim import AttitudeSim

    args = ["--ros-args", "--params-file", params, "-r", f"__ns:=/bench_devices_{os.getpid()}",
            "-p", "clock_mode:=master", "-p", "real_time_factor:=0.0",
            "-p", "start_paused:=true"]
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = AttitudeSim()
    master = node.clock
    spp = node.sim.steps_per_publish
    periods = max(1, round(seconds * 1e9 / node.sim.publish_ns))
    master.run_steps(spp * 10, final_clock=False)  # warm-up
    c0, w0 = time.process_time(), time.perf_counter()
    for _ in range(periods):
        master.run_steps(spp, final_clock=False)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    simulated = periods * node.sim.publish_ns / 1e9
    print("NODE " + json.dumps({"cpu_per_sim_s": cpu / simulated,
                                "wall_per_sim_s": wall / simulated}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def node_cpu(params: Path, seconds: float) -> float:
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env.setdefault("ROS_DOMAIN_ID", "61")
    res = subprocess.run([sys.executable, __file__, "--role", "node", "--params", str(params),
                          "--node-seconds", str(seconds)], check=False, capture_output=True,
                         text=True, env=env, timeout=600)
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("NODE ")), None)
    if res.returncode != 0 or line is None:
        sys.exit(f"node CPU child failed ({res.returncode}): {res.stderr.strip()[-500:]}")
    return json.loads(line[5:])["cpu_per_sim_s"]


def node_part(args: argparse.Namespace, microsat: Path, plain: Path) -> None:
    repeats = 1 if args.quick else args.repeats
    seconds = args.node_seconds or (2.0 if args.quick else 30.0)
    cpu: dict[str, list[float]] = {"devices (microsat.yaml)": [],
                                   "no devices (attitude_sim.yaml)": []}
    for _ in range(repeats):
        for name, params in zip(cpu, (microsat, plain), strict=True):
            cpu[name].append(node_cpu(params, seconds))
    med = {k: statistics.median(v) for k, v in cpu.items()}
    print(f"node (master, factor 0, fast path, nobody subscribed), {seconds:g} s simulated, "
          f"{repeats} repeat(s)")
    print("| case | median node CPU [s per simulated s] | runs |")
    print("|---|---|---|")
    for k, v in cpu.items():
        print(f"| {k} | {med[k]:.4f} | {', '.join(f'{x:.4f}' for x in v)} |")
    ratio = med["devices (microsat.yaml)"] / med["no devices (attitude_sim.yaml)"]
    print(f"node CPU devices / no devices: {ratio:.2f} (target ≤ 1.5: "
          f"{'met' if ratio <= 1.5 else 'missed'})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="20 s simulated, one repeat")
    ap.add_argument("--duration", type=int, help="simulated seconds (default 3600)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--before", default=BEFORE,
                    help="commit whose propagate is 'before' ('' for none)")
    ap.add_argument("--node", action="store_true", help="also part b: node CPU per "
                    "simulated second")
    ap.add_argument("--node-only", action="store_true", help="only part b")
    ap.add_argument("--node-seconds", type=float, help="simulated s per node run "
                    "(default 30, --quick 2)")
    ap.add_argument("--role", choices=["node"], help=argparse.SUPPRESS)
    ap.add_argument("--params", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == "node":
        return run_node_cpu(args.params, args.node_seconds)
    duration = args.duration or (20 if args.quick else 3600)
    repeats = 1 if args.quick else args.repeats
    microsat, plain = REPO / "config" / "microsat.yaml", REPO / "config" / "attitude_sim.yaml"
    if args.node_only:
        node_part(args, microsat, plain)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        wheels, torques = write_schedule(folder, True, duration), write_schedule(folder, False,
                                                                                 duration)
        tree = before_tree(args.before, folder) if args.before else None
        cases = [("devices (microsat.yaml)", [str(PROPAGATE)], microsat, wheels, None),
                 ("no devices (attitude_sim.yaml)", [str(PROPAGATE)], plain, torques, None)]
        if tree is not None:
            env = {**os.environ, "PYTHONPATH": str(tree)}
            cases.append((f"no devices, before ({args.before})",
                          [sys.executable, "-m", "sdf_rotation_ros.tools.propagate"], plain,
                          torques, env))
        rates: dict[str, list[float]] = {name: [] for name, *_ in cases}
        for _ in range(repeats):  # interleaved: a load change hits every case alike
            for name, argv0, params, sched, env in cases:
                rates[name].append(end_to_end(argv0, folder, params, sched, duration, env))
    med = {name: statistics.median(r) for name, r in rates.items()}
    print(f"propagate end to end, {duration} s simulated at 1 kHz, every output into an MCAP "
          f"bag, a command a second; {repeats} repeat(s), interleaved")
    print("| case | median [steps/s] | runs |")
    print("|---|---|---|")
    for name, r in rates.items():
        print(f"| {name} | {med[name]:,.0f} | {', '.join(f'{x:,.0f}' for x in r)} |")
    dev, plain_rate = med[cases[0][0]], med[cases[1][0]]
    print(f"devices / no devices: {dev / plain_rate:.2f}")
    print(f"target ≥ {TARGET_DEVICES:,} steps/s with all devices: "
          f"{'met' if dev >= TARGET_DEVICES else 'missed'}")
    if tree is not None:
        before = med[cases[2][0]]
        change = plain_rate / before - 1
        print(f"no devices against before: {change:+.1%} (target: within "
              f"{TARGET_NO_DEVICES_LOSS:.0%}): "
              f"{'met' if change >= -TARGET_NO_DEVICES_LOSS else 'missed'}")
    if args.node:
        node_part(args, microsat, plain)
    return 0


if __name__ == "__main__":
    sys.exit(main())
