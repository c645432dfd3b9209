"""Bus link faults (issue 23), no ROS, no I/O: what a port does to each datagram or frame
in and out while its link (``ccsds_udp``, ``uart.<device>``) is faulted
(:meth:`~sdf_rotation_ros.simulator.Simulator.link_fault`).

- ``drop``: lost with probability ``value[0]``;
- ``delay``: held ``value[0]`` s of simulation time: out, sent at the first emit or poll
  at which the time reached is at or after its send time + delay; in, taken at the first
  poll at or after its receipt (the poll time) + delay, as if received then;
- ``corrupt``: with probability ``value[0]`` one bit flipped, at a uniformly drawn
  position of the whole datagram or frame.

The draws come from two seeded streams per link, ``numpy.random.default_rng([SEED,
zlib.crc32(link name), 0 in / 1 out])``: one uniform ``u`` per datagram while the link
is in ``drop`` or ``corrupt`` (lost or flipped when ``u < value[0]``), then for a flip
the bit position ``integers(8 * length)`` (byte ``pos // 8``, bit ``pos % 8``, 0 the
least significant). The streams start again, and whatever is held is discarded, when the
Simulator resets (its ``counters["resets"]`` changes: seen at the next emit or poll), so a
lockstep run gives the same bytes every time.
"""

from __future__ import annotations

import heapq
import zlib
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..faults import Fault
    from ..simulator import Simulator

SEED = 0x1891_0023  # the streams' fixed first word (SET_FAULT's id, issue 23)
DIRECTIONS = ("in", "out")
COUNTERS = tuple(f"{what}_{d}" for what in ("dropped", "delayed", "corrupted")
                 for d in DIRECTIONS)


def flip_bit(data: bytes, pos: int) -> bytes:
    """``data`` with bit ``pos`` flipped (byte ``pos // 8``, bit ``pos % 8`` from the
    least significant)."""
    out = bytearray(data)
    out[pos // 8] ^= 1 << (pos % 8)
    return bytes(out)


class LinkFaults:
    """One link's faults for its port: :meth:`apply` to each datagram as it goes in or
    out, :meth:`release` for the held ones that fall due; ``counters`` (:data:`COUNTERS`)
    count what the faults did."""

    def __init__(self, sim: Simulator, link: str) -> None:
        self.sim = sim
        self.link = link
        self.counters = dict.fromkeys(COUNTERS, 0)
        self._resets = sim.counters["resets"]
        self._restart()

    def _restart(self) -> None:
        key = zlib.crc32(self.link.encode())
        self._rng = {d: np.random.default_rng([SEED, key, k]) for k, d in enumerate(DIRECTIONS)}
        self._held: dict[str, list[tuple[int, int, Any]]] = {d: [] for d in DIRECTIONS}
        self._seq = 0

    def fault(self) -> Fault | None:
        """The link's fault at the time reached; first, a Simulator reset seen since the
        last call restarts the streams and discards what is held."""
        resets = self.sim.counters["resets"]
        if resets != self._resets:
            self._resets = resets
            self._restart()
        return self.sim.link_fault(self.link)

    def apply(self, direction: str, data: bytes, t_ns: int, fault: Fault | None,
              item: Any = None) -> bytes | None:
        """``data`` going ``direction`` at ``t_ns`` under ``fault``: the bytes to pass on
        now (flipped by ``corrupt``), or None (dropped, or held by ``delay``: ``item``, or
        ``data`` when None, comes back from :meth:`release`)."""
        if fault is None or not data:
            return data
        if fault.mode == "delay":
            due = int(t_ns) + round(fault.value[0] * 1e9)
            heapq.heappush(self._held[direction],
                           (due, self._seq, data if item is None else item))
            self._seq += 1
            self.counters[f"delayed_{direction}"] += 1
            return None
        if fault.mode not in ("drop", "corrupt"):
            return data
        rng = self._rng[direction]
        if rng.random() >= fault.value[0]:
            return data
        if fault.mode == "drop":
            self.counters[f"dropped_{direction}"] += 1
            return None
        self.counters[f"corrupted_{direction}"] += 1
        return flip_bit(data, int(rng.integers(8 * len(data))))

    def release(self, direction: str, now_ns: int) -> list[tuple[int, Any]]:
        """(due time, item) of every held datagram due at or before ``now_ns``, in due
        order (held in one order at one due time: that order)."""
        held = self._held[direction]
        out = []
        while held and held[0][0] <= now_ns:
            due, _, item = heapq.heappop(held)
            out.append((due, item))
        return out

    def held(self, direction: str) -> int:
        return len(self._held[direction])

    def snapshot(self, prefix: str) -> dict[str, int]:
        """``<prefix>_fault_<counter>`` for the diagnostics."""
        return {f"{prefix}_fault_{k}": v for k, v in self.counters.items()}
