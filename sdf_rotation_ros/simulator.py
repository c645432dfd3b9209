"""The simulated spacecraft, with no ROS: every driver (the node in each clock mode, the
offline tools, the tests) uses this one object.

Inputs
    :meth:`Simulator.command`: a wrench ``(force [N], torque [N m])`` named by a frame id
    (an application point, or the body frame at the CoM), from a source topic, at a time
    [ns of simulation time]; checked against the command envelope (finite, ``max_force``,
    ``max_torque``, also for the body-frame result and the sum over sources).
Outputs
    :class:`~.core.clocked.Sample` lists from :meth:`advance_to` (locked to a clock) and
    :meth:`step` (lockstep): stamp [ns], ``q_NB`` (w, x, y, z, body → inertial), ``omega_B``
    [rad/s, body frame], net wrench; net-wrench changes with the step time they act from
    (:meth:`take_wrench_changes`); counters (:attr:`counters`) and :attr:`fault`.

Devices (issue 12; ``models/devices.py`` has the sensor grids and readings)
    :meth:`wheel_command`: motor torques [N m] for any subset of the reaction wheels, with
    the wrench commands' timing and timeout rules. With wheels or a disturbance torque the
    body steps as a gyrostat (``core/gyrostat.py``: RK4, sources at every stage, the
    external and motor torques held over a step, the motor limits at its start); with
    neither it steps exactly as a plain rigid body (bit for bit the same path).
    Source and orbit time ``t_s`` = integrated seconds since the epoch (the last reset or
    grid start: ``physics_steps · dt``; it stands still while paused or faulted), so the
    orbit's argument of latitude is ``orbit.argument_of_latitude`` at the grid's first
    step. Samples carry :class:`WheelsSample` and ``q_LB`` (body → LVLH) when configured.
    :meth:`take_readings`: :class:`ImuReading` and :class:`StarTrackerReading` in time
    order (collection on by default, bounded; :meth:`record_readings`).

The environment and its devices (issue 22)
    :attr:`environment`: an ``Environment`` (``environment/``) (the field ``b_N``, the
    Sun ``sun_N``, ``illumination``, the Earth's direction) at integrated time ``t_s``,
    built when something needs it: a magnetic field model, the ephemeris Sun, a sun
    sensor, or a star tracker's Earth exclusion; None otherwise (the fixed Sun and no
    field: gravity gradient and LVLH take the orbit directly). Its parts are evaluated
    only where used: B_N once per physics step (its midpoint) while a dipole is held and
    at each magnetometer sample; the Sun and the shadow at sun sensor and star tracker
    samples. :meth:`magnetorquer_command`: dipoles [A m²] with the wheel commands' rules;
    :class:`MagnetometerReading` and :class:`SunSensorReading` join the readings, and
    :class:`Sample` carries :class:`MagnetorquersSample`. A TLE orbit (``orbit.tle``,
    ``SimConfig.tle_orbit``) drives gravity gradient (``OrbitGravityGradient``),
    LVLH and the environment; an SGP4 failure during the run is a :attr:`fault`.
Faults (issue 23, ``faults.py``)
    :meth:`set_fault`: a device (sensor, IMU channel, wheel, magnetorquer, application
    point, bus link) in a fault mode from the first physics step at or after a time; one
    fault per device, ``none`` clears it, :meth:`reset` clears them all. Sensor faults act
    on the readings (``models/sensor_faults.py``), actuator faults on the commands and the
    propagator; bus links and ``garbage`` are the buses' (:meth:`link_fault`,
    :meth:`garbage`). :attr:`faults`, :meth:`take_fault_changes`.

All times are integer nanoseconds of simulation time.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import SimConfig
from .core import quaternion as quat
from .core.checks import clip, finite_numbers
from .core.clocked import ClockedSimulation, MagnetorquersSample, Sample, WheelsSample
from .core.commands import WheelCommands, WrenchCommands
from .core.gyrostat import (
    CircularGravityGradient,
    GyrostatPropagator,
    OrbitGravityGradient,
    WheelSet,
)
from .core.integrators import get_integrator
from .core.propagator import Propagator
from .core.wrench import CENTRE_OF_MASS, ApplicationPoint, Wrench, WrenchError
from .environment import Environment, parse_epoch
from .faults import Fault, FaultError, FaultTimeline, check, devices
from .models.devices import DeviceHub, ImuReading, Reading, StarTrackerReading
from .models.magnetometer import MagnetometerReading
from .models.orbit import EARTH_MU
from .models.sensor_faults import SensorFaults
from .models.sun_sensor import SunSensorReading

__all__ = ["ImuReading", "MagnetometerReading", "MagnetorquersSample", "Reading",
           "Rejection", "Sample", "Simulator", "StarTrackerReading", "SunSensorReading",
           "WheelsSample", "build_environment"]

# Physics steps of B_N computed at once for a held dipole (see _FieldAhead).
FIELD_AHEAD = 4096
# A stamp this far ahead of simulation time is taken for a wrong clock (wall time sent to
# a simulation running from 0, say) and rejected.
MAX_STAMP_LEAD_NS = 3600 * 1_000_000_000


@dataclass(frozen=True)
class Rejection:
    """Why a command was not taken: ``reason`` (a counter key) and a one-line message."""

    reason: str
    message: str


def _norm(v: Sequence[float]) -> float:
    return math.hypot(v[0], v[1], v[2])


class Simulator:
    """One spacecraft: configuration, held commands, propagator and the simulation grid."""

    def __init__(self, config: SimConfig, epoch_ns: int = 0, max_burst: int | None = None
                 ) -> None:
        self.config = config
        self.environment: Environment | None = build_environment(config)
        prop: Propagator | GyrostatPropagator
        if config.has_dynamics_devices:
            prop = _gyrostat_propagator(config, self.environment)
            omega_dot = prop.omega_dot_B  # of its own state, the w passed in
        else:
            prop = Propagator(config.inertia, config.q0_NB, config.omega0_B,
                              dt=config.step_ns / 1e9, integrator=config.integrator,
                              max_angular_velocity=config.max_angular_velocity)
            omega_dot = self._rigid_omega_dot
        commands = WrenchCommands(config.command_timeout_ns)
        self._devices: DeviceHub | None = None
        orbit = config.orbit if config.orbit is not None else config.tle_orbit
        if (config.wheels or config.imus or config.star_trackers or orbit is not None
                or config.magnetorquers or config.magnetometers or config.sun_sensors):
            self._devices = DeviceHub(
                prop, commands, config.wheel_names,
                list(zip(config.imus, config.imu_steps, strict=True)),
                list(zip(config.star_trackers, config.star_tracker_steps, strict=True)),
                config.mass, config.sun_direction_N, orbit, omega_dot,
                config.command_timeout_ns, config.magnetorquers,
                list(zip(config.magnetometers, config.magnetometer_steps, strict=True)),
                list(zip(config.sun_sensors, config.sun_sensor_steps, strict=True)),
                self.environment, config.steps_per_publish)
        self._faults = FaultTimeline()
        self._fault_devices = devices(config)
        self._faults.on_change = self._fault_changed
        seeds = {}
        for sp in config.imus:
            seeds[f"{sp.name}.gyro"] = seeds[f"{sp.name}.accel"] = sp.seed
        for sp in (*config.star_trackers, *config.magnetometers, *config.sun_sensors):
            seeds[sp.name] = sp.seed
        self._sensor_faults = SensorFaults(self._faults, seeds,
                                           {t.name: t.q_BS for t in config.star_trackers})
        self._clocked = ClockedSimulation(
            prop, commands, config.step_ns,
            config.steps_per_publish, epoch_ns, config.max_catch_up_ns, max_burst,
            devices=self._devices, events=self._faults,
        )
        self.counters: Counter[str] = Counter()
        self._last_stamp: dict[Hashable, int] = {}

    # -- state and time ---------------------------------------------------------------
    @property
    def _propagator(self) -> Propagator:
        return self._clocked.propagator

    def _rigid_omega_dot(self, w: Sequence[float] | None = None) -> quat.Vec3:
        """``I⁻¹ (tau − ω × I ω)`` [rad/s²] with the held torque (no wheels, no sources), at
        the rate ``w`` (the state's, which it is, when given)."""
        prop = self._propagator
        if w is None:
            w = prop.omega_B
        inertia = self.config.inertia
        h = inertia.times(w)
        t = prop.torque_B
        r = (t[0] - (w[1] * h[2] - w[2] * h[1]), t[1] - (w[2] * h[0] - w[0] * h[2]),
             t[2] - (w[0] * h[1] - w[1] * h[0]))
        k = inertia.inverse
        return (k[0][0] * r[0] + k[0][1] * r[1] + k[0][2] * r[2],
                k[1][0] * r[0] + k[1][1] * r[1] + k[1][2] * r[2],
                k[2][0] * r[0] + k[2][1] * r[1] + k[2][2] * r[2])

    def omega_dot_B(self) -> quat.Vec3:
        """``ω̇_B`` [rad/s²] now, with the torques of the step that ended now."""
        if isinstance(self._propagator, GyrostatPropagator):
            return self._propagator.omega_dot_B()
        return self._rigid_omega_dot()

    def wheels(self) -> WheelsSample | None:
        """The wheels now (angles, speeds, the motor torques of the last step), or None."""
        return self._devices.extras()[0] if self._devices is not None else None

    @property
    def step_ns(self) -> int:
        """Physics step [ns]."""
        return self._clocked.step_ns

    @property
    def steps_per_publish(self) -> int:
        return self._clocked.steps_per_publish

    @property
    def publish_ns(self) -> int:
        """Publication period [ns of simulation time]."""
        return self._clocked.publish_ns

    @property
    def epoch_ns(self) -> int:
        """Start of the grid: publication 0 [ns] (moved forward by each slip)."""
        return self._clocked.epoch_ns

    @property
    def step_index(self) -> int:
        """Index of the next physics step on the grid (steps since the epoch)."""
        return self._clocked.next_step

    @property
    def max_catch_up_ns(self) -> int:
        return self._clocked.max_catch_up_ns

    @property
    def physics_steps(self) -> int:
        """Physics steps integrated since the last reset."""
        return self._propagator.steps

    @property
    def integrator_name(self) -> str:
        return self._propagator.integrator.name

    @property
    def max_angular_velocity(self) -> float:
        return self._propagator.max_angular_velocity

    @property
    def slips(self) -> int:
        """Times the grid moved forward instead of catching up."""
        return self._clocked.slips

    @property
    def dropped(self) -> int:
        """Publications of catch-up bursts beyond ``max_burst``, not returned."""
        return self._clocked.dropped

    @property
    def queued_commands(self) -> int:
        """Commands received and not yet acting."""
        return self._clocked.commands.pending

    def next_command_event_ns(self) -> int:
        """Time [ns] of the next queued command or timeout (a huge number if none)."""
        return self._clocked.commands.next_event_ns()

    def next_wheel_event_ns(self) -> int:
        """Time [ns] of the next queued wheel command or wheel timeout (huge if none)."""
        return self._devices.next_event_ns() if self._devices is not None else 2**63 - 1

    @property
    def held_dipole_commands(self) -> tuple[float, ...]:
        """The magnetorquers' held commanded dipoles [A m²], torquer order, before the
        clipping to ``max_dipole``."""
        return self._devices.held_dipole_commands if self._devices is not None else ()

    def magnetorquers(self) -> MagnetorquersSample | None:
        """The magnetorquers' applied (clipped) dipoles now, or None without torquers."""
        return self._devices.extras()[2] if self._devices is not None else None

    @property
    def held_motor_commands(self) -> tuple[float, ...]:
        """The wheels' held commanded motor torques [N m], wheel order, before the limits."""
        return self._devices.net_motor_commands if self._devices is not None else ()

    def take_commands_due(self, t_ns: int) -> None:
        """Let the commands due at ``t_ns`` act now, without stepping (schedule checks);
        wheel commands too, so that a long schedule's queue stays one per wheel."""
        self._clocked.commands.update(t_ns)
        if self._devices is not None:
            self._devices.update(t_ns)

    def kinetic_energy(self) -> float:
        """Rotational kinetic energy now [J], the wheels' included."""
        return self._propagator.kinetic_energy()

    def angular_momentum_N(self) -> quat.Vec3:
        """Angular momentum now, inertial frame [N m s]: ``R_NB H_B``, wheels included."""
        return self._propagator.angular_momentum_N()

    @property
    def time_ns(self) -> int:
        """Simulation time reached: the start of the next physics step [ns]."""
        return self._clocked.time_ns

    @property
    def fault(self) -> str | None:
        """Why integration stopped (the state envelope), or None."""
        return self._clocked.fault

    @property
    def paused(self) -> bool:
        return self._clocked.paused

    @paused.setter
    def paused(self, value: bool) -> None:
        self._clocked.paused = bool(value)

    @property
    def net_wrench(self) -> Wrench:
        """Net force and torque acting now (body frame, about the CoM)."""
        return self._clocked.commands.net

    def state(self) -> tuple[quat.Quat, quat.Vec3]:
        """``(q_NB, omega_B)``: attitude (w, x, y, z) and body rate [rad/s] now."""
        return self._propagator.state

    def advance_to(self, now_ns: int) -> list[Sample]:
        """Every step and publication due at ``now_ns`` on the driving clock."""
        return self._clocked.advance(now_ns)

    def step(self, n: int) -> list[Sample]:
        """``n`` physics steps; the publications falling due in them."""
        return self._clocked.step(n)

    def set_state(self, q_NB: Sequence[float], omega_B: Sequence[float]) -> None:
        """New attitude (w, x, y, z, normalised) and ``omega_B`` [rad/s] from the next step
        (the wheels keep their speeds and angles).

        ``ValueError`` (with the reason) for a zero or non-finite quaternion, a non-finite
        rate or one outside ``max_angular_velocity``; the state is then unchanged.
        """
        w = finite_numbers(omega_B, 3, "angular velocity", ValueError)
        if _norm(w) > self._propagator.max_angular_velocity:
            raise ValueError(f"|omega_B| = {_norm(w):.6g} rad/s is above max_angular_velocity "
                             f"{self._propagator.max_angular_velocity:g} rad/s")
        self._clocked.set_state(quat.normalize(q_NB), w)
        self.counters["state_sets"] += 1

    def start(self, epoch_ns: int) -> None:
        """Put the grid's origin at ``epoch_ns`` before anything ran; commands are kept."""
        self._clocked.restart(epoch_ns, keep_commands=True)

    def reset(self, epoch_ns: int | None = None, keep_state: bool = False) -> None:
        """Initial state, no commands; with ``epoch_ns`` also a new grid starting there;
        with ``keep_state`` the state reached is kept (no envelope check: it is the
        simulator's own). The wheels go back to their initial speeds (angles 0), wheel
        commands are dropped and every sensor starts again from its seed, so a run after
        ``reset(epoch_ns)`` repeats the first bit for bit; orbit time restarts at 0."""
        q, w = self.state()
        if epoch_ns is None:
            self._clocked.reset()
        else:
            self._clocked.restart(epoch_ns)
        if keep_state:
            self._clocked.set_state(q, w)
        self._faults.reset(self.time_ns)
        self._sensor_faults.reset()
        self._last_stamp.clear()
        self.counters["resets"] += 1

    # -- faults -----------------------------------------------------------------------
    def set_fault(self, device: str, mode: Any, value: Sequence[Any] = (),
                  t_ns: int | None = None) -> Fault:
        """Put ``device`` in ``mode`` with ``value`` (``faults.py``: devices, modes,
        values; ``none`` clears) from the first physics step starting at or after
        ``t_ns`` (None, or a time already passed: the next step). A bad fault is a
        ``FaultError`` with the reason (counted, ``faults_rejected``) and changes
        nothing. Returns the fault as validated."""
        try:
            fault = check(self.config, device, mode, value)
        except FaultError:
            self.counters["faults_rejected"] += 1
            raise
        if fault.mode == "noise" and self._devices is not None:
            self._devices.noise_scale = self._noise_scale
        c = self._clocked
        t = c.time_ns if t_ns is None else max(int(t_ns), c.time_ns)
        t = c.epoch_ns - (c.epoch_ns - t) // c.step_ns * c.step_ns  # up onto the grid
        self._faults.push(t, fault)
        self.counters["faults_set"] += 1
        return fault

    @property
    def faults(self) -> dict[str, Fault]:
        """The active faults at the time reached, by device."""
        self._faults.update(self.time_ns)
        return dict(self._faults.active)

    def take_fault_changes(self) -> list[tuple[int, Fault]]:
        """Every fault change since the last call: (time it acts from [ns], fault; mode
        ``none`` for a cleared one), in order (a reset's clearing included)."""
        self._faults.update(self.time_ns)
        return self._faults.take_changes()

    def link_fault(self, name: str) -> Fault | None:
        """The active fault of bus link ``name`` (``ccsds_udp``, ``uart.<device>``) at the
        time reached (None: none)."""
        self._faults.update(self.time_ns)
        return self._faults.active.get(name)

    def garbage(self, device: str, stamp_ns: int) -> bool:
        """Sensor ``device`` (an IMU by its name) sends its reading of ``stamp_ns`` with a
        bad checksum or CRC on the buses (mode ``garbage``)."""
        return self._sensor_faults.garbage(device, stamp_ns)

    def _noise_scale(self, device: str, stamp_ns: int) -> float:
        """A sensor's noise factor at a sample's stamp (a ``noise`` fault; else 1)."""
        self._faults.update(stamp_ns)  # one due at this very stamp, before the loop gets to it
        f = self._faults.at(device, stamp_ns)
        return f.value[0] if f is not None and f.mode == "noise" else 1.0

    def _fault_changed(self, t_ns: int, fault: Fault) -> None:
        """An actuator fault acts from the step at ``t_ns`` (sensors and links are
        looked up when they produce output)."""
        d = self._fault_devices[fault.device]
        dev = self._devices
        if d.kind == "wheel" and dev is not None:
            dev.set_wheel_fault(d.index, fault.mode, fault.value)
        elif d.kind == "magnetorquer" and dev is not None:
            dev.set_torquer_fault(d.index, fault.mode)
        elif d.kind == "point":
            self._clocked.commands.set_frame_fault(fault.device, fault.mode)

    # -- commands ---------------------------------------------------------------------
    def resolve_frame(self, frame_id: str) -> ApplicationPoint | None:
        """The application point a command's frame id names (the CoM for the body frame)."""
        if frame_id in ("", self.config.body_frame_id):
            return CENTRE_OF_MASS
        return self.config.points.get(frame_id)

    def command(self, t_ns: int, topic: str, frame_id: str, force: Sequence[float],
                torque: Sequence[float], stamp_ns: int | None = None) -> Rejection | None:
        """Take a wrench command received at ``t_ns``; None if accepted, else why not.

        With ``command_timing: stamp`` it acts from ``stamp_ns`` (its header stamp), else
        from ``t_ns``; either way from the first physics step starting at or after that.
        A rejected command changes nothing and is counted under ``rejected_<reason>``.
        """
        rejection = self._check(t_ns, topic, frame_id, force, torque, stamp_ns)
        if rejection is not None:
            self.counters[f"rejected_{rejection.reason}"] += 1
        else:
            self.counters["commands_accepted"] += 1
        return rejection

    def _check(self, t_ns: int, topic: str, frame_id: str, force: Sequence[float],
               torque: Sequence[float], stamp_ns: int | None) -> Rejection | None:
        cfg = self.config
        where = f"wrench on {clip(topic)!r} in frame {clip(frame_id)!r}"
        point = self.resolve_frame(frame_id)
        if point is None:
            return Rejection("unknown_frame", f"rejected {where}: unknown frame_id (known: body "
                             f"frame {cfg.body_frame_id!r}, '' or {sorted(cfg.points)})")
        try:
            wrench = point.to_body(force, torque)
        except WrenchError as exc:
            return Rejection("non_finite", f"rejected {where}: {exc}")
        f_in, t_in = _norm(force), _norm(torque)
        checks = (("force", f_in, cfg.max_force), ("torque", t_in, cfg.max_torque),
                  ("force in body axes", _norm(wrench.force_B), cfg.max_force),
                  ("torque about the CoM", _norm(wrench.torque_B), cfg.max_torque))
        for what, value, limit in checks:
            if not value <= limit:  # inf and NaN (an overflowing r × F) fail too
                return Rejection("over_limit", f"rejected {where}: |{what}| = {value:.6g} "
                                 f"exceeds max_{what.split()[0]} = {limit:g}")
        commands = self._clocked.commands
        source = (topic, frame_id)
        others = [w for s, w in commands.latest.items() if s != source]
        net_f = _norm([wrench.force_B[i] + sum(w.force_B[i] for w in others) for i in range(3)])
        net_t = _norm([wrench.torque_B[i] + sum(w.torque_B[i] for w in others)
                       for i in range(3)])
        if not (net_f <= cfg.max_force and net_t <= cfg.max_torque):
            return Rejection("over_limit", f"rejected {where}: the net over all sources would "
                             f"be |F| = {net_f:.6g} N, |tau| = {net_t:.6g} N m (max_force "
                             f"{cfg.max_force:g}, max_torque {cfg.max_torque:g})")
        acts_ns = t_ns
        if cfg.command_timing == "stamp":
            if stamp_ns is None:
                return Rejection("stamp", f"rejected {where}: command_timing is 'stamp' but "
                                 "the command has no stamp")
            previous = self._last_stamp.get(source)
            if previous is not None and stamp_ns < previous:
                return Rejection("stale_stamp", f"rejected {where}: stamp {stamp_ns / 1e9:.9f} "
                                 f"s is older than this source's previous {previous / 1e9:.9f} s")
            if stamp_ns - self.time_ns > MAX_STAMP_LEAD_NS:
                return Rejection("future_stamp", f"rejected {where}: stamp {stamp_ns / 1e9:.9f} "
                                 f"s is more than 3600 s ahead of simulation time "
                                 f"{self.time_ns / 1e9:.9f} s (wrong clock?)")
            acts_ns = stamp_ns
        if acts_ns < self.time_ns:
            self.counters["late_commands"] += 1  # acts at the next step
        if not commands.push(acts_ns, source, wrench):
            return Rejection("queue_full", f"rejected {where}: {commands.max_pending} commands "
                             "are already queued")
        if stamp_ns is not None:
            self._last_stamp[source] = stamp_ns
        return None

    def wheel_command(self, t_ns: int, topic: str, names: Sequence[str],
                      efforts: Sequence[float], stamp_ns: int | None = None
                      ) -> Rejection | None:
        """Motor torques ``efforts`` [N m] for the wheels ``names`` (any subset), received at
        ``t_ns``; None if accepted, else why not (counted under ``rejected_<reason>``).

        Each wheel holds its latest torque until replaced or, with ``command_timeout``,
        until it is that old (then 0). Timing as :meth:`command`: from ``t_ns`` or, with
        ``command_timing: stamp``, from ``stamp_ns``; from the first physics step at or
        after it. The wheels' limits apply per step (counted as saturations).
        """
        rejection = self._check_wheels(t_ns, topic, names, efforts, stamp_ns)
        if rejection is not None:
            self.counters[f"rejected_{rejection.reason}"] += 1
            self.counters["wheel_commands_rejected"] += 1
        else:
            self.counters["wheel_commands_accepted"] += 1
        return rejection

    def _check_wheels(self, t_ns: int, topic: str, names: Sequence[str],
                      efforts: Sequence[float], stamp_ns: int | None) -> Rejection | None:
        dev = self._devices
        return self._check_held(
            "wheel", "efforts", t_ns, topic, names, efforts, stamp_ns,
            dev.wheel_index if dev is not None else {},
            dev.wheel_commands if dev is not None else None)

    def magnetorquer_command(self, t_ns: int, topic: str, names: Sequence[str],
                             dipoles: Sequence[float], stamp_ns: int | None = None
                             ) -> Rejection | None:
        """Dipoles [A m²] for the magnetorquers ``names`` (any subset), received at
        ``t_ns``; None if accepted, else why not (counted under ``rejected_<reason>`` and
        ``magnetorquer_commands_rejected``).

        The wheel commands' rules (:meth:`wheel_command`): each torquer holds its latest
        dipole until replaced or timed out (``command_timeout``), from ``t_ns`` or its
        stamp (``command_timing``), from the first physics step at or after it. Whenever
        the held commands change they are clipped to ``±max_dipole`` (counted,
        ``<name>_dipole_clipped``) and their net ``Σ m_i a_i`` acts as ``m_B × B_B``.
        """
        dev = self._devices
        rejection = self._check_held(
            "magnetorquer", "dipoles", t_ns, topic, names, dipoles, stamp_ns,
            dev.magnetorquer_index if dev is not None else {},
            dev.magnetorquer_commands if dev is not None else None)
        if rejection is not None:
            self.counters[f"rejected_{rejection.reason}"] += 1
            self.counters["magnetorquer_commands_rejected"] += 1
        else:
            self.counters["magnetorquer_commands_accepted"] += 1
        return rejection

    def _check_held(self, kind: str, what: str, t_ns: int, topic: str, names: Sequence[str],
                    values_in: Sequence[float], stamp_ns: int | None, index: dict[str, int],
                    queue: WheelCommands | None) -> Rejection | None:
        """The checks and the queueing of a held per-device command (wheels' motor
        torques, magnetorquers' dipoles): one rule for both; reasons ``<kind>_length_
        mismatch``, ``unknown_<kind>``, ``duplicate_<kind>``, ``non_finite``, ``stamp``,
        ``stale_stamp``, ``future_stamp``, ``queue_full``."""
        where = f"{kind} command on {clip(topic)!r}"
        names, values_in = list(names), list(values_in)
        if len(names) != len(values_in):
            return Rejection(f"{kind}_length_mismatch", f"rejected {where}: {len(names)} "
                             f"names but {len(values_in)} {what}")
        unknown = [n for n in names if n not in index]
        if unknown:
            return Rejection(f"unknown_{kind}", f"rejected {where}: unknown {kind} "
                             f"{clip(str(unknown[0]))!r} (known: {sorted(index)})")
        if len(set(names)) != len(names):
            return Rejection(f"duplicate_{kind}", f"rejected {where}: a {kind} named twice")
        try:
            values = [float(e) for e in values_in]
        except (TypeError, ValueError):
            return Rejection("non_finite", f"rejected {where}: {what} must be numbers")
        if not all(math.isfinite(v) for v in values):
            return Rejection("non_finite", f"rejected {where}: {what[:-1]} is not finite: "
                             f"{values}")
        assert queue is not None  # names were all known
        source = (f"{kind}s", topic)
        acts_ns = t_ns
        if self.config.command_timing == "stamp":
            if stamp_ns is None:
                return Rejection("stamp", f"rejected {where}: command_timing is 'stamp' but "
                                 "the command has no stamp")
            previous = self._last_stamp.get(source)
            if previous is not None and stamp_ns < previous:
                return Rejection("stale_stamp", f"rejected {where}: stamp {stamp_ns / 1e9:.9f} "
                                 f"s is older than this source's previous {previous / 1e9:.9f} s")
            if stamp_ns - self.time_ns > MAX_STAMP_LEAD_NS:
                return Rejection("future_stamp", f"rejected {where}: stamp {stamp_ns / 1e9:.9f} "
                                 f"s is more than 3600 s ahead of simulation time "
                                 f"{self.time_ns / 1e9:.9f} s (wrong clock?)")
            acts_ns = stamp_ns
        if queue.pending + len(names) > queue.max_pending:
            return Rejection("queue_full", f"rejected {where}: {queue.max_pending} commands "
                             "are already queued")
        if acts_ns < self.time_ns:
            self.counters["late_commands"] += 1
        for n, v in zip(names, values, strict=True):
            queue.push(acts_ns, index[n], v)
        if stamp_ns is not None:
            self._last_stamp[source] = stamp_ns
        return None

    def record_readings(self, on: bool = True) -> None:
        """Collect sensor readings for :meth:`take_readings` (on by default; off, the
        sensors still sample, so their noise stays on the sample index, but nothing is
        kept). At most ``models.devices.MAX_READINGS`` wait; older ones are dropped and
        counted (``dropped_readings``)."""
        if self._devices is not None:
            self._devices.record = bool(on)

    def record_invalid_readings(self, on: bool = True) -> None:
        """Also keep the star trackers' invalid samples (``valid`` false), which the buses
        report; off by default (ROS has no invalid pose: nothing is published then)."""
        if self._devices is not None:
            self._devices.keep_invalid = bool(on)

    def take_readings(self) -> list[Reading]:
        """Sensor readings since the last call, in time order, as the sensor faults make
        them (a delayed one once the time reached is its stamp + the delay)."""
        if self._devices is None:
            return []
        self._faults.update(self.time_ns)
        readings = self._devices.take()
        if not self._faults.ever and not self._sensor_faults.holding:
            self._sensor_faults.observe(readings)  # what a stuck fault would repeat
            return readings
        return self._sensor_faults.apply(readings, self.time_ns)

    def record_wrench_changes(self, on: bool = True) -> None:
        """Keep every change of the net wrench for :meth:`take_wrench_changes`."""
        self._clocked.record_wrench = on

    def take_wrench_changes(self) -> list[tuple[int, Wrench]]:
        """Net wrench changes since the last call: (step time [ns] it acts from, wrench)."""
        changes = self._clocked.wrench_changes
        self._clocked.wrench_changes = []
        return changes

    # -- runtime parameters -----------------------------------------------------------
    def apply_config(self, config: SimConfig) -> None:
        """Take the runtime-changeable values of a new, validated ``config``."""
        prop, commands = self._propagator, self._clocked.commands
        prop.integrator = get_integrator(config.integrator)
        commands.set_timeout(config.command_timeout_ns)
        prop.max_angular_velocity = config.max_angular_velocity
        if self._devices is not None:
            self._devices.wheel_commands.set_timeout(config.command_timeout_ns)
            self._devices.magnetorquer_commands.set_timeout(config.command_timeout_ns)
        self.config = config

    def snapshot(self) -> dict[str, Any]:
        """Counters and state for diagnostics (numbers and strings only)."""
        c = self._clocked
        return {
            "sim_time_s": f"{c.time_ns / 1e9:.9f}",
            "integrated_s": f"{self._propagator.t:.6f}",
            "physics_steps": self._propagator.steps,
            "active_sources": c.commands.active_sources,
            "queued_commands": c.commands.pending,
            "timed_out_sources": c.commands.expired,
            "late_ticks": c.late_calls,
            "caught_up_publications": c.caught_up,
            "dropped_publications": c.dropped,
            "slips": c.slips,
            "slipped_s": f"{c.slipped_ns / 1e9:.6f}",
            **self._device_counters(),
            **dict(self._sensor_faults.counters),
            "faults_active": len(self.faults),
            **dict(self.counters),
        }

    def _device_counters(self) -> dict[str, int]:
        """Per device ``<name>_<what>``: wheel saturations, sensor samples, invalid star
        tracker samples per reason, IMU channel saturations; ``dropped_readings``."""
        dev = self._devices
        if dev is None:
            return {}
        out: dict[str, int] = {}
        prop = self._propagator
        for i, name in enumerate(self.config.wheel_names):
            out[f"{name}_torque_clipped"] = prop.clipped[i]  # type: ignore[attr-defined]
            out[f"{name}_speed_limited"] = prop.speed_limited[i]  # type: ignore[attr-defined]
        for spec in self.config.star_trackers:
            for reason in ("rate", "sun", "earth"):
                out[f"{spec.name}_invalid_{reason}"] = 0
        out.update(dev.snapshot())
        return out


def build_environment(config: SimConfig) -> Environment | None:
    """The ``Environment`` (``environment/``) of ``config``, or None when nothing needs
    one: built with a magnetic field model, the ephemeris Sun, a sun sensor or a star
    tracker's Earth exclusion (the fixed Sun of a zero ``sun_direction`` is placed along
    +x for it, and the sun sensors then see no Sun)."""
    if not (config.magnetic_field_model != "none" or config.sun_model == "ephemeris"
            or config.sun_sensors
            or any(t.earth_exclusion_angle > 0.0 for t in config.star_trackers)):
        return None
    orbit = config.orbit if config.orbit is not None else config.tle_orbit
    sun = config.sun_direction_N if any(config.sun_direction_N) else (1.0, 0.0, 0.0)
    return Environment(parse_epoch(config.epoch), orbit, config.magnetic_field_model,
                       config.sun_model, sun)


def _gyrostat_propagator(config: SimConfig, env: Environment | None = None
                         ) -> GyrostatPropagator:
    w = config.wheels
    wheels = WheelSet([s.unit_axis_B for s in w], [s.spin_inertia for s in w],
                      [s.max_torque for s in w], [s.max_speed for s in w],
                      [s.viscous_friction for s in w], [s.coulomb_friction for s in w],
                      [s.initial_speed for s in w])
    gg: CircularGravityGradient | OrbitGravityGradient | None = None
    if "gravity_gradient" in config.disturbance_torques:
        o = config.orbit
        if o is not None:
            gg = CircularGravityGradient.of_orbit(o.mu, o.radius, o.inclination, o.raan, o.u0)
        else:
            assert config.tle_orbit is not None  # build_config: gravity_gradient needs one
            gg = OrbitGravityGradient(EARTH_MU, config.tle_orbit.positions_N)
    cache = _FieldAhead(env.b_N) if env is not None and env.has_field else None
    prop = GyrostatPropagator(config.inertia, config.q0_NB, config.omega0_B,
                              config.step_ns / 1e9, config.integrator,
                              config.max_angular_velocity, wheels, gravity_gradient=gg,
                              field_N=cache)
    if cache is not None:
        cache.prop = prop
    return prop


class _FieldAhead:
    """``B_N`` at the steps' midpoints for the propagator, computed :data:`FIELD_AHEAD`
    steps ahead in one call: the sensors cut the run into bursts as short as one step,
    and one environment call per burst costs ~0.1 ms. A burst's midpoint times are
    ``t0 + (k dt + dt/2)`` for its step indices ``k`` (the propagator's own formula),
    so the block is computed at the very same times and a row of it is the value the
    propagator's call would give (each depends on its own time only): the results do not
    depend on the cache, nor on how the steps were cut."""

    def __init__(self, b_N) -> None:
        self.b_N = b_N
        self.prop: GyrostatPropagator | None = None
        # [midpoints, step ends]: (first step index, times, B_N rows)
        self._grids: list[tuple[int, np.ndarray, np.ndarray]] = [
            (0, np.zeros(0), np.zeros((0, 3))), (0, np.zeros(0), np.zeros((0, 3)))]

    def __call__(self, times: np.ndarray) -> np.ndarray:
        times = np.asarray(times, dtype=np.float64)
        p = self.prop
        if p is None or times.ndim != 1 or times.size == 0:
            return self.b_N(times)
        n = times.size
        # the steps' midpoints (the propagator's steps), then the steps' ends t0 + k dt
        # (the propagator's ``t``: ω̇ at each IMU sample while a dipole is held)
        ks = [round(float(times[0] - p.t0) / p.dt - half) for half in (0.5, 0.0)]
        for g, k in enumerate(ks):
            k0, grid, b = self._grids[g]
            i = k - k0
            if 0 <= i and i + n <= grid.size and np.array_equal(grid[i:i + n], times):
                return b[i:i + n]
        for g, (k, half) in enumerate(zip(ks, (0.5, 0.0), strict=True)):
            if self._grid(k, 1, half)[0] != times[0]:
                continue  # (not this grid: no block built to find out)
            block = self._grid(k, max(n, FIELD_AHEAD), half)
            if np.array_equal(block[:n], times):
                b = np.asarray(self.b_N(block))
                self._grids[g] = (k, block, b)
                return b[:n]
        return self.b_N(times)

    def _grid(self, k: int, n: int, half: float) -> np.ndarray:
        """The times of steps ``k … k + n − 1``: midpoints (``half`` 0.5, the
        propagator's ``t0 + (k dt + dt/2)``) or ends (0.0, its ``t0 + k dt``)."""
        p = self.prop
        assert p is not None
        steps = np.arange(k, k + n, dtype=np.float64)
        if half:
            return p.t0 + (steps * p.dt + 0.5 * p.dt)
        return p.t0 + steps * p.dt
