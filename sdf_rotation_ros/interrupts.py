"""SIGINT and SIGTERM in an offline tool that cleans up on the way out (``propagate``,
``montecarlo``): :func:`interrupt`, the handler :mod:`.entry` installs, raises
:class:`Interrupted`. Its own module (stdlib only, no import of the tools or of the entry
points) so that a tool can ask whether that handler is the one installed."""

from __future__ import annotations

import signal
from types import FrameType
from typing import NoReturn

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(BaseException):
    """SIGINT or SIGTERM in ``propagate``: it ends with one line and exit code 128 + signal
    number, its outputs removed (a BaseException, so no ``except Exception`` swallows it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def interrupt(signum: int, _frame: FrameType | None) -> NoReturn:
    """Signal handler: raise :class:`Interrupted`, ignoring further signals so that the
    clean-up it sets off is not interrupted in turn."""
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    raise Interrupted(signum)
