"""Fixed-rate simulation on a grid of simulation time: physics steps and publications.

Physics step ``j`` covers ``[epoch + j·dt, epoch + (j+1)·dt)``; publication ``k`` carries
the state after ``k·steps_per_publish`` steps, stamped ``epoch + k·publish_period``.
Two ways to drive it:

- :meth:`ClockedSimulation.advance` locks the grid to a clock: it runs every step and
  publication the clock says is due, so a late call catches up and simulation time never
  drifts from the clock. Beyond ``max_catch_up_ns`` behind (a suspended process, a stalled
  machine) the grid moves forward instead, by whole publication periods; each such slip is
  counted. At most ``max_burst`` publications of one call are returned (the newest); the
  others are counted as dropped.
- :meth:`ClockedSimulation.step` runs a given number of physics steps (lockstep), returning
  every publication that falls due.

A step that would leave the state envelope (see :class:`~.propagator.Propagator`) is not
taken: :attr:`ClockedSimulation.fault` says why, and integration stays stopped at the last
good state (publications go on with it) until :meth:`reset` or :meth:`set_state`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from . import quaternion as quat
from .commands import WrenchCommands
from .propagator import Propagator
from .wrench import Wrench, WrenchError


@dataclass(frozen=True)
class WheelsSample:
    """The reaction wheels at a publication, in ``wheel_names`` order: angle [rad] and
    speed [rad/s] relative to the body, and the motor torque [N m] applied (after the
    limits) in the step that ended at the stamp."""

    angle_rad: tuple[float, ...]
    speed_rad_s: tuple[float, ...]
    torque_Nm: tuple[float, ...]


@dataclass(frozen=True)
class MagnetorquersSample:
    """The magnetorquers at a publication, in ``magnetorquer_names`` order: the dipole
    [A m²] applied (the held command after clipping to ``max_dipole``) in the step that
    ended at the stamp."""

    dipole_Am2: tuple[float, ...]


@dataclass(frozen=True)
class Sample:
    """State to publish: stamp [ns of simulation time], ``q_NB`` (w,x,y,z), ``omega_B``
    [rad/s], and the net wrench acting during the step that ended at the stamp; with
    wheels their state, with an orbit ``q_LB`` (body → LVLH, w,x,y,z), with
    magnetorquers their applied dipoles."""

    stamp_ns: int
    q_NB: quat.Quat
    omega_B: quat.Vec3
    wrench: Wrench
    wheels: WheelsSample | None = None
    q_LB: quat.Quat | None = None
    magnetorquers: MagnetorquersSample | None = None


class Devices(Protocol):
    """What :class:`ClockedSimulation` asks of the devices (wheel commands, sensors on
    their grids, the extra publication fields); see ``models/devices.py``."""

    def update(self, t_ns: int) -> None: ...  # wheel commands due at t_ns act
    def next_event_ns(self) -> int: ...  # next wheel command or timeout
    def next_sample_step(self) -> int: ...  # grid step index of the next sensor sample
    def sample_due(self, j: int, t_ns: int) -> None: ...  # sensors due at step index j
    def extras(self) -> tuple[WheelsSample | None, quat.Quat | None,
                              MagnetorquersSample | None]: ...
    def restart(self, next_step: int, keep_commands: bool) -> None: ...
    # why the environment (a TLE orbit's SGP4) could not be evaluated, or None
    env_fault: str | None


class Events(Protocol):
    """A further source of events on the grid (the fault timeline, ``faults.py``): what
    is due at a step's start time acts from that step."""

    def update(self, t_ns: int) -> None: ...
    def next_event_ns(self) -> int: ...


class ClockedSimulation:
    """Propagator + held commands stepped on a fixed grid of simulation time."""

    def __init__(
        self,
        propagator: Propagator,
        commands: WrenchCommands,
        step_ns: int,
        steps_per_publish: int,
        epoch_ns: int,
        max_catch_up_ns: int,
        max_burst: int | None = None,
        devices: Devices | None = None,
        events: Events | None = None,
    ) -> None:
        if step_ns <= 0 or steps_per_publish < 1:
            raise ValueError("step_ns must be > 0 and steps_per_publish >= 1")
        self.propagator = propagator
        self.commands = commands
        self.step_ns = int(step_ns)
        self.steps_per_publish = int(steps_per_publish)
        self.publish_ns = self.step_ns * self.steps_per_publish
        self.max_catch_up_ns = int(max_catch_up_ns)
        self.max_burst = max_burst
        self.devices = devices
        self.events = events
        self.paused = False
        self.fault: str | None = None
        # (t_ns, net wrench) each time the net wrench changes, when record_wrench is set
        self.record_wrench = False
        self.wrench_changes: list[tuple[int, Wrench]] = []
        # counters for diagnostics
        self.late_calls = 0  # calls that found more than one publication due
        self.caught_up = 0  # publications emitted beyond the first of their call
        self.dropped = 0  # publications of a catch-up burst beyond max_burst, not returned
        self.slips = 0  # times the grid moved forward instead of catching up
        self.slipped_ns = 0
        self.restart(epoch_ns)

    @property
    def time_ns(self) -> int:
        """Simulation time reached: the start of the next physics step [ns]."""
        return self.epoch_ns + self.next_step * self.step_ns

    def restart(self, epoch_ns: int, keep_commands: bool = False) -> None:
        """A new grid from ``epoch_ns``: initial state, publication 0 next; commands are
        dropped unless ``keep_commands`` (those timed before the epoch act at step 0)."""
        self.epoch_ns = int(epoch_ns)
        self.next_publish = 0  # index k of the next publication
        self.next_step = 0  # index j of the next physics step
        if keep_commands:
            self.propagator.reset()
            self.fault = None
            if self.devices is not None:
                self.devices.restart(0, keep_commands=True)
        else:
            self.reset()
        if self.record_wrench:  # a new grid starts with the net wrench it has
            self.wrench_changes.append((self.epoch_ns, self.commands.net))

    def advance(self, now_ns: int) -> list[Sample]:
        """Step and collect every publication due at ``now_ns`` on the clock (oldest first)."""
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
        samples = self._run_to(due * self.steps_per_publish)
        if self.max_burst is not None and len(samples) > self.max_burst:
            self.dropped += len(samples) - self.max_burst
            samples = samples[-self.max_burst:]
        return samples

    def step(self, n: int) -> list[Sample]:
        """Run ``n`` physics steps (whatever the clock); every publication falling due."""
        if n < 0:
            raise ValueError(f"cannot step a negative number of steps ({n})")
        return self._run_to(self.next_step + n)

    def _run_to(self, j_target: int) -> list[Sample]:
        """Steps up to ``j_target`` (exclusive), with every publication at or before it."""
        samples = []
        spp = self.steps_per_publish
        while self.next_publish * spp <= j_target:
            k = self.next_publish
            if self.devices is None and self._run_publications(k, j_target, samples):
                continue
            self._run_steps_until(k * spp)
            q, w = self.propagator.state
            if self.devices is None:
                samples.append(Sample(self.epoch_ns + k * self.publish_ns, q, w,
                                      self.commands.net))
            else:
                samples.append(Sample(self.epoch_ns + k * self.publish_ns, q, w,
                                      self.commands.net, *self.devices.extras()))
                self._env_fault(self.epoch_ns + k * self.publish_ns)
            self.next_publish = k + 1
        self._run_steps_until(j_target)
        return samples

    def _run_steps_until(self, j_end: int) -> None:
        """Physics steps ``next_step … j_end-1``, applying commands at their step."""
        if self.devices is not None:
            self._run_device_steps_until(j_end)
            return
        j = self.next_step
        cmds, events = self.commands, self.events
        while j < j_end:
            t_ns = self.epoch_ns + j * self.step_ns
            if events is not None:
                events.update(t_ns)
            if cmds.update(t_ns):
                self._net_changed(t_ns)
            # run in one burst up to the step at which the next command or timeout falls
            event = cmds.next_event_ns()
            if events is not None:
                event = min(event, events.next_event_ns())
            n = min(j_end, -((self.epoch_ns - event) // self.step_ns)) - j  # ceil division
            n = max(n, 1)
            if not (self.paused or self.fault):
                self._burst(t_ns, n)
            j += n
        self.next_step = j

    def _run_publications(self, k: int, j_target: int, samples: list[Sample]) -> bool:
        """Without devices: publications ``k, k+1, …`` that end before the next command
        or event and at or before ``j_target``, in one compiled call (the propagator's
        ``step_runs``), appended to ``samples``; False (nothing done) when fewer than two
        qualify. The same steps and bits as :meth:`_run_steps_until` publication by
        publication: nothing acts at the publications between (no event falls there)."""
        spp, j = self.steps_per_publish, self.next_step
        step_runs = getattr(self.propagator, "step_runs", None)
        if step_runs is None or self.paused or self.fault or j != (k - 1) * spp:
            return False
        t_ns = self.epoch_ns + j * self.step_ns
        event = self.commands.next_event_ns()
        if self.events is not None:
            event = min(event, self.events.next_event_ns())
        if event <= t_ns:
            return False  # something acts at this step: the step-by-step path applies it
        j_event = -((self.epoch_ns - event) // self.step_ns)  # ceil: the event's step
        m = min(j_event, j_target) // spp - k + 1
        if m < 2:
            return False
        try:
            done, states = step_runs(m, spp)
        except (ArithmeticError, ValueError) as exc:
            self._stop(t_ns, f"numerical failure: {exc}")
            return False
        net, t0, dt = self.commands.net, self.epoch_ns + k * self.publish_ns, self.publish_ns
        samples += [Sample(t0 + i * dt, q, w, net) for i, (q, w) in enumerate(states)]
        taken = len(states)
        if done < m * spp:  # refused: its run's publication holds the last good state
            self._refused(t_ns + done * self.step_ns)
            q, w = self.propagator.state
            samples.append(Sample(self.epoch_ns + (k + taken) * self.publish_ns, q, w, net))
            taken += 1
        self.next_step = (k + taken - 1) * spp
        self.next_publish = k + taken
        return True

    def _run_device_steps_until(self, j_end: int) -> None:
        """As :meth:`_run_steps_until`, with wheel commands acting at their step and the
        sensors sampled at theirs (at step index j: the state after j steps, before the
        commands due at j act, so with the torques of the step that ended there)."""
        j = self.next_step
        cmds, dev, events = self.commands, self.devices, self.events
        assert dev is not None
        dev.sample_due(j, self.epoch_ns + j * self.step_ns)
        while j < j_end:
            t_ns = self.epoch_ns + j * self.step_ns
            if events is not None:
                events.update(t_ns)
            if cmds.update(t_ns):
                self._net_changed(t_ns)
            dev.update(t_ns)
            event = min(cmds.next_event_ns(), dev.next_event_ns())
            if events is not None:
                event = min(event, events.next_event_ns())
            n = min(j_end, -((self.epoch_ns - event) // self.step_ns), dev.next_sample_step()) - j
            n = max(n, 1)
            if not (self.paused or self.fault):
                self._burst(t_ns, n)
            j += n
            self.next_step = j
            dev.sample_due(j, self.epoch_ns + j * self.step_ns)
            self._env_fault(self.epoch_ns + j * self.step_ns)
        self.next_step = j

    def _env_fault(self, t_ns: int) -> None:
        """Stop integration if the devices could not evaluate the environment (a TLE's
        SGP4 failing during the run); the first such fault is kept."""
        why = self.devices.env_fault if self.devices is not None else None
        if why is not None and self.fault is None:
            self._stop(t_ns, why)

    def _net_changed(self, t_ns: int) -> None:
        """The net wrench changed at ``t_ns``: the propagator holds its torque from now."""
        cmds = self.commands
        try:
            self.propagator.set_torque(cmds.net.torque_B)
        except WrenchError as exc:  # the command envelope should make this impossible
            self._stop(t_ns, f"net torque unusable: {exc}")
        if self.record_wrench:
            self.wrench_changes.append((t_ns, cmds.net))

    def _burst(self, t_ns: int, n: int) -> None:
        """``n`` physics steps from ``t_ns``; a step the envelope refuses stops there."""
        prop = self.propagator
        try:
            done = prop.step(n)
        except (ArithmeticError, ValueError) as exc:
            done = -1
            self._stop(t_ns, f"numerical failure: {exc}")
        if 0 <= done < n:
            self._refused(t_ns + done * self.step_ns)

    def _refused(self, t_ns: int) -> None:
        """The envelope refused the step from ``t_ns``: stop there, saying why."""
        prop = self.propagator
        w = prop.refused_omega
        what = (f"|omega_B| would reach {w:.6g} rad/s, above max_angular_velocity "
                f"{prop.max_angular_velocity:g} rad/s" if math.isfinite(w)
                else "the state would become non-finite")
        self._stop(t_ns, what)

    def _stop(self, t_ns: int, what: str) -> None:
        self.fault = (f"{what} at t = {t_ns / 1e9:.9f} s: integration stopped at the last good "
                      "state")

    def set_state(self, q_NB: Sequence[float], omega_B: Sequence[float]) -> None:
        """Attitude (w, x, y, z) and ``omega_B`` [rad/s] from the next step on; clears a fault."""
        self.propagator.set_state(q_NB, omega_B)
        self.fault = None

    def reset(self) -> None:
        """Initial state and no held commands; the grid and the counters go on."""
        had = self.commands.net
        self.propagator.reset()
        self.commands.clear()
        self.fault = None
        if self.devices is not None:
            self.devices.restart(self.next_step, keep_commands=False)
        if self.record_wrench and had != self.commands.net:
            self.wrench_changes.append((self.time_ns, self.commands.net))
