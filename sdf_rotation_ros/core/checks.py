"""Input checks shared by the core, the parameter layer and the scenario runner, and the one
way every message quotes untrusted input (:func:`clip`)."""

from __future__ import annotations

import math
import reprlib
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


# The longest repr :func:`shown` builds before clipping it (a 1 MB parameter value is echoed
# as its first characters and its length), and the most elements it walks to know it;
# beyond either, the whole repr is never built.
MAX_REPR_CHARS = 2_000_000
MAX_REPR_ELEMENTS = 20_000
# CPython refuses to print an int of more than 4300 digits (sys.set_int_max_str_digits).
_INT_DIGITS = 4300


def shown(value: Any, limit: int = ECHO_CHARS) -> str:
    """``repr(value)`` clipped to ``limit`` characters: how a message quotes an input value.

    The repr is never built whole for a huge value: a walk that stops after
    :data:`MAX_REPR_ELEMENTS` elements or :data:`MAX_REPR_CHARS` characters estimates its
    length first; a larger value (a 10⁹-node alias bomb, a 10⁵-digit integer) is shown by
    a bounded repr (a few elements per level, 3 levels) that says it was cut."""
    walk = [MAX_REPR_ELEMENTS]
    if _size_within(value, MAX_REPR_CHARS, walk, 0) <= MAX_REPR_CHARS:
        return clip(repr(value), limit)
    text = _BRIEF.repr(value)
    return f"{text[:limit]}… (cut)" if len(text) > limit else f"{text} (cut)"


def _size_within(value: Any, budget: int, walk: list[int], depth: int) -> int:
    """About the length of ``repr(value)``; more than ``budget`` once it is more, once
    ``walk[0]`` elements (counted down) have been visited, or nested beyond 50 levels."""
    walk[0] -= 1
    if walk[0] < 0 or depth > 50:
        return budget + 1
    if isinstance(value, str | bytes):
        return len(value) + 3
    if isinstance(value, bool) or value is None:
        return 5
    if isinstance(value, int):
        digits = value.bit_length() * 0.30103
        return int(digits) + 2 if digits < _INT_DIGITS else budget + 1
    if isinstance(value, float):
        return 24
    if isinstance(value, list | tuple | set | frozenset | dict):
        total = 2
        for item in value.items() if isinstance(value, dict) else value:
            if isinstance(value, dict):
                total += 4 + _size_within(item[0], budget - total, walk, depth + 1)
                total += _size_within(item[1], budget - total, walk, depth + 1)
            else:
                total += 2 + _size_within(item, budget - total, walk, depth + 1)
            if total > budget:
                return total
        return total
    return 200  # anything else: an object of the package, whose repr is short


class _BriefRepr(reprlib.Repr):
    """reprlib's bounded repr, with an integer too long to print (CPython refuses a repr
    of more than 4300 digits) said by its size."""

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() * 0.30103 > self.maxlong:
            return f"<an integer of about {int(x.bit_length() * 0.30103)} digits>"
        return super().repr_int(x, level)


_BRIEF = _BriefRepr()
_BRIEF.maxlevel, _BRIEF.maxlist, _BRIEF.maxtuple, _BRIEF.maxdict = 3, 6, 6, 6
_BRIEF.maxset = _BRIEF.maxfrozenset = 6
_BRIEF.maxstring, _BRIEF.maxlong, _BRIEF.maxother = 60, 40, 60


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
