"""What the simulator publishes, bit for bit: the configured / reset / set state as given,
and ``net_wrench`` only when the net changes (issue 11). Core level here (no ROS); the node
level is in the last two tests."""

from __future__ import annotations

import itertools
import math

import pytest
from sim_helpers import make_simulator

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.commands import WrenchCommands
from sdf_rotation_ros.core.integrators import get_integrator
from sdf_rotation_ros.core.propagator import Propagator
from sdf_rotation_ros.core.wrench import Wrench
from sdf_rotation_ros.simulator import Simulator

EPOCH = 5_000_000_000
STEP = 1_000_000  # default physics 1 kHz, publish 100 Hz
# Unit quaternions whose norm is exactly 1.0 in floating point: normalising keeps every bit.
Q_SET = (0.6, 0.0, 0.8, 0.0)  # (w, x, y, z)
W_SET = (0.1, -0.2, 0.3)


def make(**overrides) -> Simulator:
    return make_simulator(EPOCH, **overrides)


def test_the_default_inertia_is_not_in_principal_axes():
    # what makes the round trip change bits: the integration state is rotated to principal axes
    body = Propagator(make().config.inertia).body  # the simulator's body, built alike
    assert not body.inertia.is_diagonal
    q, _ = body.from_internal(body.to_internal(quat.IDENTITY, (0.0, 0.0, 0.0)))
    assert q != quat.IDENTITY  # the 2.8e-17 of the issue; if this changes, the tests below
    # would pass without the fix


def test_the_configured_identity_is_published_exactly_at_start_and_at_rest():
    sim = make()
    samples = sim.advance_to(EPOCH + 50 * STEP)
    assert samples[0].stamp_ns == EPOCH
    for s in samples:  # at rest the integration state does not move
        assert s.q_NB == (1.0, 0.0, 0.0, 0.0) and s.omega_B == (0.0, 0.0, 0.0), s
    assert sim.state() == ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_a_configured_attitude_and_rate_are_published_exactly_at_t0():
    w, x, y, z = Q_SET
    sim = make(initial_orientation=[x, y, z, w], initial_angular_velocity=list(W_SET))
    (first,) = sim.advance_to(EPOCH)
    assert first.q_NB == Q_SET and first.omega_B == W_SET


def test_reset_and_set_state_publish_exactly_that_state_and_stepping_is_unchanged():
    sim = make()
    assert sim.command(EPOCH, "wrench", "", (0, 0, 0), (0.3, -0.2, 0.5)) is None
    moved = sim.advance_to(EPOCH + 100 * STEP)[-1]
    assert moved.q_NB != quat.IDENTITY
    sim.reset()
    (after_reset,) = sim.step(sim.steps_per_publish)[-1:]
    assert after_reset.q_NB == quat.IDENTITY and after_reset.omega_B == (0.0, 0.0, 0.0)

    sim.set_state(Q_SET, W_SET)
    assert sim.state() == (Q_SET, W_SET)
    (published,) = sim.step(0) or [None]  # nothing due yet: the next publication is a step on
    assert published is None
    # The steps after a set state are the old computation, bit for bit: body → principal
    # axes, the integrator, and back.
    body = Propagator(sim.config.inertia).body  # the simulator's body, built alike
    y = body.to_internal(Q_SET, W_SET)
    rk4 = get_integrator(sim.integrator_name)
    u = body.input_from_torque((0.0, 0.0, 0.0))
    for _ in range(7):
        y = rk4.step(body.derivative, y, *u, sim.step_ns / 1e9)
    sim.step(7)
    assert sim.state() == body.from_internal(y)
    assert sim.state()[0] != Q_SET


def test_a_refused_first_step_keeps_the_state_as_set():
    cfg = build_config(default_values())
    prop = Propagator(cfg.inertia, Q_SET, W_SET, dt=1e-3, max_angular_velocity=0.3742)
    prop.set_torque((0.0, 0.0, 1e3))  # the first step already leaves the envelope
    assert prop.step(5) == 0
    assert prop.state == (Q_SET, W_SET)


def test_a_command_repeating_the_net_changes_nothing():
    cmds = WrenchCommands()
    a = Wrench((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    cmds.push(10, "a", a)
    assert cmds.update(10) is True
    cmds.push(20, "a", a)  # the same again
    cmds.push(20, "b", Wrench())  # a second source adding zero
    assert cmds.update(20) is False and cmds.net == a
    cmds.push(30, "b", Wrench((0.0, 0.0, 0.0), (0.0, 0.0, -1.0)))
    assert cmds.update(30) is True and cmds.net == Wrench()
    assert math.copysign(1.0, cmds.net.torque_B[2]) == 1.0  # +0.0: == is bit identity


def test_net_wrench_changes_are_recorded_only_when_the_net_changes():
    sim = make()
    sim.record_wrench_changes()
    tau = (0.0, 0.0, 2.0)
    for k in range(5):  # the same command five times, each accepted, each at its own step
        assert sim.command(EPOCH + k * 10 * STEP, "wrench", "", (0, 0, 0), tau) is None
    assert sim.command(EPOCH + 60 * STEP, "wrench_b", "", (0, 0, 0), (0, 0, 0)) is None
    assert sim.command(EPOCH + 70 * STEP, "wrench", "", (0, 0, 0), (0, 0, 1.0)) is None
    sim.advance_to(EPOCH + 100 * STEP)
    assert sim.counters["commands_accepted"] == 7
    changes = sim.take_wrench_changes()
    assert [(t, w.torque_B) for t, w in changes] == [(EPOCH, tau),
                                                     (EPOCH + 70 * STEP, (0.0, 0.0, 1.0))]
    sim.reset()  # to zero: a change
    sim.reset()  # zero again: none
    assert [w for _, w in sim.take_wrench_changes()] == [Wrench()]


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_dropping_repeated_nets_leaves_the_state_bit_for_bit(integrator):
    """What a replay from net_wrench relies on: the recorded changes alone give the run."""
    live = make(integrator=integrator)
    live.record_wrench_changes()
    for k in range(40):
        tau = (0.0, 0.1, 0.5) if k < 20 else (0.2, 0.0, -0.4)
        assert live.command(EPOCH + k * 5 * STEP, "wrench", "", (0, 0, 0), tau) is None
    end = EPOCH + 300 * STEP
    live_samples = live.advance_to(end)
    changes = live.take_wrench_changes()
    assert len(changes) == 2
    replay = make(integrator=integrator)
    for t_ns, w in changes:
        assert replay.command(t_ns, "net", "", w.force_B, w.torque_B) is None
    assert replay.advance_to(end) == live_samples


# -- the node --------------------------------------------------------------------------
def test_the_node_publishes_the_configured_attitude_exactly_and_net_wrench_on_change(tmp_path):
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from ros_helpers import Probe, init_rclpy, omega, quat_wxyz, stamp_ns, start_sim

    init_rclpy()
    probe = Probe("published_state_probe")
    nets: list[WrenchStamped] = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    probe.create_subscription(WrenchStamped, "/net_wrench", nets.append, qos)

    def torques() -> list[tuple[float, float, float]]:
        return [(m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z) for m in nets]

    sim = start_sim(tmp_path, {})  # the installed defaults: identity, at rest, full inertia
    try:
        probe.wait_for_state(sim, count=5)
        for pose, twist in zip(probe.poses, probe.twists, strict=False):
            assert quat_wxyz(pose) == (1.0, 0.0, 0.0, 0.0), pose.pose.orientation
            assert omega(twist) == (0.0, 0.0, 0.0)
        for _ in range(20):  # the same command again and again: one change of the net
            probe.send_wrench(torque=(0.0, 0.0, 0.5))
        probe.send_wrench(torque=(0.0, 0.0, -0.5))
        probe.wait_for(lambda: (0.0, 0.0, -0.5) in torques(), 20.0, "the second net")
        probe.reset()
        probe.wait_for(lambda: torques()[-1] == (0.0, 0.0, 0.0), 20.0, "the net after reset")
        t_reset = stamp_ns(nets[-1])  # a pose with this stamp was published before the reset
        probe.wait_for(lambda: sum(stamp_ns(p) > t_reset for p in probe.poses) >= 5, 20.0,
                       "poses after the reset")
    finally:
        code = sim.stop()
        probe.destroy_node()
    assert code == 0, sim.output()
    got = torques()
    assert got.count((0.0, 0.0, 0.5)) == 1, got
    assert all(a != b for a, b in itertools.pairwise(got)), got  # each one a change
    assert got[-3:] == [(0.0, 0.0, 0.5), (0.0, 0.0, -0.5), (0.0, 0.0, 0.0)], got
    after = [p for p in probe.poses if stamp_ns(p) > t_reset]
    assert all(quat_wxyz(p) == (1.0, 0.0, 0.0, 0.0) for p in after), after[0].pose.orientation


def test_get_entity_state_answers_the_set_and_the_reset_state_exactly(tmp_path):
    from simulation_interfaces.msg import EntityState, Result
    from simulation_interfaces.srv import GetEntityState, ResetSimulation, SetEntityState

    from ros_helpers import Probe, init_rclpy, start_sim

    init_rclpy()
    probe = Probe("entity_state_probe")
    sim = start_sim(tmp_path, {"clock_mode": "master", "start_paused": True})
    node = "/attitude_sim"

    def get() -> tuple[tuple[float, ...], tuple[float, ...]]:
        reply = probe.call(GetEntityState, f"{node}/get_entity_state",
                           GetEntityState.Request(entity="body"))
        assert reply.result.result == Result.RESULT_OK, reply.result.error_message
        o, a = reply.state.pose.orientation, reply.state.twist.angular
        return (o.w, o.x, o.y, o.z), (a.x, a.y, a.z)

    try:
        assert get() == ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # configured, not yet stepped
        req = SetEntityState.Request(entity="body", state=EntityState())
        req.state.header.frame_id = "body"  # twist in body axes: no rotation of W_SET
        o = req.state.pose.orientation
        o.w, o.x, o.y, o.z = Q_SET
        a = req.state.twist.angular
        a.x, a.y, a.z = W_SET
        reply = probe.call(SetEntityState, f"{node}/set_entity_state", req)
        assert reply.result.result == Result.RESULT_OK, reply.result.error_message
        q, _ = get()  # the twist comes back in inertial axes (rotated): only q is compared
        assert q == Q_SET
        reset = probe.call(ResetSimulation, f"{node}/reset_simulation", ResetSimulation.Request(
            scope=ResetSimulation.Request.SCOPE_DEFAULT))
        assert reset.result.result == Result.RESULT_OK, reset.result.error_message
        assert get() == ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    finally:
        code = sim.stop()
        probe.destroy_node()
    assert code == 0, sim.output()
