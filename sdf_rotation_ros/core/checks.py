"""Input checks shared by the core, the parameter layer and the scenario runner, and the one
way every message quotes untrusted input (:func:`clip`)."""

from __future__ import annotations

import math
from typing import Any

# How much of an untrusted string a log line or a reply echoes.
ECHO_CHARS = 64


def clip(text: str, limit: int = ECHO_CHARS) -> str:
    """``text`` for echoing in a log line or reply: untrusted input is cut to ``limit``
    characters and its full length said, so a 1 MB frame_id or parameter value makes one
    short line, not a megabyte per log line."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}… ({len(text)} characters)"


def shown(value: Any, limit: int = ECHO_CHARS) -> str:
    """``repr(value)`` clipped to ``limit`` characters: how a message quotes an input value."""
    return clip(repr(value), limit)


def finite_numbers(v: Any, n: int, what: str, error: type[Exception] = ValueError
                   ) -> tuple[float, ...]:
    """``v`` as ``n`` finite floats; otherwise ``error`` with a message naming ``what``."""
    try:
        out = tuple(float(x) for x in v)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{what} must be a list of {n} numbers, got {shown(v)}") from None
    if len(out) != n:
        raise error(f"{what} must be a list of {n} values, got {len(out)}: {shown(list(out))}")
    if not all(math.isfinite(x) for x in out):
        raise error(f"{what} is not finite: {list(out)}")
    return out
