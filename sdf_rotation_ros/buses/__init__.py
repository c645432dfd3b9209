"""Simulated buses for flight software that does not speak ROS (issue 13), with no ROS
import: ports of the :class:`~sdf_rotation_ros.simulator.Simulator`, one module per bus.

- ``ccsds_udp`` (:mod:`.ccsds_udp`, packets in :mod:`.ccsds`): CCSDS Space Packets over
  UDP with cFE headers, telecommands in and telemetry out.
- ``uart`` (:mod:`.uart`, frames in :mod:`.uart_frames`): one pseudo-terminal per device.

A port is given the simulator and a throttled warning. Whatever drives the simulator (the
node's clock modes, a test) calls :meth:`BusSet.poll` before it steps, so that what a
port received acts from that step (as a ROS command does), and hands every step's
samples and sensor readings to :meth:`BusSet.emit` (the node's output sink does it after
the ROS publications), so that in lockstep everything due in a step request is on the bus
before the request's response.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from ..config import SimConfig
    from ..simulator import Reading, Sample, Simulator

Warn = Callable[[str, str], None]  # (key, text): a warning logged at most once a second


class BusPort(Protocol):
    """What a bus offers its driver."""

    name: str

    def poll(self, now_ns: int) -> None:
        """Take everything received so far; commands act from ``now_ns`` (the simulation
        time reached: the next step)."""

    def emit(self, samples: Sequence[Sample], readings: Sequence[Reading]) -> None:
        """Send what falls due with ``samples`` (publications, oldest first) and
        ``readings`` (sensor samples in time order)."""

    def snapshot(self) -> dict[str, Any]:
        """Counters for the diagnostics (keys prefixed with the bus name)."""

    def close(self) -> None:
        """Release sockets, ptys and files (idempotent)."""


class BusSet:
    """All configured ports, driven as one (empty: every call costs a loop over nothing)."""

    def __init__(self, ports: Sequence[BusPort] = ()) -> None:
        self.ports = list(ports)

    def __bool__(self) -> bool:
        return bool(self.ports)

    def poll(self, now_ns: int) -> None:
        for p in self.ports:
            p.poll(now_ns)

    def emit(self, samples: Sequence[Sample], readings: Sequence[Reading]) -> None:
        for p in self.ports:
            p.emit(samples, readings)

    def snapshot(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for p in self.ports:
            out.update(p.snapshot())
        return out

    def close(self) -> None:
        for p in self.ports:
            p.close()
        self.ports = []


def open_buses(config: SimConfig, sim: Simulator, warn: Warn, run_dir: str) -> BusSet:
    """The ports ``config`` enables, open (sockets bound, ptys created) on ``sim``;
    ``run_dir`` holds the default pty symlinks. ``ConfigError`` (one line) if one cannot
    open (a port in use, a path that cannot be made); the ports opened are closed again."""
    ports: list[BusPort] = []
    try:
        if config.ccsds_udp is not None:
            from .ccsds_udp import CcsdsUdpPort

            ports.append(CcsdsUdpPort(config.ccsds_udp, sim, warn))
        if config.uarts:
            from .uart import UartPort

            ports.extend(UartPort(spec, sim, warn, run_dir) for spec in config.uarts)
    except BaseException:
        BusSet(ports).close()
        raise
    return BusSet(ports)
