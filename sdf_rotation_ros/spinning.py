"""Spin a node until SIGINT or SIGTERM, then shut down cleanly (exit code 0).

rclpy's own signal handler shuts the context down at once, under a running callback,
which then fails ("publisher's context is invalid") and ends the process with a
traceback. Here the signal only sets a flag, from before ``rclpy.init`` on; the callback
in progress finishes, the loop stops, the node is destroyed and rclpy is shut down, in
that order. (Before this, :mod:`.entry` has ended the process at once on a signal.)
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable

import rclpy
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .startup import StartupError, one_line

EXECUTORS = ("single", "events")
# How often the loop looks at the stop flag: bounds the time from signal to exit.
POLL_S = 0.1


def make_executor(name: str) -> Executor:
    """``single``: rclpy's SingleThreadedExecutor (the default); ``events``: the
    experimental EventsExecutor.

    EventsExecutor costs ~6× less per callback, but it serves events in arrival order: under
    a command flood (20 000 msg/s) it took 10 000 commands/s and left the publish timer
    starving (p99 jitter 26 ms at 100 Hz, 82 % of the rate at 1 kHz), where the
    SingleThreadedExecutor, which serves due timers first, kept 100 % of the rate.
    """
    if name == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if name == "single":
        return SingleThreadedExecutor()
    raise ValueError(f"unknown executor {name!r} (known: {', '.join(EXECUTORS)})")


def executor_name() -> str:
    """Executor chosen by ``SDF_ROTATION_EXECUTOR`` (default ``single``)."""
    return os.environ.get("SDF_ROTATION_EXECUTOR", "single")


def run(make_node: Callable[[], Node], args: list[str] | None = None) -> Node | None:
    """Init rclpy, build the node, spin until SIGINT/SIGTERM, shut down; returns the node.

    Exceptions from ``make_node`` propagate after rclpy has been shut down; one from
    ``rclpy.init`` (the ROS arguments, a params file rcl cannot parse, the environment)
    becomes a one-line :class:`~.startup.StartupError`.
    """
    stop: list[int] = []  # a plain flag: a handler may run at any point, even in another one

    def request_stop(signum: int, _frame: object) -> None:
        stop.append(signum)

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # rcl's RCLError, UnknownROSArgsError, ...
            raise StartupError(one_line(exc)) from None
        if stop:  # a signal during rclpy.init: nothing to start
            return None
        node = make_node()
        executor = make_executor(executor_name())
        executor.add_node(node)
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=POLL_S)
        executor.remove_node(node)
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return node
