"""Steps per second of the ROS-free Simulator with config/microsat.yaml's devices against
the same spacecraft with none, and with each group of devices alone, in the same run
(where the time of issue 12's device layer goes; bench/devices.py measures propagate end
to end). Best of 2 interleaved rounds of a median of 3.

    .venv/bin/python bench/sim_devices.py
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.simulator import Simulator

MICROSAT = Path(__file__).resolve().parents[1] / "config" / "microsat.yaml"
STEPS = 10_000


def _rate(values: dict) -> float:
    cfg = build_config(values)
    times = []
    for _ in range(3):
        sim = Simulator(cfg)
        sim.start(0)
        t0 = time.perf_counter()
        sim.step(STEPS)
        sim.take_readings()
        times.append(time.perf_counter() - t0)
    return STEPS / statistics.median(times)


def main() -> None:
    full = load_params_file(str(MICROSAT))
    none = {**full, "wheel_names": [], "imu_names": [], "star_tracker_names": [],
            "disturbance_torques": [], "orbit.radius": 0.0}
    cases = {
        "no devices (rigid-body fast path)": none,
        "all microsat devices": full,
        "wheels + gravity gradient only": {**full, "imu_names": [], "star_tracker_names": []},
        "IMU + star tracker only": {**full, "wheel_names": [], "disturbance_torques": []},
    }
    rates = {}
    for _ in range(2):  # interleaved, so a change of load hits every case alike
        for name, values in cases.items():
            rates[name] = max(rates.get(name, 0.0), _rate(values))
    base = rates["no devices (rigid-body fast path)"]
    print()
    for name, rate in rates.items():
        print(f"  {name:36s} {rate:9.0f} steps/s  ({base / rate:4.2f}x the time per step)")


if __name__ == "__main__":
    main()
