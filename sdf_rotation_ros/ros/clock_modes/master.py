"""``clock_mode: master``: this node is the time master and publishes ``/clock``.

Simulation time starts at ``start_time`` and runs at ``real_time_factor`` simulated seconds
per wall-clock second (``0``: as fast as the machine allows), or is stepped while paused.
At the start and at each reset the state at ``start_time`` (publication 0) is published
at once, before its ``/clock``; from any time ``t`` reached, ``N`` steps then publish
exactly the publications in ``(t, t + N dt]``.
``/clock`` (rosgraph_msgs/Clock) is published with every publication, or, with
``clock_rate``, at the physics steps on its own grid of simulation time (``1 / clock_rate``
apart from ``start_time``); also after every step request, and at 10 Hz of wall time,
unchanged, while paused. Its stamps are simulation time; a ``/clock`` follows the pose and
twist of the same time. Below the publish rate, followers see time advance in coarser steps
than the stamps, and playing, ``/clock`` may be up to ``1 / clock_rate`` behind the last
stamp; at factor 0 this is the way to spend less on ``/clock`` (each one costs the node
about as much as a pose). Paused means the simulation clock stands still (no
``/clock``, no publications) until it plays again or is stepped. ``~/reset`` is a full
reset: initial state, no commands, time back to ``start_time`` (a backwards ``/clock`` jump
for the nodes that follow it). Commands take the simulation time reached as receipt time:
one received between two steps acts from the next step.

The ROS 2 Simulation Interfaces (stepping, state, entity state) are served by
:mod:`..sim_control` on top of this class.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ...config import ConfigError
from .. import messages
from ..outputs import quiet_publisher

if TYPE_CHECKING:
    from ...config import SimConfig
    from ...simulator import Sample
    from .base import ModeHost

CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
MIN_TIMER_S = 0.001  # faster factors run several publications per tick
# Slower factors tick at least this often: each tick computes its target from the wall
# clock, so a shorter period costs a wake-up, while the publish period / factor of a
# tiny factor (1e-12: 1e10 s) overflows the timer's int64 nanoseconds.
MAX_TIMER_S = 0.1
FAST_BUDGET_S = 0.002  # factor 0: wall time per callback before the executor is served
PAUSED_CLOCK_PERIOD_S = 0.1  # /clock, unchanged, while paused (for late joiners)


def tick_period_s(publish_ns: int, factor: float) -> float:
    """Period [s of wall time] of the playing tick at ``factor``: one publish period of
    simulation time, within [MIN_TIMER_S, MAX_TIMER_S]; 0 (always ready) at factor 0."""
    if factor == 0.0:
        return 0.0
    publish_s = publish_ns * 1e-9
    if factor * MAX_TIMER_S <= publish_s:  # also a subnormal factor, whose quotient is inf
        return MAX_TIMER_S
    return max(MIN_TIMER_S, publish_s / factor)


class ClockMaster:
    """Runs simulation time itself, publishes it on ``/clock``."""

    def __init__(self, host: ModeHost) -> None:
        self.host = host
        self.node = node = host.node
        cfg = host.config
        self.sim = host.sim
        self.sim.start(cfg.start_time_ns)
        self._clock_pub = quiet_publisher(node, Clock, "/clock", CLOCK_QOS)
        self._clock = Clock()
        self._last_clock_ns: int | None = None
        self.playing = not cfg.start_paused
        self.factor = cfg.real_time_factor
        self.lag_resets = 0  # times the machine fell behind the factor by > max_catch_up
        self._timer = None
        self._anchor()
        self._rtf_mark = (time.monotonic(), self.sim.time_ns)
        self.achieved_factor = 0.0
        self.control = None
        self._publish_start()
        self._start_timer()
        # While paused the time stands still, but late joiners still learn what it is.
        node.create_timer(PAUSED_CLOCK_PERIOD_S, self._on_paused_tick,
                          clock=RosClock(clock_type=ClockType.STEADY_TIME))
        try:
            from ..sim_control import SimulationControl
        except ImportError as exc:
            raise ConfigError(
                f"clock_mode 'master' serves the ROS 2 Simulation Interfaces, which are not "
                f"installed ({exc}); scripts/setup_env.sh builds them, a ROS install gets "
                "ros-jazzy-simulation-interfaces") from None
        self.control = SimulationControl(host, self)

    # -- time --------------------------------------------------------------------------
    def now_ns(self) -> int:
        return self.sim.time_ns

    def _anchor(self) -> None:
        self._wall0 = time.monotonic()
        self._sim0 = self.sim.time_ns

    def _start_timer(self) -> None:
        if self._timer is not None:
            self.node.destroy_timer(self._timer)
        self._timer = self.node.create_timer(tick_period_s(self.sim.publish_ns,
                                                           self.factor), self._on_tick)
        if not self.playing:
            self._timer.cancel()

    def _on_paused_tick(self) -> None:
        # a running step request publishes /clock itself, on its grid
        if not self.playing and not (self.control and self.control.busy):
            self._publish_clock(self.sim.time_ns, again=True)

    def _on_tick(self) -> None:
        if not self.playing:
            return
        sim = self.sim
        if self.factor == 0.0:
            end = time.monotonic() + FAST_BUDGET_S
            while time.monotonic() < end:
                self.run_steps(sim.steps_per_publish, final_clock=False)
            return
        target = self._sim0 + round(self.factor * (time.monotonic() - self._wall0) * 1e9)
        # Behind by more than max_catch_up past the next publication (as in realtime mode,
        # core/clocked.py): too slow for the factor: give up the debt, keep the pace. Counted
        # from the time reached instead, a publish period longer than max_catch_up (1 Hz
        # against 0.5 s) pinned the target short of the next publication for ever.
        allowed_ns = sim.publish_ns + sim.max_catch_up_ns
        if target - sim.time_ns > allowed_ns:
            self.lag_resets += 1
            self._sim0 = target = sim.time_ns + allowed_ns
            self._wall0 = time.monotonic()
        j_target = (target - sim.epoch_ns) // sim.publish_ns * sim.steps_per_publish
        if j_target > sim.step_index:
            self.run_steps(j_target - sim.step_index, final_clock=False)

    def run_steps(self, n: int, final_clock: bool = True) -> list[Sample]:
        """``n`` physics steps; publishes what falls due, and ``/clock`` at each step on its
        grid (every ``clock_steps`` steps from the epoch) and, with ``final_clock``, at the
        time reached."""
        sim = self.sim
        every = self.host.config.clock_steps
        j_end = sim.step_index + n
        samples: list[Sample] = []
        self.host.buses.poll(sim.time_ns)  # what a bus received acts from this step on
        while True:
            # up to the next /clock (pose and twist of a time go out before its /clock)
            j = min(j_end, (sim.step_index // every + 1) * every)
            out = sim.step(j - sim.step_index)
            if out:
                self.host.sink.emit(out)
                samples += out
            if sim.step_index % every == 0:
                self._publish_clock(sim.time_ns)
            if sim.step_index >= j_end:
                break
        if final_clock:
            self._publish_clock(self.sim.time_ns)
        return samples

    def publish_clock_now(self) -> None:
        """``/clock`` at the time reached (unless it went out already)."""
        self._publish_clock(self.sim.time_ns)

    def _publish_clock(self, t_ns: int, again: bool = False) -> None:
        """``/clock`` at ``t_ns``; a time already published only with ``again``."""
        if t_ns == self._last_clock_ns and not again:
            return
        self._last_clock_ns = t_ns
        messages.set_stamp(self._clock.clock, t_ns)
        self._clock_pub.publish(self._clock)

    # -- control -----------------------------------------------------------------------
    def play(self, on: bool) -> None:
        """Let simulation time run (at the factor) or stand still; playing interrupts a
        running step request."""
        if on and self.control is not None:
            self.control.interrupt("playing")
        if on and not self.playing:
            self._anchor()
            self._timer.reset()
        elif not on and self.playing:
            # Paused, the tick timer would only wake the executor for nothing; at factor 0
            # (period 0, always ready) it would spin a core and slow every service call.
            self._timer.cancel()
        self.playing = on

    def _publish_start(self) -> None:
        """The state at the grid's first time (publication 0), then ``/clock`` at it: so
        that ``N`` steps from any time ``t`` publish exactly the publications in
        ``(t, t + N dt]``."""
        out = self.sim.step(0)
        if out:
            self.host.sink.emit(out)
        self._publish_clock(self.sim.time_ns, again=True)

    def reset(self, keep_state: bool = False) -> str:
        """Time back to ``start_time``, commands dropped, the initial state (or, with
        ``keep_state``, the state reached); publishes that state and ``/clock``. Interrupts
        a running step request (``~/reset`` must always work)."""
        if self.control is not None:
            self.control.interrupt("a reset")
        self.sim.reset(epoch_ns=self.host.config.start_time_ns, keep_state=keep_state)
        self._anchor()
        self._publish_start()
        return (f"simulation reset: initial attitude and rate, no commands, time back to "
                f"{self.sim.time_ns / 1e9:.9f} s")

    def pause(self, on: bool) -> str:
        self.play(not on)
        return ("paused: simulation time stands still" if on
                else f"playing at real_time_factor {self.factor:g}")

    def apply_config(self, config: SimConfig) -> None:
        if config.real_time_factor != self.factor:
            self.factor = config.real_time_factor
            self._anchor()
            self._start_timer()

    def diagnostics(self) -> dict[str, Any]:
        wall, sim_ns = time.monotonic(), self.sim.time_ns
        w0, s0 = self._rtf_mark
        if wall > w0:
            self.achieved_factor = (sim_ns - s0) * 1e-9 / (wall - w0)
        self._rtf_mark = (wall, sim_ns)
        return {"playing": self.playing, "real_time_factor": self.factor,
                "achieved_real_time_factor": f"{self.achieved_factor:.3f}",
                "lag_resets": self.lag_resets,
                "rejected_sim_requests": self.control.rejected if self.control else 0}
