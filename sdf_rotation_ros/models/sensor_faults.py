"""Sensor faults (issue 23) on the readings of ``models/devices.py``, with no ROS import.

A reading is judged by the fault its device had at the reading's stamp (a sample taken at
or after the step a fault acts from is faulted). Per mode, for a star tracker,
magnetometer, sun sensor, or one channel of an IMU (``<imu>.gyro``: ``rate_M``,
``<imu>.accel``: ``accel_M``):

- ``off``: no output. A star tracker, magnetometer or sun sensor reading is dropped; an
  IMU channel's vector becomes zero with ``gyro_valid``/``accel_valid`` false (a ROS
  ``Imu`` then carries -1 in that covariance's first element, its "no data"), and a
  reading with both channels off is dropped.
- ``stuck``: the device's (channel's) last output before the fault, with fresh stamps; no
  output yet: as ``off``.
- ``bias``: ``value`` added: to ``rate_M``/``accel_M``/``b_S`` [sensor axes], to a coarse
  cell's ``output``; a fine sun sensor's ``vector_S`` plus the bias, normalised again; a
  star tracker's attitude turned by the rotation vector ``value`` [rad] in sensor axes
  (``q_NB ⊗ q_BS ⊗ exp(value) ⊗ q_BS*``).
- ``intermittent``: each sample dropped with probability ``value[0]``, one uniform draw
  per sample of the device while the fault is on, from a stream of its own (seed: the
  device's ``seed`` and its name), restarted by a reset: the same run gives the same
  drops, however its steps were requested.
- ``delayed``: each sample handed out once the simulation time reaches its stamp +
  ``value[0]``, stamped with its measurement time.
- ``garbage``: the reading is unchanged here; :meth:`SensorFaults.garbage` says so to the
  buses, which send it with a bad checksum or CRC.

Counters: ``<device>_fault_dropped`` (off, stuck with nothing to repeat, intermittent),
``<device>_fault_delayed``.
"""

from __future__ import annotations

import heapq
import math
import zlib
from collections import Counter
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..core import quaternion as quat


def _rotation(v: Sequence[float]) -> quat.Quat:
    """exp of the rotation vector ``v`` [rad] as a unit quaternion (w, x, y, z)."""
    x, y, z = (float(c) for c in v)
    angle = math.sqrt(x * x + y * y + z * z)
    if angle == 0.0:
        return (1.0, 0.0, 0.0, 0.0)
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), x * s, y * s, z * s)


def _add(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


class SensorFaults:
    """Applies a run's sensor faults to its readings (see the module text).

    ``timeline``: the run's ``faults.FaultTimeline``; ``seeds``: each sensor device's seed
    (``<imu>.gyro`` and ``<imu>.accel`` the IMU's); ``q_BS``: each star tracker's mount."""

    def __init__(self, timeline: Any, seeds: dict[str, int],
                 q_BS: dict[str, quat.Quat]) -> None:
        self.timeline = timeline
        self.seeds = dict(seeds)
        self.q_BS = dict(q_BS)
        self.counters: Counter[str] = Counter()
        self.reset()

    def reset(self) -> None:
        """Forget the last outputs, restart the drop streams, drop what was held back."""
        self._last: dict[str, Any] = {}
        self._rng: dict[str, np.random.Generator] = {}
        self._held: list[tuple[int, int, Any]] = []
        self._seq = 0

    @property
    def holding(self) -> bool:
        """Delayed readings are held back."""
        return bool(self._held)

    def _uniform(self, device: str) -> float:
        rng = self._rng.get(device)
        if rng is None:
            rng = np.random.default_rng([self.seeds.get(device, 0), 23,
                                         zlib.crc32(device.encode())])
            self._rng[device] = rng
        return float(rng.random())

    def observe(self, readings: Sequence[Any]) -> None:
        """Note each device's last output (no fault anywhere: nothing else to do)."""
        last = self._last
        for r in readings:
            if hasattr(r, "rate_M"):
                last[f"{r.name}.gyro"] = r.rate_M
                last[f"{r.name}.accel"] = r.accel_M
            elif getattr(r, "valid", True):
                last[r.name] = r

    def apply(self, readings: Sequence[Any], now_ns: int) -> list[Any]:
        """``readings`` (in time order) as the faults make them, plus the delayed ones now
        due (at ``now_ns``), in time order."""
        at = self.timeline.at
        out: list[Any] = []
        for raw in readings:
            name, t = raw.name, raw.stamp_ns
            if hasattr(raw, "rate_M"):
                r = self._imu(raw, at(f"{name}.gyro", t), at(f"{name}.accel", t))
                if r is None:
                    continue
                delay = self._delay(r, f"{name}.gyro") or self._delay(r, f"{name}.accel")
            else:
                r = self._one(raw, at(name, t))
                if r is None:
                    continue
                delay = self._delay(r, name)
            if delay:
                heapq.heappush(self._held, (r.stamp_ns + delay, self._seq, r))
                self._seq += 1
            else:
                out.append(r)
        if self._held and self._held[0][0] <= now_ns:
            while self._held and self._held[0][0] <= now_ns:
                out.append(heapq.heappop(self._held)[2])
            out.sort(key=lambda r: r.stamp_ns)  # stable: ties keep the devices' order
        return out

    def _delay(self, r: Any, device: str) -> int:
        f = self.timeline.at(device, r.stamp_ns)
        if f is None or f.mode != "delayed":
            return 0
        self.counters[f"{device}_fault_delayed"] += 1
        return round(f.value[0] * 1e9)

    def _dropped(self, device: str) -> None:
        self.counters[f"{device}_fault_dropped"] += 1

    def _one(self, r: Any, fault: Any) -> Any:
        """A star tracker, magnetometer or sun sensor reading under ``fault``."""
        name = r.name
        if fault is None or fault.mode in ("garbage", "delayed"):
            if getattr(r, "valid", True):
                self._last[name] = r
            return r
        mode = fault.mode
        if mode == "off":
            self._dropped(name)
            return None
        if mode == "intermittent":
            if self._uniform(name) < fault.value[0]:
                self._dropped(name)
                return None
            self._last[name] = r
            return r
        if mode == "stuck":
            last = self._last.get(name)
            if last is None:
                self._dropped(name)
                return None
            return replace(last, stamp_ns=r.stamp_ns)
        if mode == "bias":
            return self._bias(r, fault.value)
        return r  # noise: applied by the sensor model (not here)

    def _bias(self, r: Any, b: Sequence[float]) -> Any:
        if hasattr(r, "b_S"):
            return replace(r, b_S=_add(r.b_S, b))
        if hasattr(r, "covariance_N"):  # a star tracker
            if not r.valid:
                return r
            q_BS = self.q_BS[r.name]
            turn = quat.multiply(quat.multiply(q_BS, _rotation(b)), quat.conjugate(q_BS))
            return replace(r, q_NB=quat.normalize(quat.multiply(r.q_NB, turn)))
        if r.kind == "coarse":
            return replace(r, output=r.output + b[0])
        if not r.valid:
            return r
        v = _add(r.vector_S, b)
        n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        if n == 0.0:
            return r
        return replace(r, vector_S=(v[0] / n, v[1] / n, v[2] / n))

    def _imu(self, r: Any, gyro: Any, accel: Any) -> Any:
        """An IMU reading with its two channels' faults; None when neither has output."""
        if gyro is None and accel is None:
            self._last[f"{r.name}.gyro"] = r.rate_M
            self._last[f"{r.name}.accel"] = r.accel_M
            return r
        rate, ok_rate = self._channel(f"{r.name}.gyro", r.rate_M, gyro)
        acc, ok_acc = self._channel(f"{r.name}.accel", r.accel_M, accel)
        if not (ok_rate or ok_acc):
            return None
        return replace(r, rate_M=rate, accel_M=acc, gyro_valid=ok_rate, accel_valid=ok_acc)

    def _channel(self, device: str, v: quat.Vec3, fault: Any) -> tuple[quat.Vec3, bool]:
        zero = (0.0, 0.0, 0.0)
        if fault is None or fault.mode in ("garbage", "delayed"):
            self._last[device] = v
            return v, True
        mode = fault.mode
        if mode == "off":
            self._dropped(device)
            return zero, False
        if mode == "intermittent":
            if self._uniform(device) < fault.value[0]:
                self._dropped(device)
                return zero, False
            self._last[device] = v
            return v, True
        if mode == "stuck":
            last = self._last.get(device)
            if last is None:
                self._dropped(device)
                return zero, False
            return last, True
        if mode == "bias":
            return _add(v, fault.value), True
        return v, True

    def garbage(self, device: str, stamp_ns: int) -> bool:
        """The device (a sensor, or an IMU by its name: either channel) is in ``garbage``
        mode at ``stamp_ns``: the buses send its reading with a bad checksum or CRC."""
        if not self.timeline.ever:  # no fault since the start or the reset
            return False
        at = self.timeline.at
        for d in (device, f"{device}.gyro", f"{device}.accel"):
            f = at(d, stamp_ns)
            if f is not None and f.mode == "garbage":
                return True
        return False
