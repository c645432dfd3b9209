"""``clock_mode: realtime``: the grid locked to the system clock (ROS time).

A timer at the publish rate runs whatever the clock says is due (catching up a late tick,
slipping whole periods beyond ``max_catch_up``). ``~/pause`` freezes the state while the
stamps go on; ``~/reset`` restores the initial state on the same grid.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .base import HeldStateControls

if TYPE_CHECKING:
    from .base import ModeHost


class RealtimeClock(HeldStateControls):
    """Drives the simulator from a timer on the node's clock."""

    def __init__(self, host: ModeHost) -> None:
        self.host = host
        self.node = host.node
        tick = self.node.create_timer(host.sim.publish_ns * 1e-9, self._on_tick)
        # The grid starts at the timer's first due time: every tick then finds exactly one
        # publication due, however it jitters (a timer never fires early).
        host.sim.start(self.now_ns() + tick.time_until_next_call())

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _on_tick(self) -> None:
        now = self.now_ns()
        self.host.buses.poll(now)
        self.host.sink.emit(self.host.sim.advance_to(now))

    def diagnostics(self) -> dict[str, Any]:
        return {}
