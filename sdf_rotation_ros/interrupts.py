"""SIGINT and SIGTERM in an offline tool that cleans up on the way out (``propagate``,
``montecarlo``): :func:`interrupt`, the handler :mod:`.entry` installs, raises
:class:`Interrupted`. Its own module (stdlib only, no import of the tools or of the entry
points) so that a tool can ask whether that handler is the one installed.

Raised from a handler, the exception lands wherever the main thread happens to be; code
that swallows exceptions there (a ``__del__``, a library's ``except BaseException``, a
weakref callback: Python prints "Exception ignored" and goes on) lost it, and a run with
the signals now ignored went on for minutes. A long loop therefore runs under
:func:`deferred`: there the handler only records the signal, and :func:`check`, called by
the loop between chunks, raises it at a known point.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _State:
    pending: int | None = None  # the signal recorded under deferred()
    deferring = 0  # nesting depth of deferred()


_state = _State()


class Interrupted(BaseException):
    """SIGINT or SIGTERM in ``propagate``: it ends with one line and exit code 128 + signal
    number, its outputs removed (a BaseException, so no ``except Exception`` swallows it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def interrupt(signum: int, _frame: FrameType | None) -> None:
    """Signal handler: ignore further signals (the clean-up it sets off is not
    interrupted in turn), then raise :class:`Interrupted`, or under :func:`deferred` record
    the signal for :func:`check`."""
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    if _state.deferring:
        _state.pending = signum
        return
    raise Interrupted(signum)


def check() -> None:
    """Raise :class:`Interrupted` if a signal was recorded under :func:`deferred`."""
    if _state.pending is not None:
        raise Interrupted(_state.pending)


@contextmanager
def deferred() -> Iterator[None]:
    """A block in which :func:`interrupt` records the signal instead of raising; one
    recorded is raised by the next :func:`check` or, at the latest, on leaving the block."""
    _state.deferring += 1
    try:
        yield
    finally:
        _state.deferring -= 1
    check()


def reset() -> None:
    """Forget a recorded signal (tests that install the handler in their own process)."""
    _state.pending = None
