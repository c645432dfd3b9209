"""A ROS domain id of a benchmark's own on a machine shared with other test runs (no rclpy)."""

from __future__ import annotations

from pathlib import Path


def free_domain(first: int) -> int:
    """The first ROS domain id from ``first`` on (10…99, wrapping) whose DDS ports nobody on
    this machine has bound (Fast DDS: UDP 7400 + 250·id + 0…249); ``first`` if all are.

    Other test runs here pick their domain from the same range (10 + pid % 90): a run that
    shared ours would answer our service calls and publish on our ``/clock``.
    """
    bound = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        bound.update(int(line.split()[1].rsplit(":", 1)[1], 16) for line in lines)
    for k in range(90):
        d = 10 + (first - 10 + k) % 90
        if not any(7400 + 250 * d <= port < 7650 + 250 * d for port in bound):
            return d
    return first
