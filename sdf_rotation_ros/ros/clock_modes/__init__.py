"""Clock modes of the node: what drives the :class:`~sdf_rotation_ros.simulator.Simulator`.

One module per mode, each a class with the same small interface (:class:`ClockMode`):

- ``realtime`` (:mod:`.realtime`): the system clock; a timer at the publish rate.
- ``sim_time`` (:mod:`.sim_time`): follows ``/clock`` from another time master.
- ``master`` (:mod:`.master`): this node is the time master, publishes ``/clock``, runs at
  ``real_time_factor`` and can be stepped through the ROS 2 Simulation Interfaces.
"""

from __future__ import annotations

from .base import ClockMode, HeldStateControls, ModeHost

__all__ = ["ClockMode", "HeldStateControls", "ModeHost", "make_clock"]


def make_clock(mode: str, host: ModeHost) -> ClockMode:
    """The clock mode called ``mode``, started on ``host``."""
    if mode == "realtime":
        from .realtime import RealtimeClock

        return RealtimeClock(host)
    if mode == "sim_time":
        from .sim_time import SimTimeFollower

        return SimTimeFollower(host)
    if mode == "master":
        from .master import ClockMaster

        return ClockMaster(host)
    raise ValueError(f"unknown clock mode {mode!r}")
