"""Cost of writing state messages into a bag: BagWriter against rosbags' own writer.

    .venv/bin/python bench/bag_write.py [--quick] [--messages N] [--runs R]

Per run, N messages into a fresh bag (the time includes closing it): BagWriter.write_pose
(CDR packed by bags.cdr, MCAP by the mcap library), BagWriter.write_raw of ready CDR, and as
the baseline rosbags' Writer (MCAP storage) with rosbags' CDR serializer building a
PoseStamped. Prints the median µs per message over the runs. No ROS is started.
"""

from __future__ import annotations

import argparse
import math
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from sdf_rotation_ros import bags

STAMP0 = 1_700_000_000 * 10**9
PERIOD = 10_000_000


def quats(n: int) -> list[tuple[float, float, float, float]]:
    return [(0.0, 0.0, math.sin(1e-3 * k), math.cos(1e-3 * k)) for k in range(n)]


def run_write_pose(path: Path, q: list) -> float:
    t0 = time.perf_counter()
    with bags.BagWriter(path) as w:
        write_pose = w.write_pose
        for k, qk in enumerate(q):
            write_pose("pose", STAMP0 + k * PERIOD, "inertial", qk)
    return time.perf_counter() - t0


def run_write_raw(path: Path, q: list) -> float:
    data = [bags.state_cdr("pose", STAMP0 + k * PERIOD, "inertial", (0.0, 0.0, 0.0, *qk))
            for k, qk in enumerate(q)]
    t0 = time.perf_counter()
    with bags.BagWriter(path) as w:
        w.add_topic("pose", bags.POSE_STAMPED)
        write_raw = w.write_raw
        for k, d in enumerate(data):
            write_raw("pose", STAMP0 + k * PERIOD, d)
    return time.perf_counter() - t0


def run_rosbags(path: Path, q: list) -> float:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    t0 = time.perf_counter()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/pose", bags.POSE_STAMPED, typestore=store)
        for k, (x, y, z, w) in enumerate(q):
            stamp = STAMP0 + k * PERIOD
            msg = T[bags.POSE_STAMPED](
                T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](*divmod(stamp, 10**9)),
                                         "inertial"),
                T["geometry_msgs/msg/Pose"](T["geometry_msgs/msg/Point"](0.0, 0.0, 0.0),
                                            T["geometry_msgs/msg/Quaternion"](x, y, z, w)))
            writer.write(conn, stamp, store.serialize_cdr(msg, bags.POSE_STAMPED))
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 000 messages, 3 runs")
    ap.add_argument("--messages", type=int, default=100_000)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    n, runs = (10_000, 3) if args.quick else (args.messages, args.runs)
    q = quats(n)
    cases = {"BagWriter.write_pose": run_write_pose, "BagWriter.write_raw": run_write_raw,
             "rosbags Writer + serialize_cdr (baseline)": run_rosbags}
    times: dict[str, list[float]] = {name: [] for name in cases}
    tmp = Path(tempfile.mkdtemp(prefix="bag_write_"))
    try:
        for r in range(runs):  # alternate the cases so machine noise hits all alike
            for name, fn in cases.items():
                path = tmp / f"b{r}_{len(times[name])}"
                times[name].append(fn(path, q) / n * 1e6)
                shutil.rmtree(path)
        check = tmp / "check"
        run_write_pose(check, q[:3])
        got = [m.msg.pose.orientation.z for m in bags.read_messages(check)]
        assert got == [qk[2] for qk in q[:3]], got
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{n} PoseStamped per run, {runs} runs, µs per message (median [min … max]):")
    for name, ts in times.items():
        print(f"  {name:44s} {statistics.median(ts):6.2f}  [{min(ts):.2f} … {max(ts):.2f}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
