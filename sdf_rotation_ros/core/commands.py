"""Zero-order hold of wrench commands from many sources, applied in time order.

Each source (for the ROS node: one wrench topic and one frame id) holds its latest
command until a newer one replaces it or, with a timeout, until it is older than that.
Times are integer nanoseconds on one clock. Commands are queued with their receipt
time and take effect at the first physics step that starts at or after it, so a
command's timing is resolved to one physics step even when steps run in bursts.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable

from .wrench import Wrench, net_wrench

NEVER = 2**63 - 1  # later than any event


class WrenchCommands:
    """Latest command of every source and their sum (body frame, about the CoM)."""

    def __init__(self, timeout_ns: int = 0) -> None:
        self.timeout_ns = int(timeout_ns)  # 0: a command holds until replaced
        self._pending: deque[tuple[int, Hashable, Wrench]] = deque()
        self._active: dict[Hashable, tuple[int, Wrench]] = {}
        self.net = Wrench()
        self.expired = 0  # sources that stopped contributing by timeout

    def push(self, receipt_ns: int, source: Hashable, wrench: Wrench) -> None:
        """Queue ``wrench`` of ``source``, received at ``receipt_ns``."""
        if self._pending and receipt_ns < self._pending[-1][0]:
            receipt_ns = self._pending[-1][0]  # a clock that stepped back: keep the order
        self._pending.append((receipt_ns, source, wrench))

    def clear(self) -> None:
        """Drop every held and queued command."""
        self._pending.clear()
        self._active.clear()
        self.net = Wrench()

    def set_timeout(self, timeout_ns: int) -> None:
        """Change the timeout; it applies to commands already held as well."""
        self.timeout_ns = int(timeout_ns)

    @property
    def active_sources(self) -> int:
        """How many sources contribute now."""
        return len(self._active)

    def next_event_ns(self) -> int:
        """Time of the next queued command or timeout, :data:`NEVER` if none."""
        t = self._pending[0][0] if self._pending else NEVER
        if self.timeout_ns > 0 and self._active:
            t = min(t, min(r for r, _ in self._active.values()) + self.timeout_ns)
        return t

    def update(self, t_ns: int) -> bool:
        """Apply what is due at ``t_ns``: queued commands, then timeouts; True if net changed."""
        changed = False
        pending = self._pending
        while pending and pending[0][0] <= t_ns:
            receipt, source, wrench = pending.popleft()
            self._active[source] = (receipt, wrench)
            changed = True
        if self.timeout_ns > 0:
            stale = [s for s, (r, _) in self._active.items() if t_ns - r >= self.timeout_ns]
            for s in stale:
                del self._active[s]
            self.expired += len(stale)
            changed = changed or bool(stale)
        if changed:
            self.net = net_wrench(w for _, w in self._active.values())
        return changed
