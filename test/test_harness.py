"""``sdf_rotation_ros.ros.harness`` against the real node (master, started paused), driven only
through the harness: the states it returns equal the core's (the ROS-free Simulator,
offline) bit for bit, after steps, ``set_state``, ``reset`` and stamped commands; nothing
accumulates over 2000 calls, where ``rclpy.spin_until_future_complete`` does."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message
from simulation_interfaces.srv import GetSimulationState

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.ros import messages
from sdf_rotation_ros.ros.harness import Harness, HarnessError, State
from sdf_rotation_ros.simulator import Simulator

from ros_helpers import init_rclpy, start_sim

NS = "/harness_t"
INERTIA = [2.0, 0.1, 0.0, 0.1, 3.0, -0.2, 0.0, -0.2, 4.0]
PARAMS = {"inertia": INERTIA, "physics_rate": 1000.0, "publish_rate": 100.0,
          "initial_angular_velocity": [0.05, -0.02, 0.1], "clock_mode": "master",
          "start_paused": True, "start_time": 5.0, "command_timing": "stamp"}
STEP = 1_000_000
PUBLISH = 10 * STEP
START = 5_000_000_000


class Core:
    """The same spacecraft offline, stepped one step at a time: the state at every
    publication time reached, as the node should publish it."""

    def __init__(self) -> None:
        values = default_values()
        values.update(PARAMS)
        self.sim = Simulator(build_config(values))
        self.sim.start(START)

    def step(self, n: int) -> list[State]:
        out = []
        for _ in range(n):
            self.sim.step(1)
            t = self.sim.time_ns
            if (t - START) % PUBLISH == 0:
                q, w = self.sim.state()
                out.append(State(t, q, w))
        return out

    def command(self, torque, frame_id: str = "", force=(0.0, 0.0, 0.0)) -> None:
        t = self.sim.time_ns
        assert self.sim.command(t, "wrench", frame_id, force, torque, stamp_ns=t) is None


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    init_rclpy()
    sim = start_sim(tmp_path_factory.mktemp("harness"), PARAMS, extra=["-r", f"__ns:={NS}"])
    try:
        h = Harness(f"{NS}/attitude_sim")
    except BaseException:
        sim.stop()
        raise
    try:
        yield h
    finally:
        h.close()
        assert sim.stop() == 0, sim.output()
        assert "Traceback" not in sim.output()


@pytest.mark.parametrize("frame_id", ["", "b", "body", "inertial", "x" * 7, "frame_äö" * 5])
def test_the_serialized_state_decoders_agree_with_rclpy(frame_id):
    """The harness decodes pose and twist from their CDR bytes (messages.pose_from_cdr,
    twist_from_cdr): the same numbers as rclpy's deserializer, for every padding of the
    header's frame_id before the 8-aligned doubles."""
    pose, twist = PoseStamped(), TwistStamped()
    q = (0.1 + len(frame_id), -0.2, 0.3e-300, -1.0 / 3.0)
    messages.fill_pose(pose, 1_234_567_891_234, q)
    messages.fill_twist(twist, 2**31 * messages.NS_PER_S - 1, (1e-310, -2.5, 7.0 / 3.0))
    pose.header.frame_id = twist.header.frame_id = frame_id
    pose.pose.position.x = twist.twist.linear.z = 99.0  # what the decoders must skip
    assert messages.pose_from_cdr(serialize_message(pose)) == \
        (1_234_567_891_234, messages.pose_q_wxyz(pose)) == (1_234_567_891_234, q)
    assert messages.twist_from_cdr(serialize_message(twist)) == \
        (messages.stamp_to_ns(twist.header.stamp), messages.twist_omega(twist))


def test_connect_reads_the_configuration_and_the_time(harness):
    assert harness.config.step_ns == STEP and harness.config.steps_per_publish == 10
    assert harness.config.command_timing == "stamp"
    harness.reset()
    assert harness.time_ns == START
    got, (q0, w0) = harness.state(), Core().sim.state()
    assert got.stamp_ns == START and got.q_NB == q0
    # its rate went to inertial axes and back (GetEntityState's twist): a few ulps
    assert max(abs(a - b) for a, b in zip(got.omega_B, w0, strict=True)) < 1e-16


def test_step_returns_exactly_the_states_published_in_the_steps(harness):
    harness.reset()
    core = Core()
    got = harness.step(25)  # (5.000, 5.025]: publications at 5.010, 5.020
    assert [s.stamp_ns for s in got] == [START + PUBLISH, START + 2 * PUBLISH]
    assert got == core.step(25)
    assert harness.step(5) == core.step(5)  # 5.030 only
    assert harness.step(3) == [] == core.step(3)  # no publication in (5.030, 5.033]
    long = harness.step(1207)  # in requests of 90 steps: 121 publications, none lost
    assert len(long) == 121 and long == core.step(1207)
    assert harness.time_ns == START + 1240 * STEP
    assert harness.step(60, states=False) == [] and harness.time_ns == START + 1300 * STEP
    core.step(60)
    assert harness.step(10) == core.step(10)


def test_set_state_then_step_matches_the_core(harness):
    harness.reset()
    q = quat.normalize((0.8, 0.1, -0.4, 0.3))
    w_B = (0.3, -0.1, 0.25)
    harness.set_state(q, w_B)
    core = Core()
    core.sim.set_state(quat.normalize(q), w_B)  # the node normalises what it is given
    assert harness.step(40) == core.step(40)
    got = harness.state()
    assert got.stamp_ns == START + 40 * STEP
    assert got.q_NB == core.sim.state()[0]


def test_commands_stamped_at_the_time_reached_act_from_the_next_step(harness):
    """A new torque before every one of 30 single steps: each must be in the simulator
    before its step (else it is late and acts a step later), so all 30 publications'
    states match the core's only if ``command`` returned once the node had it."""
    harness.reset()
    core = Core()
    got, want = [], []
    for k in range(30):
        torque = (0.0, 0.2 * (k % 3), 0.8 - 0.05 * k)
        harness.command(torque=torque)
        core.command(torque)
        got += harness.step(10 if k % 2 else 1)
        want += core.step(10 if k % 2 else 1)
    harness.command(force=(1.0, 0.0, 0.0), frame_id="thruster_yaw_pos")
    core.command((0.0, 0.0, 0.0), frame_id="thruster_yaw_pos", force=(1.0, 0.0, 0.0))
    got += harness.step(37)
    want += core.step(37)
    assert len(got) == 20 and got == want  # 165 + 37 steps
    assert want[-1].omega_B != Core().step(202)[-1].omega_B  # the commands did act


def test_reset_goes_back_to_the_initial_state_and_drops_commands(harness):
    harness.reset()
    harness.command(torque=(0.0, 0.0, 2.0))
    harness.step(50)
    harness.reset()
    assert harness.time_ns == START
    assert harness.step(30) == Core().step(30)


def test_a_harness_without_states_steps_the_same_simulation(harness):
    harness.reset()
    blind = Harness(f"{NS}/attitude_sim", states=False, name="harness_t_blind")
    try:
        assert blind.time_ns == START and blind.step(25) == []
        with pytest.raises(ValueError, match="states=False"):
            blind.step(1, states=True)
        core = Core()
        core.step(25)
        got = blind.state()
        assert got.stamp_ns == START + 25 * STEP and got.q_NB == core.sim.state()[0]
    finally:
        blind.close()
    harness.reset()


def test_states_another_client_made_the_node_publish_are_not_taken(harness):
    """Another client steps from another state; then this harness resets and steps: it
    must return its own states, not the other client's of the same stamps, and keep none
    of them. Before: the other client's 5.020 stayed queued and kept."""
    harness.reset()
    other = Harness(f"{NS}/attitude_sim", states=False, name="harness_t_other")
    try:
        other.set_state(quat.normalize((0.6, 0.0, 0.8, 0.1)), (0.4, 0.0, -0.3))
        other.step(25)  # publishes 5.010 and 5.020 (to this harness's queue too)
    finally:
        other.close()
    harness.reset()
    assert harness.step(10) == Core().step(10)
    assert not harness._poses and not harness._twists


def test_2000_calls_leave_nothing_behind_and_stay_exact(harness):
    """The harness keeps no state per call (no executor, no futures, no kept messages);
    its waits per call do not grow; the 2000th call still gives the core's state bit for
    bit. The rclpy way this replaces grows an executor task list call after call (the
    check this test makes on the harness would fail there)."""
    harness.reset()
    core = Core()
    per_call_waits, lat = [], []
    for _ in range(2000):
        w0, t0 = harness.waits, time.perf_counter()
        got = harness.step(10)
        lat.append(time.perf_counter() - t0)
        per_call_waits.append(harness.waits - w0)
        assert len(got) == 1
        assert not harness._poses and not harness._twists  # nothing kept between calls
    assert got == core.step(20_000)[-1:]
    first, last = sum(lat[:100]) / 100, sum(lat[-100:]) / 100
    print(f"harness.step: mean latency calls 1-100 {1e3 * first:.3f} ms, 1901-2000 "
          f"{1e3 * last:.3f} ms; waits per call max {max(per_call_waits)}")
    # a call waits for its response, pose and twist: at most one wait each, plus the
    # WAIT_S wake-ups of a stalled machine; not a count that grows with the calls
    assert sorted(per_call_waits)[len(per_call_waits) // 2] <= 3

    # the rclpy way, for contrast: its executor keeps tasks from call to call
    node = rclpy.create_node("harness_t_naive")
    executor = SingleThreadedExecutor()
    try:
        client = node.create_client(GetSimulationState, f"{NS}/attitude_sim/get_simulation_state")
        assert client.wait_for_service(timeout_sec=20.0)
        for _ in range(200):
            future = client.call_async(GetSimulationState.Request())
            rclpy.spin_until_future_complete(node, future, executor=executor)
            assert future.done()
        assert len(executor._tasks) >= 200  # what grows there: per-call leftovers
    finally:
        executor.shutdown()
        node.destroy_node()


def test_commands_wait_for_the_simulators_own_subscription_not_any(harness):
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from sdf_rotation_ros.ros.harness import simulator_subscribed

    node, sim = harness.node, harness.sim
    # the harness's command publisher reaches the running simulator
    assert simulator_subscribed(node, harness._wrench_pub, sim)
    topic = f"{NS}/decoy_commands"
    pub = node.create_publisher(JointState, topic, 10)
    decoy = Node("record", namespace=NS)  # a recorder listening to the commands
    own = None
    try:
        decoy.create_subscription(JointState, topic, lambda _m: None, 10)
        deadline = time.monotonic() + 20.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pub.get_subscription_count() > 0  # the count alone would say "matched"
        assert not simulator_subscribed(node, pub, sim)
        own = Node("attitude_sim_commands", namespace=NS)  # the simulator's input node
        own.create_subscription(JointState, topic, lambda _m: None, 10)
        while not simulator_subscribed(node, pub, sim) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert simulator_subscribed(node, pub, sim)
    finally:
        decoy.destroy_node()
        if own is not None:
            own.destroy_node()
        node.destroy_publisher(pub)


def test_a_node_that_is_not_there_is_one_clear_error():
    init_rclpy()
    with pytest.raises(HarnessError, match="timed out after 1 s waiting for"):
        Harness("/harness_t_nobody/attitude_sim", timeout_s=1.0)


def test_the_example_runs_and_its_burn_is_the_cores():
    """examples/harness_step.py as a user runs it (it starts the node on its defaults)."""
    example = Path(__file__).resolve().parents[1] / "examples" / "harness_step.py"
    run = subprocess.run([sys.executable, str(example), "--start-node"], check=False,
                         capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    sim = Simulator(build_config(default_values()))
    sim.start(0)
    sim.command(0, "wrench", "thruster_yaw_pos", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), stamp_ns=0)
    w = sim.step(500)[-1].omega_B
    assert f"omega_B = [{w[0]:.6f}, {w[1]:.6f}, {w[2]:.6f}] rad/s" in run.stdout, run.stdout
    assert "after coasting: t = 10.500 s" in run.stdout


def test_the_node_executor_serves_its_nodes_in_the_order_they_were_added():
    """spinning.run adds the node before its input nodes so that, in each wait round, its
    timers and services come before the command subscriptions; rclpy keeps the nodes in a
    set (address order: the input node came first in half of the runs)."""
    from sdf_rotation_ros.ros import spinning

    init_rclpy()
    nodes, served = [], []
    try:
        for k in range(4):
            owner = rclpy.create_node(f"harness_t_owner{k}")
            nodes += [owner, spinning.make_input_node(owner)]
        executor = spinning.make_executor("single")
        for n in nodes:
            executor.add_node(n)
            name = n.get_name()
            n.create_timer(0.0, lambda name=name: served.append(name))
        assert executor.get_nodes() == nodes
        for _ in range(len(nodes)):  # one wait round: every timer is ready
            executor.spin_once(timeout_sec=1.0)
        assert served == [n.get_name() for n in nodes]
        executor.shutdown()
    finally:
        for n in nodes[1::2]:
            spinning.destroy_input_node(n)
        for n in nodes[::2]:
            n.destroy_node()


def test_the_node_executor_polls_no_parameter_event_handlers():
    """Each node's /parameter_events publisher comes with two QoS-event handlers that the
    executor adds to and polls in every wait round; the node's executor drops them (the
    publisher stays)."""
    from sdf_rotation_ros.ros import spinning

    init_rclpy()
    node = rclpy.create_node("harness_t_param_events")
    try:
        pub = next(p for p in node.publishers if p.topic_name == "/parameter_events")
        assert len(pub.event_handlers) == 2
        before = len(list(node.waitables))
        executor = spinning.make_executor("single")
        executor.add_node(node)
        assert len(list(node.waitables)) == before - 2
        assert not set(pub.event_handlers) & set(node.waitables)
        node.declare_parameter("harness_t_p", 1.0)  # still publishes its events
        executor.spin_once(timeout_sec=0.01)
        executor.shutdown()
    finally:
        node.destroy_node()
