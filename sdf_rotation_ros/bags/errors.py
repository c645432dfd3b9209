"""Errors of the bag code: :class:`BagError` and one-line descriptions of library errors."""

from __future__ import annotations


class BagError(ValueError):
    """A bag that cannot be written or read; the message names the path and the problem."""


def _describe(exc: BaseException) -> str:
    """A library exception as one short line."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."
