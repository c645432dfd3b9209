"""cProfile summaries shared by the benchmark scripts."""

from __future__ import annotations

import pstats


def self_time_by_module(stats: pstats.Stats) -> tuple[dict[str, float], float]:
    """Self time [s] per module (this package's files by their path in it, a library by
    its top-level name, C built-ins together) and the total."""
    by_module: dict[str, float] = {}
    total = 0.0
    for (file, _line, _fn), (_cc, _nc, tt, _ct, _callers) in stats.stats.items():
        total += tt
        key = file
        if "sdf_rotation_ros" in file:
            key = "sdf_rotation_ros/" + file.split("sdf_rotation_ros/")[-1]
        elif "site-packages" in file:
            key = file.split("site-packages/")[-1].split("/")[0]
        elif file == "~":
            key = "built-ins (struct.pack, marshal, …)"
        by_module[key] = by_module.get(key, 0.0) + tt
    return by_module, total


def print_module_table(by_module: dict[str, float], total: float, rows: int) -> None:
    """The ``rows`` largest modules as a Markdown table."""
    print("| module | self time [s] | share |")
    print("|---|---|---|")
    for key, tt in sorted(by_module.items(), key=lambda kv: -kv[1])[:rows]:
        print(f"| {key} | {tt:.2f} | {tt / total:.0%} |")
