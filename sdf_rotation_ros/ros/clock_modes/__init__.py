"""Clock modes of the node: what drives the :class:`~sdf_rotation_ros.simulator.Simulator`.

One module per mode, each a class with the same small interface (:class:`ClockMode`):

- ``realtime`` (:mod:`.realtime`): the system clock; a timer at the publish rate.
- ``sim_time`` (:mod:`.sim_time`): follows ``/clock`` from another time master.
- ``master`` (:mod:`.master`): this node is the time master, publishes ``/clock``, runs at
  ``real_time_factor`` and can be stepped through the ROS 2 Simulation Interfaces.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from ...config import SimConfig
    from ..attitude_sim import AttitudeSim


class ClockMode(Protocol):
    """What the node asks of its clock mode."""

    def now_ns(self) -> int:
        """Simulation time [ns] to give a command received now."""

    def reset(self) -> str:
        """Serve ``~/reset``; returns the reply text."""

    def pause(self, on: bool) -> str:
        """Serve ``~/pause``; returns the reply text."""

    def apply_config(self, config: SimConfig) -> None:
        """Take runtime-changed parameters."""

    def diagnostics(self) -> dict[str, Any]:
        """Mode-specific diagnostics values."""


class HeldStateControls:
    """``~/reset`` and ``~/pause`` of a mode whose clock cannot stop (realtime, sim_time):
    reset restores the initial state on the same grid; pause holds the state while the
    publications go on."""

    node: AttitudeSim

    def reset(self) -> str:
        self.node.sim.reset()
        return "state reset to the initial attitude and rate; held commands cleared"

    def pause(self, on: bool) -> str:
        self.node.sim.paused = on
        return "paused: state held, publications go on" if on else "running"

    def apply_config(self, config: SimConfig) -> None:
        pass


def make_clock(mode: str, node: AttitudeSim) -> ClockMode:
    """The clock mode called ``mode``, started on ``node``."""
    if mode == "realtime":
        from .realtime import RealtimeClock

        return RealtimeClock(node)
    if mode == "sim_time":
        from .sim_time import SimTimeFollower

        return SimTimeFollower(node)
    if mode == "master":
        from .master import ClockMaster

        return ClockMaster(node)
    raise ValueError(f"unknown clock mode {mode!r}")
