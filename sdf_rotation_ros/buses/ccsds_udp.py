"""The CCSDS/UDP bus: telecommands in on one UDP socket, telemetry out to one address
(cFS conventions; packets in :mod:`.ccsds`, the byte layouts in the interface control
document, docs/reference/icd.md).

- :meth:`CcsdsUdpPort.poll` takes at most ``MAX_DATAGRAMS_PER_POLL`` datagrams (the rest
  wait in the socket for the next poll, so a flood cannot hold a tick) and hands each
  valid command to the simulator at the poll time, through the same checks, frames,
  timeouts and counters as a ROS command; a bus command has no stamp: it acts on receipt
  (the poll time) in both ``command_timing`` modes.
- :meth:`CcsdsUdpPort.emit` sends, in time order, one packet per IMU, star tracker,
  magnetometer and fine sun sensor reading, one coarse sun sensor packet per instant at
  which any coarse sensor sampled (each coarse sensor's latest output), a truth, a wheels
  and a magnetorquers packet per publication and housekeeping at the first publication of
  each second of simulation time.

Issue 23: telecommand ``0x1891`` fc 1 SET_FAULT (the test conductor's) puts a device in
a fault mode through :meth:`Simulator.set_fault`, from the poll time; a sensor in mode
``garbage`` sends its packets with a wrong Packet Error Control field (:mod:`.ccsds`);
the link's own faults (device ``ccsds_udp``: drop, delay, corrupt) act on every datagram
in and out through :mod:`.link_faults` (counted ``ccsds_udp_fault_*``).

Counters and sequence counts live as long as the port (the node): a ResetSimulation
changes neither (sequence counts run on, as a ground system expects of a stream), only
RESET_COUNTERS zeroes the counters; housekeeping restarts its 1 Hz grid when the stamps go
back.
"""

from __future__ import annotations

import errno
import socket
import struct
from collections.abc import Sequence
from typing import Any

from ..config import ConfigError, SimConfig
from ..core.checks import clip
from ..faults import MODES_BY_CODE, FaultError, device_order, value_length
from ..models.magnetometer import MagnetometerReading
from ..models.sun_sensor import SunSensorReading
from ..simulator import ImuReading, Reading, Sample, Simulator, StarTrackerReading
from .base import Warn
from .ccsds import (
    CMD_MID,
    COARSE_SUN_MID,
    FAULT_MID,
    FC_MAGNETORQUER_DIPOLE,
    FC_NOOP,
    FC_RESET_COUNTERS,
    FC_SET_FAULT,
    FC_WHEEL_TORQUE,
    FC_WRENCH,
    FINE_SUN_MID,
    HK_MID,
    IMU_MID,
    MAGNETOMETER_MID,
    MAGNETORQUERS_MID,
    MAX_FINE_SUN_SENSORS,
    MAX_IMUS,
    MAX_MAGNETOMETERS,
    MAX_TRACKERS,
    ORDER,
    SEQ_MODULO,
    TC_HEADER_LEN,
    TRACKER_MID,
    TRUTH_MID,
    WHEELS_MID,
    PacketError,
    Telecommand,
    apid_of,
    decode_command,
    encode_telemetry,
)
from .link_faults import LinkFaults
from .specs import CcsdsUdpSpec

NAME = "ccsds_udp"
MAX_DATAGRAMS_PER_POLL = 256
RECV_BUFFER = 1 << 20  # [bytes] socket receive buffer asked for (the kernel may cap it)
HEX_BYTES = 32  # bytes of a bad datagram shown in the log
HK_PERIOD_NS = 1_000_000_000
# housekeeping uint32 counters, in packet order (after command and error counters)
HK_COUNTERS = ("datagrams", "bad_length", "bad_checksum", "unknown_id", "bad_function_code",
               "rejected")


class CcsdsUdpPort:
    """CCSDS Space Packets over UDP on a :class:`Simulator` (see the module doc)."""

    name = NAME

    def __init__(self, spec: CcsdsUdpSpec, sim: Simulator, warn: Warn) -> None:
        """Bind ``spec.listen_address:listen_port`` (0: a port the OS picks, see
        :attr:`listen_port`); ``ConfigError`` (one line) if it cannot be bound."""
        self.spec = spec
        self.sim = sim
        self.warn = warn
        self.header = spec.header
        self.order = ORDER[spec.byte_order]
        self.destination = (spec.telemetry_address, spec.telemetry_port)
        cfg: SimConfig = sim.config
        coarse = [s.name for s in cfg.sun_sensors if s.type == "coarse"]
        fine = [s.name for s in cfg.sun_sensors if s.type == "fine"]
        for what, n, most in (("IMUs", len(cfg.imus), MAX_IMUS),
                              ("star trackers", len(cfg.star_trackers), MAX_TRACKERS),
                              ("magnetometers", len(cfg.magnetometers), MAX_MAGNETOMETERS),
                              ("fine sun sensors", len(fine), MAX_FINE_SUN_SENSORS)):
            if n > most:
                raise ConfigError(f"ccsds_udp: {n} {what}, but the telemetry ids have room for "
                                  f"{most}")
        self.wheel_names = cfg.wheel_names
        self.torquer_names = tuple(m.name for m in cfg.magnetorquers)
        self.point_names = list(cfg.points)
        self.imu_index = {s.name: k for k, s in enumerate(cfg.imus)}
        self.tracker_index = {s.name: k for k, s in enumerate(cfg.star_trackers)}
        self.magnetometer_index = {s.name: k for k, s in enumerate(cfg.magnetometers)}
        self.coarse_index = {n: k for k, n in enumerate(coarse)}
        self.fine_index = {n: k for k, n in enumerate(fine)}
        o = self.order
        self._wrench = struct.Struct(f"{o}B7x6d")
        self._hk = struct.Struct(f"{o}BBH6I")
        self._truth = struct.Struct(f"{o}7d")
        self._imu = struct.Struct(f"{o}6d")
        self._tracker = struct.Struct(f"{o}4dB7x")
        self._wheels = struct.Struct(f"{o}{2 * len(self.wheel_names)}d")
        self._magnetometer = struct.Struct(f"{o}3d")
        self._coarse = struct.Struct(f"{o}{len(coarse)}d")
        self._fine = struct.Struct(f"{o}3dB7x")
        self._torquers = struct.Struct(f"{o}{len(self.torquer_names)}d")
        # the actuator commands, one float64 per device in its list's order: function code
        # -> (payload layout, device names, the Simulator's entry point, source name)
        self._actuators = {
            fc: (struct.Struct(f"{o}{len(names)}d"), names, method, f"{NAME}/{source}")
            for fc, names, method, source in (
                (FC_WHEEL_TORQUE, self.wheel_names, sim.wheel_command, "wheel_torque"),
                (FC_MAGNETORQUER_DIPOLE, self.torquer_names,
                 sim.magnetorquer_command, "magnetorquer_dipole"))
            if names}
        self._payload_len = {FC_NOOP: 0, FC_RESET_COUNTERS: 0,
                             FC_WRENCH: self._wrench.size,
                             **{fc: a[0].size for fc, a in self._actuators.items()}}
        self._max_len = TC_HEADER_LEN + max(self._payload_len.values())
        # SET_FAULT: uint16 device index, uint8 mode code, 5 spare, float64 value[4]
        self._set_fault = struct.Struct(f"{o}HB5x4d")
        self._fault_payload_len = {FC_SET_FAULT: self._set_fault.size}
        self._fault_devices = device_order(cfg)
        self.links = LinkFaults(sim, NAME)
        self.garbage_sent = 0
        self._coarse_garbage = False
        self._out_fault = None
        # the coarse sun sensors' latest outputs (0 before a sensor's first sample), and the
        # stamp of the coarse samples not yet sent
        self._coarse_out = [0.0] * len(coarse)
        self._coarse_due: int | None = None
        self._coarse_last: int | None = None
        self.seq: dict[int, int] = {}  # APID -> next sequence count
        self.command_count = 0
        self.error_count = 0
        self.counts = dict.fromkeys(HK_COUNTERS, 0)
        self.sent = 0
        self.send_errors = 0
        self._next_hk_ns: int | None = None
        self._last_stamp_ns: int | None = None
        self._buf = bytearray(65536)
        sim.record_invalid_readings(True)  # the tracker packet has a valid flag
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECV_BUFFER)
            self.sock.bind((spec.listen_address, spec.listen_port))
        except OSError as exc:
            self.sock.close()
            why = "in use" if exc.errno == errno.EADDRINUSE else exc.strerror
            raise ConfigError(f"ccsds_udp: cannot listen on {spec.listen_address}:"
                              f"{spec.listen_port}: {why}") from None
        self.sock.setblocking(False)
        self.listen_port: int = self.sock.getsockname()[1]
        # the normal start-up line: logged at INFO by the node (BusSet.start_lines)
        self.start_line = (f"ccsds_udp: telecommands on {spec.listen_address}:"
                           f"{self.listen_port}, telemetry to {spec.telemetry_address}:"
                           f"{spec.telemetry_port} ({spec.header}, {spec.byte_order}-endian "
                           "payloads)")

    # -- telecommands -----------------------------------------------------------------
    def poll(self, now_ns: int) -> None:
        """Take up to ``MAX_DATAGRAMS_PER_POLL`` datagrams; commands act from ``now_ns``.
        Under a link fault each goes through :attr:`links` first (a delayed one is taken
        at the first poll at or after its receipt + delay); delayed telemetry due is sent."""
        buf = self._buf
        links = self.links
        fault = links.fault()
        self._out_fault = fault
        self._release_telemetry()
        self._release_commands(now_ns)
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                n, addr = self.sock.recvfrom_into(buf)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:  # e.g. an ICMP error queued on the socket
                self.warn("ccsds_udp_recv", f"ccsds_udp: receive error: {exc}")
                break
            data = links.apply("in", bytes(buf[:n]), now_ns, fault, (bytes(buf[:n]), addr))
            if data is not None:
                self.handle(data, now_ns, addr)
        self._release_commands(now_ns)

    def _release_commands(self, now_ns: int) -> None:
        """The delayed datagrams due by ``now_ns``, handled as received now."""
        for _, (data, addr) in self.links.release("in", now_ns):
            self.handle(data, now_ns, addr)

    def handle(self, data: bytes, now_ns: int, source: Any = None) -> None:
        """Check and carry out one datagram received at ``now_ns``; a bad one changes
        nothing but its counters."""
        self.counts["datagrams"] += 1
        fault_id = len(data) >= 2 and ((data[0] << 8) | data[1]) == FAULT_MID
        lengths = self._fault_payload_len if fault_id else self._payload_len
        try:
            tc = decode_command(data, TC_HEADER_LEN + max(lengths.values()),
                                FAULT_MID if fault_id else CMD_MID)
            want = lengths.get(tc.function_code)
            if want is None:
                raise PacketError("bad_function_code",
                                        f"unknown function code {tc.function_code}")
            if len(tc.payload) != want:
                raise PacketError("bad_length", f"function code {tc.function_code} "
                                        f"takes {want} payload bytes, got {len(tc.payload)}")
        except PacketError as exc:
            self._error(exc.kind, str(exc), data, source)
            return
        self._execute(tc, now_ns)

    def _execute(self, tc: Telecommand, now_ns: int) -> None:
        fc = tc.function_code
        if tc.msg_id == FAULT_MID:
            self._execute_set_fault(tc.payload, now_ns)
            return
        if fc == FC_NOOP:
            self.command_count += 1
            return
        if fc == FC_RESET_COUNTERS:
            self.command_count = self.error_count = 0
            self.counts = dict.fromkeys(HK_COUNTERS, 0)
            return
        actuator = self._actuators.get(fc)
        if actuator is not None:  # WHEEL_TORQUE, MAGNETORQUER_DIPOLE: one value per device
            layout, names, method, source = actuator
            rejection = method(now_ns, source, names, layout.unpack(tc.payload), now_ns)
        else:
            index, *values = self._wrench.unpack(tc.payload)
            if index > len(self.point_names):
                self._reject(f"rejected wrench on '{NAME}/wrench': point index {index}, "
                             f"there are {len(self.point_names)} application points")
                return
            frame = "" if index == 0 else self.point_names[index - 1]
            rejection = self.sim.command(now_ns, f"{NAME}/wrench", frame, values[:3],
                                         values[3:], now_ns)
        if rejection is not None:
            self._reject(rejection.message)
        else:
            self.command_count += 1

    def _execute_set_fault(self, payload: bytes, now_ns: int) -> None:
        """SET_FAULT: device ``index`` of :func:`faults.device_order` in the mode of
        ``code`` with the mode's number of the four values, from ``now_ns``; a bad index,
        code or value is rejected (the reason logged), nothing changed."""
        index, code, *values = self._set_fault.unpack(payload)
        devices = self._fault_devices
        try:
            if index >= len(devices):
                raise FaultError(f"device index {index}, there are {len(devices)} devices "
                                 f"(0 to {len(devices) - 1})")
            mode = MODES_BY_CODE.get(code)
            if mode is None:
                raise FaultError(f"unknown mode code {code} (0 to {max(MODES_BY_CODE)})")
            device = devices[index]
            try:
                n = value_length(self.sim.config, device, mode)
            except FaultError:
                n = 0  # a mode the device does not have: set_fault says so (and counts it)
            self.sim.set_fault(device, mode, values[:n], t_ns=now_ns)
        except FaultError as exc:
            self._reject(f"SET_FAULT refused: {exc}", "ccsds_udp_set_fault")
            return
        self.command_count += 1

    def _reject(self, message: str, key: str = "ccsds_udp_rejected") -> None:
        self.counts["rejected"] += 1
        self.error_count += 1
        self.warn(key, f"ccsds_udp: {message}")

    def _error(self, kind: str, why: str, data: bytes, source: Any) -> None:
        self.counts[kind] += 1
        self.error_count += 1
        where = f" from {source[0]}:{source[1]}" if isinstance(source, tuple) else ""
        self.warn("ccsds_udp_bad_datagram",
                  f"ccsds_udp: bad datagram{where} ({kind}): {why}; {len(data)} bytes: "
                  f"{clip(data[:HEX_BYTES + 1].hex(), 2 * HEX_BYTES)}")

    # -- telemetry --------------------------------------------------------------------
    def emit(self, samples: Sequence[Sample], readings: Sequence[Reading]) -> None:
        """Send the packets of ``readings`` and ``samples``, in time order (at one stamp:
        sensors in the readings' order with the coarse sun sensor packet after the last of
        them, truth, wheels, magnetorquers, housekeeping); delayed packets due go first."""
        self._out_fault = self.links.fault()
        self._release_telemetry()
        events: list[tuple[int, int, Any]] = [(r.stamp_ns, 0, r) for r in readings]
        events += [(s.stamp_ns, 1, s) for s in samples]
        events.sort(key=lambda e: (e[0], e[1]))
        for stamp, kind, item in events:
            if self._coarse_due is not None and (kind == 1 or stamp != self._coarse_due):
                self._send_coarse()
            if kind == 0:
                self._send_reading(item)
            else:
                self._send_sample(item)
        if self._coarse_due is not None:
            self._send_coarse()
        self._release_telemetry()

    def _send_reading(self, r: Reading) -> None:
        if isinstance(r, ImuReading):
            k = self.imu_index.get(r.name)
            if k is not None:
                self._send(IMU_MID + k, r.stamp_ns, self._imu.pack(*r.rate_M, *r.accel_M),
                           self.sim.garbage(r.name, r.stamp_ns))
        elif isinstance(r, StarTrackerReading):
            k = self.tracker_index.get(r.name)
            if k is not None:
                w, x, y, z = r.q_NB if r.valid else (0.0, 0.0, 0.0, 0.0)
                self._send(TRACKER_MID + k, r.stamp_ns,
                           self._tracker.pack(x, y, z, w, 1 if r.valid else 0),
                           self.sim.garbage(r.name, r.stamp_ns))
        elif isinstance(r, MagnetometerReading):
            k = self.magnetometer_index.get(r.name)
            if k is not None:
                self._send(MAGNETOMETER_MID + k, r.stamp_ns, self._magnetometer.pack(*r.b_S),
                           self.sim.garbage(r.name, r.stamp_ns))
        elif isinstance(r, SunSensorReading):
            self._sun_reading(r)

    def _sun_reading(self, r: SunSensorReading) -> None:
        k = self.fine_index.get(r.name)
        if k is not None:
            v = r.vector_S if r.valid else (0.0, 0.0, 0.0)
            self._send(FINE_SUN_MID + k, r.stamp_ns, self._fine.pack(*v, 1 if r.valid else 0),
                       self.sim.garbage(r.name, r.stamp_ns))
            return
        k = self.coarse_index.get(r.name)
        if k is None:
            return
        if self._coarse_last is not None and r.stamp_ns < self._coarse_last:
            self._coarse_out = [0.0] * len(self._coarse_out)  # a reset: no older outputs
        self._coarse_last = r.stamp_ns
        self._coarse_out[k] = r.output
        if self._coarse_due != r.stamp_ns:
            self._coarse_garbage = False
        self._coarse_due = r.stamp_ns
        # the shared packet is garbage when any coarse sensor sampling at its instant is
        self._coarse_garbage |= self.sim.garbage(r.name, r.stamp_ns)

    def _send_coarse(self) -> None:
        """The coarse sun sensor packet of the instant ``_coarse_due``."""
        t = self._coarse_due
        self._coarse_due = None
        garbage, self._coarse_garbage = self._coarse_garbage, False
        self._send(COARSE_SUN_MID, t, self._coarse.pack(*self._coarse_out), garbage)

    def _send_sample(self, s: Sample) -> None:
        t = s.stamp_ns
        w, x, y, z = s.q_NB
        self._send(TRUTH_MID, t, self._truth.pack(x, y, z, w, *s.omega_B))
        if s.wheels is not None and self.wheel_names:
            self._send(WHEELS_MID, t,
                       self._wheels.pack(*s.wheels.speed_rad_s, *s.wheels.torque_Nm))
        if s.magnetorquers is not None and self.torquer_names:
            self._send(MAGNETORQUERS_MID, t, self._torquers.pack(*s.magnetorquers.dipole_Am2))
        if self._last_stamp_ns is not None and t < self._last_stamp_ns:
            self._next_hk_ns = None  # a reset to an earlier time: a new 1 Hz grid
        self._last_stamp_ns = t
        if self._next_hk_ns is None or t >= self._next_hk_ns:
            self._send(HK_MID, t, self.housekeeping())
            self._next_hk_ns = (t // HK_PERIOD_NS + 1) * HK_PERIOD_NS

    def housekeeping(self) -> bytes:
        """The housekeeping payload (counters as uint8 / uint32 wrap)."""
        c = self.counts
        return self._hk.pack(self.command_count & 0xFF, self.error_count & 0xFF, 0,
                             *(c[k] & 0xFFFFFFFF for k in HK_COUNTERS))

    def _send(self, msg_id: int, t_ns: int, payload: bytes, garbage: bool = False) -> None:
        """One packet stamped ``t_ns`` (a lost or held one still takes its sequence
        count); ``garbage``: with a wrong Packet Error Control field."""
        apid = apid_of(msg_id)
        count = self.seq.get(apid, 0)
        self.seq[apid] = (count + 1) % SEQ_MODULO
        packet = encode_telemetry(msg_id, count, t_ns, payload, self.header, garbage)
        self.garbage_sent += garbage
        out = self.links.apply("out", packet, t_ns, self._out_fault)
        if out is not None:
            self._transmit(out)

    def _release_telemetry(self) -> None:
        """The delayed packets due at the time reached."""
        for _, packet in self.links.release("out", self.sim.time_ns):
            self._transmit(packet)

    def _transmit(self, packet: bytes) -> None:
        try:
            self.sock.sendto(packet, self.destination)
            self.sent += 1
        except OSError as exc:  # a full send buffer (EAGAIN, ENOBUFS): drop, go on
            self.send_errors += 1
            self.warn("ccsds_udp_send", f"ccsds_udp: telemetry to {self.destination[0]}:"
                      f"{self.destination[1]} not sent: {exc}")

    # -- port -------------------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """Counters for the diagnostics, keys ``ccsds_udp_*``."""
        out: dict[str, Any] = {f"{NAME}_listen_port": self.listen_port,
                               f"{NAME}_commands": self.command_count,
                               f"{NAME}_command_errors": self.error_count,
                               f"{NAME}_telemetry_sent": self.sent,
                               f"{NAME}_telemetry_send_errors": self.send_errors}
        out.update({f"{NAME}_{k}": v for k, v in self.counts.items()})
        out[f"{NAME}_garbage_sent"] = self.garbage_sent
        out.update(self.links.snapshot(NAME))
        return out

    def close(self) -> None:
        """Close the socket (idempotent)."""
        self.sock.close()
