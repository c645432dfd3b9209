"""The ROS-free Simulator as the core tests build it: defaults, overrides, a grid start."""

from __future__ import annotations

from typing import Any

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.simulator import Simulator


def make_simulator(epoch_ns: int, **overrides: Any) -> Simulator:
    """A Simulator on the built-in defaults with ``overrides``, its grid starting at
    ``epoch_ns``."""
    values = default_values()
    values.update(overrides)
    sim = Simulator(build_config(values))
    sim.start(epoch_ns)
    return sim
