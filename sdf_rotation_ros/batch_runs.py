"""Configurations and command schedules as the compiled batch kernel's arrays
(:mod:`.core.kernel`, issue 14); no ROS import.

``batch_model`` and ``initial_state`` read validated :class:`~.config.SimConfig` objects;
``held_inputs`` resolves each run's schedule with a :class:`~.simulator.Simulator` of its
own configuration, so that the kernel's held torques are exactly what the node and
``propagate`` would act on.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from .core.gyrostat import CircularGravityGradient
from .core.kernel import SOURCES, BatchInputs, BatchModel

if TYPE_CHECKING:
    from .config import SimConfig
    from .schedule import Command, MagnetorquerCommand, WheelCommand


def batch_model(configs: Sequence[SimConfig]) -> BatchModel:
    """The runs' physical parameters from their validated configurations; ``ValueError``
    (naming it) for what the kernel cannot run: different steps or wheel counts, an
    integrator other than rk4, wheel friction, another disturbance torque, a batch mixing
    plain rigid bodies and gyrostats, a TLE orbit (the kernel's gravity gradient is the
    circular orbit's closed form). Of issue 22's environment the kernel runs only what
    leaves the dynamics as they are: a field model, the ephemeris Sun, magnetometers, sun
    sensors and Earth exclusion change readings only (the kernel's rows have none), and
    magnetorquers without a command hold no dipole; a magnetorquer command is refused by
    :func:`held_inputs` (the kernel has no m × B torque). Refused runs go through the
    Simulator under ``auto``."""
    configs = list(configs)
    if not configs:
        raise ValueError("a batch needs at least one configuration")
    c0 = configs[0]
    nw = len(c0.wheels)
    for i, c in enumerate(configs):
        if c.step_ns != c0.step_ns:
            raise ValueError(f"run {i}: physics step {c.step_ns} ns, not the batch's "
                             f"{c0.step_ns} ns")
        if len(c.wheels) != nw:
            raise ValueError(f"run {i}: {len(c.wheels)} wheels, not the batch's {nw}")
        if c.integrator != "rk4":
            raise ValueError(f"run {i}: the batch kernel runs only rk4, not integrator "
                             f"{c.integrator!r}")
        if c.tle:
            raise ValueError(f"run {i}: the batch kernel has no TLE orbit (orbit.tle: its "
                             "gravity gradient is the circular orbit's)")
        other = [s for s in c.disturbance_torques if s not in SOURCES]
        if other:
            raise ValueError(f"run {i}: the batch kernel does not implement the disturbance "
                             f"torque {other[0]!r}")
        if any(w.viscous_friction or w.coulomb_friction for w in c.wheels):
            raise ValueError(f"run {i}: the batch kernel does not run wheel friction "
                             "(viscous_friction / coulomb_friction)")
        if c.has_dynamics_devices != c0.has_dynamics_devices:
            raise ValueError(f"run {i}: a batch mixes plain rigid bodies and bodies with "
                             "wheels or gravity gradient")
    n = len(configs)
    gg = np.zeros(n, dtype=bool)
    k, mm, u0 = np.zeros(n), np.zeros(n), np.zeros(n)
    p, q = np.zeros((n, 3)), np.zeros((n, 3))
    for i, c in enumerate(configs):
        if "gravity_gradient" in c.disturbance_torques:
            o = c.orbit
            assert o is not None  # build_config refuses gravity_gradient without an orbit
            g = CircularGravityGradient.of_orbit(o.mu, o.radius, o.inclination, o.raan, o.u0)
            gg[i] = True
            k[i], mm[i], u0[i], p[i], q[i] = g.k, g.n, g.u0, g.P, g.Q

    def wheel(attr: str) -> np.ndarray:
        return np.array([[float(getattr(w, attr)) for w in c.wheels] for c in configs],
                        dtype=float).reshape(n, nw)

    max_speed = wheel("max_speed")
    max_speed[~np.isfinite(max_speed)] = 0.0
    return BatchModel(
        inertia_B=np.array([c.inertia.matrix for c in configs], dtype=float),
        wheel_axes_B=np.array([[w.unit_axis_B for w in c.wheels] for c in configs],
                              dtype=float).reshape(n, nw, 3),
        wheel_J=wheel("spin_inertia"), wheel_max_torque=wheel("max_torque"),
        wheel_max_speed=max_speed, wheel_viscous=wheel("viscous_friction"),
        wheel_coulomb=wheel("coulomb_friction"), gravity_gradient=gg, gg_k=k, gg_n=mm,
        gg_u0=u0, gg_P=p, gg_Q=q,
        max_angular_velocity=np.array([c.max_angular_velocity for c in configs], dtype=float),
        gyrostat=c0.has_dynamics_devices, dt=c0.step_ns / 1e9, integrator="rk4")


def initial_state(configs: Sequence[SimConfig]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q0_NB (N, 4), omega0_B (N, 3), wheel_speed0 (N, W))`` of the configurations."""
    return (np.array([c.q0_NB for c in configs], dtype=float),
            np.array([c.omega0_B for c in configs], dtype=float),
            np.array([[w.initial_speed for w in c.wheels] for c in configs],
                     dtype=float).reshape(len(configs), -1))


def held_inputs(configs: Sequence[SimConfig],
                schedules: Sequence[tuple[Sequence[Command],
                                          Sequence[WheelCommand | MagnetorquerCommand]]],
                n_steps: int, start_ns: int = 0) -> BatchInputs:
    """The held net torque and commanded motor torques of every run over ``n_steps``,
    resolved by a :class:`~sdf_rotation_ros.simulator.Simulator` of its configuration as
    ``propagate`` drives one (each command pushed at the first step at or after its time,
    with its time as stamp; frames, envelope, timeouts, "acts from the first step at or
    after"), without stepping it. A command the Simulator rejects is skipped, as in a run,
    and counted in :attr:`BatchInputs.rejected`. Step ``j`` starts at
    ``start_ns + j · step_ns``."""
    from .schedule import FaultCommand, MagnetorquerCommand
    from .simulator import Simulator

    if len(schedules) != len(configs):
        raise ValueError(f"{len(configs)} configurations but {len(schedules)} schedules")
    for r, (_, devices) in enumerate(schedules):
        fault = next((c for c in devices if isinstance(c, FaultCommand)), None)
        if fault is not None:
            raise ValueError(f"run {r}: the batch kernel does not model faults (a fault of "
                             f"{fault.device} at t = {fault.t_ns / 1e9:.9g} s)")
        mtq = next((c for c in devices if isinstance(c, MagnetorquerCommand)), None)
        if mtq is not None:
            raise ValueError(f"run {r}: the batch kernel has no magnetorquer torque (a "
                             f"magnetorquer command at t = {mtq.t_ns / 1e9:.9g} s)")
    rows: list[tuple[list[int], list, list]] = []
    rejected = np.zeros(len(configs), dtype=np.int64)
    for r, (config, (commands, wheel_cmds)) in enumerate(zip(configs, schedules,
                                                              strict=True)):
        # receipt timing with the command's time: what stamp timing gives in a run (the
        # stamp checks against a simulation time this unstepped Simulator does not have)
        sim = Simulator(replace(config, command_timing="receipt"))
        sim.record_readings(False)
        sim.start(start_ns)
        step_ns = config.step_ns
        nw = len(config.wheels)
        steps, torques, motors = [0], [(0.0, 0.0, 0.0)], [(0.0,) * nw]
        i = k = j = 0
        while j < n_steps:
            now = start_ns + j * step_ns
            while i < len(commands) and commands[i].t_ns <= now:
                c = commands[i]
                if sim.command(c.t_ns, c.topic, c.frame_id, c.force, c.torque) is not None:
                    rejected[r] += 1
                i += 1
            while k < len(wheel_cmds) and wheel_cmds[k].t_ns <= now:
                wc = wheel_cmds[k]
                if sim.wheel_command(wc.t_ns, wc.topic, wc.names, wc.efforts) is not None:
                    rejected[r] += 1
                k += 1
            sim.take_commands_due(now)
            tau, mot = tuple(sim.net_wrench.torque_B), tuple(sim.held_motor_commands)
            if tau != torques[-1] or mot != motors[-1]:
                if steps[-1] == j:
                    torques[-1], motors[-1] = tau, mot
                else:
                    steps.append(j)
                    torques.append(tau)
                    motors.append(mot)
            event = min(sim.next_command_event_ns(), sim.next_wheel_event_ns())
            if i < len(commands):
                event = min(event, commands[i].t_ns)
            if k < len(wheel_cmds):
                event = min(event, wheel_cmds[k].t_ns)
            j = max(j + 1, -((start_ns - event) // step_ns))
        rows.append((steps, torques, motors))
    n_ev = max(len(s) for s, _, _ in rows)
    nw = len(configs[0].wheels)
    event_step = np.full((len(rows), n_ev), max(n_steps, 0) + 1, dtype=np.int64)
    torque = np.zeros((len(rows), n_ev, 3))
    motor = np.zeros((len(rows), n_ev, nw))
    for r, (s, t, m) in enumerate(rows):
        e = len(s)
        event_step[r, :e] = s
        torque[r, :e] = t
        torque[r, e:] = t[-1]
        motor[r, :e] = np.array(m, dtype=float).reshape(e, nw)
        motor[r, e:] = motor[r, e - 1]
    return BatchInputs(event_step, torque, motor, rejected)
