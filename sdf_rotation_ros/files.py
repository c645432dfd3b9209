"""Input files a user names (a schedule, a campaign's ``params_file`` and ``commands``):
regular files only, read within a bound (no ROS import).

A directory, a device (``/dev/zero`` would be read forever), a FIFO (whose open would wait
for a writer) or a socket is refused in one line saying which, before anything is read;
so is a file of more than :data:`MAX_INPUT_BYTES`, and one that grows beyond it while it
is read.
"""

from __future__ import annotations

import errno
import io
import os
import stat
from pathlib import Path

# The largest input file read [bytes]: 1 GiB, some 20 million schedule rows (a 200 000-row
# schedule is about 12 MB).
MAX_INPUT_BYTES = 1 << 30

_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


class InputFileError(ValueError):
    """A named input that is not a regular file of bounded size; ``reason`` is the part
    of the message after the path ("is a directory", ...)."""

    def __init__(self, path: str | os.PathLike[str], reason: str) -> None:
        super().__init__(f"{path}: {reason}")
        self.reason = reason


def _problem(st: os.stat_result, limit: int) -> str | None:
    if stat.S_ISDIR(st.st_mode):
        return "is a directory"
    if not stat.S_ISREG(st.st_mode):
        kind = next((k for test, k in _KINDS if test(st.st_mode)), "not a file")
        return f"not a regular file ({kind})"
    if st.st_size > limit:
        return f"{st.st_size} bytes: larger than the {limit} an input file may be"
    return None


def input_problem(path: str | os.PathLike[str], limit: int = MAX_INPUT_BYTES) -> str | None:
    """Why ``path`` (symbolic links followed) cannot be read as an input file: "no such
    file", "is a directory", "not a regular file (a character device)", ...; None if it is
    a regular file of at most ``limit`` bytes."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return "no such file"
    except OSError as exc:
        return f"cannot read: {exc.strerror}"
    return _problem(st, limit)


class _Bounded(io.RawIOBase):
    """A file descriptor read to at most ``limit`` bytes: past it, OSError(EFBIG)."""

    def __init__(self, raw: io.FileIO, limit: int) -> None:
        super().__init__()
        self._raw, self._left, self._limit = raw, limit, limit

    def readable(self) -> bool:
        return True

    def readinto(self, b: bytearray | memoryview) -> int:  # type: ignore[override]
        view = memoryview(b)
        n = self._raw.readinto(view[: max(0, min(len(view), self._left + 1))])
        if n is None:
            return 0
        if n > self._left:
            raise OSError(errno.EFBIG, f"it grew beyond the {self._limit} bytes an input "
                                       "file may be")
        self._left -= n
        return n

    def close(self) -> None:
        self._raw.close()
        super().close()


def open_input(path: str | os.PathLike[str], limit: int = MAX_INPUT_BYTES
               ) -> io.BufferedReader:
    """``path`` opened for reading (binary, buffered), after its open descriptor was found
    a regular file of at most ``limit`` bytes (:class:`InputFileError` otherwise; no wait
    on a FIFO, no race with the check); reading past ``limit`` raises OSError(EFBIG).
    OSError for a file that cannot be opened (missing, no permission)."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        st = os.fstat(fd)
        if (why := _problem(st, limit)) is not None:
            raise InputFileError(Path(path), why)
        os.set_blocking(fd, True)
        raw = io.FileIO(fd, "rb", closefd=True)
    except BaseException:
        os.close(fd)
        raise
    return io.BufferedReader(_Bounded(raw, limit))
