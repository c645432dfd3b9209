"""Where the UART links and their locks live, made and checked so that no other local user
can take them over (issue 19); no ROS, no package import.

- The run directory (the default links, ``<run dir>/<device>``) is private, as ssh-agent
  and tmux make theirs: :func:`default_run_dir` is ``$XDG_RUNTIME_DIR/sdf_rotation_ros/
  <node>`` when ``XDG_RUNTIME_DIR`` is a directory of ours with mode 0700 (as the XDG base
  directory specification requires), else ``/tmp/sdf_rotation_ros-<uid>/<node>``. Its own
  components (``sdf_rotation_ros[-<uid>]`` and ``<node>``) are made with mode 0700 and
  checked with ``lstat`` (not following symlinks): each must be a directory, not a
  symlink, owned by the effective uid, with no permission for group or others.
- Every directory above it, and above a ``uart.<name>.path`` given by the user, must be
  :func:`safe <check_safe>`: owned by root or by us and not writable by group or others,
  unless it is sticky (``/tmp``: others may add entries there but not rename or remove
  ours). A symlink on the way is followed only if root or we own it (who can change it
  is then who could change the directory it is in, already checked). A directory that
  has to be made is made with mode 0700 and checked as the run directory is.
- The lock (:class:`PathLock`) is ``flock`` on a lock file beside the link, in the real
  directory (symlinks resolved), mode 0600: it holds across network namespaces and
  whatever name reaches the directory, and dies with the process that holds it.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass

MAX_SYMLINKS = 40  # as the kernel's ELOOP limit
LOCK_ATTEMPTS = 8  # a lock file removed while we waited for it: open the new one


class PathError(Exception):
    """A directory or file that cannot be made or is not safe to use (one line, starting
    with the path concerned)."""


@dataclass(frozen=True)
class RunDir:
    """The run directory ``path``; its last ``private_depth`` components belong to the
    node (made with mode 0700, checked private with ``lstat``)."""

    path: str
    private_depth: int = 1

    def __str__(self) -> str:
        return self.path


def _q(path: str) -> str:
    return repr(path) if len(path) <= 200 else repr(path[:197] + "...")


def _private_reason(st: os.stat_result) -> str | None:
    """Why a directory (``lstat``) is not private: not a directory, a symlink, another
    owner, or a permission for group or others."""
    if stat.S_ISLNK(st.st_mode):
        return "is a symlink (a private directory must not be one)"
    if not stat.S_ISDIR(st.st_mode):
        return "is not a directory"
    if st.st_uid != os.geteuid():
        return f"is owned by uid {st.st_uid}, not by this process's uid {os.geteuid()}"
    if st.st_mode & 0o077:
        return (f"has mode {stat.S_IMODE(st.st_mode):04o}: open to group or others "
                "(0700 required)")
    return None


def check_safe(path: str, st: os.stat_result) -> None:
    """``PathError`` unless the directory ``path`` (``st`` from ``lstat``) is owned by root
    or by us and not writable by group or others, or writable but sticky."""
    if not stat.S_ISDIR(st.st_mode):
        raise PathError(f"{_q(path)} is not a directory")
    if st.st_uid not in (0, os.geteuid()):
        raise PathError(f"{_q(path)} is owned by uid {st.st_uid}, who could replace what "
                        "is in it")
    if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
        raise PathError(f"{_q(path)} has mode {stat.S_IMODE(st.st_mode):04o}: writable by "
                        "other users and not sticky")


def _make_private(path: str) -> None:
    """Make the directory ``path`` with mode 0700 (or find it) and check it is private."""
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError as exc:
        raise PathError(f"{_q(path)} cannot be made: {exc.strerror}") from None
    try:
        st = os.lstat(path)
    except OSError as exc:
        raise PathError(f"{_q(path)} cannot be checked: {exc.strerror}") from None
    why = _private_reason(st)
    if why is not None:
        raise PathError(f"{_q(path)} {why}")


def _walk(path: str) -> str:
    """The real path of the directory ``path``, every directory on the way checked safe
    (missing ones made private), every symlink on the way owned by root or us."""
    euid = os.geteuid()
    cur = "/"
    check_safe(cur, os.lstat(cur))
    todo = [c for c in os.path.abspath(path).split("/") if c]
    hops = 0
    while todo:
        c = todo.pop(0)
        if c == ".":
            continue
        if c == "..":
            cur = os.path.dirname(cur)
            continue
        nxt = os.path.join(cur, c)
        try:
            st = os.lstat(nxt)
        except FileNotFoundError:
            _make_private(nxt)
            cur = nxt
            continue
        except OSError as exc:
            raise PathError(f"{_q(nxt)} cannot be checked: {exc.strerror}") from None
        if stat.S_ISLNK(st.st_mode):
            hops += 1
            if hops > MAX_SYMLINKS:
                raise PathError(f"{_q(path)}: too many levels of symlinks")
            if st.st_uid not in (0, euid):
                raise PathError(f"{_q(nxt)} is a symlink owned by uid {st.st_uid}, who "
                                "could point it elsewhere")
            target = os.readlink(nxt)
            if target.startswith("/"):
                cur = "/"
            todo[:0] = [t for t in target.split("/") if t]
            continue
        check_safe(nxt, st)
        cur = nxt
    return cur


def ensure_dir(path: str, private_depth: int = 0) -> str:
    """Make (missing components with mode 0700) and check the directory ``path``; its last
    ``private_depth`` components must be private (see the module doc), every other
    directory on the way safe. The real path; ``PathError`` (one line) if unsafe."""
    parts = [c for c in os.path.abspath(path).split("/") if c]  # no "." or ".." left
    if private_depth > len(parts):
        raise PathError(f"{_q(path)} has fewer than {private_depth} components")
    head = _walk("/" + "/".join(parts[:len(parts) - private_depth]))
    for c in parts[len(parts) - private_depth:]:
        head = os.path.join(head, c)
        _make_private(head)
    return head


def default_run_dir(node: str, environ: Mapping[str, str] | None = None) -> RunDir:
    """The node's run directory: ``$XDG_RUNTIME_DIR/sdf_rotation_ros/<node>`` when
    ``XDG_RUNTIME_DIR`` is an absolute path to a directory of ours with mode 0700, else
    ``/tmp/sdf_rotation_ros-<uid>/<node>``; nothing is made here."""
    env = os.environ if environ is None else environ
    xdg = env.get("XDG_RUNTIME_DIR", "")
    if xdg.startswith("/"):
        try:
            usable = _private_reason(os.lstat(xdg)) is None
        except OSError:
            usable = False
        if usable:
            return RunDir(os.path.join(xdg, "sdf_rotation_ros", node), 2)
    return RunDir(f"/tmp/sdf_rotation_ros-{os.geteuid()}/{node}", 2)


def real_link_path(path: str) -> str:
    """``path`` with its directory resolved (symlinks, ``..``), not its last component:
    the file a link made at ``path`` is."""
    path = os.path.abspath(path)
    return os.path.join(os.path.realpath(os.path.dirname(path)), os.path.basename(path))


class PathLock:
    """An exclusive ``flock`` on ``<directory>/.<name>.lock`` (mode 0600), held until
    :meth:`release` or the process's end; the file is removed at release."""

    def __init__(self, directory: str, name: str) -> None:
        """``directory``: a real path (:func:`ensure_dir`). ``PathError`` if the lock file
        is not ours or not private; ``BlockingIOError`` if a live process holds it."""
        self.path = os.path.join(directory, f".{name}.lock")
        self._fd = -1
        for _ in range(LOCK_ATTEMPTS):
            fd = self._open()
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                if self._same(fd):
                    self._fd = fd
                    return
            except BaseException:
                os.close(fd)
                raise
            os.close(fd)  # removed (and perhaps made again) by its last holder: again
        raise PathError(f"{_q(self.path)} keeps being replaced")

    def _open(self) -> int:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
                         | os.O_NONBLOCK, 0o600)
        except OSError as exc:
            why = "is a symlink" if exc.errno == errno.ELOOP else exc.strerror
            raise PathError(f"lock file {_q(self.path)} cannot be opened: {why}") from None
        st = os.fstat(fd)
        why = None
        if not stat.S_ISREG(st.st_mode):
            why = "is not a regular file"
        elif st.st_uid != os.geteuid():
            why = f"is owned by uid {st.st_uid}"
        elif st.st_mode & 0o077:
            why = f"has mode {stat.S_IMODE(st.st_mode):04o} (0600 required)"
        if why is not None:
            os.close(fd)
            raise PathError(f"lock file {_q(self.path)} {why}: not used")
        return fd

    def _same(self, fd: int) -> bool:
        """Whether ``fd`` is still the file at :attr:`path` (not one removed since)."""
        try:
            now = os.lstat(self.path)
        except FileNotFoundError:
            return False
        st = os.fstat(fd)
        return (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino)

    def release(self) -> None:
        """Remove the lock file (if still ours) and release the lock (idempotent)."""
        if self._fd < 0:
            return
        with contextlib.suppress(OSError):
            if self._same(self._fd):
                os.unlink(self.path)
        os.close(self._fd)
        self._fd = -1
