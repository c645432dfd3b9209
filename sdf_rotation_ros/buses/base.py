"""What every bus port offers its driver (:class:`BusPort`) and the set of them
(:class:`BusSet`); below the ports, which import it, and the package, which re-exports it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from ..simulator import Reading, Sample

Warn = Callable[[str, str], None]  # (key, text): a warning logged at most once a second


class BusPort(Protocol):
    """What a bus offers its driver."""

    name: str
    start_line: str  # what the port is on, for the node's log at INFO (once, at start-up)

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

    def start_lines(self) -> list[str]:
        """One line per port saying where it is (the node logs them at INFO)."""
        return [p.start_line for p in self.ports]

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
