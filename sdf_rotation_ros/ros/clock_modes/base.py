"""What every clock mode shares: the host the node gives it (:class:`ModeHost`), the interface
the node asks of it (:class:`ClockMode`), and the ``~/reset``/``~/pause`` of a mode whose clock
cannot stop (:class:`HeldStateControls`). The mode modules import this, never the package."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from ...buses import BusSet

if TYPE_CHECKING:
    from rclpy.node import Node

    from ...config import SimConfig
    from ...simulator import Simulator
    from ..outputs import OutputSink, Warn


@dataclass
class ModeHost:
    """What the node gives its clock mode: the rclpy node (timers, publishers, services,
    logger), the simulator to drive, the sink its outputs go to, the configuration in
    force (the node replaces it on a runtime change), a throttled warning and the buses
    (polled before every step, :mod:`sdf_rotation_ros.buses`). A mode never calls back into
    the node."""

    node: Node
    sim: Simulator
    sink: OutputSink
    config: SimConfig
    warn: Warn
    buses: BusSet = field(default_factory=BusSet)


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

    host: ModeHost

    def reset(self) -> str:
        self.host.sim.reset()
        return "state reset to the initial attitude and rate; held commands cleared"

    def pause(self, on: bool) -> str:
        self.host.sim.paused = on
        return "paused: state held, publications go on" if on else "running"

    def apply_config(self, config: SimConfig) -> None:
        pass
