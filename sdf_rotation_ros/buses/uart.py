"""Device UARTs over pseudo-terminals (issue 13): one :class:`UartPort` per device in
``uart_devices`` (an IMU, a star tracker, a magnetometer, a sun sensor, ``wheels`` or
``magnetorquers``), no ROS.

Each port owns a pty (slave in raw mode, no echo; master non-blocking) and a symlink to
its slave at ``uart.<name>.path`` (default ``<run_dir>/<name>``), removed at close and at
interpreter exit. The run directory is private and a user's directory checked safe; the
port holds an ``flock`` on ``.<name>.lock`` beside the link, in its real directory, as
long as it lives (:mod:`.private`).

Out: the device's frames (:mod:`.uart_frames`) for every reading or publication, sent
when due in simulation time and within the line's byte budget (8N1: ``baud / 10`` bytes
per second of simulation time; a frame due while the one before is
still on the line is an overrun, dropped and counted). In, on ``wheels``: wheel torque
commands, taken at :meth:`UartPort.poll` and acting from the next step, through
:meth:`~sdf_rotation_ros.simulator.Simulator.wheel_command` (source ``uart/wheels``); on
``magnetorquers`` (which sends nothing but sync echoes) dipole commands, likewise through
``Simulator.magnetorquer_command`` (source ``uart/magnetorquers``).
Issue 23: a sensor in fault mode ``garbage`` sends its frames with a wrong CRC (the right
one XOR 0xFFFF); the link's faults (device ``uart.<name>``: drop, delay, corrupt,
:mod:`.link_faults`) act on each frame out and each command frame in (sync requests and
their echoes, the lockstep handshake, are exempt), counted ``uart_<name>_fault_*``. A
dropped frame out still takes its time on the line; a corrupted command frame in is
decoded again and refused by the decoder's checks, counted as they count.
A reader thread per port takes the client's bytes as they arrive and answers a sync
request (type 0x7F) at once, after every frame before it has been taken: a lockstep
client that has its answer knows that its commands act from the next step. The node
never blocks on a pty and no client (absent, closing, reopening, writing garbage) stops
it.
"""

from __future__ import annotations

import atexit
import contextlib
import fcntl
import os
import select
import stat
import struct
import termios
import threading
import time
from collections import deque
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from ..config import UART_MAGNETORQUERS, UART_WHEELS, ConfigError
from ..core.checks import clip, shown
from ..models.devices import ImuReading, StarTrackerReading
from ..models.magnetometer import MagnetometerReading
from ..models.sun_sensor import SunSensorReading
from .link_faults import LinkFaults
from .private import PathError, PathLock, RunDir, ensure_dir
from .uart_frames import (
    OVERHEAD_BYTES,
    TYPE_IMU,
    TYPE_MAGNETOMETER,
    TYPE_MAGNETORQUER_DIPOLE,
    TYPE_STAR_TRACKER,
    TYPE_SUN_SENSOR,
    TYPE_SYNC,
    TYPE_WHEEL_TORQUE,
    TYPE_WHEELS,
    FrameDecoder,
    coarse_sun_payload,
    crc16_ccitt_false,
    decode_floats,
    encode_frame,
    fine_sun_payload,
    imu_payload,
    magnetometer_payload,
    star_tracker_payload,
    wheels_payload,
)

if TYPE_CHECKING:
    from ..simulator import Reading, Sample, Simulator
    from .base import Warn
    from .specs import UartSpec

COMMAND_TOPIC = f"uart/{UART_WHEELS}"  # the Simulator's source of the wheel commands
DIPOLE_COMMAND_TOPIC = f"uart/{UART_MAGNETORQUERS}"  # ... and of the magnetorquer commands
# Input read between two polls: more waits in the kernel (the writer blocks), so that a
# flood costs the node a bounded amount of work per step.
MAX_READ_BYTES = 16384
SYNC_PAYLOAD = 4  # a sync request's token, echoed
# Frames are not written while this much waits unread at the device end (no client, or
# one that does not read): a late client finds at most this much of old frames.
MAX_UNREAD_BYTES = 4000
PARTIAL_TIMEOUT_NS = 100_000_000  # + the longest accepted frame's time on the line
NS_PER_S = 1_000_000_000
BITS_PER_BYTE = 10  # 8N1: start, 8 data, stop


def _make_raw(fd: int, baud: int) -> None:
    """``cfmakeraw`` on the tty ``fd`` (8 bits, no echo, no line editing, no signals, no
    translation); its speed set to ``baud`` when that is a standard rate (a pty ignores
    it; clients may read it)."""
    attrs = termios.tcgetattr(fd)
    attrs[0] &= ~(termios.IGNBRK | termios.BRKINT | termios.PARMRK | termios.ISTRIP
                  | termios.INLCR | termios.IGNCR | termios.ICRNL | termios.IXON)
    attrs[1] &= ~termios.OPOST
    attrs[2] &= ~(termios.CSIZE | termios.PARENB)
    attrs[2] |= termios.CS8
    attrs[3] &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG
                  | termios.IEXTEN)
    attrs[6][termios.VMIN] = 1
    attrs[6][termios.VTIME] = 0
    speed = getattr(termios, f"B{baud}", None)
    if speed is not None:
        attrs[4] = attrs[5] = speed
    termios.tcsetattr(fd, termios.TCSANOW, attrs)


def _unread(fd: int) -> int:
    """Bytes waiting to be read at the tty ``fd``."""
    return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0]


def link_path(spec: UartSpec, run_dir: str | RunDir) -> str:
    """The symlink of ``spec``'s pty: ``uart.<name>.path``, or ``<run_dir>/<name>``."""
    return spec.path or os.path.join(str(run_dir), spec.name)


class UartPort:
    """One device's UART on a pty: frames out, wheel torque commands in (``wheels``),
    dipole commands in (``magnetorquers``)."""

    def __init__(self, spec: UartSpec, sim: Simulator, warn: Warn,
                 run_dir: str | RunDir) -> None:
        """The pty and its link (``run_dir``: where the default link goes, made private;
        see :mod:`.private`); ``ConfigError`` (one line) if the path is unsafe, in use by
        another node, or cannot be made."""
        cfg = sim.config
        self.spec = spec
        self.device = spec.name
        self.name = f"uart_{spec.name}"
        self.sim = sim
        self.warn = warn
        self.byte_order = spec.byte_order
        self.wheel_names = tuple(cfg.wheel_names)
        fine = {s.name for s in cfg.sun_sensors if s.type == "fine"}
        if spec.name == UART_WHEELS:
            self.kind = "wheels"
        elif spec.name == UART_MAGNETORQUERS and cfg.magnetorquers:
            self.kind = "magnetorquers"
        elif spec.name in {s.name for s in cfg.imus}:
            self.kind = "imu"
        elif spec.name in {s.name for s in cfg.star_trackers}:
            self.kind = "star_tracker"
        elif spec.name in {s.name for s in cfg.magnetometers}:
            self.kind = "magnetometer"
        elif spec.name in {s.name for s in cfg.sun_sensors}:
            self.kind = "fine_sun_sensor" if spec.name in fine else "coarse_sun_sensor"
        else:
            raise ConfigError(f"parameter 'uart_devices': {shown(spec.name)} is not a "
                              "configured device")
        accept = {TYPE_SYNC: SYNC_PAYLOAD}
        # an actuator set's command (wheels, magnetorquers: one code path): the Simulator's
        # entry point, the devices (one float32 each, in their list's order), the source
        self._actuator: tuple[Any, tuple[str, ...], str] | None = None
        self._command_type = -1
        if self.kind == "wheels":
            self._command_type = TYPE_WHEEL_TORQUE
            accept[TYPE_WHEEL_TORQUE] = 4 * len(self.wheel_names)
            self._actuator = (sim.wheel_command, self.wheel_names, COMMAND_TOPIC)
        elif self.kind == "magnetorquers":
            names = tuple(m.name for m in cfg.magnetorquers)
            self._command_type = TYPE_MAGNETORQUER_DIPOLE
            accept[TYPE_MAGNETORQUER_DIPOLE] = 4 * len(names)
            self._actuator = (sim.magnetorquer_command, names, DIPOLE_COMMAND_TOPIC)
        longest = max(accept.values(), default=0) + OVERHEAD_BYTES
        self.decoder = FrameDecoder(
            accept, PARTIAL_TIMEOUT_NS + longest * BITS_PER_BYTE * NS_PER_S // spec.baud)
        # the line, in units of ns·baud (exact integers): free from line_free / baud ns
        self._line_free = 0
        self._last_stamp: int | None = None
        self._count = 0  # the device's samples since the start (or the last reset)
        # the reader thread decodes; poll takes the commands (under _lock, as all writes)
        self._lock = threading.Lock()
        self._commands: deque[bytes] = deque()
        self._read_budget = MAX_READ_BYTES
        self._may_read = threading.Event()
        self._may_read.set()
        self._now_ns = 0  # the simulation time of the last poll (the receiver's clock)
        self._thread: threading.Thread | None = None
        self._wake_r = self._wake_w = -1
        self._tx = bytearray()  # written in part when the pty was full: finished first
        self._waiting = 0  # unread bytes at the pty when the current emit began
        self.counters = dict.fromkeys(
            ("frames_sent", "bytes_out", "overruns", "blocked", "bytes_in", "frames_in",
             "bad_crc", "partial", "bad_header", "garbage_bytes", "commands", "rejected",
             "syncs", "io_errors", "garbage_sent"), 0)
        self.links = LinkFaults(sim, f"uart.{spec.name}")
        self._out_fault = None
        self._reported = 0  # refused input frames already warned about
        self._closed = False
        self._master = self._slave = -1
        self._link: str | None = None
        self._path_lock: PathLock | None = None
        self.path = link_path(spec, run_dir)
        self._real = os.path.join(self._prepare_dir(run_dir), os.path.basename(self.path))
        self._path_lock = self._claim_path()
        try:
            self._open()
            self._wake_r, self._wake_w = os.pipe()
            self._thread = threading.Thread(target=self._read_loop, name=f"{self.name}_rx",
                                            daemon=True)
            self._thread.start()
        except BaseException:
            self.close()
            raise
        atexit.register(self.close)
        if self.kind in ("star_tracker", "fine_sun_sensor"):
            sim.record_invalid_readings(True)  # the frame has a valid flag

    # -- set-up --------------------------------------------------------------------------
    def _error(self, what: str) -> ConfigError:
        return ConfigError(f"parameter 'uart.{self.device}.path': {clip(self.path)!r} {what}")

    def _prepare_dir(self, run_dir: str | RunDir) -> str:
        """The link's directory made and checked (:func:`.private.ensure_dir`): the run
        directory private, a user's directory safe; its real path."""
        if self.spec.path:
            where, directory, depth = "", os.path.dirname(os.path.abspath(self.path)), 0
        else:
            rd = run_dir if isinstance(run_dir, RunDir) else RunDir(str(run_dir))
            where, directory, depth = " in the run directory", rd.path, rd.private_depth
        try:
            return ensure_dir(directory, depth)
        except PathError as exc:
            raise self._error(f"cannot be made{where}: {exc}") from None

    def _claim_path(self) -> PathLock:
        """The lock beside the link, in its real directory: one node per file, whatever
        name reaches it and whatever network namespace it runs in."""
        try:
            return PathLock(os.path.dirname(self._real), os.path.basename(self._real))
        except BlockingIOError:
            raise self._error("is in use by another running node") from None
        except PathError as exc:
            raise self._error(f"cannot be locked: {exc}") from None
        except OSError as exc:
            raise self._error(f"cannot be locked: {exc.strerror}") from None

    def _open(self) -> None:
        real, euid = self._real, os.geteuid()
        try:
            st: os.stat_result | None = os.lstat(real)
        except FileNotFoundError:
            st = None
        except OSError as exc:
            raise self._error(f"cannot be checked: {exc.strerror}") from None
        if st is not None:
            # We hold the path's lock, so a symlink of ours to a pty is one a killed node
            # left; another user's is never replaced.
            target = os.readlink(real) if stat.S_ISLNK(st.st_mode) else None
            if target is None or not target.startswith("/dev/pts/"):
                raise self._error("exists and is not a symlink to a pty: not replaced")
            if st.st_uid != euid:
                raise self._error(f"exists and belongs to uid {st.st_uid}: not replaced")
            try:
                os.unlink(real)
            except OSError as exc:
                raise self._error(f"stale symlink cannot be removed: {exc.strerror}") from None
        self._master, self._slave = os.openpty()
        os.set_blocking(self._master, False)
        _make_raw(self._slave, self.spec.baud)
        self.pty = os.ttyname(self._slave)
        try:
            os.symlink(self.pty, real)
            st = os.lstat(real)
            ours = (stat.S_ISLNK(st.st_mode) and st.st_uid == euid
                    and os.readlink(real) == self.pty)
        except OSError as exc:
            raise self._error(f"cannot be made: {exc.strerror}") from None
        if not ours:  # in a sticky directory only its owner could have replaced it
            raise self._error("was replaced as it was made: not used")
        self._link = self.pty
        self.start_line = (f"{self.name}: {self.path} -> {self.pty} ({self.spec.baud} baud "
                           "8N1)")

    def close(self) -> None:
        """Remove the symlink (if still ours), close the pty, release the path's lock."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        if self._thread is not None:
            os.write(self._wake_w, b"x")
            self._may_read.set()
            self._thread.join(5.0)
        for fd in (self._wake_r, self._wake_w):
            if fd >= 0:
                os.close(fd)
        if self._link is not None:
            with contextlib.suppress(OSError):
                if (os.readlink(self._real) == self._link
                        and os.lstat(self._real).st_uid == os.geteuid()):
                    os.unlink(self._real)
            self._link = None
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = -1
        if self._path_lock is not None:
            self._path_lock.release()

    # -- out -----------------------------------------------------------------------------
    def emit(self, samples: Sequence[Sample], readings: Sequence[Reading]) -> None:
        """The device's frames due with ``samples`` / ``readings``, in time order."""
        if self._closed:
            return
        with self._lock:
            self._emit(samples, readings)

    def _emit(self, samples: Sequence[Sample], readings: Sequence[Reading]) -> None:
        # the frames of one call go out in one write (a syscall per frame cost more than
        # the frame); the unread bytes at the pty are read once
        self._waiting = self._pty_unread()
        self._out_fault = self.links.fault()
        self._release_frames()
        self._emit_frames(samples, readings)
        self._release_frames()
        self._flush()

    def _release_frames(self) -> None:
        """The delayed frames due at the time reached, on the line at their due time."""
        for due, frame in self.links.release("out", self.sim.time_ns):
            self._line(due, frame, None)

    def _emit_frames(self, samples: Sequence[Sample], readings: Sequence[Reading]) -> None:
        order = self.byte_order
        if self.kind == "wheels":
            for s in samples:
                if s.wheels is not None and self._due(s.stamp_ns):
                    self._send(s.stamp_ns, encode_frame(
                        TYPE_WHEELS, wheels_payload(s.wheels.speed_rad_s, order)))
            return
        if self.kind == "magnetorquers":
            return  # commands in only
        for r in readings:
            if r.name != self.device or not self._due(r.stamp_ns):
                continue
            count = self._count
            self._count += 1
            if isinstance(r, ImuReading):
                frame = encode_frame(TYPE_IMU,
                                        imu_payload(count, r.rate_M, r.accel_M, order))
            elif isinstance(r, StarTrackerReading):
                w, x, y, z = r.q_NB
                frame = encode_frame(TYPE_STAR_TRACKER, star_tracker_payload(
                    count, (x, y, z, w), r.valid, order))
            elif isinstance(r, MagnetometerReading):
                frame = encode_frame(TYPE_MAGNETOMETER, magnetometer_payload(count, r.b_S, order))
            elif isinstance(r, SunSensorReading):
                frame = encode_frame(TYPE_SUN_SENSOR, (
                    fine_sun_payload(count, r.vector_S, r.valid, order) if r.kind == "fine"
                    else coarse_sun_payload(count, r.output, order)))
            else:
                continue
            if self.sim.garbage(r.name, r.stamp_ns):  # the CRC made wrong
                crc = crc16_ccitt_false(frame[2:-2]) ^ 0xFFFF
                frame = frame[:-2] + crc.to_bytes(2, "big")
                self.counters["garbage_sent"] += 1
            self._send(r.stamp_ns, frame)

    def _due(self, t_ns: int) -> bool:
        """Note a sample at ``t_ns``; a time not after the last one is a reset (of the
        simulation): the sample count and the line start again."""
        if self._last_stamp is not None and t_ns <= self._last_stamp:
            self._count = 0
            self._line_free = 0
        self._last_stamp = t_ns
        return True

    def _send(self, t_ns: int, frame: bytes) -> None:
        """``frame`` on the line at ``t_ns`` if the line is free then (else an overrun),
        to the pty unless too much waits unread there (then ``blocked``); under a link
        ``delay`` it goes on the line that much later."""
        fault = self._out_fault
        if fault is not None and fault.mode == "delay":
            self.links.apply("out", frame, t_ns, fault)
            return
        self._line(t_ns, frame, fault)

    def _line(self, t_ns: int, frame: bytes, fault: Any) -> None:
        c = self.counters
        baud = self.spec.baud
        if self._line_free > t_ns * baud:
            c["overruns"] += 1
            return
        sent = self.links.apply("out", frame, t_ns, fault)
        if sent is None:  # dropped: it took its time on the line all the same
            self._line_free = t_ns * baud + len(frame) * BITS_PER_BYTE * NS_PER_S
            return
        frame = sent
        if not self._write(frame, self._waiting, flush=False):
            return
        self._line_free = t_ns * baud + len(frame) * BITS_PER_BYTE * NS_PER_S
        c["frames_sent"] += 1
        c["bytes_out"] += len(frame)

    def _flush(self) -> None:
        while self._tx:
            try:
                n = os.write(self._master, self._tx)
            except BlockingIOError:
                return  # the rest goes with the next frame
            except OSError:
                self.counters["io_errors"] += 1
                return
            del self._tx[:n]

    # -- in ------------------------------------------------------------------------------
    def _read_loop(self) -> None:
        """The reader thread: wait for bytes, decode them (commands queued for poll, sync
        requests answered), at most ``MAX_READ_BYTES`` between two polls."""
        waiter = select.poll()  # any fd number (select.select stops at 1024)
        waiter.register(self._master, select.POLLIN)
        waiter.register(self._wake_r, select.POLLIN)
        while True:
            self._may_read.wait()
            if self._closed:
                return
            try:
                ready = {fd for fd, _ in waiter.poll()}
            except OSError:
                return
            if self._wake_r in ready or self._closed:
                return
            with self._lock:
                if self._closed:
                    return
                ok = self._drain_locked()
            if not ok:  # the master stays readable after EIO or at EOF: do not spin
                time.sleep(0.1)

    def _drain_locked(self) -> bool:
        """Read and decode what waits (within the budget); False after an I/O error."""
        try:
            data = os.read(self._master, max(self._read_budget, 0))
        except BlockingIOError:
            return True
        except OSError:  # EIO: no slave open (we keep one; a hang-up): reopen ours
            self.counters["io_errors"] += 1
            self._reopen_slave()
            return False
        if not data:
            return self._read_budget <= 0  # b"" with budget left: EOF
        self.counters["bytes_in"] += len(data)
        self._read_budget -= len(data)
        if self._read_budget <= 0:
            self._may_read.clear()  # until the next poll
        self._take(self.decoder.feed(data, self._now_ns))
        return True

    def _take(self, frames: list[tuple[int, bytes]]) -> None:
        for frame_type, payload in frames:
            if frame_type == TYPE_SYNC:
                self.counters["syncs"] += 1
                self._write(encode_frame(TYPE_SYNC, payload))
            else:
                self._commands.append(payload)
        dec, c = self.decoder, self.counters
        c["frames_in"], c["bad_crc"], c["partial"] = dec.frames, dec.bad_crc, dec.partial
        c["bad_header"], c["garbage_bytes"] = dec.bad_header, dec.garbage_bytes

    def _pty_unread(self) -> int:
        try:
            return _unread(self._slave)
        except OSError:
            return 0

    def _write(self, frame: bytes, waiting: int | None = None, flush: bool = True) -> bool:
        """``frame`` to the pty (queued, with ``flush`` written) unless too much waits
        unread there (``waiting``, read now if None; then ``blocked``)."""
        if waiting is None:
            waiting = self._pty_unread()
        if waiting + len(self._tx) + len(frame) > MAX_UNREAD_BYTES:
            self.counters["blocked"] += 1
            return False
        self._tx += frame
        if flush:
            self._flush()
        return True

    def _reopen_slave(self) -> None:
        with contextlib.suppress(OSError):
            fd = os.open(self.pty, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            os.close(self._slave)
            self._slave = fd

    def poll(self, now_ns: int) -> None:
        """Take the commands received so far; they act from ``now_ns`` (the next step),
        stamped ``now_ns`` (a UART frame has no stamp)."""
        if self._closed:
            return
        with self._lock:
            self._now_ns = now_ns
            fault = self.links.fault()
            self._waiting = self._pty_unread()
            self._release_frames()
            self._flush()
            self._drain_locked()  # what arrived just now (the thread may not have woken)
            self._take(self.decoder.expire(now_ns))
            commands = self._faulted_commands(list(self._commands), now_ns, fault)
            self._commands.clear()
            self._read_budget = MAX_READ_BYTES
            if not self._may_read.is_set():
                self._may_read.set()
            dec = self.decoder
            refused = dec.bad_crc + dec.partial + dec.bad_header + dec.garbage_bytes
            report = refused > self._reported
            self._reported = refused
            last = dec.last_bad
        c = self.counters
        if commands:  # the decoder takes only an actuator set's command (and syncs)
            assert self._actuator is not None
            method, names, source = self._actuator
        for payload in commands:
            rejection = method(now_ns, source, names, decode_floats(payload, self.byte_order),
                               stamp_ns=now_ns)
            c["commands"] += 1
            if rejection is not None:
                c["rejected"] += 1
                self.warn(f"{self.name}_rejected", f"{self.name}: {rejection.message}")
        if report:
            self.warn(f"{self.name}_input", (
                f"{self.name}: input frames refused (so far {dec.bad_crc} bad CRC, "
                f"{dec.partial} partial, {dec.bad_header} bad header, {dec.garbage_bytes} "
                f"bytes outside frames); last refused: {clip(last.hex(' '), 96) or '-'}"))

    def _faulted_commands(self, commands: list[bytes], now_ns: int, fault: Any) -> list[bytes]:
        """The command payloads to carry out now: the held ones due, then the new ones
        through the link's fault (a corrupted frame decoded again: refused and counted by
        the decoder's checks)."""
        links = self.links
        out = [payload for _, payload in links.release("in", now_ns)]
        if fault is None:
            return out + commands
        for payload in commands:
            frame = encode_frame(self._command_type, payload)
            got = links.apply("in", frame, now_ns, fault, payload)
            if got is None:
                continue
            if got == frame:
                out.append(payload)
                continue
            dec = FrameDecoder(self.decoder.accept, self.decoder.timeout_ns)
            found = dec.feed(got, now_ns) + dec.expire(now_ns + dec.timeout_ns)
            main = self.decoder
            main.bad_crc += dec.bad_crc
            main.partial += dec.partial
            main.bad_header += dec.bad_header
            main.garbage_bytes += dec.garbage_bytes
            main.last_bad = dec.last_bad or main.last_bad
            out += [p for t, p in found if t == self._command_type]
        out += [payload for _, payload in links.release("in", now_ns)]  # a delay of 0
        self._take([])  # the decoder's counts into the counters
        return out

    def snapshot(self) -> dict[str, Any]:
        """Counters (``uart_<name>_<what>``) and the pty."""
        with self._lock:
            out: dict[str, Any] = {f"{self.name}_{k}": v for k, v in self.counters.items()}
            out.update(self.links.snapshot(self.name))
        out[f"{self.name}_path"] = self.path
        out[f"{self.name}_pty"] = getattr(self, "pty", "")
        return out
