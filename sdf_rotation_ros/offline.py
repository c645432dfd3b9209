"""An offline run: a configuration for a given time, from a command schedule, through the
:class:`~sdf_rotation_ros.simulator.Simulator` the node drives (no ROS import).

:func:`check_schedule` reads a schedule file (:mod:`.schedule`) and checks each command as
the simulator will; :func:`run` propagates and summarises (:class:`Summary`: counts, final
state, invariant drift over torque-free spans). ``propagate`` (:mod:`.tools.propagate`) is
this with a command line, a bag reader and bag/CSV outputs; the Monte Carlo campaigns
(:mod:`.montecarlo`) run each draw through it.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol

from . import interrupts
from .config import SimConfig
from .core import quaternion as quat
from .core.wrench import Wrench
from .faults import FaultError, check
from .schedule import (
    Command,
    CommandTable,
    FaultCommand,
    MagnetorquerCommand,
    ScheduledFault,
    ScheduledMagnetorquerCommand,
    ScheduledWheelCommand,
    ScheduleError,
    WheelCommand,
    iter_schedule,
)
from .simulator import Simulator

CHUNK_PUBLICATIONS = 1000  # publications per burst between progress updates


class PropagateError(ValueError):
    """Bad input to an offline run (``propagate``, a campaign's run): one line; exit code
    2 in ``propagate``."""


class RunOutputs(Protocol):
    """Where :func:`run` hands what the live node would publish (``propagate``'s bag/CSV
    writer, a campaign's sampler)."""

    def samples(self, samples: list, t0_ns: int, readings: Sequence = ()) -> None:
        """The publications of one chunk (``t0_ns``: the run's start [ns]) and the sensor
        readings that fell in it."""

    def wrench(self, t_ns: int, w: Wrench) -> None:
        """The net wrench applied from ``t_ns`` [ns] on."""


@dataclass
class Summary:
    """What a run did: counts, times [s], final state, worst invariant drift."""

    steps: int = 0
    simulated_s: float = 0.0
    wall_s: float = 0.0
    publications: int = 0
    commands_accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    q_NB: quat.Quat = quat.IDENTITY
    omega_B: quat.Vec3 = (0.0, 0.0, 0.0)
    energy_drift: float = 0.0  # max relative change of kinetic energy over torque-free spans
    momentum_drift: float = 0.0  # same for |H|
    torque_free_s: float = 0.0
    fault: str | None = None
    wheels: bool = False  # configured: momentum drift is of R_NB H_B as a vector
    wheel_commands_accepted: int = 0
    magnetorquers: bool = False  # configured
    magnetorquer_commands_accepted: int = 0
    faults_set: int = 0  # fault changes the run applied (schedule fault rows)
    faults_active: dict[str, str] = field(default_factory=dict)  # device -> mode at the end

    def lines(self) -> list[str]:
        rtf = self.simulated_s / self.wall_s if self.wall_s > 0 else math.inf
        q = quat.to_xyzw(self.q_NB)
        out = [
            f"steps: {self.steps}  simulated: {self.simulated_s:.6f} s  wall: {self.wall_s:.3f} s"
            f"  real-time factor: {rtf:.1f}  ({self.steps / max(self.wall_s, 1e-9):.0f} steps/s)",
            f"publications: {self.publications}  commands accepted: {self.commands_accepted}"
            + (f"  wheel commands accepted: {self.wheel_commands_accepted}" if self.wheels
               else "")
            + (f"  magnetorquer commands accepted: {self.magnetorquer_commands_accepted}"
               if self.magnetorquers else "")
            + (f"  rejected: {self.rejected}" if self.rejected else ""),
            f"final q_NB (x, y, z, w): [{q[0]:+.12f}, {q[1]:+.12f}, {q[2]:+.12f}, {q[3]:+.12f}]",
            f"final omega_B [rad/s]: [{self.omega_B[0]:+.12e}, {self.omega_B[1]:+.12e}, "
            f"{self.omega_B[2]:+.12e}]",
            f"torque-free spans: {self.torque_free_s:.3f} s, max relative drift of energy "
            f"{self.energy_drift:.3e}, of |H| {self.momentum_drift:.3e}" if not self.wheels else
            f"torque-free spans: {self.torque_free_s:.3f} s, max relative drift of the total "
            f"angular momentum R_NB H_B (wheels included) {self.momentum_drift:.3e}",
        ]
        if self.faults_set:
            active = ", ".join(f"{d} {m}" for d, m in self.faults_active.items()) or "none"
            out.append(f"faults set: {self.faults_set}  active at the end: {active}")
        if self.fault:
            out.append(f"state envelope: {self.fault}")
        return out


DeviceCommand = WheelCommand | MagnetorquerCommand | FaultCommand


def check_schedule(config: SimConfig, path: str
                   ) -> tuple[CommandTable, list[DeviceCommand]]:
    """A schedule's wrench commands and its device commands (wheel, magnetorquer and the
    fault rows, interleaved in file order), each checked as the simulator will check it
    (frame or device names, finite, command envelope, the net over sources; a fault by
    ``faults.check``: device, mode, value length and range); the first it would reject is
    a :class:`PropagateError` naming the file and line.

    The verdict is the run's: the simulator bounds the net by each source's newest
    command, held or timed out, which depends on the order of the commands, not on time.
    """
    sim = Simulator(replace(config, command_timing="receipt"))  # stamps: the run's own
    table = CommandTable()
    wheels: list[DeviceCommand] = []
    try:
        for line, e in iter_schedule(path):
            if isinstance(e, ScheduledFault):
                try:
                    f = check(config, e.device, e.mode, e.value)
                except FaultError as exc:
                    raise PropagateError(f"{path}:{line}: {exc}") from None
                wheels.append(FaultCommand(e.t_ns, f.device, f.mode, f.value))
                continue
            if isinstance(e, ScheduledWheelCommand):
                rejection = sim.wheel_command(e.t_ns, e.topic, e.names, e.efforts)
            elif isinstance(e, ScheduledMagnetorquerCommand):
                rejection = sim.magnetorquer_command(e.t_ns, e.topic, e.names, e.dipoles)
            else:
                rejection = sim.command(e.t_ns, e.topic, e.frame_id, e.force, e.torque)
            if rejection is not None:
                raise PropagateError(f"{path}:{line}: the simulator would reject it "
                                     f"({rejection.reason}): {rejection.message}")
            sim.take_commands_due(e.t_ns)  # apply it: the queue stays one per source
            if isinstance(e, ScheduledWheelCommand):
                wheels.append(WheelCommand(e.t_ns, e.topic, e.names, e.efforts))
            elif isinstance(e, ScheduledMagnetorquerCommand):
                wheels.append(MagnetorquerCommand(e.t_ns, e.topic, e.names, e.dipoles))
            else:
                table.append(e.t_ns, e.topic, e.frame_id, e.force, e.torque)
    except ScheduleError as exc:
        raise PropagateError(str(exc)) from None
    return table, wheels


def _invariants(sim: Simulator) -> tuple[float, float, quat.Vec3]:
    h = sim.angular_momentum_N()
    return sim.kinetic_energy(), math.hypot(*h), h


def _vector_relative(h: quat.Vec3, start: quat.Vec3) -> float:
    """|h − start| / |start| (absolute when it starts at zero)."""
    d = math.hypot(h[0] - start[0], h[1] - start[1], h[2] - start[2])
    n = math.hypot(*start)
    return d / n if n else d


def _relative(value: float, start: float) -> float:
    """Relative change from ``start`` (absolute when it starts at zero, e.g. at rest)."""
    return abs(value - start) / start if start else abs(value - start)


def run(config: SimConfig, commands: Sequence[Command], duration_s: float, start_ns: int = 0,
        outputs: RunOutputs | None = None, progress: bool = False,
        wheel_commands: Sequence[DeviceCommand] = ()) -> Summary:
    """Propagate ``duration_s`` from ``start_ns`` applying ``commands`` and
    ``wheel_commands`` (the device commands: wheel and magnetorquer ones and faults,
    interleaved; each list sorted by time; all through the Simulator with ``stamp_ns`` =
    their time, a fault by ``set_fault(..., t_ns=its time)``); write ``outputs`` (the
    fault changes, ``[(t_ns it acts from, Fault)]``, to ``outputs.faults`` when it has
    one).

    A fault acts from the first physics step at or after its time, before the commands
    acting at that step (the Simulator's order: faults, then wrench commands, then device
    commands): a wheel ``stuck`` at t holds the motor torque of the step before t, and a
    command at t to a device ``off`` at t is ignored.

    The run goes in chunks that end where the next command or timeout acts, so the net
    torque is constant over each chunk and torque-free spans are known exactly.
    """
    # the Simulator's start (numba's cache load) under deferred() too: a SIGINT raised
    # there landed in llvmlite's ctypes callback (ExecutionEngine._raw_object_cache_notify:
    # "Exception ignored"), was lost, and the run went on for minutes (1 CI run)
    with interrupts.deferred():
        sim = Simulator(config)
    sim.record_wrench_changes()
    sim.record_readings(outputs is not None)
    sim.start(start_ns)
    has_wheels = bool(config.wheels)
    # a disturbance torque (gravity gradient) acts always, magnetorquers whenever a dipole
    # is held (their timeouts fall inside chunks): no span is taken as torque-free
    never_free = bool(config.disturbance_torques or config.magnetorquers)
    wheel_cmds = wheel_commands
    k = 0
    step_ns = config.step_ns
    total_steps = round(duration_s * 1e9) // step_ns
    max_chunk = CHUNK_PUBLICATIONS * config.steps_per_publish
    summary = Summary()
    span: tuple[int, float, float, quat.Vec3] | None = None  # free span: start, E, |H|, H
    free_ns = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total_steps, unit="step", unit_scale=True, disable=None,
                   file=sys.stderr, desc="propagate", leave=False)
    wall0 = time.perf_counter()
    i = 0
    done = 0
    with interrupts.deferred():  # a SIGINT/SIGTERM is raised between chunks, never lost
        while done < total_steps:
            interrupts.check()
            now_ns = sim.time_ns
            while i < len(commands) and commands[i].t_ns <= now_ns:
                c = commands[i]
                sim.command(c.t_ns, c.topic, c.frame_id, c.force, c.torque, stamp_ns=c.t_ns)
                i += 1
            while k < len(wheel_cmds) and wheel_cmds[k].t_ns <= now_ns:
                wc = wheel_cmds[k]
                if isinstance(wc, FaultCommand):
                    try:
                        sim.set_fault(wc.device, wc.mode, wc.value, t_ns=wc.t_ns)
                    except FaultError as exc:
                        raise PropagateError(f"the fault at t = {wc.t_ns / 1e9:.9g} s: "
                                             f"{exc}") from None
                elif isinstance(wc, MagnetorquerCommand):
                    sim.magnetorquer_command(wc.t_ns, wc.topic, wc.names, wc.dipoles,
                                             stamp_ns=wc.t_ns)
                else:
                    sim.wheel_command(wc.t_ns, wc.topic, wc.names, wc.efforts,
                                      stamp_ns=wc.t_ns)
                k += 1
            event = sim.next_command_event_ns()
            if i < len(commands):
                event = min(event, commands[i].t_ns)
            if k < len(wheel_cmds):
                event = min(event, wheel_cmds[k].t_ns)
            # steps from now until the step at which the next event acts (at least one)
            n = min(max_chunk, total_steps - done, max(1, -((now_ns - event) // step_ns)))
            e0, h0, hv0 = _invariants(sim)
            samples = sim.step(n)
            done += n
            if not never_free and sim.net_wrench.torque_B == (0.0, 0.0, 0.0):
                if span is None:
                    span = (now_ns, e0, h0, hv0)
            elif span is not None:
                _close_span(summary, span, e0, h0, hv0, has_wheels)
                free_ns += now_ns - span[0]
                span = None
            if outputs is not None:
                outputs.samples(samples, start_ns, sim.take_readings())
                for t_ns, w in sim.take_wrench_changes():
                    outputs.wrench(t_ns, w)
                on_faults = getattr(outputs, "faults", None)
                changes = sim.take_fault_changes()
                if on_faults is not None and changes:
                    on_faults(changes)
            summary.publications += len(samples)
            if bar is not None:
                bar.update(n)
    if span is not None:
        _close_span(summary, span, *_invariants(sim), has_wheels)
        free_ns += sim.time_ns - span[0]
    summary.wall_s = time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    summary.steps = done
    summary.simulated_s = done * step_ns / 1e9
    summary.q_NB, summary.omega_B = sim.state()
    summary.torque_free_s = free_ns / 1e9
    summary.commands_accepted = sim.counters["commands_accepted"]
    summary.wheels = has_wheels
    summary.wheel_commands_accepted = sim.counters["wheel_commands_accepted"]
    summary.magnetorquers = bool(config.magnetorquers)
    summary.magnetorquer_commands_accepted = sim.counters["magnetorquer_commands_accepted"]
    summary.rejected = {k: v for k, v in sim.counters.items() if k.startswith("rejected_")}
    summary.fault = sim.fault
    summary.faults_set = sim.counters["faults_set"]
    summary.faults_active = {d: f.mode for d, f in sim.faults.items()}
    return summary


def _close_span(summary: Summary, span: tuple, e: float, h: float, hv: quat.Vec3,
                wheels: bool) -> None:
    """Fold a finished torque-free span into the summary's worst drifts."""
    if wheels:
        summary.momentum_drift = max(summary.momentum_drift, _vector_relative(hv, span[3]))
    else:
        summary.energy_drift = max(summary.energy_drift, _relative(e, span[1]))
        summary.momentum_drift = max(summary.momentum_drift, _relative(h, span[2]))
