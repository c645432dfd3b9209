"""``clock_mode: sim_time``: follow ``/clock`` (rosgraph_msgs/Clock) from another master.

Sets ``use_sim_time`` on the node. The grid starts at the first ``/clock`` received; each
``/clock`` runs what has fallen due. A backwards jump resets the simulation to its initial
state on a new grid starting at the new time (logged, counted as ``clock_jumps_back``); a
forward jump beyond ``max_catch_up`` is one counted slip; a stopped clock publishes
nothing and holds the state. Commands take the latest ``/clock`` time as receipt time.

A ``/clock`` that is no time (negative, or ``nanosec`` of 1e9 or more) is refused, counted
(``rejected_clock``) and logged at most once a second; the state and grid go on from the
last good one. :class:`TimeSourceGuard` does the same for rclpy's own ``/clock``
subscription (``use_sim_time`` in any mode), whose ``Time.from_msg`` raised ValueError on a
negative time and ended the node.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from .. import messages
from .base import HeldStateControls

if TYPE_CHECKING:
    from rclpy.node import Node

    from ..outputs import Warn
    from .base import ModeHost

# Best effort takes /clock from any publisher (rclcpp's ClockQoS is best effort).
CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def refused_clock(warn: Warn, msg: Clock) -> bool:
    """Whether ``/clock`` message ``msg`` is no time to run on; if so it is logged with
    ``warn`` (at most once a second)."""
    why = messages.time_error(msg.clock)
    if why is not None:
        warn("rejected_clock", f"/clock refused: {why}; it is no time to run "
                            "on, the simulation goes on from the last good /clock")
    return why is not None


class TimeSourceGuard:
    """rclpy's TimeSource (``use_sim_time``) behind :func:`refused_clock`: its ``/clock``
    callback, present or future, sees only good times. ``counting``: count the refused ones
    here (not in ``sim_time`` mode, where the follower, with the deeper queue, counts)."""

    def __init__(self, node: Node, warn: Warn, counting: bool) -> None:
        self.node = node
        self.counting = counting
        self.rejected = 0
        source = node._time_source
        take = source.clock_callback

        def guarded(msg: Clock) -> None:
            if refused_clock(warn, msg):
                self.rejected += self.counting
                return
            take(msg)

        source.clock_callback = guarded  # for a subscription made later
        if source._clock_sub is not None:  # use_sim_time set at start-up: made already
            source._clock_sub.callback = guarded

    def diagnostics(self) -> dict[str, Any]:
        return {"rejected_clock": self.rejected} if self.counting else {}


class SimTimeFollower(HeldStateControls):
    """Drives the simulator from ``/clock`` messages."""

    def __init__(self, host: ModeHost) -> None:
        self.host = host
        self.node = node = host.node
        node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        self.last_ns: int | None = None
        self.jumps_back = 0
        self.rejected = 0
        node.create_subscription(Clock, "/clock", self._on_clock, CLOCK_QOS)

    def now_ns(self) -> int:
        return self.last_ns if self.last_ns is not None else self.host.sim.time_ns

    def _on_clock(self, msg: Clock) -> None:
        if refused_clock(self.host.warn, msg):
            self.rejected += 1
            return
        t_ns = messages.stamp_to_ns(msg.clock)
        sim = self.host.sim
        if self.last_ns is None:
            sim.start(t_ns)
            self.node.get_logger().info(f"/clock started at {t_ns / 1e9:.9f} s: grid starts there")
        elif t_ns < self.last_ns:
            self.jumps_back += 1
            sim.reset(epoch_ns=t_ns)
            self.node.get_logger().warn(
                f"/clock jumped back from {self.last_ns / 1e9:.9f} s to {t_ns / 1e9:.9f} s: "
                "simulation reset to the initial state on a new grid")
        self.last_ns = t_ns
        self.host.buses.poll(sim.time_ns)
        self.host.sink.emit(sim.advance_to(t_ns))

    def diagnostics(self) -> dict[str, Any]:
        last = "none yet" if self.last_ns is None else f"{self.last_ns / 1e9:.9f}"
        return {"last_clock_s": last, "clock_jumps_back": self.jumps_back,
                "rejected_clock": self.rejected}
