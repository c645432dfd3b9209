"""The Simulation Interfaces of ``clock_mode: master`` against requests from outside (issue
11): filters and factors that overflowed or froze the node, long step requests that held
the executor, concurrent requests, unknown reset scopes. One node (/simctl) serves every
test over loopback DDS. A factor too small to use (1e-12: a raw pybind TypeError at
start-up before) is refused with one line at start-up (test_startup.py) and at run time
(here); the tick period stays bounded for any factor that is taken."""

from __future__ import annotations

import time

import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import EntityState, Result, SimulationState
from simulation_interfaces.srv import (
    GetEntities,
    GetEntityState,
    GetSimulationState,
    ResetSimulation,
    SetEntityState,
    SetSimulationState,
    StepSimulation,
)
from std_srvs.srv import SetBool, Trigger
from test_clock_modes import START, STEP, start, stop

from sdf_rotation_ros.ros import messages
from sdf_rotation_ros.ros.clock_modes.master import MAX_TIMER_S, MIN_TIMER_S, tick_period_s
from sdf_rotation_ros.ros.sim_control import FEEDBACK_S, MAX_FILTER_CHARS

from ros_helpers import stamp_ns

NS = "/simctl"
SERVICES = {
    "get_state": (GetSimulationState, "get_simulation_state"),
    "set_state": (SetSimulationState, "set_simulation_state"),
    "step": (StepSimulation, "step_simulation"),
    "reset": (ResetSimulation, "reset_simulation"),
    "entities": (GetEntities, "get_entities"),
    "get_entity": (GetEntityState, "get_entity_state"),
    "set_entity": (SetEntityState, "set_entity_state"),
    "std_reset": (Trigger, "reset"),
    "std_pause": (SetBool, "pause"),
    "params": (SetParameters, "set_parameters"),
}


class Node:
    """The node under test, its probe and one ready client per service (created once:
    each new client costs a DDS discovery)."""

    def __init__(self, sim, probe) -> None:
        self.sim, self.probe = sim, probe
        self.clients = {}
        for key, (srv_type, name) in SERVICES.items():
            client = probe.create_client(srv_type, f"{NS}/attitude_sim/{name}")
            self.clients[key] = client
        for key, client in self.clients.items():
            probe.wait_for(client.service_is_ready, 20.0, f"service {key}")

    def send(self, key: str, request=None):
        srv_type = SERVICES[key][0]
        return self.clients[key].call_async(request if request is not None
                                            else srv_type.Request())

    def call(self, key: str, request=None, timeout: float = 20.0):
        future = self.send(key, request)
        self.probe.wait_for(future.done, timeout, f"reply from {key}")
        return future.result()

    def alive(self) -> None:
        """The node still answers (and has not exited)."""
        assert self.sim.proc.poll() is None, self.sim.output()
        assert self.call("get_state").result.result == Result.RESULT_OK

    def set_state(self, state: int):
        req = SetSimulationState.Request()
        req.state.state = state
        return self.call("set_state", req).result

    def time_ns(self) -> int:
        reply = self.call("get_entity", GetEntityState.Request(entity="body"))
        return messages.stamp_to_ns(reply.state.header.stamp)

    def set_factor(self, factor: float) -> bool:
        param = Parameter("real_time_factor", value=factor).to_parameter_msg()
        reply = self.call("params", SetParameters.Request(parameters=[param]))
        return reply.results[0].successful


@pytest.fixture(scope="module")
def node(tmp_path_factory):
    sim, probe = start(tmp_path_factory.mktemp("simctl"), "simctl",
                       {"clock_mode": "master", "start_paused": True, "start_time": 5.0,
                        "real_time_factor": 1.0}, NS)
    try:
        probe.wait_for(lambda: probe.clocks, 20.0, "the first /clock")
        yield Node(sim, probe)
    finally:
        stop(sim, probe)


@pytest.mark.parametrize("factor, period", [
    (0.0, 0.0), (1.0, 0.01), (0.5, 0.02), (100.0, MIN_TIMER_S), (1e4, MIN_TIMER_S),
    (0.1, MAX_TIMER_S), (0.01, MAX_TIMER_S), (1e-12, MAX_TIMER_S), (1e-300, MAX_TIMER_S),
    (5e-324, MAX_TIMER_S)])
def test_the_tick_period_is_bounded_whatever_the_factor(factor, period):
    # publish period 10 ms: period = 10 ms / factor within [1 ms, 100 ms]
    assert tick_period_s(10_000_000, factor) == pytest.approx(period, rel=1e-12)


def test_tiny_factors_at_runtime_are_refused_and_keep_the_node(node):
    for factor in (5e-324, 1e-300, 1e-12):  # before: each one killed the node
        assert not node.set_factor(factor)
        node.alive()
    # the smallest factor taken (one publication a wall-clock day at 100 Hz: 1.16e-7)
    # plays with a bounded tick, and the time stands nearly still
    t0 = node.time_ns()
    assert node.set_factor(2e-7)
    assert node.set_state(SimulationState.STATE_PLAYING).result == Result.RESULT_OK
    node.probe.spin_for(0.3)
    assert node.set_state(SimulationState.STATE_PAUSED).result == Result.RESULT_OK
    assert node.time_ns() == t0  # 6e-8 s in 0.3 s: not one 1 ms step
    assert node.set_factor(1.0)
    node.alive()


FILTERS = [  # (filter, result, entities)
    ("a{4294967295}", Result.RESULT_OPERATION_FAILED, []),  # before: OverflowError, exit 1
    ("(" * 2000 + ")" * 2000, Result.RESULT_OPERATION_FAILED, []),  # before: RecursionError
    ("(" * 120 + ")" * 120, Result.RESULT_OK, ["body"]),  # deep but within the bound
    ("(.*)*" * 15 + "X", Result.RESULT_OK, []),  # before: the node froze for 21 s
    ("(", Result.RESULT_OPERATION_FAILED, []),
    ("x" * (MAX_FILTER_CHARS + 1), Result.RESULT_OPERATION_FAILED, []),
    ("^bo.y$", Result.RESULT_OK, ["body"]),
    ("", Result.RESULT_OK, ["body"]),
    ("^x", Result.RESULT_OK, []),
]


def test_get_entities_answers_every_filter_at_once(node):
    for pattern, result, entities in FILTERS:
        req = GetEntities.Request()
        req.filters.filter = pattern
        reply = node.call("entities", req, timeout=10.0)
        assert (reply.result.result, list(reply.entities)) == (result, entities), pattern[:40]
        message = reply.result.error_message
        assert len(message) < 400 and "\n" not in message, message[:400]
        node.alive()


def test_an_unknown_reset_scope_is_refused_and_changes_nothing(node):
    node.probe.clear()
    assert node.call("step", StepSimulation.Request(steps=10)).result.result == Result.RESULT_OK
    t = node.time_ns()
    assert t > START
    for scope in (8, 200, 254):  # before: OK, nothing done
        reply = node.call("reset", ResetSimulation.Request(scope=scope)).result
        assert reply.result == Result.RESULT_OPERATION_FAILED, scope
        assert f"unknown scope {scope}" in reply.error_message
        assert node.time_ns() == t
    reply = node.call("reset", ResetSimulation.Request(scope=ResetSimulation.Request.SCOPE_ALL))
    assert reply.result.result == Result.RESULT_OK
    assert node.time_ns() == START


def test_a_long_step_request_leaves_the_node_responsive_and_refuses_the_rest(node):
    probe = node.probe
    probe.diagnostics = {}
    probe.wait_for(lambda: probe.diagnostics, 10.0, "diagnostics")
    rejected0 = int(probe.diagnostics["rejected_sim_requests"])
    probe.clear()
    probe.diagnostics = {}
    stepping = node.send("step", StepSimulation.Request(steps=10**6))
    # served while the steps run, and the time moves between two calls: before, every call
    # waited for the whole request (11-18 s), both then read its end
    t1 = node.time_ns()
    t2 = node.time_ns()
    assert START <= t1 < t2 < START + 10**6 * STEP
    assert node.call("get_state").state.state == SimulationState.STATE_PAUSED
    probe.wait_for(lambda: probe.diagnostics, 10.0, "diagnostics during the step request")
    assert not stepping.done()
    # what would change the state or time meanwhile is refused, with why
    second = node.call("step", StepSimulation.Request(steps=1)).result
    assert second.result == Result.RESULT_OPERATION_FAILED
    assert "StepSimulation call is running" in second.error_message
    assert node.call("reset").result.result == Result.RESULT_INCORRECT_STATE
    req = SetEntityState.Request(entity="body", state=EntityState())
    req.state.pose.orientation.w = 1.0
    assert node.call("set_entity", req).result.result == Result.RESULT_INCORRECT_STATE
    for state in (SimulationState.STATE_PLAYING, SimulationState.STATE_STOPPED):
        assert node.set_state(state).result == SetSimulationState.Response.STATE_TRANSITION_ERROR
    assert node.set_state(SimulationState.STATE_PAUSED).result == \
        SetSimulationState.Response.ALREADY_IN_TARGET_STATE
    assert not stepping.done()
    # ~/reset interrupts it: the request answers, the simulation is back at the start
    assert node.call("std_reset").success
    probe.wait_for(stepping.done, 10.0, "the interrupted step request's answer")
    answer = stepping.result().result
    assert answer.result == Result.RESULT_OPERATION_FAILED
    assert "interrupted by a reset after" in answer.error_message
    assert node.time_ns() == START
    probe.wait_for(lambda: probe.poses and stamp_ns(probe.poses[-1]) == START, 10.0,
                   "the pose at the start time after the reset")
    # on the grid and in order (keep-last 10: a probe slower than the burst may miss some)
    stamps = [stamp_ns(p) for p in probe.poses[:-1]]
    assert stamps and stamps == sorted(set(stamps)) and stamps[0] > START
    assert all((t - START) % (10 * STEP) == 0 for t in stamps)
    # and stepping goes on from there: exactly the publication in (START, START + 10 dt]
    probe.clear()
    assert node.call("step", StepSimulation.Request(steps=10)).result.result == Result.RESULT_OK
    probe.wait_for(lambda: probe.poses, 10.0, "the pose after 10 steps")
    probe.spin_for(0.2)
    assert [stamp_ns(p) for p in probe.poses] == [START + 10 * STEP]
    probe.diagnostics = {}
    probe.wait_for(lambda: probe.diagnostics, 10.0, "diagnostics")
    # second step, reset, set_entity, PLAYING, STOPPED, PAUSED (already), the interrupted
    # request: 7 counted
    assert int(probe.diagnostics["rejected_sim_requests"]) == rejected0 + 7


def test_simulate_steps_is_one_at_a_time_and_owns_the_simulation(node):
    probe = node.probe
    client = ActionClient(probe, SimulateSteps, f"{NS}/attitude_sim/simulate_steps")
    try:
        probe.wait_for(client.server_is_ready, 20.0, "the simulate_steps action")
        topic = f"{NS}/attitude_sim/simulate_steps/_action/feedback"
        probe.wait_for(lambda: probe.count_publishers(topic) == 1
                       and probe.count_subscribers(topic) == 1, 20.0, "feedback topic")
        # feedback at most every FEEDBACK_S of wall time and at the end (before: one per
        # publish period, 200 for these 2000 steps, and 7 s of wall time for them)
        feedback = []
        t0 = time.monotonic()
        sent = client.send_goal_async(SimulateSteps.Goal(steps=2000),
                                      feedback_callback=lambda f: feedback.append(
                                          (f.feedback.completed_steps, f.feedback.remaining_steps)))
        probe.wait_for(sent.done, 10.0, "goal answer")
        result = sent.result().get_result_async()
        probe.wait_for(result.done, 60.0, "the result")
        elapsed = time.monotonic() - t0
        assert result.result().result.result.result == Result.RESULT_OK
        probe.wait_for(lambda: feedback and feedback[-1] == (2000, 0), 5.0, "final feedback")
        assert len(feedback) <= 1 + elapsed / FEEDBACK_S, (len(feedback), elapsed)
        assert all(c + r == 2000 for c, r in feedback)
        assert [c for c, _ in feedback] == sorted({c for c, _ in feedback})

        # a long goal: a second goal and a step call are refused meanwhile, and so are
        # PLAYING and STOPPED (before: accepted, the simulation ran at twice the factor
        # and read STOPPED while its time advanced)
        sent = client.send_goal_async(SimulateSteps.Goal(steps=10**8))
        probe.wait_for(sent.done, 10.0, "the long goal's answer")
        goal = sent.result()
        assert goal.accepted
        other = client.send_goal_async(SimulateSteps.Goal(steps=10))
        probe.wait_for(other.done, 10.0, "the second goal's answer")
        assert not other.result().accepted
        step = node.call("step", StepSimulation.Request(steps=1)).result
        assert step.result == Result.RESULT_OPERATION_FAILED and "goal" in step.error_message
        for state in (SimulationState.STATE_PLAYING, SimulationState.STATE_STOPPED):
            reply = node.set_state(state)
            assert reply.result == SetSimulationState.Response.STATE_TRANSITION_ERROR
            assert "cancel the goal" in reply.error_message
        assert node.call("get_state").state.state == SimulationState.STATE_PAUSED
        cancel = goal.cancel_goal_async()
        probe.wait_for(cancel.done, 10.0, "cancel answered")
        result = goal.get_result_async()
        probe.wait_for(result.done, 20.0, "the cancelled result")
        assert "cancelled after" in result.result().result.result.error_message
        # paused again, for real: the time stands still
        t = node.time_ns()
        probe.spin_for(0.3)
        assert node.time_ns() == t
        assert node.call("get_state").state.state == SimulationState.STATE_PAUSED
        # ~/pause false (std_srvs, cannot refuse) interrupts a goal, then plays
        sent = client.send_goal_async(SimulateSteps.Goal(steps=10**8))
        probe.wait_for(sent.done, 10.0, "the third goal's answer")
        assert sent.result().accepted
        assert node.call("std_pause", SetBool.Request(data=False)).success
        result = sent.result().get_result_async()
        probe.wait_for(result.done, 20.0, "the interrupted goal's result")
        assert "interrupted by playing after" in result.result().result.result.error_message
        assert node.call("get_state").state.state == SimulationState.STATE_PLAYING
        assert node.call("std_pause", SetBool.Request(data=True)).success
    finally:
        client.destroy()


def test_sigint_during_a_long_step_request_stops_the_node(node):
    probe = node.probe
    probe.clear()
    node.send("step", StepSimulation.Request(steps=10**6))
    probe.wait_for(lambda: len(probe.poses) > 10, 10.0, "poses from the step request")
    assert node.sim.stop(timeout=10.0) == 0, node.sim.output()
    # it stopped part-way (before: only after all 10^6 steps, 100 000 publications)
    probe.spin_for(0.5)
    assert len(probe.poses) < 100_000
    assert "Traceback" not in node.sim.output()
