"""attitude_sim over real DDS (loopback): started as a user would, probed from this process."""

import itertools
import math
import signal
import time

import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.inertia import Inertia
from sdf_rotation_ros.core.propagator import Propagator

from ros_helpers import DiagnosticsProbe, Probe, init_rclpy, omega, quat_wxyz, stamp_ns, start_sim

PUBLISH_HZ = 50.0
PHYSICS_HZ = 1000.0
PERIOD_NS = 20_000_000
INERTIA = [2.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 4.0]
S = math.sqrt(0.5)
PARAMS = {
    "inertia": INERTIA,
    "publish_rate": PUBLISH_HZ,
    "physics_rate": PHYSICS_HZ,
    "inertial_frame_id": "eci",
    "body_frame_id": "sc_body",
    "wrench_topics": ["wrench", "wrench_b"],
    "application_point_names": ["p1", "p2"],
    "application_points": {
        "p1": {"position": [0.0, 1.0, 0.0]},
        # mount x axis along body +z (−90° about body y), at +x
        "p2": {"position": [1.0, 0.0, 0.0], "orientation": [0.0, -S, 0.0, S]},
    },
}


class SimProbe(DiagnosticsProbe):
    def __init__(self):
        super().__init__("sim_probe")

    def pairs(self):
        """(pose, twist) sharing a stamp, oldest first."""
        twists = {stamp_ns(t): t for t in self.twists}
        return [(p, twists[stamp_ns(p)]) for p in self.poses if stamp_ns(p) in twists]

    def fresh_pairs(self, n, timeout=10.0):
        self.clear()
        self.wait_for(lambda: len(self.pairs()) >= n, timeout, f"{n} pose/twist pairs")
        return self.pairs()

    def set_param(self, name, value):
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return self.call(SetParameters, "/attitude_sim/set_parameters", req).results[0]


@pytest.fixture(scope="module")
def node(tmp_path_factory):
    init_rclpy()
    sim = start_sim(tmp_path_factory.mktemp("node"), PARAMS)
    probe = SimProbe()
    try:
        probe.wait_for_state(sim, count=5)
        yield sim, probe
    finally:
        probe.destroy_node()
        assert sim.stop() == 0, sim.output()  # SIGINT ends it cleanly
        assert "Traceback" not in sim.output()


@pytest.fixture
def probe(node):
    sim, probe = node
    assert probe.reset().success
    probe.spin_for(0.1)
    yield probe
    assert sim.proc.poll() is None, sim.output()


def predict(pose, twist, tau_B, duration_ns):
    """Where the core says the body is ``duration_ns`` after (pose, twist) under tau_B."""
    prop = Propagator(Inertia.from_values(INERTIA), quat_wxyz(pose), omega(twist),
                      dt=1.0 / PHYSICS_HZ)
    prop.set_torque(tau_B)
    prop.step(round(duration_ns * 1e-9 * PHYSICS_HZ))
    return prop.state


def assert_follows(pairs, tau_B, tol=1e-9):
    """Every later pair is what the core predicts from the first under the torque tau_B."""
    p0, t0 = pairs[0]
    for p, t in pairs[1:]:
        q, w = predict(p0, t0, tau_B, stamp_ns(p) - stamp_ns(p0))
        assert quat.angle_between(q, quat_wxyz(p)) < tol
        assert max(abs(a - b) for a, b in zip(w, omega(t), strict=True)) < tol


def test_pose_and_twist_arrive_on_exact_stamps_in_pairs(probe):
    pairs = probe.fresh_pairs(25)
    for msgs in (probe.poses, probe.twists):
        stamps = [stamp_ns(m) for m in msgs]
        assert all(b - a == PERIOD_NS for a, b in itertools.pairwise(stamps)), stamps
    # every pose has its twist with the same stamp (the first or last may be in flight)
    assert len(pairs) >= min(len(probe.poses), len(probe.twists)) - 1
    pose, twist = pairs[-1]
    assert pose.header.frame_id == "eci" and twist.header.frame_id == "sc_body"
    p = pose.pose.position
    assert (p.x, p.y, p.z) == (0.0, 0.0, 0.0)
    assert quat_wxyz(pose) == (1.0, 0.0, 0.0, 0.0)  # identity default, at rest


def test_constant_torque_about_principal_axis_is_analytic(probe):
    probe.send_wrench(torque=(0.0, 0.0, 0.8), frame_id="sc_body")  # alpha_z = 0.2 rad/s²
    probe.spin_for(0.3)
    # The first message of a new writer can reach the node later than that (DDS matches
    # the two ends one after the other; CI once saw the torque start inside the window):
    # measure from a state it already acts in.
    deadline = time.monotonic() + 10.0
    while omega(probe.fresh_pairs(1)[0][1])[2] == 0.0:
        assert time.monotonic() < deadline, "the torque never reached the node"
    pairs = probe.fresh_pairs(10)
    (p1, t1), (p2, t2) = pairs[0], pairs[-1]
    dt = (stamp_ns(p2) - stamp_ns(p1)) * 1e-9
    # omega grows by alpha * (stamp difference): the stamps are simulation time
    assert omega(t2)[2] - omega(t1)[2] == pytest.approx(0.2 * dt, rel=1e-9)
    for pose, twist in pairs:
        w = omega(twist)
        assert w[0] == 0.0 and w[1] == 0.0 and w[2] > 0.0
        # from rest: angle = ω² / (2α), about +z
        angle = quat.angle_between(quat.IDENTITY, quat_wxyz(pose))
        assert angle == pytest.approx(w[2] ** 2 / (2 * 0.2), rel=1e-9)
        assert pose.pose.orientation.z > 0.0


def test_force_at_point_gives_r_cross_f_and_sources_superpose(probe):
    probe.send_wrench(force=(0.0, 0.0, 2.0), frame_id="p1")  # (0,1,0) × (0,0,2) = (2,0,0)
    probe.spin_for(0.3)
    assert_follows(probe.fresh_pairs(6), (2.0, 0.0, 0.0))
    # p2 (mount x → body +z) at (1,0,0): force (1,0,0)_P = (0,0,1)_B → torque (0,−1,0);
    # on another topic, plus a pure torque on that same topic at the CoM
    probe.send_wrench(force=(1.0, 0.0, 0.0), frame_id="p2", topic="wrench_b")
    probe.send_wrench(torque=(0.0, 0.0, 0.3), frame_id="", topic="wrench_b")
    probe.spin_for(0.3)
    assert_follows(probe.fresh_pairs(6), (2.0, -1.0, 0.3))
    # replacing one source's command changes only that source
    probe.send_wrench(force=(0.0, 0.0, 0.0), frame_id="p1")
    probe.spin_for(0.3)
    assert_follows(probe.fresh_pairs(6), (0.0, -1.0, 0.3))


def test_command_older_than_timeout_stops_acting(probe):
    assert probe.set_param("command_timeout", 0.25).successful
    try:
        probe.send_wrench(torque=(0.0, 0.0, 0.8))
        probe.spin_for(0.6)
        pairs = probe.fresh_pairs(5)
        w = [omega(t)[2] for _, t in pairs]
        assert w[0] == w[-1]  # no torque any more
        # it acted for 0.25 s: alpha · 0.25 s, to one physics step
        assert w[-1] == pytest.approx(0.2 * 0.25, abs=0.2 / PHYSICS_HZ + 1e-12)
    finally:
        assert probe.set_param("command_timeout", 0.0).successful


def test_bad_parameter_change_is_rejected_and_counted(probe):
    before = int(probe.diagnostics.get("rejected_parameter", 0))
    result = probe.set_param("integrator", "leapfrog")
    assert not result.successful and "integrator" in result.reason
    assert not probe.set_param("command_timeout", -1.0).successful
    assert not probe.set_param("inertia", [1.0] * 9).successful  # read-only
    probe.wait_for(lambda: int(probe.diagnostics.get("rejected_parameter", 0)) >= before + 2,
                   5.0, "diagnostics counting the rejected changes")
    assert probe.diagnostics["integrator"] == "rk4"


def test_nan_and_unknown_frame_are_rejected_and_state_goes_on(probe):
    probe.wait_for(lambda: probe.diagnostics, 5.0, "diagnostics")
    before = {k: int(probe.diagnostics[k]) for k in ("rejected_non_finite",
                                                      "rejected_unknown_frame")}
    probe.send_wrench(force=(math.nan, 0.0, 0.0), frame_id="p1")
    probe.send_wrench(torque=(0.0, math.inf, 0.0))
    probe.send_wrench(torque=(1.0, 0.0, 0.0), frame_id="no_such_thruster")
    probe.spin_for(0.3)
    pairs = probe.fresh_pairs(5)
    for pose, twist in pairs:  # still at rest: nothing was applied
        assert omega(twist) == (0.0, 0.0, 0.0)
        assert quat_wxyz(pose) == (1.0, 0.0, 0.0, 0.0)
    probe.wait_for(
        lambda: int(probe.diagnostics["rejected_non_finite"]) == before["rejected_non_finite"] + 2
        and int(probe.diagnostics["rejected_unknown_frame"])
        == before["rejected_unknown_frame"] + 1,
        5.0, "diagnostics counting the rejected commands",
    )
    # and a good command afterwards still works
    probe.send_wrench(torque=(0.0, 0.0, 0.8))
    probe.spin_for(0.3)
    assert_follows(probe.fresh_pairs(5), (0.0, 0.0, 0.8))


def test_pause_holds_state_and_reset_restores_it(probe):
    probe.send_wrench(torque=(0.4, 0.0, 0.0))
    probe.spin_for(0.3)
    assert probe.pause(True).success
    probe.spin_for(0.1)
    held = probe.fresh_pairs(5)
    assert len({(quat_wxyz(p), omega(t)) for p, t in held}) == 1  # frozen
    stamps = [stamp_ns(p) for p, _ in held]
    assert all(b - a == PERIOD_NS for a, b in itertools.pairwise(stamps))  # clock goes on
    assert probe.pause(False).success
    moving = probe.fresh_pairs(3)
    assert omega(moving[-1][1])[0] > omega(held[-1][1])[0]
    reply = probe.reset()
    assert reply.success and "reset" in reply.message
    probe.spin_for(0.1)
    pose, twist = probe.fresh_pairs(2)[-1]
    assert omega(twist) == (0.0, 0.0, 0.0) and quat_wxyz(pose) == (1.0, 0.0, 0.0, 0.0)


def test_integer_literals_are_accepted_and_sigterm_ends_cleanly(tmp_path):
    extra = ["-p", "physics_rate:=500", "-p", "publish_rate:=25",
             "-p", "inertia:=[2, 0, 0, 0, 3, 0, 0, 0, 4]",
             "-p", "initial_angular_velocity:=[0, 0, 1]", "-r", "__ns:=/ints"]
    init_rclpy()
    sim = start_sim(tmp_path, extra=extra)
    probe = Probe("ints_probe", sim_namespace="/ints")  # apart from the module's node
    try:
        probe.wait_for_state(sim, count=3)
        stamps = [stamp_ns(p) for p in probe.poses]
        assert all(b - a == 40_000_000 for a, b in itertools.pairwise(stamps))
        assert omega(probe.twists[-1]) == (0.0, 0.0, 1.0)  # spin about a principal axis
    finally:
        probe.destroy_node()
        code = sim.stop(sig=signal.SIGTERM)
    assert code == 0 and "Traceback" not in sim.output()


@pytest.mark.parametrize(
    "params, words",
    [
        ({"inertia": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 5.0]}, "triangle inequality"),
        ({"inertia": [1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]}, "not symmetric"),
        ({"inertia": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]}, "9 values"),
        ({"publish_rate": 300.0}, "physics_rate / publish_rate"),
        ({"integrator": "leapfrog"}, "integrator"),
        ({"application_point_names": ["t1"]}, "application_points.t1.position"),
    ],
)
def test_invalid_configuration_stops_start_up_with_a_clear_message(tmp_path, params, words):
    sim = start_sim(tmp_path, params)
    try:
        code = sim.proc.wait(30)
    finally:
        sim.stop()
    out = sim.output()
    assert code != 0
    assert words in out and "Traceback" not in out


def test_monitor_prints_the_published_state(node, tmp_path):
    from ros_helpers import SimProcess
    sim, probe = node
    monitor = SimProcess([], tmp_path / "monitor.log",
                         executable=sim.proc.args[0].replace("attitude_sim", "attitude_monitor"))
    try:
        probe.wait_for(lambda: "q_xyzw=" in monitor.output(), 20.0,
                       "a line from attitude_monitor")
    finally:  # (a monitor left running would outlive the suite)
        code = monitor.stop()
    assert code == 0
    line = next(s for s in monitor.output().splitlines() if "q_xyzw=" in s)
    assert "omega_B=" in line and line.endswith("Hz")


# -- issue 6: envelopes over the real node ------------------------------------------------
def test_overflowing_commands_are_rejected_and_the_node_goes_on(probe):
    probe.wait_for(lambda: probe.diagnostics, 5.0, "diagnostics")
    before = int(probe.diagnostics.get("rejected_over_limit", 0))
    probe.send_wrench(force=(0.0, 0.0, 1.7e308), frame_id="p1")  # r × F overflows
    probe.send_wrench(torque=(1e308, 1e308, 1e308))
    probe.send_wrench(torque=(0.0, 0.0, 1.7e308), topic="wrench_b")
    probe.spin_for(0.3)
    for pose, twist in probe.fresh_pairs(5):
        assert omega(twist) == (0.0, 0.0, 0.0) and quat_wxyz(pose) == (1.0, 0.0, 0.0, 0.0)
    probe.wait_for(lambda: int(probe.diagnostics["rejected_over_limit"]) == before + 3, 5.0,
                   "diagnostics counting the oversized commands")


def test_leaving_the_state_envelope_holds_the_last_good_state_until_reset(node, probe):
    sim, _ = node
    probe.send_wrench(torque=(0.0, 0.0, 1e4))  # alpha 2500 rad/s²: 100 rad/s in 40 ms
    probe.wait_for(lambda: probe.diagnostics.get("fault"), 10.0, "a fault in the diagnostics")
    assert "max_angular_velocity" in probe.diagnostics["fault"]
    pairs = probe.fresh_pairs(10)
    states = {(quat_wxyz(p), omega(t)) for p, t in pairs}
    assert len(states) == 1  # held
    (q, w), = states
    assert all(math.isfinite(x) for x in (*q, *w)) and 90.0 < math.hypot(*w) <= 100.0
    stamps = [stamp_ns(p) for p, _ in pairs]
    assert all(b - a == PERIOD_NS for a, b in itertools.pairwise(stamps))  # stamps go on
    assert sim.output().count("state envelope") == 1  # logged once
    assert probe.reset().success
    probe.wait_for(lambda: not probe.diagnostics.get("fault"), 5.0, "the fault cleared")
    _, twist = probe.fresh_pairs(2)[-1]
    assert omega(twist) == (0.0, 0.0, 0.0)


def test_a_catch_up_burst_is_cut_to_the_queue_depth_and_counted(node, probe):
    sim, _ = node
    probe.wait_for(lambda: probe.diagnostics, 5.0, "diagnostics")
    before = int(probe.diagnostics.get("dropped_publications", 0))
    sim.proc.send_signal(signal.SIGSTOP)  # a stall of 0.45 s: 22 publications fall due
    time.sleep(0.45)
    sim.proc.send_signal(signal.SIGCONT)
    probe.wait_for(lambda: int(probe.diagnostics.get("dropped_publications", 0)) > before,
                   10.0, "dropped publications counted")
    assert "publications of catch-up bursts dropped" in sim.output()
