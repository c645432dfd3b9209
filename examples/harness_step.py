"""Step ``attitude_sim`` from a test harness: a 0.5 s yaw burn, exact to the step.

Start the simulator paused, as its master clock, with stamped commands::

    scripts/run_sim.sh -p clock_mode:=master -p start_paused:=true -p command_timing:=stamp
    # or: ros2 run sdf_rotation_ros attitude_sim --ros-args \\
    #         --params-file config/attitude_sim.yaml \\
    #         -p clock_mode:=master -p start_paused:=true -p command_timing:=stamp

then, from the repository root (``python3`` instead of ``.venv/bin/python`` in a sourced
ROS install)::

    .venv/bin/python examples/harness_step.py              # ROS_DOMAIN_ID 42 unless set
    .venv/bin/python examples/harness_step.py --start-node # starts the node itself

It prints the body rate after each phase and the calls per second of the stepping loop.
"""

from __future__ import annotations

import os

# DDS on this machine only, in the simulator's domain: before rclpy is imported.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", "42")  # scripts/run_sim.sh's default

import argparse
import signal
import subprocess
import sys
import time

import rclpy

from sdf_rotation_ros.ros.harness import Harness, HarnessError, attitude_sim_executable


def start_node() -> subprocess.Popen:
    """``attitude_sim`` (this virtual environment's or the ROS install's): master, paused,
    stamped commands."""
    return subprocess.Popen([attitude_sim_executable(), "--ros-args", "-p", "clock_mode:=master",
                             "-p", "start_paused:=true", "-p", "command_timing:=stamp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)


def run(sim_name: str) -> None:
    with Harness(sim_name) as sim:          # services and topics matched, paused
        sim.reset()                          # initial state, t = start_time
        print(f"t = {sim.time_ns / 1e9:.3f} s, physics step {sim.step_ns / 1e6:g} ms")
        # a 1 N thrust at the +x face's yaw thruster (0.5 N m about +z) from the next step
        sim.command(force=(1.0, 0.0, 0.0), frame_id="thruster_yaw_pos")
        states = sim.step(500)               # 0.5 s: the 50 states published in it
        sim.command(force=(0.0, 0.0, 0.0), frame_id="thruster_yaw_pos")  # off, at 0.5 s
        w = states[-1].omega_B
        print(f"after the burn: t = {states[-1].stamp_ns / 1e9:.3f} s, "
              f"omega_B = [{w[0]:.6f}, {w[1]:.6f}, {w[2]:.6f}] rad/s")
        n, t0 = 1000, time.perf_counter()
        for _ in range(n):                   # coast, one publish period per call
            state = sim.step(10)[-1]
        rate = n / (time.perf_counter() - t0)
        w = state.omega_B
        print(f"after coasting: t = {state.stamp_ns / 1e9:.3f} s, "
              f"omega_B = [{w[0]:.6f}, {w[1]:.6f}, {w[2]:.6f}] rad/s "
              f"({rate:.0f} step calls/s)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sim", default="/attitude_sim", help="the node's full name")
    parser.add_argument("--start-node", action="store_true",
                        help="start attitude_sim (master, paused, stamp) for the example")
    args = parser.parse_args()
    node = start_node() if args.start_node else None
    rclpy.init()
    try:
        run(args.sim)
    except HarnessError as exc:
        print(f"harness_step: {exc}", file=sys.stderr)
        return 1
    finally:
        rclpy.try_shutdown()
        if node is not None:
            node.send_signal(signal.SIGINT)
            node.wait(10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
