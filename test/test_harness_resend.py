"""The harness sends a read-only query again when its answer does not come: a server that
drops the first request (as DDS does when the server's reply writer has not yet matched a
new client) is still answered; a call that changes state is never sent twice."""

from __future__ import annotations

import threading
import time

import pytest
from rcl_interfaces.srv import GetParameters
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from sdf_rotation_ros.ros import harness as harness_mod
from sdf_rotation_ros.ros.harness import Harness, HarnessError

from ros_helpers import init_rclpy


class DroppingServer:
    """A GetParameters server, taken by hand: drops the first ``drop`` requests."""

    def __init__(self, name: str, drop: int) -> None:
        self.node = Node(name, start_parameter_services=False, enable_rosout=False)
        self.srv = self.node.create_service(GetParameters, f"/{name}/get_parameters",
                                            lambda req, resp: resp)
        self.drop = drop
        self.received = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            with self.srv.handle:
                taken = self.srv.handle.service_take_request(GetParameters.Request)
            if taken is None or taken[0] is None:
                time.sleep(0.005)
                continue
            _request, header = taken
            self.received += 1
            if self.received <= self.drop:
                continue
            response = GetParameters.Response()
            with self.srv.handle:
                self.srv.handle.service_send_response(response, header.request_id)

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.node.destroy_node()


def _bare_harness(timeout_s: float) -> Harness:
    """A Harness with only what :meth:`Harness.call` uses (no simulator to connect to)."""
    h = Harness.__new__(Harness)
    h.timeout_s = timeout_s
    h.calls = h.waits = h.resends = 0
    h.node = Node("resend_client", start_parameter_services=False, enable_rosout=False)
    h._clients = {}
    h._subs = ()
    h._wait_set = _rclpy.WaitSet(0, 0, 0, 1, 0, 0, h.node.context.handle)
    return h


@pytest.fixture
def ros():
    init_rclpy()
    yield


def test_a_query_whose_first_request_is_dropped_is_answered(ros):
    server = DroppingServer("resend_sim", drop=1)
    h = _bare_harness(timeout_s=harness_mod.RESEND_S * 5)
    try:
        h.call(GetParameters, "/resend_sim/get_parameters",
               GetParameters.Request(names=["x"]), query=True)
        assert h.resends >= 1
        assert server.received == h.resends + 1
        assert h.calls == 1
    finally:
        h.node.destroy_node()
        server.close()


def test_a_state_changing_call_is_sent_once_and_times_out(ros):
    server = DroppingServer("once_sim", drop=1)
    h = _bare_harness(timeout_s=harness_mod.RESEND_S * 2)
    try:
        with pytest.raises(HarnessError, match="timed out"):
            h.call(GetParameters, "/once_sim/get_parameters",
                   GetParameters.Request(names=["x"]))
        assert server.received == 1 and h.resends == 0
    finally:
        h.node.destroy_node()
        server.close()
