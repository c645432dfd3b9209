"""The devices of one spacecraft on the simulation grid (no ROS): wheel commands, the
IMUs and star trackers sampled on their own grids, their typed readings and counters.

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
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..core import quaternion as quat
from ..core.clocked import WheelsSample
from ..core.commands import NEVER, WheelCommands
from .imu import Imu, ImuSpec
from .orbit import CircularOrbit
from .star_tracker import StarTracker, StarTrackerSpec

MAX_READINGS = 100_000  # readings kept for take(); older ones are dropped, counted
IMU_BATCH = 512  # IMU samples computed together


@dataclass(frozen=True)
class ImuReading:
    """One IMU sample: rate [rad/s] and specific force [m/s²], mount axes."""

    name: str
    stamp_ns: int
    rate_M: quat.Vec3
    accel_M: quat.Vec3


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


Reading = ImuReading | StarTrackerReading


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


class DeviceHub:
    """Wheel commands, sensors and their readings; see the module text."""

    def __init__(self, propagator, commands, wheel_names: Sequence[str],
                 imus: Sequence[tuple[ImuSpec, int]],
                 trackers: Sequence[tuple[StarTrackerSpec, int]],
                 mass: float, sun_N: Sequence[float], orbit: CircularOrbit | None,
                 omega_dot: Callable[[quat.Vec3], quat.Vec3], command_timeout_ns: int) -> None:
        self.prop = propagator
        self.commands = commands  # the wrench commands: the net force for accelerometers
        self.wheel_names = tuple(wheel_names)
        self.wheel_index = {n: i for i, n in enumerate(self.wheel_names)}
        self.wheel_commands = WheelCommands(len(self.wheel_names), command_timeout_ns)
        self.imus = [_ImuStream(s, n, mass) for s, n in imus]
        self.trackers = [_TrackerStream(s, n, sun_N) for s, n in trackers]
        self.orbit = orbit
        if orbit is not None:
            self._n = orbit.mean_motion
            self._q_LN0 = quat.conjugate(orbit.q_NL(0.0))
        self.omega_dot = omega_dot
        self.record = True
        self.keep_invalid = False
        self.readings: deque[tuple[int, int, Reading]] = deque()
        self.counters: Counter[str] = Counter()
        self._order = {**{s.imu.spec.name: i for i, s in enumerate(self.imus)},
                       **{t.tracker.spec.name: len(self.imus) + i
                          for i, t in enumerate(self.trackers)}}
        self._next_sample = 0

    # -- the clocked simulation's hooks ------------------------------------------------
    def update(self, t_ns: int) -> None:
        if self.wheel_names and self.wheel_commands.update(t_ns):
            self.prop.set_motor_commands(self.wheel_commands.net)

    def next_event_ns(self) -> int:
        return self.wheel_commands.next_event_ns() if self.wheel_names else NEVER

    def next_sample_step(self) -> int:
        return self._next_sample

    def _update_next(self) -> None:
        nxt = NEVER
        for s in self.imus:
            nxt = min(nxt, s.next_k * s.steps)
        for t in self.trackers:
            nxt = min(nxt, t.next_k * t.steps)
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
        self._update_next()

    def extras(self) -> tuple[WheelsSample | None, quat.Quat | None]:
        wheels = None
        if self.wheel_names:
            p = self.prop
            wheels = WheelsSample(tuple(p.angles), tuple(p.speeds), tuple(p.applied))
        q_LB = None
        if self.orbit is not None:
            # L turns uniformly about y_L at −n: q_NL(t) = q_NL(0) ⊗ (cos(nt/2), 0,
            # −sin(nt/2), 0), so q_LB = (cos(nt/2), 0, sin(nt/2), 0) ⊗ q_NL(0)* ⊗ q_NB
            half = 0.5 * self._n * self.prop.t
            turn = (math.cos(half), 0.0, math.sin(half), 0.0)
            q_LB = quat.multiply(turn, quat.multiply(self._q_LN0, self.prop.state[0]))
        return wheels, q_LB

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
        if not keep_commands:
            self.wheel_commands.clear()
            if self.wheel_names:
                self.prop.set_motor_commands(self.wheel_commands.net)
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
        out = tr.sample(q, w)
        name = tr.spec.name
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
        rate, acc = s.imu.sample(w, wd, f)
        name = s.imu.spec.name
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

    def flush(self) -> None:
        """Compute every IMU sample taken so far."""
        for s in self.imus:
            self._flush_imu(s)

    def take(self) -> list[Reading]:
        """Readings since the last call, in time order (ties: IMUs, then trackers, in
        their parameter order)."""
        self.flush()
        if not self.readings:
            return []
        items = sorted(self.readings, key=lambda r: (r[0], r[1]))
        self.readings.clear()
        return [r for _, _, r in items]

    def snapshot(self) -> dict[str, int]:
        for s in self.imus:
            self._count_imu(s)
        out = dict(self.counters)
        for s in self.imus:
            out[f"{s.imu.spec.name}_samples"] = s.samples
        return out

    # -- wheel commands ----------------------------------------------------------------
    @property
    def net_motor_commands(self) -> tuple[float, ...]:
        return self.wheel_commands.net  # type: ignore[return-value]

