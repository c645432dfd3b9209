"""Spin a node until SIGINT or SIGTERM, then shut down cleanly (exit code 0).

rclpy's own signal handler shuts the context down at once, under a running callback,
which then fails ("publisher's context is invalid") and ends the process with a
traceback. Here the signal only sets a flag, from before ``rclpy.init`` on; the callback
in progress finishes, the loop stops, the node is destroyed and rclpy is shut down, in
that order. (Before this, :mod:`.entry` has ended the process at once on a signal.)

High-rate input (commands) can be put on a DDS participant of its own
(:func:`make_input_node`), spun by the same executor: see its docstring for why.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.validate_topic_name import validate_topic_name

from .startup import StartupError, one_line

EXECUTORS = ("single", "events")
# How often the loop looks at the stop flag: bounds the time from signal to exit.
POLL_S = 0.1


PARAMETER_EVENTS = "/parameter_events"


def drop_parameter_event_handlers(node: Node) -> int:
    """Remove the QoS-event handlers of ``node``'s own ``/parameter_events`` publisher
    (rclpy's) from its waitables and destroy them; returns how many.

    rclpy gives that publisher its default handlers (incompatible QoS, incompatible type):
    two waitables the executor adds to, and polls in, every wait round, for a topic whose
    QoS nobody configures (a mismatched subscriber still reports it on its side). The
    publisher itself is untouched: it still publishes.
    """
    dropped = 0
    for pub in list(node.publishers):
        if pub.topic_name == PARAMETER_EVENTS and pub.event_handlers:
            waitables = list(node.waitables)
            for handler in pub.event_handlers:
                if handler in waitables:
                    node.remove_waitable(handler)
                handler.destroy()
                dropped += 1
            pub.event_handlers = []  # as destroy_publisher expects them gone from the node
    return dropped


class OrderedExecutor(SingleThreadedExecutor):
    """rclpy's SingleThreadedExecutor serving its nodes in the order they were added, each
    without the event handlers of its ``/parameter_events`` publisher
    (:func:`drop_parameter_event_handlers`: 4 of the node's and its input node's 8
    remaining waitables besides the action server).

    rclpy keeps an executor's nodes in a set and serves each wait round node by node in
    the set's order, which depends on the nodes' addresses: with a node and its input
    node, the input node's command subscriptions came before the node's timers and
    services in half of the runs. Here the node added first is served first.

    What a client may rely on (``sdf_rotation_ros.ros.harness`` does): everything ready when a
    wait returns is taken (one message per subscription) before the next wait.
    """

    def __init__(self) -> None:
        super().__init__()
        self._order: list[Node] = []

    def add_node(self, node: Node) -> bool:
        added = super().add_node(node)
        if added:
            self._order.append(node)
            drop_parameter_event_handlers(node)
        return added

    def remove_node(self, node: Node) -> None:
        super().remove_node(node)
        if node in self._order:
            self._order.remove(node)

    def get_nodes(self) -> list[Node]:
        """The nodes in the order they were added (rclpy's wait rounds follow it)."""
        with self._nodes_lock:
            return [n for n in self._order if n in self._nodes]


def make_executor(name: str) -> Executor:
    """``single``: :class:`OrderedExecutor`, rclpy's SingleThreadedExecutor with the nodes
    served in the order they were added (the default); ``events``: the experimental
    EventsExecutor.

    EventsExecutor costs ~6× less per callback, but it serves events in arrival order: under
    a command flood (20 000 msg/s) it took 10 000 commands/s and left the publish timer
    starving (p99 jitter 26 ms at 100 Hz, 82 % of the rate at 1 kHz), where the
    SingleThreadedExecutor, which serves due timers first, kept 100 % of the rate.
    """
    if name == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if name == "single":
        return OrderedExecutor()
    raise ValueError(f"unknown executor {name!r} (known: {', '.join(EXECUTORS)})")


def executor_name() -> str:
    """Executor chosen by ``SDF_ROTATION_EXECUTOR`` (default ``single``)."""
    return os.environ.get("SDF_ROTATION_EXECUTOR", "single")


INPUT_NODE_SUFFIX = "_commands"  # the input node of ``attitude_sim``: attitude_sim_commands


def make_input_node(owner: Node, suffix: str = INPUT_NODE_SUFFIX) -> Node:
    """A node ``<owner's name><suffix>`` in ``owner``'s namespace, on a DDS participant of its own.

    Create the owner's command subscriptions on it, with the names the owner resolves
    (:func:`resolve_input_topic`: the owner's namespace and remappings; this node takes
    no command-line arguments, parameters or rosout), and list it in the owner's
    ``input_nodes``: :func:`run` then spins it with the owner in one executor, after the
    owner's timers and services in each wait round. Destroy it with
    :func:`destroy_input_node`.

    Why: one participant receives all its traffic through the same transport queue and
    receive thread. Under a flood of reliable commands (4 publishers as fast as they can)
    that queue overflows and drops a share of whatever arrives, service requests and
    parameter calls included; a lost request is only resent after the client's next
    heartbeat (Fast DDS: 3 s), so ``~/pause`` took up to 3 s and some calls more than 5 s.
    The executor never saw those requests, so no executor order or callback group helps;
    commands on a participant of their own leave the node's own queue to the control
    plane (``bench/flood.py``; docs/development/benchmarks.md).

    The executor's wait set then holds entities of two contexts: rcl does not tie a wait
    set's entities to its context, and rmw_fastrtps waits on each entity's own condition.
    """
    context = Context()
    context.init([], initialize_logging=False, domain_id=owner.context.get_domain_id())
    try:
        return Node(owner.get_name() + suffix, namespace=owner.get_namespace(),
                    context=context, use_global_arguments=False,
                    start_parameter_services=False, enable_rosout=False)
    except BaseException:
        context.try_shutdown()
        raise


def resolve_input_topic(owner: Node, topic: str) -> str:
    """``topic`` as ``owner`` resolves it (namespace, ``~``, remappings), for an input node.

    Invalid names raise rclpy's InvalidTopicNameException, as ``create_subscription`` does.
    """
    validate_topic_name(topic)
    return owner.resolve_topic_name(topic)


def destroy_input_node(node: Node) -> None:
    """Destroy a node made by :func:`make_input_node` and shut its context down."""
    context = node.context
    node.destroy_node()
    context.try_shutdown()


class ShutdownWatchdog:
    """Ends the process ``grace_s`` after SIGINT or SIGTERM if it is still running then.

    The signal's byte reaches a thread of its own through ``signal.set_wakeup_fd`` (written
    by the C-level handler, so it arrives even while the main thread is stuck inside rcl or
    DDS and no Python handler can run). After the grace the watchdog says in one line on
    stderr which stage did not finish (:attr:`stage`) and ends the process with exit code 0:
    the stop was asked for and the simulation has stopped; only DDS's clean-up is skipped.
    Once in ~400 signal trials in CI a node just started never ended after SIGINT.
    """

    def __init__(self, name: str, grace_s: float) -> None:
        self.name = name
        self.grace_s = grace_s
        self.stage = "starting"
        self._read, self._write = os.pipe()
        os.set_blocking(self._write, False)
        self._previous_fd = signal.set_wakeup_fd(self._write, warn_on_full_buffer=False)
        self._closed = False
        threading.Thread(target=self._watch, name="shutdown-watchdog", daemon=True).start()

    def _watch(self) -> None:
        wanted = {int(signal.SIGINT), int(signal.SIGTERM)}
        while True:
            data = os.read(self._read, 64)
            if not data or self._closed:
                os.close(self._read)
                return
            hit = [b for b in data if b in wanted]
            if hit:
                break
        time.sleep(self.grace_s)
        if self._closed:
            return
        name = signal.Signals(hit[0]).name
        try:
            sys.stderr.write(f"[{self.name}] {name}: shutdown still in '{self.stage}' after "
                             f"{self.grace_s:g} s: exiting without finishing it\n")
            sys.stderr.flush()
        finally:
            os._exit(0)

    def close(self) -> None:
        """Stop watching (the process goes on, as after an in-process run)."""
        self._closed = True
        signal.set_wakeup_fd(self._previous_fd)
        os.close(self._write)  # the thread's read returns b"": it closes its end and ends


def run(make_node: Callable[[], Node], args: list[str] | None = None,
        shutdown_grace_s: float | None = None) -> Node | None:
    """Init rclpy, build the node, spin until SIGINT/SIGTERM, shut down; returns the node.

    Exceptions from ``make_node`` propagate after rclpy has been shut down; one from
    ``rclpy.init`` (the ROS arguments, a params file rcl cannot parse, the environment)
    becomes a one-line :class:`~.startup.StartupError`. With ``shutdown_grace_s`` (main
    thread only) a :class:`ShutdownWatchdog` ends the process that long after a signal if
    the shutdown has not finished by then.
    """
    stop: list[int] = []  # a plain flag: a handler may run at any point, even in another one

    def request_stop(signum: int, _frame: object) -> None:
        stop.append(signum)

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    watchdog = None
    if shutdown_grace_s is not None and threading.current_thread() is threading.main_thread():
        watchdog = ShutdownWatchdog(os.path.basename(sys.argv[0]) or "node", shutdown_grace_s)

    def stage(what: str) -> None:
        if watchdog is not None:
            watchdog.stage = what

    node = None
    try:
        try:
            stage("rclpy.init")
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # rcl's RCLError, UnknownROSArgsError, ...
            raise StartupError(one_line(exc)) from None
        if stop:  # a signal during rclpy.init: nothing to start
            return None
        stage("building the node")
        node = make_node()
        executor = make_executor(executor_name())
        # The node first: in each wait round its timers and services come before the
        # subscriptions of its input nodes (make_input_node).
        nodes = [node, *getattr(node, "input_nodes", ())]
        for n in nodes:
            executor.add_node(n)
        stage("spinning")
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=POLL_S)
        stage("removing the nodes from the executor")
        for n in nodes:
            executor.remove_node(n)
    finally:
        if node is not None:
            stage("destroying the node")
            node.destroy_node()
        if rclpy.ok():
            stage("rclpy.shutdown")
            rclpy.shutdown()
        stage("done")
        for s, handler in previous.items():
            signal.signal(s, handler)
        if watchdog is not None:
            watchdog.close()
    return node
