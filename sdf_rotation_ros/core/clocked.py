"""Fixed-rate simulation locked to a clock: physics steps and publications on one grid.

Physics step ``j`` covers ``[epoch + j·dt, epoch + (j+1)·dt)``; publication ``k`` carries
the state after ``k·steps_per_publish`` steps, stamped ``epoch + k·publish_period``. Every
call to :meth:`ClockedSimulation.advance` runs all steps and publications that the clock
says are due, so a late call catches up and simulation time never drifts from the clock.
Beyond ``max_catch_up_ns`` behind (a suspended process, a stalled machine) the grid
moves forward instead, by whole publication periods; each such slip is counted.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import quaternion as quat
from .commands import WrenchCommands
from .propagator import Propagator
from .wrench import Wrench


@dataclass(frozen=True)
class Sample:
    """State to publish: stamp [ns on the clock], ``q_NB`` (w,x,y,z), ``omega_B`` [rad/s]."""

    stamp_ns: int
    q_NB: quat.Quat
    omega_B: quat.Vec3
    wrench: Wrench


class ClockedSimulation:
    """Propagator + held commands stepped on a fixed grid of the caller's clock."""

    def __init__(
        self,
        propagator: Propagator,
        commands: WrenchCommands,
        step_ns: int,
        steps_per_publish: int,
        epoch_ns: int,
        max_catch_up_ns: int,
    ) -> None:
        if step_ns <= 0 or steps_per_publish < 1:
            raise ValueError("step_ns must be > 0 and steps_per_publish >= 1")
        self.propagator = propagator
        self.commands = commands
        self.step_ns = int(step_ns)
        self.steps_per_publish = int(steps_per_publish)
        self.publish_ns = self.step_ns * self.steps_per_publish
        self.epoch_ns = int(epoch_ns)
        self.max_catch_up_ns = int(max_catch_up_ns)
        self.paused = False
        self.next_publish = 0  # index k of the next publication
        self.next_step = 0  # index j of the next physics step
        # counters for diagnostics
        self.late_calls = 0  # calls that found more than one publication due
        self.caught_up = 0  # publications emitted beyond the first of their call
        self.slips = 0  # times the grid moved forward instead of catching up
        self.slipped_ns = 0

    def advance(self, now_ns: int) -> list[Sample]:
        """Step and collect every publication due at ``now_ns`` (oldest first)."""
        due = (now_ns - self.epoch_ns) // self.publish_ns  # last publication index due
        if due < self.next_publish:
            return []
        behind_ns = (due - self.next_publish) * self.publish_ns
        if behind_ns > self.max_catch_up_ns:
            skip = (behind_ns - self.max_catch_up_ns + self.publish_ns - 1) // self.publish_ns
            self.epoch_ns += skip * self.publish_ns
            self.slips += 1
            self.slipped_ns += skip * self.publish_ns
            due -= skip
        n_due = due - self.next_publish + 1
        if n_due > 1:
            self.late_calls += 1
            self.caught_up += n_due - 1
        samples = []
        for k in range(self.next_publish, due + 1):
            self._run_steps_until(k * self.steps_per_publish)
            q, w = self.propagator.state
            samples.append(Sample(self.epoch_ns + k * self.publish_ns, q, w, self.commands.net))
        self.next_publish = due + 1
        return samples

    def _run_steps_until(self, j_end: int) -> None:
        """Physics steps ``next_step … j_end-1``, applying commands at their step."""
        j = self.next_step
        prop = self.propagator
        cmds = self.commands
        while j < j_end:
            t_ns = self.epoch_ns + j * self.step_ns
            if cmds.update(t_ns):
                prop.set_torque(cmds.net.torque_B)
            # run in one burst up to the step at which the next command or timeout falls
            event = cmds.next_event_ns()
            n = min(j_end, -((self.epoch_ns - event) // self.step_ns)) - j  # ceil division
            n = max(n, 1)
            if not self.paused:
                prop.step(n)
            j += n
        self.next_step = j

    def reset(self) -> None:
        """Initial state and no held commands; the grid and the counters go on."""
        self.propagator.reset()
        self.commands.clear()
