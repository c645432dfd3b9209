"""Stand-ins for what :class:`sdf_rotation_ros.ros.outputs.OutputSink` is given, to run it
without a ROS graph: a node whose publishers record (topic, a copy of the message) and the
message type of each topic, a simulator handing out fixed readings, and buses recording
what they are given."""

from __future__ import annotations

import copy


class Pub:
    def __init__(self, topic: str, msg_type: type, sent: list) -> None:
        self.topic, self.msg_type, self.sent = topic, msg_type, sent

    def publish(self, msg) -> None:
        assert isinstance(msg, self.msg_type)
        self.sent.append((self.topic, copy.deepcopy(msg)))  # the node reuses its messages


class Logger:
    def error(self, text: str) -> None:
        raise AssertionError(text)


class Node:
    def __init__(self) -> None:
        self.sent: list = []
        self.types: dict[str, type] = {}

    def create_publisher(self, msg_type, topic, qos, event_callbacks=None):
        self.types[topic] = msg_type
        return Pub(topic, msg_type, self.sent)

    def get_logger(self) -> Logger:
        return Logger()

    def get_fully_qualified_name(self) -> str:
        return "/attitude_sim"


class Sim:
    dropped = 0
    fault = None

    def __init__(self, readings: list) -> None:
        self.readings = readings

    def take_readings(self) -> list:
        out, self.readings = self.readings, []
        return out

    def take_wrench_changes(self) -> list:
        return []

    # the fault side of the sink (issue 23): no faults, no resets
    counters: dict = {"resets": 0}  # noqa: RUF012
    time_ns = 0

    def take_fault_changes(self) -> list:
        return []


class Buses:
    def __init__(self) -> None:
        self.got: list = []

    def emit(self, samples, readings) -> None:
        self.got.append((list(samples), list(readings)))
