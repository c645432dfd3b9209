"""Fault injection (issue 23), with no ROS import: the fault table (which devices of a
configuration can fail, in which modes, with which value) and its one validation, used by
every way in (runtime parameters, schedules, the test-conductor telecommand, campaigns).

A fault is (device, mode, value); one per device at a time, mode ``none`` clears it. The
devices, in :func:`device_order` (the index of telecommand ``0x1891`` SET_FAULT):

- sensors: each IMU's ``<imu>.gyro`` and ``<imu>.accel``, each star tracker,
  magnetometer and sun sensor: modes :data:`SENSOR_MODES`;
- wheels (:data:`WHEEL_MODES`), magnetorquers (:data:`TORQUER_MODES`), wrench
  application points (:data:`POINT_MODES`);
- bus links: ``ccsds_udp`` and ``uart.<device>`` for each device UART
  (:data:`LINK_MODES`).

Values: ``bias`` 3 numbers in sensor axes (1 for a coarse sun sensor's scalar output; for a
star tracker a rotation vector [rad] in sensor axes); ``noise`` 1 (the factor on every
noise sigma, >= 0); ``intermittent``, ``drop``, ``corrupt`` 1 probability in [0, 1];
``delayed``, ``delay`` 1 time [s] in [0, :data:`MAX_DELAY_S`]; ``seized`` 1 time [s] > 0
(the wheel's speed goes to zero over it); ``derated`` 1 torque [N m] >= 0 (the new
``max_torque``); every other mode none.

YAML 1.1 reads an unquoted ``off`` as the boolean false (in parameter files, schedules and
``ros2 param set``): a mode of ``False`` is taken as ``off``; ``True`` (``on``, ``yes``) is
refused with the quoting to write.
"""

from __future__ import annotations

import bisect
import heapq
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .config import SimConfig

NEVER = 2**63 - 1  # later than any event (as core.commands.NEVER)

SENSOR_MODES = ("none", "off", "stuck", "bias", "noise", "intermittent", "delayed", "garbage")
WHEEL_MODES = ("none", "off", "stuck", "seized", "derated")
TORQUER_MODES = ("none", "off", "stuck", "reversed")
POINT_MODES = ("none", "off", "stuck")
LINK_MODES = ("none", "drop", "delay", "corrupt")
# uint8 mode codes of telecommand 0x1891 SET_FAULT (one numbering for every class; a code
# of a mode the device's class does not have is refused like a mode name)
MODE_CODES = {m: i for i, m in enumerate(dict.fromkeys(
    SENSOR_MODES + WHEEL_MODES + TORQUER_MODES + POINT_MODES + LINK_MODES))}
MODES_BY_CODE = {i: m for m, i in MODE_CODES.items()}
MAX_DELAY_S = 3600.0  # a delayed sensor or link: at most an hour
MAX_NOISE_FACTOR = 1e6
MAX_VALUE = 1e6  # a bias component, a seizure time, a derated torque: far beyond any device

KINDS = ("imu_gyro", "imu_accel", "star_tracker", "magnetometer", "sun_sensor", "wheel",
         "magnetorquer", "point", "link")


class FaultError(ValueError):
    """A fault that cannot be applied: one line saying why."""


@dataclass(frozen=True)
class Fault:
    """One fault: ``device`` in ``mode`` with ``value`` (see the module text)."""

    device: str
    mode: str
    value: tuple[float, ...] = ()

    @property
    def active(self) -> bool:
        return self.mode != "none"


@dataclass(frozen=True)
class FaultDevice:
    """A device that can fail: its name, kind (:data:`KINDS`) and index in its kind's
    list in the configuration (a wheel's in ``wheel_names``, a point's in
    ``application_point_names``; for a link 0 = ``ccsds_udp``, k + 1 = the k-th UART)."""

    name: str
    kind: str
    index: int

    @property
    def modes(self) -> tuple[str, ...]:
        return _MODES[self.kind]


_MODES = {"imu_gyro": SENSOR_MODES, "imu_accel": SENSOR_MODES, "star_tracker": SENSOR_MODES,
          "magnetometer": SENSOR_MODES, "sun_sensor": SENSOR_MODES, "wheel": WHEEL_MODES,
          "magnetorquer": TORQUER_MODES, "point": POINT_MODES, "link": LINK_MODES}


def devices(config: SimConfig) -> dict[str, FaultDevice]:
    """Every device of ``config`` that can fail, by name, in :func:`device_order`."""
    out: list[FaultDevice] = []
    for i, s in enumerate(config.imus):
        out += [FaultDevice(f"{s.name}.gyro", "imu_gyro", i),
                FaultDevice(f"{s.name}.accel", "imu_accel", i)]
    out += [FaultDevice(s.name, "star_tracker", i) for i, s in enumerate(config.star_trackers)]
    out += [FaultDevice(s.name, "magnetometer", i) for i, s in enumerate(config.magnetometers)]
    out += [FaultDevice(s.name, "sun_sensor", i) for i, s in enumerate(config.sun_sensors)]
    out += [FaultDevice(n, "wheel", i) for i, n in enumerate(config.wheel_names)]
    out += [FaultDevice(s.name, "magnetorquer", i) for i, s in enumerate(config.magnetorquers)]
    out += [FaultDevice(n, "point", i) for i, n in enumerate(config.points)]
    if config.ccsds_udp is not None:
        out.append(FaultDevice("ccsds_udp", "link", 0))
    out += [FaultDevice(f"uart.{s.name}", "link", i + 1) for i, s in enumerate(config.uarts)]
    return {d.name: d for d in out}


def device_order(config: SimConfig) -> list[str]:
    """The devices' names in the order of SET_FAULT's uint16 device index: IMU channels
    (``<imu>.gyro``, ``<imu>.accel`` per IMU), star trackers, magnetometers, sun sensors,
    wheels, magnetorquers, application points (each in its parameter list's order),
    ``ccsds_udp`` when enabled, then ``uart.<device>`` per UART."""
    return list(devices(config))


def _value_rule(kind: str, mode: str, coarse: bool) -> tuple[int, float, float] | None:
    """(length, low, high) of ``mode``'s value for a device of ``kind``; None: no value."""
    if mode == "bias":
        return (1 if coarse else 3), -MAX_VALUE, MAX_VALUE
    if mode == "noise":
        return 1, 0.0, MAX_NOISE_FACTOR
    if mode in ("intermittent", "drop", "corrupt"):
        return 1, 0.0, 1.0
    if mode in ("delayed", "delay"):
        return 1, 0.0, MAX_DELAY_S
    if mode == "seized":
        return 1, 1e-9, MAX_VALUE
    if mode == "derated":
        return 1, 0.0, MAX_VALUE
    return None


def value_length(config: SimConfig, device: str, mode: str) -> int:
    """How many numbers ``mode`` takes for ``device`` (0: none); ``FaultError`` for an
    unknown device or mode (SET_FAULT's value[4] carries this many, the rest ignored)."""
    table = devices(config)
    if device not in table:
        raise FaultError(f"unknown fault device {device!r}")
    d = table[device]
    if mode not in d.modes:
        raise FaultError(f"{device}: unknown mode {mode!r} (modes: {', '.join(d.modes)})")
    coarse = d.kind == "sun_sensor" and config.sun_sensors[d.index].type == "coarse"
    rule = _value_rule(d.kind, mode, coarse)
    return 0 if rule is None else rule[0]


def mode_name(mode: Any) -> str:
    """A mode as given (a string, or YAML 1.1's boolean of an unquoted ``off``) as its
    name; :class:`FaultError` for what is not one."""
    if mode is False:
        return "off"  # YAML 1.1: an unquoted off
    if mode is True:
        raise FaultError("mode true: YAML reads an unquoted on/yes/true as a boolean; "
                         "write the mode in quotes (mode: 'off', mode: \"stuck\")")
    if not isinstance(mode, str):
        raise FaultError(f"mode {mode!r}: expected a string")
    return mode


def check(config: SimConfig, device: Any, mode: Any, value: Sequence[Any] = ()) -> Fault:
    """The fault (``device``, ``mode``, ``value``) for ``config``, validated: an unknown
    device or mode, a value of the wrong length, a non-finite or out-of-range value is a
    :class:`FaultError` (one line)."""
    table = devices(config)
    if not isinstance(device, str) or device not in table:
        known = ", ".join(list(table)[:12]) + (" …" if len(table) > 12 else "")
        raise FaultError(f"unknown fault device {device!r} (known: {known or 'none'})")
    d = table[device]
    name = mode_name(mode)
    if name not in d.modes:
        raise FaultError(f"{device}: unknown mode {name!r} for a {d.kind.replace('_', ' ')} "
                         f"(modes: {', '.join(d.modes)})")
    try:
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise FaultError(f"{device} {name}: value {value!r} is not a list of numbers"
                         ) from None
    coarse = d.kind == "sun_sensor" and config.sun_sensors[d.index].type == "coarse"
    rule = _value_rule(d.kind, name, coarse)
    if rule is None:
        if values:
            raise FaultError(f"{device} {name}: takes no value, got {len(values)}")
        return Fault(device, name)
    n, lo, hi = rule
    if len(values) != n:
        raise FaultError(f"{device} {name}: value needs {n} number{'s' if n > 1 else ''}, "
                         f"got {len(values)}")
    for v in values:
        if not math.isfinite(v):
            raise FaultError(f"{device} {name}: value {v!r} is not finite")
        if not lo <= v <= hi:
            raise FaultError(f"{device} {name}: value {v:.17g} outside [{lo:g}, {hi:g}]")
    return Fault(device, name, values)


class FaultTimeline:
    """The faults of one run in simulation time: :meth:`push` queues a fault acting from
    ``t_ns`` (already on the physics grid); :meth:`update` applies those due at a step
    (``on_change`` is called for each, in push order for one time), so faults are an event
    source of the clocked simulation like commands. :meth:`at` answers which fault a
    device had at a past time (a sensor sample's stamp, a datagram's send time);
    :meth:`take_changes` hands out what changed since the last call."""

    def __init__(self) -> None:
        self._pending: list[tuple[int, int, Fault]] = []
        self._seq = 0
        self.active: dict[str, Fault] = {}  # device -> its fault now (none: absent)
        self._history: dict[str, tuple[list[int], list[Fault]]] = {}
        self._changes: list[tuple[int, Fault]] = []
        self.on_change: Callable[[int, Fault], None] | None = None

    def push(self, t_ns: int, fault: Fault) -> None:
        heapq.heappush(self._pending, (int(t_ns), self._seq, fault))
        self._seq += 1

    @property
    def pending(self) -> int:
        return len(self._pending)

    @property
    def ever(self) -> bool:
        """A fault has been applied since the start or the last reset."""
        return bool(self._history)

    def next_event_ns(self) -> int:
        return self._pending[0][0] if self._pending else NEVER

    def update(self, t_ns: int) -> None:
        """Apply every queued fault due at or before ``t_ns`` (from ``t_ns``: the step)."""
        while self._pending and self._pending[0][0] <= t_ns:
            _, _, fault = heapq.heappop(self._pending)
            self._apply(t_ns, fault)

    def _apply(self, t_ns: int, fault: Fault) -> None:
        old = self.active.get(fault.device)
        if old == fault or (old is None and not fault.active):
            return
        if fault.active:
            self.active[fault.device] = fault
        else:
            self.active.pop(fault.device, None)
        times, faults = self._history.setdefault(fault.device, ([], []))
        if times and times[-1] == t_ns:  # two changes at one step: the later wins
            faults[-1] = fault
        else:
            times.append(t_ns)
            faults.append(fault)
        self._changes.append((t_ns, fault))
        if self.on_change is not None:
            self.on_change(t_ns, fault)

    def at(self, device: str, t_ns: int) -> Fault | None:
        """The active fault of ``device`` at ``t_ns`` (None: none)."""
        h = self._history.get(device)
        if h is None:
            return None
        k = bisect.bisect_right(h[0], t_ns) - 1
        if k < 0:
            return None
        f = h[1][k]
        return f if f.active else None

    def take_changes(self) -> list[tuple[int, Fault]]:
        """(time it acts from [ns], fault) of every change since the last call, in order."""
        out, self._changes = self._changes, []
        return out

    def reset(self, t_ns: int) -> None:
        """Every fault cleared from ``t_ns`` (each clearing reported and passed to
        ``on_change``), nothing queued, the history forgotten (a reset may take the time
        back)."""
        self._pending.clear()
        self._history.clear()
        for device in list(self.active):
            fault = Fault(device, "none")
            del self.active[device]
            self._changes.append((t_ns, fault))
            if self.on_change is not None:
                self.on_change(t_ns, fault)

    def forget_before(self, t_ns: int) -> None:
        """Drop the history of changes older than what is still asked about (bounded)."""
        for times, faults in self._history.values():
            k = bisect.bisect_right(times, t_ns) - 1
            if k > 0:
                del times[:k]
                del faults[:k]
