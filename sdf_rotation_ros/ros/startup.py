"""Start-up checks of ``attitude_sim``: whatever is wrong before the node runs ends in one
line naming it, and exit code 2 (see :func:`.attitude_sim.main`).

- the environment (:func:`check_environment`) and the command line (:func:`check_argv`),
  before rclpy is initialised; what rcl itself refuses when it parses the ROS arguments
  (a params file its parser rejects, ``-p``/``-r`` syntax, ``--log-level``) is turned into
  one line by :func:`one_line`;
- anything else the node's constructor raises (:func:`guarded`);
- the parameter overrides (:func:`check_overrides`): a name the node does not declare is
  refused with the closest known name; a params file whose section for this node's name
  rcl did not apply (keyed ``attitude_sim:`` for a node in a namespace) is refused; the
  names that were set are logged;
- the command topics (:func:`check_wrench_topics`): valid, distinct once resolved, none of
  the node's own;
- another node with the same fully qualified name (:class:`NamesakeWatch`).

rclpy is imported only inside the functions that take a node, so that :mod:`.spinning`
and the checks before ``rclpy.init`` stay cheap.
"""

from __future__ import annotations

import os
import re
import socket
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from ..config import NODE_NAME, ConfigError, unknown_parameters_message
from ..core.checks import clip, shown
from ..params_sections import unapplied_section

T = TypeVar("T")

# The longest line a start-up error prints (rcl's messages quote the arguments whole).
LINE_CHARS = 300
# ROS arguments that take an operand (rcl's arguments.c), so that an operand is not read
# as a flag.
_OPERAND_FLAGS = frozenset({
    "--params-file", "-p", "--param", "-r", "--remap", "--log-level", "-e", "--enclave",
    "--log-config-file", "--log-file-name",
})
# Topics the node publishes, or rclpy for it: a command topic must not be one of them.
OWN_TOPICS = ("pose", "twist", "net_wrench", "/diagnostics", "faults", "/clock", "/rosout",
              "/parameter_events")
# Another node with this node's fully qualified name that says nothing of itself and was
# in the graph this soon after start-up makes this one refuse to run (discovery takes
# 0.5-2.5 s here); see NamesakeWatch.
NAMESAKE_WINDOW_S = 3.0
# How long a namesake in the graph may stay silent about itself (diagnostics, 1 Hz)
# before it is taken for another program.
NAMESAKE_GRACE_S = 3.0
NAMESAKE_PERIOD_S = 0.5
# The largest domain id with UDP ports under the DDS port mapping (port base 7400).
MAX_DOMAIN_ID = 232
RMW_INDEX = os.path.join("share", "ament_index", "resource_index", "rmw_typesupport")

_RCL_FRAME = re.compile(r",? at \S+?\.(?:c|cc|cpp|h|hpp):\d+")

_params_files: list[str] = []  # of this process's command line, set by check_argv


class StartupError(Exception):
    """The node cannot start; the message is one line saying why (exit code 2)."""

    heading = "configuration error"


class NamesakeError(StartupError):
    """Another node with this node's fully qualified name is running."""

    heading = "cannot start"


def heading(exc: BaseException) -> str:
    """What kind of start-up error ``exc`` is, for the line ``[attitude_sim] <heading>: …``."""
    return getattr(exc, "heading", "configuration error")


def one_line(error: BaseException | str, limit: int = LINE_CHARS) -> str:
    """``error`` as one clipped line: whitespace folded, rcl's ``, at file.c:123`` dropped."""
    text = str(error)
    if isinstance(error, BaseException) and type(error).__name__ == "UnknownROSArgsError":
        text = f"unknown ROS arguments: {text}"
    return clip(" ".join(_RCL_FRAME.sub("", text).split()), limit)


# -- before rclpy.init ---------------------------------------------------------------------
def check_environment(executors: Sequence[str]) -> None:
    """Refuse an environment the node would fail on later: an unknown executor (it failed
    after "ready"), a domain id without UDP ports (Fast DDS ended the process with exit
    code 1 when the node was created)."""
    name = os.environ.get("SDF_ROTATION_EXECUTOR", "single")
    if name not in executors:
        raise StartupError(f"environment variable SDF_ROTATION_EXECUTOR = {shown(name)} is "
                           f"not a known executor (known: {', '.join(executors)})")
    domain = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if domain.isdigit() and int(domain) > MAX_DOMAIN_ID:
        raise StartupError(
            f"environment variable ROS_DOMAIN_ID = {shown(domain)} is above {MAX_DOMAIN_ID}: "
            "DDS puts domain d on UDP ports 7400 + 250 d + ..., which end at 65535")


def _listdir(path: str) -> list[str]:
    try:
        return os.listdir(path)
    except OSError:
        return []


def check_rmw_implementation() -> None:
    """Refuse an ``RMW_IMPLEMENTATION`` that is not installed. Call before rclpy is imported:
    loading rcl checks it and ends the process with exit code 102."""
    name = os.environ.get("RMW_IMPLEMENTATION", "").strip()
    if not name:
        return
    # Each RMW implementation registers itself in the ament index (what `ros2 doctor`
    # lists); the ROS wheels keep theirs under sys.prefix, a ROS install on
    # AMENT_PREFIX_PATH.
    prefixes = [*os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep), sys.prefix]
    known = sorted({entry for prefix in prefixes if prefix
                    for entry in _listdir(os.path.join(prefix, RMW_INDEX))}
                   - {"rmw_implementation"})
    if known and name not in known:
        raise StartupError(f"environment variable RMW_IMPLEMENTATION = {shown(name)} is not "
                           f"an installed RMW implementation (installed: {', '.join(known)})")


def ros_arguments(argv: Sequence[str]) -> list[str]:
    """The ROS arguments of ``argv``: what stands between ``--ros-args`` and ``--`` (or the
    end), over every such section, as rcl reads them."""
    out: list[str] = []
    inside = False
    for arg in argv[1:]:
        if arg == "--ros-args":
            inside = True
        elif arg == "--" and inside:
            inside = False
        elif inside:
            out.append(arg)
    return out


def params_files_of(argv: Sequence[str]) -> list[str]:
    """The ``--params-file`` operands of ``argv``, in order."""
    args = ros_arguments(argv)
    files = []
    i = 0
    while i < len(args):
        if args[i] in _OPERAND_FLAGS:
            if args[i] == "--params-file" and i + 1 < len(args):
                files.append(args[i + 1])
            i += 2
        else:
            i += 1
    return files


def check_argv(argv: Sequence[str]) -> list[str]:
    """Check the ROS arguments of ``argv`` with rcl's own parser (params files included),
    before ``rclpy.init``, which would log an extra ERROR line for them; remember the
    params files for :func:`check_overrides` and return them."""
    from rclpy import logging
    from rclpy.utilities import remove_ros_args

    files = params_files_of(argv)
    for path in files:  # what rcl says least clearly ("Error opening YAML file")
        try:
            with open(path, "rb"):
                pass
        except OSError as exc:
            raise StartupError(f"--params-file {shown(path)}: cannot read it: "
                               f"{exc.strerror}") from None
    level = logging.get_logger_level("rcl")
    logging.set_logger_level("rcl", logging.LoggingSeverity.FATAL)  # its WARN is a 2nd line
    try:
        remove_ros_args(list(argv))
    except Exception as exc:  # RCLInvalidROSArgsError, UnknownROSArgsError
        raise StartupError(one_line(exc)) from None
    finally:
        logging.set_logger_level("rcl", level)
    _params_files[:] = files
    return files


def guarded(make: Callable[[], T]) -> Callable[[], T]:
    """``make`` (the node's constructor) with every error it raises as one line."""
    def build() -> T:
        from rclpy.exceptions import ParameterException

        try:
            return make()
        except (ConfigError, StartupError):
            raise
        except ParameterException as exc:  # an override of the wrong type, ...
            raise StartupError(f"invalid parameter: {one_line(exc)}") from None
        except Exception as exc:
            raise StartupError(f"{type(exc).__name__}: {one_line(exc)}") from None
    return build


# -- parameter overrides -------------------------------------------------------------------
def check_overrides(node: Any, params_files: Sequence[str] | None = None) -> list[str]:
    """Refuse overrides that do not reach ``node``'s declared parameters; returns the names
    that were set. Call after every parameter is declared."""
    files = _params_files if params_files is None else params_files
    fqn = node.get_fully_qualified_name()
    for path in files:
        why = unapplied_section(path, fqn, {node.get_name(), NODE_NAME})
        if why is not None:
            raise StartupError(why)
    overrides = sorted(getattr(node, "_parameter_overrides", {}))  # rclpy keeps them there
    unknown = [n for n in overrides if not node.has_parameter(n)]
    if unknown:
        known = node.list_parameters([], 0).names
        # `application_point_names: []` is an uninitialised parameter to rclpy, whose
        # get_parameter then raised instead of this naming the unknown ones
        points = node.get_parameter_or("application_point_names").value or []
        raise StartupError(unknown_parameters_message(unknown, known, points))
    return overrides


def warn_mode_only(node: Any, overrides: Sequence[str], clock_mode: str,
                   master_only: Sequence[str]) -> list[str]:
    """One WARN line naming the parameters set at start-up to other than their default that
    act only in clock_mode master, when the node runs another mode; returns them. (A shared
    params file or the launch file may set them for every node: a warning, not a refusal.)"""
    from ..config import SPECS

    if clock_mode == "master":
        return []
    idle = [n for n in master_only if n in overrides
            and node.get_parameter(n).value != SPECS[n].default]
    if idle:
        node.get_logger().warn(
            f"parameters {', '.join(idle)} act only in clock_mode master; this node runs "
            f"{clock_mode}, so they do nothing")
    return idle


def log_overrides(node: Any, names: Sequence[str]) -> None:
    """One INFO line: which parameters were set at start-up (the rest are defaults)."""
    node.get_logger().info(
        f"parameters set at start-up (params file or -p): {', '.join(names)}" if names
        else "no parameters set at start-up: every parameter at its built-in default")


def check_wrench_topics(node: Any, topics: Sequence[str]) -> list[str]:
    """The command topics resolved against ``node``'s namespace and remapping; refuses an
    invalid name, two names for one topic (every command would count twice) and one of the
    node's own topics."""
    own = {node.resolve_topic_name(t): t for t in OWN_TOPICS}
    resolved: dict[str, str] = {}
    for topic in topics:
        try:
            full = node.resolve_topic_name(topic)
        except Exception as exc:  # rclpy's InvalidTopicNameException, ...
            raise ConfigError(f"parameter 'wrench_topics': {shown(topic)} is not a valid "
                              f"topic name: {one_line(exc, 200)}") from None
        if full in resolved:
            raise ConfigError(f"parameter 'wrench_topics': {shown(resolved[full])} and "
                              f"{shown(topic)} are both {full}: each command would count twice")
        if full in own:
            raise ConfigError(f"parameter 'wrench_topics': {shown(topic)} is {full}, one of "
                              "this node's own topics")
        resolved[full] = topic
    return list(resolved)


# -- another node with this name -------------------------------------------------------------
class NamesakeWatch:
    """Watches for another node with ``node``'s fully qualified name, and settles which of
    the two goes on.

    Each attitude_sim says in its diagnostics which process it is and when it started
    (:meth:`diagnostics`: ``instance``, ``started_at_ns``). A node that hears of an older
    namesake ends with :class:`NamesakeError` (exit code 2), whenever discovery lets it
    hear (0.5-2.5 s here, longer under load); the older one reports ERROR in its log and
    diagnostics (:meth:`status`) while the newer one is in the graph. A namesake in the
    graph that says nothing of the kind for :data:`NAMESAKE_GRACE_S` (another program, an
    older version) counts as the older if it was there within :data:`NAMESAKE_WINDOW_S` of
    this node's start, else as a newcomer. The graph is looked at every
    :data:`NAMESAKE_PERIOD_S` on the steady clock (a local cache: microseconds).
    """

    def __init__(self, node: Any, window_s: float = NAMESAKE_WINDOW_S,
                 grace_s: float = NAMESAKE_GRACE_S, period_s: float = NAMESAKE_PERIOD_S
                 ) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType

        self._node = node
        self._fqn = node.get_fully_qualified_name()
        self._window_s = window_s
        self._grace_s = grace_s
        self._start = time.monotonic()
        self.instance = f"{socket.gethostname()}:{os.getpid()}"
        self.started_at_ns = time.time_ns()
        self.present = False  # another node of this name is in the graph (ERROR)
        self._seen_since: float | None = None  # when the graph first showed it
        self._newer: set[str] = set()  # namesakes that said they started after this one
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self._timer = node.create_timer(period_s, self.check,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def diagnostics(self) -> dict[str, str]:
        """Key-values for this node's diagnostics status: who it is, since when."""
        return {"instance": self.instance, "started_at_ns": str(self.started_at_ns)}

    def others(self) -> int:
        """How many other nodes with this node's name and namespace the graph shows."""
        me = (self._node.get_name(), self._node.get_namespace())
        return sum(1 for entry in self._node.get_node_names_and_namespaces() if entry == me) - 1

    def _what(self) -> str:
        domain = os.environ.get("ROS_DOMAIN_ID", "0")
        return f"another node named {self._fqn} is running in ROS_DOMAIN_ID {domain}"

    def _refuse(self, since: str) -> NamesakeError:
        return NamesakeError(
            f"{self._what()}{since}: two would interleave their states on the same topics; "
            "stop it, or give this one another name or namespace (-r __node:=NAME, "
            "-r __ns:=/NS). A node killed with SIGKILL stays in the graph for ~20 s.")

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            if status.hardware_id != self._fqn:
                continue
            values = {kv.key: kv.value for kv in status.values}
            other = values.get("instance")
            if other is None or other == self.instance:
                continue
            try:
                started = int(values.get("started_at_ns", ""))
            except ValueError:
                continue
            if (started, other) < (self.started_at_ns, self.instance):
                when = time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(started / 1e9))
                raise self._refuse(f" (since {when}, process {shown(other)})")
            self._newer.add(other)

    def check(self) -> None:
        """One look at the graph (the timer's callback)."""
        now = time.monotonic()
        if self.others() == 0:
            if self.present:
                self._node.get_logger().info(f"the other node named {self._fqn} is gone")
            self.present, self._seen_since = False, None
            self._newer.clear()
            return
        if self._seen_since is None:
            self._seen_since = now
        if self.present:
            return
        if self._newer:
            why = f" (process {shown(sorted(self._newer)[0])}), started after this one"
        elif now - self._seen_since >= self._grace_s:  # it says nothing of itself
            if self._seen_since - self._start < self._window_s:
                raise self._refuse("")  # it was there when this one started
            why = ", seen after this one started"
        else:
            return  # wait for what it says in its diagnostics
        self.present = True
        self._node.get_logger().error(
            f"{self._what()}{why}: its messages interleave with this node's on the same topics")

    def status(self, level: bytes, message: str) -> tuple[bytes, str]:
        """The diagnostics ``(level, message)``, made ERROR while another is present."""
        if not self.present:
            return level, message
        from diagnostic_msgs.msg import DiagnosticStatus

        return DiagnosticStatus.ERROR, f"another node named {self._fqn} in the graph; {message}"
