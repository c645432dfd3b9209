"""The devices of one spacecraft on the simulation grid (no ROS): wheel and magnetorquer
commands, the IMUs, star trackers, magnetometers and sun sensors sampled on their own
grids, their typed readings and counters.

The :class:`~sdf_rotation_ros.simulator.Simulator` owns one :class:`DeviceHub`; the
clocked simulation calls it between physics bursts (``core/clocked.py``, ``Devices``).

Sensor grids: sensor ``s`` with ``steps_s`` physics steps per sample takes sample ``k`` at
grid step index ``k · steps_s``, stamped ``epoch + k · period``, from the state there and
``ω̇`` with the torques of the step that ended there (sample 0: those held at the start).

Readings are gathered (in sample order per sensor) and handed out, merged in time order,
by :meth:`DeviceHub.take`. IMU samples are computed in batches (the noise model gives
the same values in batches as one by one), so a reading exists once taken or once its
batch is full. At most :data:`MAX_READINGS` readings wait; beyond, the oldest are dropped
and counted (``dropped_readings``). With recording off the sensors still sample (their
noise streams stay on the sample index) but the readings are discarded.

Magnetorquers (issue 22): their commands follow the wheels' rules (one
``core.commands.WheelCommands`` queue: held, timeout); whenever the held commands
change, they are clipped to ``±max_dipole`` (:class:`.magnetorquers.DipoleLimits`,
counted per torquer) and the net dipole ``Σ m_i a_i`` goes to the propagator
(``set_dipole``), which adds ``m_B × B_B`` at every stage.

Magnetometers and sun sensors are batched like the IMUs: a sample records its stamp, the
integrated time ``t_s`` and ``q_NB`` (and the applied dipoles); the batch then evaluates
the ``environment.Environment`` once for all its times (``b_N``, ``sun_N``,
``illumination``) and rotates into body axes with each sample's own ``q_NB``; sun cells
whose batch has the same times and ``q_NB`` as the previous cell's (a spacecraft's cells
at one rate) reuse its truth: one evaluation per batch for all the cells. The star
trackers take the ephemeris Sun (from the spacecraft) and the Earth's direction and
angular radius at their sample time. A TLE orbit whose SGP4 fails during the run leaves
those samples out and sets ``DeviceHub.env_fault`` (the clocked simulation stops).
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..core import quaternion as quat
from ..core.clocked import MagnetorquersSample, WheelsSample
from ..core.commands import NEVER, WheelCommands
from .imu import Imu, ImuSpec
from .magnetometer import Magnetometer, MagnetometerReading, MagnetometerSpec
from .magnetorquers import DipoleLimits, MagnetorquerSpec, net_dipole_B
from .orbit import CircularOrbit
from .star_tracker import StarTracker, StarTrackerSpec
from .sun_sensor import SunSensor, SunSensorReading, SunSensorSpec

MAX_READINGS = 100_000  # readings kept for take(); older ones are dropped, counted
IMU_BATCH = 512  # IMU samples computed together


@dataclass(frozen=True)
class ImuReading:
    """One IMU sample: rate [rad/s] and specific force [m/s²], mount axes."""

    name: str
    stamp_ns: int
    rate_M: quat.Vec3
    accel_M: quat.Vec3
    gyro_valid: bool = True  # false: the channel has no output (a fault: zeros here)
    accel_valid: bool = True


@dataclass(frozen=True)
class StarTrackerReading:
    """One star-tracker sample: measured ``q_NB`` (w, x, y, z) and its rotation covariance
    [rad², inertial axes, 3×3 rows]. An invalid one (``valid`` false, kept only with
    ``DeviceHub.keep_invalid``: the buses report them) has ``q_NB`` all zero and the
    ``reason`` (``rate`` or ``sun``)."""

    name: str
    stamp_ns: int
    q_NB: quat.Quat
    covariance_N: tuple[quat.Vec3, quat.Vec3, quat.Vec3]
    valid: bool = True
    reason: str = ""


Reading = ImuReading | StarTrackerReading | MagnetometerReading | SunSensorReading
LVLH_CHUNK = 256  # publications whose LVLH attitude (TLE orbit) is computed together


def rotate_rows_N_to_B(q_NB: np.ndarray, v_N: np.ndarray) -> np.ndarray:
    """``R_BN v_N`` per row: ``q_NB`` (n, 4) (w, x, y, z, unit), ``v_N`` (n, 3) -> (n, 3)
    (the same rotation as ``core.quaternion.rotate_inertial_to_body``)."""
    w, x, y, z = q_NB[:, 0], q_NB[:, 1], q_NB[:, 2], q_NB[:, 3]
    # R_NB rows; R_BN = R_NB^T, so (R_BN v)_i = sum_j R_NB[j, i] v_j
    r = np.empty((len(q_NB), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return np.einsum("nji,nj->ni", r, v_N)


class _ImuStream:
    def __init__(self, spec: ImuSpec, steps: int, mass: float) -> None:
        self.imu = Imu(spec, mass)
        self.steps = steps
        self.next_k = 0
        self.samples = 0  # taken since the start (across resets)
        self.pending: list[tuple[int, quat.Vec3, quat.Vec3, quat.Vec3]] = []


class _TrackerStream:
    def __init__(self, spec: StarTrackerSpec, steps: int, sun_N: Sequence[float]) -> None:
        self.tracker = StarTracker(spec, sun_N)
        self.steps = steps
        self.next_k = 0


class _MagStream:
    def __init__(self, spec: MagnetometerSpec, steps: int) -> None:
        self.mag = Magnetometer(spec)
        self.steps = steps
        self.next_k = 0
        self.samples = 0  # taken since the start (across resets)
        self.saturated = 0  # folded in from the channel before a reset
        self.pending: list[tuple[int, float, quat.Quat, tuple[float, ...]]] = []


class _SunStream:
    def __init__(self, spec: SunSensorSpec, steps: int) -> None:
        self.sensor = SunSensor(spec)
        self.steps = steps
        self.next_k = 0
        self.samples = 0
        self.pending: list[tuple[int, float, quat.Quat]] = []


class DeviceHub:
    """Wheel and magnetorquer commands, sensors and their readings; see the module text.

    ``environment`` (an ``environment.Environment``, or None) gives the field,
    the Sun and the Earth; ``publish_steps`` the physics steps per publication (for the
    TLE orbit's LVLH attitude, computed a chunk of publications at a time)."""

    def __init__(self, propagator, commands, wheel_names: Sequence[str],
                 imus: Sequence[tuple[ImuSpec, int]],
                 trackers: Sequence[tuple[StarTrackerSpec, int]],
                 mass: float, sun_N: Sequence[float], orbit: CircularOrbit | None,
                 omega_dot: Callable[[quat.Vec3], quat.Vec3], command_timeout_ns: int,
                 magnetorquers: Sequence[MagnetorquerSpec] = (),
                 magnetometers: Sequence[tuple[MagnetometerSpec, int]] = (),
                 sun_sensors: Sequence[tuple[SunSensorSpec, int]] = (),
                 environment=None, publish_steps: int = 1) -> None:
        self.prop = propagator
        self.commands = commands  # the wrench commands: the net force for accelerometers
        self.wheel_names = tuple(wheel_names)
        self.wheel_index = {n: i for i, n in enumerate(self.wheel_names)}
        self.wheel_commands = WheelCommands(len(self.wheel_names), command_timeout_ns)
        self.torquers = tuple(magnetorquers)
        self.magnetorquer_names = tuple(s.name for s in self.torquers)
        self.magnetorquer_index = {n: i for i, n in enumerate(self.magnetorquer_names)}
        self.magnetorquer_commands = WheelCommands(len(self.torquers), command_timeout_ns)
        self.dipole_limits = DipoleLimits(self.torquers)
        self.applied_dipoles: tuple[float, ...] = (0.0,) * len(self.torquers)
        self._clipped_dipoles: tuple[float, ...] = self.applied_dipoles
        # actuator faults: index -> (mode, the value held by a stuck one)
        self.wheel_faults: dict[int, tuple[str, float]] = {}
        self.torquer_faults: dict[int, tuple[str, float]] = {}
        # a sensor's noise factor at a sample time (device name, stamp); None: 1 always
        self.noise_scale: Callable[[str, int], float] | None = None
        self.imus = [_ImuStream(s, n, mass) for s, n in imus]
        self.trackers = [_TrackerStream(s, n, sun_N) for s, n in trackers]
        self.mags = [_MagStream(s, n) for s, n in magnetometers]
        self.suns = [_SunStream(s, n) for s, n in sun_sensors]
        self.env = environment
        self.env_fault: str | None = None
        self._ephemeris = environment is not None and environment.sun_model == "ephemeris"
        # the fixed Sun of a zero sun_direction: no Sun at all
        self._no_sun = not self._ephemeris and not np.any(np.asarray(sun_N, dtype=float))
        self._earth = environment is not None and environment.orbit is not None and any(
            t.tracker.spec.earth_exclusion_angle > 0.0 for t in self.trackers)
        self.orbit = orbit
        self._circular = isinstance(orbit, CircularOrbit)
        if self._circular:
            self._n = orbit.mean_motion
            self._q_LN0 = quat.conjugate(orbit.q_NL(0.0))
        self._spp = int(publish_steps)
        self._lvlh: tuple[int, list[quat.Quat]] = (0, [])  # first step, q_LN per publication
        self._last_q_LB: quat.Quat = (1.0, 0.0, 0.0, 0.0)
        self.omega_dot = omega_dot
        self.record = True
        self.keep_invalid = False
        self.readings: deque[tuple[int, int, Reading]] = deque()
        self.counters: Counter[str] = Counter()
        names = ([s.imu.spec.name for s in self.imus]
                 + [t.tracker.spec.name for t in self.trackers]
                 + [m.mag.spec.name for m in self.mags]
                 + [u.sensor.spec.name for u in self.suns])
        self._order = {n: i for i, n in enumerate(names)}
        self._next_sample = 0
        # the last sun-sensor batch's key (times, q_NB) and truth (see _sun_truth)
        self._sun_memo: tuple[tuple[bytes, bytes], list[list[float]], list[float]] | None \
            = None

    # -- the clocked simulation's hooks ------------------------------------------------
    def update(self, t_ns: int) -> None:
        if self.wheel_names and self.wheel_commands.update(t_ns):
            self._set_motor_commands()
        if self.torquers and self.magnetorquer_commands.update(t_ns):
            self._apply_dipoles()

    def _set_motor_commands(self) -> None:
        """The held motor commands, as the wheel faults leave them, to the propagator."""
        u = self.wheel_commands.net
        if self.wheel_faults:
            u = list(u)
            for i, (mode, frozen) in self.wheel_faults.items():
                if mode in ("off", "seized"):
                    u[i] = 0.0
                elif mode == "stuck":
                    u[i] = frozen
        self.prop.set_motor_commands(u)

    def _apply_dipoles(self) -> None:
        """The held dipole commands, clipped (counted), as the propagator's net dipole."""
        self._clipped_dipoles = tuple(self.dipole_limits.apply(self.magnetorquer_commands.net))
        self._set_dipoles()

    def _set_dipoles(self) -> None:
        """The clipped commands as the magnetorquer faults leave them: applied."""
        applied = list(self._clipped_dipoles)
        for i, (mode, frozen) in self.torquer_faults.items():
            if mode == "off":
                applied[i] = 0.0
            elif mode == "stuck":
                applied[i] = frozen
            elif mode == "reversed":
                applied[i] = -applied[i]
        self.applied_dipoles = tuple(applied)
        self.prop.set_dipole(net_dipole_B(self.torquers, applied))

    # -- actuator faults (issue 23; the Simulator's fault timeline calls these) ---------
    def set_wheel_fault(self, i: int, mode: str, value: Sequence[float] = ()) -> None:
        """Wheel ``i`` from the next step: ``off`` (no motor torque: it coasts with its
        friction), ``stuck`` (the motor torque applied in the last step, held; commands
        ignored), ``seized``, ``derated`` (``GyrostatPropagator.set_wheel_fault``;
        seized: no motor torque either), ``none``."""
        self.wheel_faults.pop(i, None)
        if mode != "none":
            self.wheel_faults[i] = (mode, float(self.prop.applied[i]))
        self.prop.set_wheel_fault(i, mode, value)
        self._set_motor_commands()

    def set_torquer_fault(self, i: int, mode: str) -> None:
        """Magnetorquer ``i`` from the next step: ``off`` (no dipole), ``stuck`` (the
        dipole applied now, held; commands ignored), ``reversed`` (the applied dipole's
        sign turned), ``none``."""
        self.torquer_faults.pop(i, None)
        if mode != "none":
            self.torquer_faults[i] = (mode, float(self.applied_dipoles[i]))
        self._set_dipoles()

    def next_event_ns(self) -> int:
        t = self.wheel_commands.next_event_ns() if self.wheel_names else NEVER
        if self.torquers:
            t = min(t, self.magnetorquer_commands.next_event_ns())
        return t

    def next_sample_step(self) -> int:
        return self._next_sample

    def _update_next(self) -> None:
        nxt = NEVER
        for s in self.imus:
            nxt = min(nxt, s.next_k * s.steps)
        for t in self.trackers:
            nxt = min(nxt, t.next_k * t.steps)
        for m in self.mags:
            nxt = min(nxt, m.next_k * m.steps)
        for u in self.suns:
            nxt = min(nxt, u.next_k * u.steps)
        self._next_sample = nxt

    def sample_due(self, j: int, t_ns: int) -> None:
        if j < self._next_sample:
            return
        q, w = self.prop.state
        wd = None
        for s in self.imus:
            if s.next_k * s.steps == j:
                if wd is None:
                    wd = self.omega_dot(w)
                s.pending.append((t_ns, w, wd, self.commands.net.force_B))
                s.next_k += 1
                s.samples += 1
                if len(s.pending) >= IMU_BATCH:
                    self._flush_imu(s)
        for s in self.trackers:
            if s.next_k * s.steps == j:
                s.next_k += 1
                self._sample_tracker(s, t_ns, q, w)
        if self.mags or self.suns:
            t_s = self.prop.t
            for m in self.mags:
                if m.next_k * m.steps == j:
                    m.pending.append((t_ns, t_s, q, self.applied_dipoles))
                    m.next_k += 1
                    m.samples += 1
                    if len(m.pending) >= IMU_BATCH:
                        self._flush_mag(m)
            for u in self.suns:
                if u.next_k * u.steps == j:
                    u.pending.append((t_ns, t_s, q))
                    u.next_k += 1
                    u.samples += 1
                    if len(u.pending) >= IMU_BATCH:
                        self._flush_sun(u)
        self._update_next()

    def extras(self) -> tuple[WheelsSample | None, quat.Quat | None,
                              MagnetorquersSample | None]:
        wheels = None
        if self.wheel_names:
            p = self.prop
            wheels = WheelsSample(tuple(p.angles), tuple(p.speeds), tuple(p.applied))
        q_LB = None
        if self._circular:
            # L turns uniformly about y_L at −n: q_NL(t) = q_NL(0) ⊗ (cos(nt/2), 0,
            # −sin(nt/2), 0), so q_LB = (cos(nt/2), 0, sin(nt/2), 0) ⊗ q_NL(0)* ⊗ q_NB
            half = 0.5 * self._n * self.prop.t
            turn = (math.cos(half), 0.0, math.sin(half), 0.0)
            q_LB = quat.multiply(turn, quat.multiply(self._q_LN0, self.prop.state[0]))
        elif self.orbit is not None:
            q_LB = self._tle_q_LB()
        mtq = MagnetorquersSample(self.applied_dipoles) if self.torquers else None
        return wheels, q_LB, mtq

    def _tle_q_LB(self) -> quat.Quat:
        """``q_LB`` on a TLE orbit: ``q_NL`` from r, v at this publication's time, computed
        for :data:`LVLH_CHUNK` publications at once (one SGP4 call); on an SGP4 failure the
        last good value (and :attr:`env_fault` says why)."""
        p = self.prop
        first, q_LN = self._lvlh
        d = p.steps - first
        if not (d >= 0 and d % self._spp == 0 and d // self._spp < len(q_LN)):
            steps = p.steps + self._spp * np.arange(LVLH_CHUNK, dtype=np.float64)
            t = p.t0 + steps * p.dt
            try:
                r, v = self.orbit.states_N(t)
            except ValueError as exc:
                self._fault(exc)
                return self._last_q_LB
            q_LN = [quat.conjugate(q) for q in lvlh_quaternions(r, v)]
            first, d = p.steps, 0
            self._lvlh = (first, q_LN)
        self._last_q_LB = quat.multiply(q_LN[d // self._spp], p.state[0])
        return self._last_q_LB

    def _fault(self, exc: Exception) -> None:
        if self.env_fault is None:
            self.env_fault = str(exc).splitlines()[0] if str(exc) else type(exc).__name__

    def restart(self, next_step: int, keep_commands: bool) -> None:
        """The sensors from their seeds, their next sample the first on the grid at or
        after ``next_step``; wheel commands dropped unless ``keep_commands``."""
        self.flush()
        for s in self.imus:
            self._count_imu(s)
            s.imu.reset()
            s.next_k = -(-next_step // s.steps)
        for t in self.trackers:
            t.tracker.reset()
            t.next_k = -(-next_step // t.steps)
        for m in self.mags:
            self._count_mag(m)
            m.mag.reset()
            m.next_k = -(-next_step // m.steps)
        for u in self.suns:
            self._count_sun(u)
            u.sensor.reset()
            u.next_k = -(-next_step // u.steps)
        self.env_fault = None
        self._lvlh = (0, [])
        if not keep_commands:
            self.wheel_commands.clear()
            if self.wheel_names:
                self._set_motor_commands()
            self.magnetorquer_commands.clear()
            if self.torquers:
                self._apply_dipoles()
        self._update_next()

    # -- readings ----------------------------------------------------------------------
    def _keep(self, reading: Reading) -> None:
        if not self.record:
            return
        if len(self.readings) >= MAX_READINGS:
            self.readings.popleft()
            self.counters["dropped_readings"] += 1
        self.readings.append((reading.stamp_ns, self._order[reading.name], reading))

    def _sample_tracker(self, s: _TrackerStream, t_ns: int, q: quat.Quat, w: quat.Vec3
                        ) -> None:
        tr = s.tracker
        sun = earth = None
        if self._ephemeris or self._earth:
            env, t = self.env, self.prop.t
            try:
                if self._ephemeris:
                    sun = tuple(env.sun_N(t)[0].tolist())
                if self._earth and tr.spec.earth_exclusion_angle > 0.0:
                    earth = (tuple(env.earth_N(t)[0].tolist()),
                             float(env.earth_angular_radius(t)[0]))
            except ValueError as exc:
                self._fault(exc)
                s.tracker.sample(q, w)  # the noise stays on the sample index
                return
        name = tr.spec.name
        k = 1.0 if self.noise_scale is None else self.noise_scale(name, t_ns)
        out = tr.sample(q, w, sun, earth, k)
        if out.q_NB is None:
            self.counters[f"{name}_invalid_{out.reason}"] += 1
            if self.record and self.keep_invalid:
                zero = (0.0, 0.0, 0.0)
                self._keep(StarTrackerReading(name, t_ns, (0.0, 0.0, 0.0, 0.0),
                                              (zero, zero, zero), False, out.reason))
            return
        self.counters[f"{name}_samples"] += 1
        if self.record:
            c = tr.covariance_N(q)
            cov = tuple(tuple(float(v) for v in row) for row in c)
            self._keep(StarTrackerReading(name, t_ns, out.q_NB, cov))  # type: ignore[arg-type]

    def _flush_imu(self, s: _ImuStream) -> None:
        if not s.pending:
            return
        stamps = [p[0] for p in s.pending]
        w = np.array([p[1] for p in s.pending])
        wd = np.array([p[2] for p in s.pending])
        f = np.array([p[3] for p in s.pending])
        s.pending = []
        name = s.imu.spec.name
        scale = None
        if self.noise_scale is not None:
            ns = self.noise_scale
            scale = np.array([(ns(f"{name}.gyro", t), ns(f"{name}.accel", t)) for t in stamps])
        rate, acc = s.imu.sample(w, wd, f, scale)
        if self.record:
            for t, r, a in zip(stamps, rate.tolist(), acc.tolist(), strict=True):
                self._keep(ImuReading(name, t, tuple(r), tuple(a)))  # type: ignore[arg-type]

    def _count_imu(self, s: _ImuStream) -> None:
        """Fold the channels' saturation counts into the counters (before a reset)."""
        name = s.imu.spec.name
        for ch in ("gyro", "accel"):
            c = getattr(s.imu, ch)
            self.counters[f"{name}_{ch}_saturated"] += c.saturated
            c.saturated = 0

    def _flush_mag(self, m: _MagStream) -> None:
        if not m.pending:
            return
        pending, m.pending = m.pending, []
        t = np.array([p[1] for p in pending])
        q = np.array([p[2] for p in pending])
        try:
            b_N = self.env.b_N(t)
        except ValueError as exc:
            self._fault(exc)
            m.mag.sample(np.zeros((len(pending), 3)))  # the noise stays on the index
            return
        b_B = rotate_rows_N_to_B(q, b_N)
        dipoles = np.array([p[3] for p in pending], dtype=float).reshape(len(pending), -1)
        scale = None
        if self.noise_scale is not None:
            scale = np.array([self.noise_scale(m.mag.spec.name, p[0]) for p in pending])
        out = m.mag.sample(b_B, dipoles if m.mag.spec.torquers else None, scale)
        if self.record:
            name = m.mag.spec.name
            for (t_ns, *_), b in zip(pending, out.tolist(), strict=True):
                self._keep(MagnetometerReading(name, t_ns, tuple(b)))  # type: ignore[arg-type]

    def _flush_sun(self, u: _SunStream) -> None:
        if not u.pending:
            return
        pending, u.pending = u.pending, []
        sun_B, lit = self._sun_truth(pending)
        sensor = u.sensor
        name, kind = sensor.spec.name, sensor.spec.type
        zero = (0.0, 0.0, 0.0)
        ns = self.noise_scale
        for (t_ns, *_), s_B, f in zip(pending, sun_B, lit, strict=True):
            out = sensor.sample(s_B, f, 1.0 if ns is None else ns(name, t_ns))
            if not self.record:
                continue
            if kind == "coarse":
                self._keep(SunSensorReading(name, t_ns, kind, out.output, zero, True, ""))
            elif out.valid:
                self._keep(SunSensorReading(name, t_ns, kind, 0.0, out.vector_S, True, ""))
            elif self.keep_invalid:
                self._keep(SunSensorReading(name, t_ns, kind, 0.0, zero, False, out.reason))

    def _sun_truth(self, pending: list[tuple[int, float, quat.Quat]]
                   ) -> tuple[list[list[float]], list[float]]:
        """The Sun in body axes (unit rows) and the illumination at the pending samples'
        times and attitudes. The cells of a spacecraft sample at the same instants with
        the same ``q_NB``: the last batch's result is reused when both match (the very
        same evaluation, so the same bits), one environment call for all the cells."""
        n = len(pending)
        if self._no_sun:
            return [[0.0, 0.0, 0.0]] * n, [0.0] * n
        t = np.array([p[1] for p in pending])
        q = np.array([p[2] for p in pending])
        key = (t.tobytes(), q.tobytes())
        memo = self._sun_memo
        if memo is not None and memo[0] == key:
            return memo[1], memo[2]
        try:
            sun_N, lit = self.env.sun_N(t), self.env.illumination(t)
        except ValueError as exc:
            self._fault(exc)
            sun_N, lit = np.zeros((n, 3)), np.zeros(n)
        out = (rotate_rows_N_to_B(q, sun_N).tolist(), lit.tolist())
        self._sun_memo = (key, *out)
        return out

    def _count_mag(self, m: _MagStream) -> None:
        """Fold the channel's saturation count into the stream's (before a reset)."""
        self._flush_mag(m)
        m.saturated += m.mag.channel.saturated
        m.mag.channel.saturated = 0

    def _count_sun(self, u: _SunStream) -> None:
        """Fold the sensor's invalid counts into the counters (before a reset)."""
        self._flush_sun(u)
        for reason, c in u.sensor.invalid.items():
            self.counters[f"{u.sensor.spec.name}_invalid_{reason}"] += c
        u.sensor.invalid.clear()

    def flush(self) -> None:
        """Compute every IMU, magnetometer and sun sensor sample taken so far."""
        for s in self.imus:
            self._flush_imu(s)
        for m in self.mags:
            self._flush_mag(m)
        for u in self.suns:
            self._flush_sun(u)

    def take(self) -> list[Reading]:
        """Readings since the last call, in time order (ties: IMUs, star trackers,
        magnetometers, sun sensors, each in their parameter order)."""
        self.flush()
        if not self.readings:
            return []
        items = sorted(self.readings, key=lambda r: (r[0], r[1]))
        self.readings.clear()
        return [r for _, _, r in items]

    def snapshot(self) -> dict[str, int]:
        for s in self.imus:
            self._count_imu(s)
        for m in self.mags:
            self._count_mag(m)
        for u in self.suns:
            self._count_sun(u)
        out = dict(self.counters)
        for s in self.imus:
            out[f"{s.imu.spec.name}_samples"] = s.samples
        for m in self.mags:
            out[f"{m.mag.spec.name}_samples"] = m.samples
            out[f"{m.mag.spec.name}_saturated"] = m.saturated
        for u in self.suns:
            name = u.sensor.spec.name
            out[f"{name}_samples"] = u.samples
            if u.sensor.spec.type == "fine":  # a coarse cell is always valid
                for reason in ("fov", "umbra"):
                    out.setdefault(f"{name}_invalid_{reason}", 0)
        for i, s in enumerate(self.torquers):
            out[f"{s.name}_dipole_clipped"] = self.dipole_limits.clipped[i]
        return out

    # -- wheel commands ----------------------------------------------------------------
    @property
    def net_motor_commands(self) -> tuple[float, ...]:
        return self.wheel_commands.net  # type: ignore[return-value]

    @property
    def held_dipole_commands(self) -> tuple[float, ...]:
        """The magnetorquers' held commanded dipoles [A m²], before the clipping."""
        return self.magnetorquer_commands.net  # type: ignore[return-value]


def lvlh_quaternions(r_N: np.ndarray, v_N: np.ndarray) -> list[quat.Quat]:
    """``q_NL`` (w, x, y, z) per row of positions and velocities (n, 3), N axes: LVLH as
    ``environment.tle.lvlh_quaternion`` (z to nadir, y against h = r × v)."""
    z = -r_N / np.linalg.norm(r_N, axis=1)[:, None]
    h = np.cross(r_N, v_N)
    y = -h / np.linalg.norm(h, axis=1)[:, None]
    x = np.cross(y, z)
    m = np.stack([x, y, z], axis=2)  # columns x, y, z: R_NL
    return [quat.from_rotation_matrix(row) for row in m.tolist()]

