"""Clock modes over loopback DDS: sim_time following a test clock, master at a factor and
stepped through the ROS 2 Simulation Interfaces (the generated simulation_interfaces
types), stamped commands, state setting, determinism, two spacecraft side by side."""

from __future__ import annotations

import itertools
import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.action import ActionClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import EntityState, Result, SimulationState
from simulation_interfaces.srv import (
    GetEntityState,
    GetSimulationState,
    GetSimulatorFeatures,
    ResetSimulation,
    SetEntityState,
    SetSimulationState,
    StepSimulation,
)

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.ros import messages
from sdf_rotation_ros.simulator import Simulator

from ros_helpers import DiagnosticsProbe, init_rclpy, omega, quat_wxyz, stamp_ns, start_sim

INERTIA = [2.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 4.0]
BASE = {"inertia": INERTIA, "physics_rate": 1000.0, "publish_rate": 100.0,
        "initial_angular_velocity": [0.05, -0.02, 0.1]}
STEP = 1_000_000
START = 5_000_000_000  # master start_time 5 s


class ControlProbe(DiagnosticsProbe):
    """Probe plus /clock, /diagnostics and the simulator's control services."""

    def __init__(self, name: str, ns: str = "") -> None:
        super().__init__(name, sim_namespace=ns)
        self.clocks: list[int] = []
        self.create_subscription(Clock, "/clock", lambda m: self.clocks.append(
            messages.stamp_to_ns(m.clock)), QoSProfile(depth=1000,
                                                      reliability=ReliabilityPolicy.RELIABLE))
        self._clock_pub = None

    def step(self, n: int) -> int:
        return self.srv(StepSimulation, "step_simulation", StepSimulation.Request(steps=n)
                        ).result.result

    def set_state(self, state: int) -> int:
        req = SetSimulationState.Request()
        req.state.state = state
        return self.srv(SetSimulationState, "set_simulation_state", req).result.result

    def clock_until(self, t_ns: int, predicate, what: str, timeout: float = 10.0) -> None:
        """Publish /clock at ``t_ns`` every 50 ms until ``predicate`` holds: /clock is best
        effort at the follower, so one message may be lost on a loaded machine (repeating
        the same time is a no-op for it)."""
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.publish_clock(t_ns)
            self.spin_for(0.05)

    def publish_clock(self, t_ns: int) -> None:
        if self._clock_pub is None:
            self._clock_pub = self.create_publisher(Clock, "/clock", 10)
            # this probe's own subscription counts too: wait for the simulator's
            self.wait_for(lambda: self._clock_pub.get_subscription_count() > 1, 20.0,
                          "the simulator to subscribe to /clock")
        self._clock_pub.publish(Clock(clock=messages.ns_to_stamp(t_ns)))


def start(tmp_path, name: str, params: dict, ns: str):
    init_rclpy()
    tmp_path.mkdir(parents=True, exist_ok=True)
    sim = start_sim(tmp_path, {**BASE, **params}, extra=["-r", f"__ns:={ns}"])
    probe = ControlProbe(f"{name}_probe", ns)
    return sim, probe


def stop(sim, probe) -> None:
    probe.destroy_node()
    assert sim.stop() == 0, sim.output()
    assert "Traceback" not in sim.output()


def core_sim(**params) -> Simulator:
    values = default_values()
    values.update({**BASE, **params})
    sim = Simulator(build_config(values))
    sim.start(START)
    return sim


@pytest.fixture(scope="class")
def stepped(tmp_path_factory):
    """A paused master: stepped by the tests through the Simulation Interfaces."""
    sim, probe = start(tmp_path_factory.mktemp("stepped"), "stepped",
                       {"clock_mode": "master", "start_paused": True, "start_time": 5.0,
                        "command_timing": "stamp"}, "/stepped")
    try:
        probe.wait_for(lambda: probe.clocks, 20.0, "the first /clock")
        probe.wrench_publisher()
        yield sim, probe
    finally:
        stop(sim, probe)


class TestStepped:
    """One paused master (/stepped), gone before the tests that follow /clock."""

    def test_stepping_runs_exactly_n_steps_and_publishes_what_falls_due(self, stepped):
        _, probe = stepped
        probe.clear()
        reset = ResetSimulation.Request(scope=ResetSimulation.Request.SCOPE_DEFAULT)
        reply = probe.srv(ResetSimulation, "reset_simulation", reset)
        assert reply.result.result == Result.RESULT_OK
        # the reset publishes the state at the start time (before: only /clock, and the
        # first step then published two poses)
        probe.wait_for(lambda: probe.poses and probe.twists, 10.0, "the pose at the start time")
        probe.spin_for(0.3)
        assert [stamp_ns(p) for p in probe.poses] == [START]
        assert [stamp_ns(t) for t in probe.twists] == [START]
        start_state = (quat_wxyz(probe.poses[0]), omega(probe.twists[0]))
        probe.clear()
        probe.clocks.clear()
        assert probe.step(25) == Result.RESULT_OK  # publications 1, 2 fall due: (t, t + 25 dt]
        probe.wait_for(lambda: len(probe.poses) >= 2 and probe.clocks
                       and probe.clocks[-1] == START + 25 * STEP, 10.0, "2 poses, /clock at 25")
        assert [stamp_ns(p) for p in probe.poses] == [START + 10 * STEP, START + 20 * STEP]
        assert probe.step(5) == Result.RESULT_OK
        probe.wait_for(lambda: len(probe.poses) >= 3 and probe.clocks[-1] == START + 30 * STEP,
                       10.0, "the third pose")
        probe.spin_for(0.2)
        assert len(probe.poses) == 3 and stamp_ns(probe.poses[-1]) == START + 30 * STEP
        assert probe.clocks == sorted(probe.clocks)  # monotonic
        # the core from the same initial state gives the same states, bit for bit
        ref = core_sim()
        expected = ref.step(30)
        assert start_state == (expected[0].q_NB, expected[0].omega_B)
        assert [(quat_wxyz(p), omega(t)) for p, t in zip(probe.poses, probe.twists, strict=True)] \
            == [(s.q_NB, s.omega_B) for s in expected[1:]]

    def test_state_machine_and_refusals_follow_the_standard(self, stepped):
        _, probe = stepped
        get = probe.srv(GetSimulationState, "get_simulation_state", GetSimulationState.Request())
        assert get.state.state == SimulationState.STATE_PAUSED
        feats = probe.srv(GetSimulatorFeatures, "get_simulator_features",
                          GetSimulatorFeatures.Request()).features.features
        assert 31 in feats and 33 in feats  # STEP_SIMULATION_SINGLE, _ACTION
        assert probe.set_state(SimulationState.STATE_PAUSED) == \
            SetSimulationState.Response.ALREADY_IN_TARGET_STATE
        assert probe.set_state(SimulationState.STATE_PLAYING) == Result.RESULT_OK
        try:
            assert probe.step(1) == Result.RESULT_OPERATION_FAILED  # stepping while playing
        finally:
            assert probe.set_state(SimulationState.STATE_PAUSED) == Result.RESULT_OK
        unknown = probe.srv(GetEntityState, "get_entity_state", GetEntityState.Request(entity="x"))
        assert unknown.result.result == Result.RESULT_NOT_FOUND


    def test_set_entity_state_then_stepping_matches_the_core(self, stepped):
        _, probe = stepped
        q = quat.normalize((0.8, 0.1, -0.4, 0.3))
        w_B = (0.3, -0.1, 0.25)
        req = SetEntityState.Request(entity="body")
        req.state = EntityState()
        req.state.header.frame_id = "inertial"
        o = req.state.pose.orientation
        o.w, o.x, o.y, o.z = q
        w_N = quat.rotate_body_to_inertial(q, w_B)  # the standard's twist: in the header frame
        req.state.twist.angular.x, req.state.twist.angular.y, req.state.twist.angular.z = w_N
        req.state.pose.position.x = 7.0
        res = probe.srv(SetEntityState, "set_entity_state", req).result
        assert res.result == Result.RESULT_OK and "ignored" in res.error_message
        got = probe.srv(GetEntityState, "get_entity_state", GetEntityState.Request(entity="body"))
        a = got.state.twist.angular
        assert max(abs(x - y) for x, y in zip((a.x, a.y, a.z), w_N, strict=True)) < 1e-15
        t0 = messages.stamp_to_ns(got.state.header.stamp)
        probe.clear()
        assert probe.step(40) == Result.RESULT_OK
        probe.wait_for(lambda: probe.poses and stamp_ns(probe.poses[-1]) == t0 + 40 * STEP
                       and len(probe.twists) == len(probe.poses), 10.0, "poses after stepping")
        ref = core_sim()
        q1 = quat.normalize(q)  # what the node does with the request, step by step
        ref.set_state(q1, quat.rotate_inertial_to_body(q1, w_N))
        ref.step(40)
        assert (quat_wxyz(probe.poses[-1]), omega(probe.twists[-1])) == ref.state()


    def test_stamped_burn_in_a_stepped_run_is_exact_to_the_step(self, stepped):
        _, probe = stepped
        probe.srv(ResetSimulation, "reset_simulation", ResetSimulation.Request())
        probe.spin_for(0.2)
        on, off = START + 137 * STEP, START + 637 * STEP  # 0.5 s burn about principal z
        pub = probe.wrench_publisher()
        pub.publish(messages.make_wrench(on, "", torque=(0.0, 0.0, 0.8)))
        pub.publish(messages.make_wrench(off, "", torque=(0.0, 0.0, 0.0)))
        probe.spin_for(0.5)  # both delivered before the steps they act on
        probe.clear()
        assert probe.step(800) == Result.RESULT_OK
        probe.wait_for(lambda: len(probe.twists) >= 80, 10.0, "80 twists (publications 1 … 80)")
        ref = core_sim(command_timing="stamp")
        ref.command(0, "wrench", "", (0, 0, 0), (0, 0, 0.8), stamp_ns=on)
        ref.command(0, "wrench", "", (0, 0, 0), (0, 0, 0.0), stamp_ns=off)
        expected = ref.step(800)[1:]  # publication 0 went out with the reset
        assert [omega(t) for t in probe.twists] == [s.omega_B for s in expected]
        # the burn began at step 137: publication 13 (step 130) is still torque-free, 14 is not
        free = core_sim().step(140)
        assert omega(probe.twists[12]) == free[13].omega_B != omega(probe.twists[13])


    def test_simulate_steps_action_gives_feedback_and_can_be_cancelled(self, stepped):
        _, probe = stepped
        client = ActionClient(probe, SimulateSteps, "/stepped/attitude_sim/simulate_steps")
        probe.wait_for(client.server_is_ready, 20.0, "the simulate_steps action")
        feedback = []
        goal = client.send_goal_async(
            SimulateSteps.Goal(steps=50), feedback_callback=lambda f: feedback.append(f.feedback))
        probe.wait_for(goal.done, 10.0, "goal accepted")
        result = goal.result().get_result_async()
        probe.wait_for(result.done, 20.0, "the action's result")
        assert result.result().result.result.result == Result.RESULT_OK
        # feedback at most every 0.1 s of wall time (and publish period), and at the end
        probe.wait_for(lambda: feedback and feedback[-1].completed_steps == 50, 5.0,
                       "the final feedback")
        assert (feedback[-1].completed_steps, feedback[-1].remaining_steps) == (50, 0)
        # a long goal cancelled part-way stops early
        goal = client.send_goal_async(SimulateSteps.Goal(steps=10_000_000))
        probe.wait_for(goal.done, 10.0, "second goal accepted")
        probe.spin_for(0.3)
        cancel = goal.result().cancel_goal_async()
        probe.wait_for(cancel.done, 10.0, "cancel answered")
        result = goal.result().get_result_async()
        probe.wait_for(result.done, 20.0, "the cancelled result")
        assert "cancelled after" in result.result().result.result.error_message
        client.destroy()


def run_stepped_sequence(tmp_path, name: str) -> list:
    sim, probe = start(tmp_path, name, {"clock_mode": "master", "start_paused": True,
                                        "start_time": 5.0}, f"/{name}")
    try:
        probe.wait_for(lambda: probe.clocks, 20.0, "the first /clock")
        for k in range(6):
            probe.send_wrench(force=(0.5 * k, 0.0, 0.0), frame_id="thruster_yaw_pos")
            # taken by the node before the steps it should act on: its own count says so
            # (a fixed 0.2 s wait was once too short in CI, and one run got the force 3
            # steps later than the other)
            probe.wait_for(lambda k=k: int(probe.diagnostics.get("commands_accepted", 0))
                           > k, 20.0, f"the node to accept wrench {k}")
            assert probe.step(37) == Result.RESULT_OK
        # publication 0 went out at the start, maybe before the probe's subscription matched
        stepped = 6 * 37 // 10  # publications 1 … 22
        probe.wait_for(lambda: sum(stamp_ns(p) > START for p in probe.poses) >= stepped
                       and sum(stamp_ns(t) > START for t in probe.twists) >= stepped, 10.0,
                       f"{stepped} publications")
        poses = [p for p in probe.poses if stamp_ns(p) > START]
        twists = [t for t in probe.twists if stamp_ns(t) > START]
        assert [stamp_ns(p) for p in poses] == [stamp_ns(t) for t in twists]
        return [(stamp_ns(p), quat_wxyz(p), omega(t))
                for p, t in zip(poses, twists, strict=True)]
    finally:
        stop(sim, probe)


def test_two_identical_stepped_runs_give_identical_sequences(tmp_path):
    first = run_stepped_sequence(tmp_path / "a", "det_a")
    second = run_stepped_sequence(tmp_path / "b", "det_b")
    assert len(first) == 22 and first == second
    assert first[-1][2] != first[0][2]  # the commands did act


def test_master_at_factor_10_and_0(tmp_path):
    for factor, lo, hi in ((10.0, 1.0, 10.0), (0.0, 1.0, None)):
        sim, probe = start(tmp_path / str(factor), f"rtf{int(factor)}",
                           {"clock_mode": "master", "real_time_factor": factor},
                           f"/rtf{int(factor)}")
        try:
            probe.wait_for(lambda p=probe: len(p.clocks) > 5, 20.0, "/clock")
            c0, w0 = probe.clocks[-1], time.monotonic()
            # 3 s: /clock reaches the probe in bursts on a loaded machine, so the newest one
            # at either end may be ~0.3 s of wall time old; over 1 s that once read 12.9 at
            # factor 10 in CI
            probe.spin_for(3.0)
            c1, w1 = probe.clocks[-1], time.monotonic()
            ratio = (c1 - c0) / 1e9 / (w1 - w0)
            assert ratio > lo, ratio  # loose: a loaded machine is slower, never faster
            if hi is not None:
                assert ratio < hi * 1.2 + 0.5, ratio  # never faster than the factor
            # Paused, the time stands still: what is in flight arrives (at factor 0 the
            # probe may be thousands of messages behind on a loaded machine), then /clock
            # repeats the time reached (10 Hz) and the newest pose (keep-last keeps it) is
            # of that time. Compared only then: playing, /clock and /pose reach the probe
            # through separate queues, so one may be seconds of sim time ahead.
            assert probe.set_state(SimulationState.STATE_PAUSED) == Result.RESULT_OK
            probe.wait_for(lambda p=probe: len(p.clocks) > 2 and p.clocks[-1] == p.clocks[-3],
                           30.0, "/clock repeated while paused")
            probe.spin_for(0.2)
            clocks = list(probe.clocks)
            assert all(b >= a for a, b in itertools.pairwise(clocks))
            assert all(b > a for a, b in itertools.pairwise(dict.fromkeys(clocks)))
            stamps = [stamp_ns(p) for p in probe.poses]
            # stamps are simulation time on the grid (keep-last queues may drop some at
            # factor 0, so no one-to-one match with /clock is asked for)
            assert stamps == sorted(stamps) and all(t % 10_000_000 == 0 for t in stamps)
            assert stamps[-1] == clocks[-1], (stamps[-3:], clocks[-3:])
        finally:
            stop(sim, probe)


def test_sim_time_follows_a_test_clock(tmp_path):
    sim, probe = start(tmp_path, "follow", {"clock_mode": "sim_time", "max_catch_up": 0.5},
                       "/follow")
    try:
        t = 1000 * 1_000_000_000  # a clock that ran before the node: no slip, grid from here
        probe.wait_matched()  # the pose at t goes out once: the probe must hear it
        # until the follower has its first /clock (its subscription may match after the
        # TimeSource's one that publish_clock waited for)
        probe.clock_until(t, lambda: probe.poses, "the first pose")
        assert stamp_ns(probe.poses[0]) == t
        for _ in range(30):
            t += 10 * STEP
            probe.publish_clock(t)
            probe.spin_for(0.01)
        probe.clock_until(t, lambda: stamp_ns(probe.poses[-1]) == t, "poses")
        probe.wait_for(lambda: probe.diagnostics.get("slips") == "0"
                       and probe.level == DiagnosticStatus.OK, 10.0, "OK with no slip")
        w_moving = omega(probe.twists[-1])
        assert w_moving != (0.05, -0.02, 0.1)  # the torque-free tumble moves the rates
        # a stopped clock publishes nothing
        probe.spin_for(0.5)
        n = len(probe.poses)
        probe.spin_for(0.5)
        assert len(probe.poses) == n
        # a backwards jump: initial state on a new grid, counted
        t_back = t - 200 * STEP
        probe.clock_until(t_back, lambda: stamp_ns(probe.twists[-1]) == t_back,
                          "twist after the jump")
        assert omega(probe.twists[-1]) == (0.05, -0.02, 0.1)
        probe.wait_for(lambda: probe.diagnostics.get("clock_jumps_back") == "1", 10.0,
                       "the jump counted")
        # a forward jump beyond max_catch_up is one slip; the level returns to OK after
        t = t_back + 5_000_000_000
        probe.clock_until(t, lambda: probe.diagnostics.get("slips") == "1", "one slip")
        for _ in range(5):
            t += 10 * STEP
            probe.publish_clock(t)
        probe.wait_for(lambda: probe.level == DiagnosticStatus.OK
                       and probe.diagnostics.get("slips") == "1", 10.0, "OK after the slip")
    finally:
        stop(sim, probe)


def test_two_spacecraft_one_master_one_follower(tmp_path):
    init_rclpy()
    (tmp_path / "m").mkdir()
    master = start_sim(tmp_path / "m", {**BASE, "clock_mode": "master",
                                        "real_time_factor": 2.0},
                       extra=["-r", "__ns:=/sat1"])
    (tmp_path / "f").mkdir()
    follower = start_sim(tmp_path / "f", {**BASE, "clock_mode": "sim_time"},
                         extra=["-r", "__ns:=/sat2"])
    p1 = ControlProbe("sat1_probe", "/sat1")
    p2 = ControlProbe("sat2_probe", "/sat2")
    try:
        p1.wait_for_state(master, count=5)
        p2.wait_for_state(follower, count=5)

        # the follower's stamps are on the master's /clock: both grids share times. Both
        # probes spin until they do (a loaded machine delays the follower's first /clocks;
        # a fixed half second of spinning saw only its first stamps in 3 of ~10 runs)
        def shared() -> set[int]:
            return {stamp_ns(p) for p in p1.poses} & {stamp_ns(p) for p in p2.poses}

        end = time.monotonic() + 20.0
        while len(shared()) < 3 and time.monotonic() < end:
            p1.spin_for(0.1)
            p2.spin_for(0.1)
        s2 = sorted(stamp_ns(p) for p in p2.poses)
        assert len(shared()) >= 3, (f"master from {min(stamp_ns(p) for p in p1.poses)}, "
                                    f"follower {s2[:3]} … {s2[-3:]}")
    finally:
        p2.destroy_node()
        stop(master, p1)
        assert follower.stop() == 0, follower.output()
