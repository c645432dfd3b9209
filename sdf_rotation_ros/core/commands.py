"""Zero-order hold of wrench commands from many sources, applied in time order.

Each source (for the ROS node: one wrench topic and one frame id) holds its latest
command until a newer one replaces it or, with a timeout, until it is older than that.
Times are integer nanoseconds on one clock. A command is queued with the time from which
it acts (its receipt time, or its stamp) and takes effect at the first physics step that
starts at or after that time, so its timing is resolved to one physics step even when
steps run in bursts. Commands due at the same step act in the order they were pushed.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Hashable

from .wrench import Wrench, net_wrench

NEVER = 2**63 - 1  # later than any event
MAX_PENDING = 10_000  # queued commands at most (future-stamped ones can pile up)


class WrenchCommands:
    """Latest command of every source and their sum (body frame, about the CoM)."""

    def __init__(self, timeout_ns: int = 0, max_pending: int = MAX_PENDING) -> None:
        self.timeout_ns = int(timeout_ns)  # 0: a command holds until replaced
        self.max_pending = int(max_pending)
        # heap of [t_ns, seq, source, wrench]; entries are lists so a newer command of the
        # same source for the same time can replace the wrench in place
        self._pending: list[list] = []
        self._last_pending: dict[Hashable, list] = {}
        self._seq = itertools.count()
        self._active: dict[Hashable, tuple[int, Wrench]] = {}
        # each source's newest pushed command, held, queued or timed out: a bound on what
        # the net can be made of (per source, pushes come in time order)
        self.latest: dict[Hashable, Wrench] = {}
        self.net = Wrench()
        self.expired = 0  # sources that stopped contributing by timeout
        # point faults (issue 23): frame id -> "off" (its sources count for nothing) or
        # "stuck" (its sources' held wrenches frozen: new commands and timeouts ignored)
        self.frame_faults: dict[str, str] = {}
        self._dirty = False

    def push(self, t_ns: int, source: Hashable, wrench: Wrench) -> bool:
        """Queue ``wrench`` of ``source`` acting from ``t_ns``; False if the queue is full.

        A command for the same source and the same time as its last queued one replaces it
        in the queue (the later would win at that step anyway), so a stopped clock under
        command traffic keeps one entry per source.
        """
        last = self._last_pending.get(source)
        if last is not None and last[0] == t_ns:
            last[3] = wrench
            self.latest[source] = wrench
            return True
        if len(self._pending) >= self.max_pending:
            return False
        entry = [int(t_ns), next(self._seq), source, wrench]
        heapq.heappush(self._pending, entry)
        self._last_pending[source] = entry
        self.latest[source] = wrench
        return True

    def clear(self) -> None:
        """Drop every held and queued command (point faults stay: the fault timeline
        clears them)."""
        self._pending.clear()
        self._last_pending.clear()
        self._active.clear()
        self.latest.clear()
        self.net = Wrench()

    def set_timeout(self, timeout_ns: int) -> None:
        """Change the timeout; it applies to commands already held as well."""
        self.timeout_ns = int(timeout_ns)

    @property
    def active_sources(self) -> int:
        """How many sources contribute now."""
        return len(self._active)

    @property
    def pending(self) -> int:
        """How many commands are queued for a later step."""
        return len(self._pending)

    def next_event_ns(self) -> int:
        """Time of the next queued command or timeout, :data:`NEVER` if none."""
        t = self._pending[0][0] if self._pending else NEVER
        if self.timeout_ns > 0 and self._active:
            stuck = self._stuck_frames() if self.frame_faults else ()
            held = [r for s, (r, _) in self._active.items() if not (stuck and _frame(s) in stuck)]
            if held:
                t = min(t, min(held) + self.timeout_ns)
        return t

    def update(self, t_ns: int) -> bool:
        """Apply what is due at ``t_ns``: queued commands, then timeouts; True if net changed."""
        changed = False
        pending = self._pending
        stuck = self._stuck_frames() if self.frame_faults else ()
        while pending and pending[0][0] <= t_ns:
            entry = heapq.heappop(pending)
            t, _, source, wrench = entry
            if self._last_pending.get(source) is entry:
                del self._last_pending[source]
            if stuck and _frame(source) in stuck:
                continue  # a stuck point takes no command
            self._active[source] = (t, wrench)
            changed = True
        if self._dirty:
            self._dirty = False
            changed = True
        if self.timeout_ns > 0:
            stale = [s for s, (r, _) in self._active.items() if t_ns - r >= self.timeout_ns
                     and not (stuck and _frame(s) in stuck)]
            for s in stale:
                del self._active[s]
            self.expired += len(stale)
            changed = changed or bool(stale)
        if not changed:
            return False
        # a command repeating the net it replaces changes nothing (nets are sums from +0.0,
        # never -0.0, so == is bit identity here)
        net = self._combine()
        if net == self.net:
            return False
        self.net = net
        return True

    def _combine(self) -> Wrench:
        if self.frame_faults:
            off = {f for f, m in self.frame_faults.items() if m == "off"}
            return net_wrench(w for s, (_, w) in self._active.items() if _frame(s) not in off)
        return net_wrench(w for _, w in self._active.values())

    def _stuck_frames(self) -> set[str]:
        return {f for f, m in self.frame_faults.items() if m == "stuck"}

    def set_frame_fault(self, frame_id: str, mode: str) -> None:
        """A point fault on the sources commanding at ``frame_id`` (sources are
        ``(topic, frame_id)``): ``off``, ``stuck`` or ``none``; acts at the next
        :meth:`update` (the step it is due at)."""
        if mode == "none":
            self.frame_faults.pop(frame_id, None)
        else:
            self.frame_faults[frame_id] = mode
        self._dirty = True


def _frame(source: Hashable) -> object:
    """The frame id of a ``(topic, frame_id)`` source (None for another kind)."""
    return source[1] if isinstance(source, tuple) and len(source) == 2 else None


class WheelCommands(WrenchCommands):
    """The same hold, queue and timeout rules for the motor torques of ``n`` reaction
    wheels: each wheel (its index) is one source holding a torque [N m]; :attr:`net` is
    the tuple of held torques in wheel order, 0 for a wheel with none (or timed out)."""

    def __init__(self, n: int, timeout_ns: int = 0, max_pending: int = MAX_PENDING) -> None:
        self.n = int(n)
        super().__init__(timeout_ns, max_pending)
        self.net = (0.0,) * self.n  # type: ignore[assignment]

    def clear(self) -> None:
        super().clear()
        self.net = (0.0,) * self.n  # type: ignore[assignment]

    def _combine(self) -> tuple[float, ...]:  # type: ignore[override]
        held = [0.0] * self.n
        for i, (_, u) in self._active.items():
            held[i] = u  # type: ignore[index, call-overload]
        return tuple(held)
