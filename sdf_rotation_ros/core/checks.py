"""Input checks shared by the core, the parameter layer and the scenario runner."""

from __future__ import annotations

import math
from typing import Any


def finite_numbers(v: Any, n: int, what: str, error: type[Exception] = ValueError
                   ) -> tuple[float, ...]:
    """``v`` as ``n`` finite floats; otherwise ``error`` with a message naming ``what``."""
    try:
        out = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise error(f"{what} must be a list of {n} numbers, got {v!r}") from None
    if len(out) != n:
        raise error(f"{what} must be a list of {n} values, got {len(out)}: {list(out)}")
    if not all(math.isfinite(x) for x in out):
        raise error(f"{what} is not finite: {list(out)}")
    return out
