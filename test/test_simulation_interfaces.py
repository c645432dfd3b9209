"""simulation_interfaces, generated into the venv by scripts/build_interfaces.sh, is the standard's.

The package has no PyPI wheel; interfaces/simulation_interfaces holds the definitions of
release 1.5.1 (the Jazzy one) and the build generates them. Checked here: the generated
Python types import from the venv; their RIHS01 type hashes (the ones DDS peers compare)
equal a ROS install's, as listed in ../shared/notes/message-packages-from-pypi.md, also as
the compiled type support reports them; the field layouts and constants the node needs are
the standard's; a StepSimulation service and a SimulateSteps action work over loopback in
one process; and a colcon build of the repository does not pick the nested package up.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from rclpy.action import ActionClient, ActionServer
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import EntityState, Result, SimulationState, SimulatorFeatures
from simulation_interfaces.srv import (
    GetEntities,
    GetEntityState,
    GetSimulationState,
    GetSimulatorFeatures,
    ResetSimulation,
    SetEntityState,
    SetSimulationState,
    StepSimulation,
)

from ros_helpers import init_rclpy

REPO = Path(__file__).resolve().parents[1]
SHARE = Path(sys.prefix) / "share" / "simulation_interfaces"
COLCON = Path(sys.executable).with_name("colcon")
# Start and end of a ROS 2 Jazzy install's RIHS01 hashes (the notes above list them).
REFERENCE_HASHES = {
    "srv/StepSimulation": ("913fe065", "8565c"),
    "action/SimulateSteps": ("f0837c89", "467eb"),
    "msg/SimulationState": ("bb9f87cc", "e415"),
    "srv/SetEntityState": ("ca210e7d", "ee5e"),
}


def rihs01(type_path: str) -> str:
    """The RIHS01 hash rosidl wrote for simulation_interfaces/<type_path> (its .json file)."""
    doc = json.loads((SHARE / f"{type_path}.json").read_text())
    name = f"simulation_interfaces/{type_path}"
    (entry,) = [h for h in doc["type_hashes"] if h["type_name"] == name]
    return entry["hash_string"]


def test_types_come_from_the_venv():
    import simulation_interfaces

    assert Path(simulation_interfaces.__file__).is_relative_to(sys.prefix)
    assert (Path(sys.prefix) / "share/ament_index/resource_index/packages"
            / "simulation_interfaces").is_file()
    assert "1.5.1" in (SHARE / "package.xml").read_text()


@pytest.mark.parametrize("type_path", sorted(REFERENCE_HASHES))
def test_type_hash_equals_a_ros_install(type_path):
    prefix, suffix = REFERENCE_HASHES[type_path]
    digest = rihs01(type_path).removeprefix("RIHS01_")
    assert len(digest) == 64, digest
    assert digest.startswith(prefix) and digest.endswith(suffix), digest


def test_field_layouts_are_the_standards():
    def fields(t) -> dict[str, str]:
        return t.get_fields_and_field_types()

    p = "simulation_interfaces/"
    assert fields(Result) == {"result": "uint8", "error_message": "string"}
    assert fields(SimulationState) == {"state": "uint8"}
    assert fields(EntityState) == {"header": "std_msgs/Header", "pose": "geometry_msgs/Pose",
                                   "twist": "geometry_msgs/Twist",
                                   "acceleration": "geometry_msgs/Accel"}
    assert fields(SimulatorFeatures) == {"features": "sequence<uint16>",
                                         "spawn_formats": "sequence<string>",
                                         "custom_info": "string"}
    result = {"result": p + "Result"}
    assert fields(GetSimulatorFeatures.Request) == {}
    assert fields(GetSimulatorFeatures.Response) == {"features": p + "SimulatorFeatures"}
    assert fields(GetSimulationState.Request) == {}
    # Order matters for the wire format: state first, then result.
    assert list(fields(GetSimulationState.Response).items()) == [
        ("state", p + "SimulationState"), ("result", p + "Result")]
    assert fields(SetSimulationState.Request) == {"state": p + "SimulationState"}
    assert fields(SetSimulationState.Response) == result
    assert fields(StepSimulation.Request) == {"steps": "uint64"}
    assert fields(StepSimulation.Response) == result
    assert fields(SimulateSteps.Goal) == {"steps": "uint64"}
    assert fields(SimulateSteps.Result) == result
    assert fields(SimulateSteps.Feedback) == {"completed_steps": "uint64",
                                              "remaining_steps": "uint64"}
    assert fields(ResetSimulation.Request) == {"scope": "uint8"}
    assert fields(ResetSimulation.Response) == result
    assert fields(GetEntityState.Request) == {"entity": "string"}
    assert list(fields(GetEntityState.Response).items()) == [
        ("result", p + "Result"), ("state", p + "EntityState")]
    assert list(fields(SetEntityState.Request).items()) == [
        ("entity", "string"), ("state", p + "EntityState")]
    assert fields(SetEntityState.Response) == result
    assert fields(GetEntities.Request) == {"filters": p + "EntityFilters"}
    assert fields(GetEntities.Response) == {"result": p + "Result",
                                            "entities": "sequence<string>"}


def test_defaults_are_the_standards():
    assert StepSimulation.Request().steps == 1
    assert SimulateSteps.Goal().steps == 0
    assert ResetSimulation.Request().scope == ResetSimulation.Request.SCOPE_DEFAULT
    assert Result().result == Result.RESULT_FEATURE_UNSUPPORTED  # 0: nothing claimed
    assert SimulationState().state == SimulationState.STATE_STOPPED
    assert EntityState().header.frame_id == ""  # the standard reads empty as "world"


def test_constants_are_the_standards():
    def constants(t, names: str) -> dict[str, int]:
        return {n: getattr(t, n) for n in names.split()}

    assert constants(Result, "RESULT_FEATURE_UNSUPPORTED RESULT_OK RESULT_NOT_FOUND "
                     "RESULT_INCORRECT_STATE RESULT_OPERATION_FAILED") == {
        "RESULT_FEATURE_UNSUPPORTED": 0, "RESULT_OK": 1, "RESULT_NOT_FOUND": 2,
        "RESULT_INCORRECT_STATE": 3, "RESULT_OPERATION_FAILED": 4}
    assert constants(SimulationState, "STATE_STOPPED STATE_PLAYING STATE_PAUSED STATE_QUITTING "
                     "STATE_NO_WORLD STATE_LOADING_WORLD") == {
        "STATE_STOPPED": 0, "STATE_PLAYING": 1, "STATE_PAUSED": 2, "STATE_QUITTING": 3,
        "STATE_NO_WORLD": 4, "STATE_LOADING_WORLD": 5}
    assert constants(SimulatorFeatures, (
        "SPAWNING DELETING NAMED_POSES POSE_BOUNDS ENTITY_TAGS ENTITY_BOUNDS ENTITY_BOUNDS_BOX "
        "ENTITY_BOUNDS_CONVEX ENTITY_CATEGORIES SPAWNING_RESOURCE_STRING ENTITY_STATE_GETTING "
        "ENTITY_STATE_SETTING ENTITY_INFO_GETTING ENTITY_INFO_SETTING SPAWNABLES "
        "SIMULATION_RESET SIMULATION_RESET_TIME SIMULATION_RESET_STATE SIMULATION_RESET_SPAWNED "
        "SIMULATION_STATE_GETTING SIMULATION_STATE_SETTING SIMULATION_STATE_PAUSE "
        "STEP_SIMULATION_SINGLE STEP_SIMULATION_MULTIPLE STEP_SIMULATION_ACTION "
        "WORLD_LOADING WORLD_RESOURCE_STRING WORLD_TAGS WORLD_UNLOADING WORLD_INFO_GETTING "
        "AVAILABLE_WORLDS SPAWNING_ENTITIES")) == {
        "SPAWNING": 0, "DELETING": 1, "NAMED_POSES": 2, "POSE_BOUNDS": 3, "ENTITY_TAGS": 4,
        "ENTITY_BOUNDS": 5, "ENTITY_BOUNDS_BOX": 6, "ENTITY_BOUNDS_CONVEX": 7,
        "ENTITY_CATEGORIES": 8, "SPAWNING_RESOURCE_STRING": 9, "ENTITY_STATE_GETTING": 10,
        "ENTITY_STATE_SETTING": 11, "ENTITY_INFO_GETTING": 12, "ENTITY_INFO_SETTING": 13,
        "SPAWNABLES": 14, "SIMULATION_RESET": 20, "SIMULATION_RESET_TIME": 21,
        "SIMULATION_RESET_STATE": 22, "SIMULATION_RESET_SPAWNED": 23,
        "SIMULATION_STATE_GETTING": 24, "SIMULATION_STATE_SETTING": 25,
        "SIMULATION_STATE_PAUSE": 26, "STEP_SIMULATION_SINGLE": 31,
        "STEP_SIMULATION_MULTIPLE": 32, "STEP_SIMULATION_ACTION": 33, "WORLD_LOADING": 40,
        "WORLD_RESOURCE_STRING": 41, "WORLD_TAGS": 42, "WORLD_UNLOADING": 43,
        "WORLD_INFO_GETTING": 44, "AVAILABLE_WORLDS": 45, "SPAWNING_ENTITIES": 50}
    assert constants(SetSimulationState.Response, "ALREADY_IN_TARGET_STATE "
                     "STATE_TRANSITION_ERROR INCORRECT_TRANSITION") == {
        "ALREADY_IN_TARGET_STATE": 101, "STATE_TRANSITION_ERROR": 102,
        "INCORRECT_TRANSITION": 103}
    assert SetEntityState.Response.INVALID_POSE == 101
    assert constants(ResetSimulation.Request, "SCOPE_DEFAULT SCOPE_TIME SCOPE_STATE "
                     "SCOPE_SPAWNED SCOPE_ALL") == {
        "SCOPE_DEFAULT": 0, "SCOPE_TIME": 1, "SCOPE_STATE": 2, "SCOPE_SPAWNED": 4,
        "SCOPE_ALL": 255}


class Loopback(Node):
    """One node that serves and calls, spun by its own executor with bounded waits."""

    def __init__(self) -> None:
        super().__init__("simulation_interfaces_test")
        self.executor_ = SingleThreadedExecutor()
        self.executor_.add_node(self)

    def wait_for(self, predicate: Callable[[], bool], what: str, timeout: float = 20.0) -> None:
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor_.spin_once(timeout_sec=0.02)


@pytest.fixture(scope="module")
def loopback():
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    init_rclpy()
    node = Loopback()
    yield node
    node.executor_.shutdown()
    node.destroy_node()


def test_compiled_type_hash_matches_the_json(loopback):
    topic = f"/simif_test_{os.getpid()}/state"
    pub = loopback.create_publisher(SimulationState, topic, 1)
    try:
        loopback.wait_for(lambda: loopback.get_publishers_info_by_topic(topic), "graph entry")
        (info,) = loopback.get_publishers_info_by_topic(topic)
        assert info.topic_type == "simulation_interfaces/msg/SimulationState"
        assert str(info.topic_type_hash) == rihs01("msg/SimulationState")
    finally:
        loopback.destroy_publisher(pub)


def test_step_simulation_round_trip(loopback):
    stepped: list[int] = []

    def step(request: StepSimulation.Request, response: StepSimulation.Response):
        if request.steps == 0:
            response.result.result = Result.RESULT_OPERATION_FAILED
            response.result.error_message = "zero steps"
        else:
            stepped.append(request.steps)
            response.result.result = Result.RESULT_OK
        return response

    name = f"/simif_test_{os.getpid()}/step_simulation"
    service = loopback.create_service(StepSimulation, name, step)
    client = loopback.create_client(StepSimulation, name)
    try:
        loopback.wait_for(client.service_is_ready, "service")
        replies = []
        for steps in (None, 7, 2**64 - 1, 0):
            req = StepSimulation.Request() if steps is None else StepSimulation.Request(steps=steps)
            future = client.call_async(req)
            loopback.wait_for(future.done, "reply")
            replies.append(future.result().result)
        assert stepped == [1, 7, 2**64 - 1]  # the default, and uint64 end to end
        assert [r.result for r in replies] == [Result.RESULT_OK] * 3 + [
            Result.RESULT_OPERATION_FAILED]
        assert replies[-1].error_message == "zero steps"
    finally:
        loopback.destroy_client(client)
        loopback.destroy_service(service)


def test_simulate_steps_action_round_trip(loopback):
    def execute(goal_handle):
        feedback = SimulateSteps.Feedback()
        for done in range(1, goal_handle.request.steps + 1):
            feedback.completed_steps = done
            feedback.remaining_steps = goal_handle.request.steps - done
            goal_handle.publish_feedback(feedback)
        goal_handle.succeed()
        return SimulateSteps.Result(result=Result(result=Result.RESULT_OK))

    name = f"/simif_test_{os.getpid()}/simulate_steps"
    server = ActionServer(loopback, SimulateSteps, name, execute)
    client = ActionClient(loopback, SimulateSteps, name)
    feedback: list[tuple[int, int]] = []
    try:
        loopback.wait_for(client.server_is_ready, "action server")
        # Feedback is a volatile topic: wait until both of its ends are in the graph.
        topic = f"{name}/_action/feedback"
        loopback.wait_for(lambda: loopback.count_publishers(topic) == 1
                          and loopback.count_subscribers(topic) == 1, "feedback topic")
        sent = client.send_goal_async(
            SimulateSteps.Goal(steps=3),
            feedback_callback=lambda m: feedback.append(
                (m.feedback.completed_steps, m.feedback.remaining_steps)))
        loopback.wait_for(sent.done, "goal response")
        goal = sent.result()
        assert goal.accepted
        result = goal.get_result_async()
        loopback.wait_for(result.done, "result")
        loopback.wait_for(lambda: len(feedback) >= 3, "three feedback messages", timeout=5.0)
        assert result.result().result.result.result == Result.RESULT_OK
        assert feedback == [(1, 2), (2, 1), (3, 0)]
    finally:
        client.destroy()
        server.destroy()


def test_colcon_skips_the_nested_package():
    # A ROS install brings its own simulation_interfaces; colcon must not build this copy.
    assert (REPO / "interfaces" / "COLCON_IGNORE").is_file()
    env = {k: v for k, v in os.environ.items() if k != "COLCON_PREFIX_PATH"}
    found = subprocess.run([str(COLCON), "list", "--names-only", "--base-paths",
                            str(REPO / "interfaces"), str(REPO)], capture_output=True,
                           text=True, check=True, env=env, timeout=60).stdout.split()
    assert found == ["sdf_rotation_ros"]
