"""The UART links cannot be taken over by another local user, another node or another
name for the same file (issue 19), without ROS:

- the run directory and every directory the node makes are mode 0700 and ours, checked
  with ``lstat``; one that another user owns, that group or others can open, or that is a
  symlink is refused in one line naming the key; ``XDG_RUNTIME_DIR`` is used when private;
- a user's ``uart.<name>.path``: a directory on the way that another user owns or can
  write (not sticky), or a symlink another user owns, is refused; in a sticky directory
  (``/tmp``) the link is made and is ours; another user's link is never replaced;
- the lock is ``flock`` on a 0600 file beside the link in its real directory: a node in
  another network namespace (``unshare -n``) and a node reaching the file through a
  symlinked directory are refused; two devices on one file are refused;
- what the buses make (directories, links, lock files) is private, and no abstract socket
  (which any local user could bind first) is left.

We run as root in CI, so "another user" is uid 65534 (``os.chown``); a test that needs
root or ``unshare`` says so when it cannot run.
"""

from __future__ import annotations

import ast
import fcntl
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from sdf_rotation_ros.buses import BusSet, RunDir, default_run_dir, open_buses
from sdf_rotation_ros.buses.ccsds_udp import CcsdsUdpPort
from sdf_rotation_ros.buses.uart import UartPort
from sdf_rotation_ros.config import ConfigError, build_config, load_params_file
from sdf_rotation_ros.simulator import Simulator

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"
OTHER = 65534  # nobody
DEVICES = ("imu", "star_tracker", "wheels")

needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="chown to another uid needs root")


def config(**over):
    values = load_params_file(str(MICROSAT))
    values.update({"uart_devices": list(DEVICES), **over})
    return build_config(values)


def one(path: str, name: str = "imu"):
    return config(uart_devices=[name], **{f"uart.{name}.path": path})


def port(cfg, run_dir: str | RunDir = "") -> UartPort:
    return UartPort(cfg.uarts[0], Simulator(cfg), lambda k, t: None, run_dir)


def refused(cfg, run_dir: str | RunDir, *words: str) -> str:
    """Opening ``cfg``'s buses fails with a one-line ConfigError naming the key and
    ``words``; the message."""
    sim = Simulator(cfg)
    with pytest.raises(ConfigError) as e:
        open_buses(cfg, sim, lambda k, t: None, run_dir)
    msg = str(e.value)
    assert "\n" not in msg and len(msg) < 600, msg
    assert msg.startswith(f"parameter 'uart.{cfg.uarts[0].name}.path': "), msg
    for w in words:
        assert w in msg, msg
    return msg


def mode(p: Path) -> int:
    return stat.S_IMODE(os.lstat(p).st_mode)


def _unchanged(st: os.stat_result) -> tuple[int, ...]:
    """What a change would alter: not the access time."""
    return (st.st_ino, st.st_mode, st.st_uid, st.st_gid, st.st_size, st.st_mtime_ns)


def entries(root: Path) -> dict[Path, os.stat_result]:
    """Everything under ``root`` (itself included), by ``lstat``."""
    out = {root: os.lstat(root)}
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames + filenames:
            p = Path(dirpath) / n
            out[p] = os.lstat(p)
    return out


def own_unix_socket_names() -> list[str]:
    """The names of this process's Unix sockets (``@…``: abstract), from ``/proc``."""
    mine = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            mine.add(target[8:-1])
    names = []
    for line in Path("/proc/net/unix").read_text().splitlines()[1:]:
        fields = line.split()
        if len(fields) > 7 and fields[6] in mine:
            names.append(fields[7])
    return sorted(names)


# -- the run directory ------------------------------------------------------------------
def test_the_run_dir_is_xdg_runtime_dir_when_private_else_per_user_under_tmp(tmp_path):
    uid = os.geteuid()
    tmp_default = RunDir(f"/tmp/sdf_rotation_ros-{uid}/sim", 2)
    xdg = tmp_path / "xdg"
    xdg.mkdir(mode=0o700)
    assert default_run_dir("sim", {"XDG_RUNTIME_DIR": str(xdg)}) == RunDir(
        str(xdg / "sdf_rotation_ros" / "sim"), 2)
    assert default_run_dir("sim", {}) == tmp_default
    assert default_run_dir("sim", {"XDG_RUNTIME_DIR": ""}) == tmp_default
    assert default_run_dir("sim", {"XDG_RUNTIME_DIR": "relative/dir"}) == tmp_default
    assert default_run_dir("sim", {"XDG_RUNTIME_DIR": str(tmp_path / "none")}) == tmp_default
    xdg.chmod(0o755)  # not private: the XDG specification's 0700 is not met
    assert default_run_dir("sim", {"XDG_RUNTIME_DIR": str(xdg)}) == tmp_default
    link = tmp_path / "xdg_link"
    xdg.chmod(0o700)
    link.symlink_to(xdg)
    assert default_run_dir("sim", {"XDG_RUNTIME_DIR": str(link)}) == tmp_default


def test_what_the_buses_make_is_private_and_goes_at_close(tmp_path):
    run_dir = tmp_path / "run" / "attitude_sim"  # both made by the node
    cfg = config(**{"ccsds_udp.enabled": True, "ccsds_udp.listen_port": 0})
    before = own_unix_socket_names()
    buses = open_buses(cfg, Simulator(cfg), lambda k, t: None, str(run_dir))
    try:
        made = entries(tmp_path / "run")
        uid = os.geteuid()
        dirs = {p for p, st in made.items() if stat.S_ISDIR(st.st_mode)}
        links = {p for p, st in made.items() if stat.S_ISLNK(st.st_mode)}
        files = {p for p, st in made.items() if stat.S_ISREG(st.st_mode)}
        assert dirs == {tmp_path / "run", run_dir}
        assert links == {run_dir / n for n in DEVICES}
        assert files == {run_dir / f".{n}.lock" for n in DEVICES}
        assert set(made) == dirs | links | files  # no FIFO, no socket file
        assert all(made[p].st_uid == uid for p in made)
        assert all(mode(p) == 0o700 for p in dirs)
        assert all(mode(p) == 0o600 for p in files)
        ptys = {p.path: p.pty for p in buses.ports if isinstance(p, UartPort)}
        assert {str(p): os.readlink(p) for p in links} == ptys
        # the old lock, an abstract socket, had no owner or mode: anyone could bind it first
        assert own_unix_socket_names() == before
    finally:
        buses.close()
    assert set(entries(tmp_path / "run")) == {tmp_path / "run", run_dir}


def test_the_default_run_dir_under_xdg_is_made_private(tmp_path):
    xdg = tmp_path / "xdg"
    xdg.mkdir(mode=0o700)
    run_dir = default_run_dir("attitude_sim", {"XDG_RUNTIME_DIR": str(xdg)})
    cfg = config()
    buses = open_buses(cfg, Simulator(cfg), lambda k, t: None, run_dir)
    try:
        for p in (xdg / "sdf_rotation_ros", xdg / "sdf_rotation_ros" / "attitude_sim"):
            assert mode(p) == 0o700 and os.lstat(p).st_uid == os.geteuid()
        assert {p.path for p in buses.ports} == {
            str(xdg / "sdf_rotation_ros" / "attitude_sim" / n) for n in DEVICES}
        assert all(p.start_line.startswith(f"{p.name}: {p.path} -> /dev/pts/")
                   for p in buses.ports)
    finally:
        buses.close()


def _make(kind: str, base: Path) -> RunDir:
    """A run directory ``base/<user dir>/attitude_sim`` (the node's two components, as
    the default ones) prepared by someone else as ``kind`` says."""
    user, node = base / "sdf_rotation_ros-0", base / "sdf_rotation_ros-0" / "attitude_sim"
    if kind == "node_dir_0777":
        node.mkdir(parents=True)
        user.chmod(0o700)
        node.chmod(0o777)
    elif kind == "node_dir_0750":
        node.mkdir(parents=True)
        user.chmod(0o700)
        node.chmod(0o750)
    elif kind == "node_dir_of_another_user":
        node.mkdir(parents=True, mode=0o700)
        user.chmod(0o700)
        os.chown(node, OTHER, OTHER)
    elif kind == "user_dir_of_another_user":
        user.mkdir(mode=0o700)
        os.chown(user, OTHER, OTHER)
    elif kind == "node_dir_a_symlink":
        user.mkdir(mode=0o700)
        (base / "elsewhere").mkdir(mode=0o700)
        node.symlink_to(base / "elsewhere")  # ours, to a private directory of ours
    elif kind == "user_dir_a_symlink_of_another_user":
        (base / "theirs").mkdir(mode=0o700)
        os.chown(base / "theirs", OTHER, OTHER)
        user.symlink_to(base / "theirs")
        os.lchown(user, OTHER, OTHER)
    elif kind == "user_dir_a_file":
        user.write_text("")
    return RunDir(str(node), 2)


REFUSED_RUN_DIRS = {
    "node_dir_0777": "has mode 0777",
    "node_dir_0750": "has mode 0750",
    "node_dir_of_another_user": f"is owned by uid {OTHER}",
    "user_dir_of_another_user": f"is owned by uid {OTHER}",
    "node_dir_a_symlink": "is a symlink",
    "user_dir_a_symlink_of_another_user": "is a symlink",
    "user_dir_a_file": "is not a directory",
}


@needs_root
@pytest.mark.parametrize("kind", sorted(REFUSED_RUN_DIRS))
def test_a_run_dir_someone_else_could_use_is_refused_in_one_line(tmp_path, kind):
    run_dir = _make(kind, tmp_path)
    before = entries(tmp_path)
    refused(config(), run_dir, "cannot be made in the run directory",
            REFUSED_RUN_DIRS[kind])
    # nothing made, nothing changed (the access time aside: a look at a link updates it)
    assert {p: _unchanged(st) for p, st in entries(tmp_path).items()} == {
        p: _unchanged(st) for p, st in before.items()}


@needs_root
def test_the_run_dir_under_a_sticky_shared_dir_is_ours_and_private(tmp_path):
    shared = tmp_path / "tmp"
    shared.mkdir()
    shared.chmod(0o1777)  # as /tmp
    os.chown(shared, 0, 0)
    cfg = config()
    buses = open_buses(cfg, Simulator(cfg), lambda k, t: None,
                       RunDir(str(shared / "sdf_rotation_ros-0" / "attitude_sim"), 2))
    try:
        for p in (shared / "sdf_rotation_ros-0", shared / "sdf_rotation_ros-0" / "attitude_sim"):
            assert mode(p) == 0o700 and os.lstat(p).st_uid == os.geteuid()
    finally:
        buses.close()
    # above it, a directory others can write that is not sticky: they could rename ours
    shared.chmod(0o777)
    refused(cfg, RunDir(str(shared / "sdf_rotation_ros-0" / "attitude_sim"), 2),
            f"{str(shared)!r} has mode 0777: writable by other users and not sticky")


# -- a path the user gives --------------------------------------------------------------
@needs_root
@pytest.mark.parametrize("kind", ["owned_by_another_user", "writable_by_others",
                                  "group_writable", "symlink_of_another_user"])
def test_a_user_path_in_a_directory_another_user_controls_is_refused(tmp_path, kind):
    d = tmp_path / "dev"
    d.mkdir(mode=0o755)
    link = d / "imu"
    words = {"owned_by_another_user": f"{str(d)!r} is owned by uid {OTHER}",
             "writable_by_others": f"{str(d)!r} has mode 0777",
             "group_writable": f"{str(d)!r} has mode 0775",
             "symlink_of_another_user": f"is a symlink owned by uid {OTHER}"}[kind]
    if kind == "owned_by_another_user":
        os.chown(d, OTHER, OTHER)
    elif kind == "writable_by_others":
        d.chmod(0o777)
    elif kind == "group_writable":
        d.chmod(0o775)
    else:
        alias = tmp_path / "alias"
        alias.symlink_to(d)
        os.lchown(alias, OTHER, OTHER)
        link = alias / "imu"
    refused(one(str(link)), "", "cannot be made: ", words)
    assert not os.path.lexists(d / "imu")


@needs_root
def test_a_user_path_in_a_sticky_dir_is_made_ours_and_another_users_link_is_kept(tmp_path):
    shared = tmp_path / "tmp"
    shared.mkdir()
    shared.chmod(0o1777)
    link = shared / "imu"
    p = port(one(str(link)))
    try:
        st = os.lstat(link)
        assert stat.S_ISLNK(st.st_mode) and st.st_uid == os.geteuid()
        assert os.readlink(link) == p.pty
        assert mode(shared / ".imu.lock") == 0o600
    finally:
        p.close()
    assert not os.path.lexists(link) and not os.path.lexists(shared / ".imu.lock")
    # another user's link to a pty (as a stale one looks) is not ours to replace
    link.symlink_to("/dev/pts/9999")
    os.lchown(link, OTHER, OTHER)
    refused(one(str(link)), "", f"exists and belongs to uid {OTHER}: not replaced")
    assert os.readlink(link) == "/dev/pts/9999" and os.lstat(link).st_uid == OTHER
    link.unlink()
    # a lock file another user made first is not used (nor is a symlink in its place)
    (shared / ".imu.lock").write_text("")
    os.chown(shared / ".imu.lock", OTHER, OTHER)
    refused(one(str(link)), "", "cannot be locked", f"is owned by uid {OTHER}: not used")
    (shared / ".imu.lock").unlink()
    (shared / ".imu.lock").symlink_to(tmp_path / "target")
    refused(one(str(link)), "", "cannot be locked", "is a symlink")
    assert not (tmp_path / "target").exists() and not os.path.lexists(link)


def test_missing_directories_of_a_user_path_are_made_0700(tmp_path):
    link = tmp_path / "a" / "b" / "imu"
    p = port(one(str(link)))
    try:
        assert mode(tmp_path / "a") == mode(tmp_path / "a" / "b") == 0o700
        assert os.readlink(link) == p.pty
    finally:
        p.close()


# -- the lock ---------------------------------------------------------------------------
HOLDER = """
import sys
from sdf_rotation_ros.buses.uart import UartPort
from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.simulator import Simulator
v = load_params_file(sys.argv[1])
v.update({"uart_devices": ["imu"], "uart.imu.path": sys.argv[2]})
cfg = build_config(v)
port = UartPort(cfg.uarts[0], Simulator(cfg), lambda k, t: None, "")
print(port.pty, flush=True)
sys.stdin.readline()  # until the test says
"""


def _holder(path: Path, prefix: list[str]) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([*prefix, sys.executable, "-c", HOLDER, str(MICROSAT), str(path)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    pty = proc.stdout.readline().strip()
    if not pty.startswith("/dev/pts/"):
        proc.kill()
        _, err = proc.communicate(timeout=60)
        raise AssertionError(f"the holder did not start: {err}")
    return proc, pty


def _end(proc: subprocess.Popen) -> None:
    proc.stdin.close()
    assert proc.wait(timeout=60) == 0, proc.stderr.read()


def _unshare_works() -> bool:
    try:
        return subprocess.run(["unshare", "-n", "true"], check=False, capture_output=True,
                              timeout=30).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@pytest.mark.skipif(not _unshare_works(), reason="needs `unshare -n` (util-linux, root)")
def test_a_node_in_another_network_namespace_keeps_its_link(tmp_path):
    link = tmp_path / "imu"
    proc, pty = _holder(link, ["unshare", "-n"])
    try:
        # an abstract-socket lock is per network namespace: this one would have taken it
        refused(one(str(link)), "", "is in use by another running node")
        assert os.readlink(link) == pty
    finally:
        _end(proc)
    assert not os.path.lexists(link)  # the holder removed its own link at exit
    p = port(one(str(link)))
    p.close()


def test_a_held_flock_refuses_and_a_lock_file_left_by_a_killed_node_does_not(tmp_path):
    link = tmp_path / "imu"
    lock = tmp_path / ".imu.lock"
    lock.touch(mode=0o600)
    fd = os.open(lock, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # as a live node in any namespace holds it
        refused(one(str(link)), "", "is in use by another running node")
        assert not os.path.lexists(link)
    finally:
        os.close(fd)
    link.symlink_to("/dev/pts/9999")  # what a SIGKILLed node leaves, with its lock file
    p = port(one(str(link)))
    try:
        assert os.readlink(link) == p.pty
    finally:
        p.close()
    assert not os.path.lexists(lock)


# -- one file, two names ----------------------------------------------------------------
def _alias(tmp_path: Path) -> tuple[Path, Path]:
    real = tmp_path / "real"
    real.mkdir(mode=0o700)
    alias = tmp_path / "alias"
    alias.symlink_to(real)
    return real, alias


def test_two_devices_on_one_file_through_a_symlinked_dir_are_refused(tmp_path):
    real, alias = _alias(tmp_path)
    cfg = config(uart_devices=["imu", "star_tracker"],
                 **{"uart.imu.path": str(real / "x"), "uart.star_tracker.path": str(alias / "x")})
    sim = Simulator(cfg)
    with pytest.raises(ConfigError) as e:
        open_buses(cfg, sim, lambda k, t: None, "")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("parameter 'uart.star_tracker.path': "), msg
    assert f"is the same file as uart.imu.path {str(real / 'x')!r}" in msg, msg
    assert not os.path.lexists(real / "x")  # refused before anything opened
    # the same with one default path and one given: the run directory's file
    cfg = config(uart_devices=["imu", "wheels"], **{"uart.wheels.path": str(alias / "imu")})
    with pytest.raises(ConfigError, match=r"parameter 'uart.wheels.path': .* is the same file"):
        open_buses(cfg, Simulator(cfg), lambda k, t: None, str(real))


def test_a_second_node_reaching_the_link_through_a_symlinked_dir_is_refused(tmp_path):
    real, alias = _alias(tmp_path)
    first = port(one(str(real / "imu")))
    try:
        refused(one(str(alias / "imu")), "", "is in use by another running node")
        assert os.readlink(real / "imu") == first.pty
    finally:
        first.close()
    assert not os.path.lexists(real / "imu")


# -- the CCSDS bus's start-up line; the structure -----------------------------------------
def test_the_ccsds_start_line_is_not_a_warning():
    cfg = config(uart_devices=[], **{"ccsds_udp.enabled": True, "ccsds_udp.listen_port": 0})
    warnings: list[tuple[str, str]] = []
    port = CcsdsUdpPort(cfg.ccsds_udp, Simulator(cfg), lambda k, t: warnings.append((k, t)))
    try:
        assert warnings == []
        assert BusSet([port]).start_lines() == [
            f"ccsds_udp: telecommands on 127.0.0.1:{port.listen_port}, telemetry to "
            "127.0.0.1:47001 (cfe7, little-endian payloads)"]
    finally:
        port.close()


def test_the_bus_modules_do_not_import_their_package():
    """Imports go downward: the package re-exports its modules, so none of them may import
    the package (``from . import x``, ``from .. import buses``)."""
    for f in sorted((REPO / "sdf_rotation_ros" / "buses").glob("*.py")):
        if f.name == "__init__.py":
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                target = node.module if node.level == 0 else (
                    "." * node.level + (node.module or ""))
                assert target not in (".", "..buses", "sdf_rotation_ros.buses"), (
                    f.name, ast.unparse(node))
