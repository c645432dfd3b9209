"""Replay equivalence (issue 8): a live run, recorded with ``record``, replayed offline with
``propagate`` gives the same states, bit for bit.

1. A run stepped in ``master`` mode, replayed from the flight-software commands it got.
2. A wall-clock (``realtime``) run under CPU load, replayed from its recorded ``net_wrench``.
"""

from __future__ import annotations

import random
import subprocess
import sys
import time
from pathlib import Path

from simulation_interfaces.msg import Result
from simulation_interfaces.srv import ResetSimulation
from test_clock_modes import ControlProbe

from sdf_rotation_ros.bags import read_messages
from sdf_rotation_ros.ros import messages

from ros_helpers import SimProcess, init_rclpy, start_sim

RECORD = Path(sys.executable).with_name("record")
PROPAGATE = Path(sys.executable).with_name("propagate")
BASE = {"physics_rate": 1000.0, "publish_rate": 100.0,
        "initial_angular_velocity": [0.05, -0.02, 0.1]}  # default inertia: products too


def states(bag: Path, ns: str = "") -> dict[int, tuple]:
    """{stamp: (q x,y,z,w, omega_B)} of the bag's pose/twist pairs."""
    poses, twists = {}, {}
    for m in read_messages(bag, [f"{ns}/pose", f"{ns}/twist"]):  # /tf has no header
        h = m.msg.header.stamp
        t = h.sec * 1_000_000_000 + h.nanosec
        if m.topic == f"{ns}/pose":
            o = m.msg.pose.orientation
            poses[t] = (o.x, o.y, o.z, o.w)
        elif m.topic == f"{ns}/twist":
            a = m.msg.twist.angular
            twists[t] = (a.x, a.y, a.z)
    return {t: (poses[t], twists[t]) for t in poses if t in twists}


def recorder(tmp_path: Path, ns: str) -> SimProcess:
    return SimProcess(["--output", str(tmp_path / "live_bag"), "--namespace", ns],
                      tmp_path / "record.log", executable=RECORD)


def wait_recorded(probe, topics: list[str], node: str = "record") -> None:
    """Until ``node`` has subscribed to each topic (``record`` follows the graph)."""
    probe.wait_for(lambda: all(any(i.node_name == node for i in
                                   probe.get_subscriptions_info_by_topic(t)) for t in topics),
                   20.0, f"{node} to subscribe to {topics}")


def propagate(*args) -> subprocess.CompletedProcess:
    res = subprocess.run([str(PROPAGATE), *map(str, args), "--quiet"], capture_output=True,
                         text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    return res


def test_a_stepped_master_run_replays_bit_for_bit_from_its_recorded_commands(tmp_path):
    init_rclpy()
    ns = "/rp1"
    rec = recorder(tmp_path, ns)
    sim = start_sim(tmp_path, {**BASE, "clock_mode": "master", "start_paused": True,
                               "start_time": 5.0}, extra=["-r", f"__ns:={ns}"])
    probe = ControlProbe("replay1_probe", ns)
    try:
        probe.wait_for(lambda: probe.clocks, 20.0, "/clock")
        probe.wrench_publisher()
        wait_recorded(probe, [f"{ns}/pose", f"{ns}/twist", f"{ns}/wrench"])
        # the recorder's subscription counts too: wait for the simulator's own
        wait_recorded(probe, [f"{ns}/wrench"], node="attitude_sim_commands")
        # the state at the start time went out at the start, maybe before the recorder
        # subscribed: a reset publishes it again (nothing has run yet)
        reset = probe.srv(ResetSimulation, "reset_simulation", ResetSimulation.Request())
        assert reset.result.result == Result.RESULT_OK
        rng = random.Random(7)
        for k in range(8):
            frame = rng.choice(["thruster_yaw_pos", "thruster_pitch_neg", "body"])
            force = (rng.uniform(0, 2), 0.0, 0.0) if frame != "body" else (0.0, 0.0, 0.0)
            torque = (0.0, 0.0, 0.0) if frame != "body" else (0.0, rng.uniform(-1, 1), 0.0)
            # stamped with the simulation time it should act at (what a stepping harness
            # knows: start_time + the steps it made)
            probe.wrench_publisher().publish(
                messages.make_wrench(5_000_000_000 + k * 37_000_000, frame, force, torque))
            probe.spin_for(0.2)  # delivered (and recorded) before the steps it acts on
            assert probe.step(37) == Result.RESULT_OK
        probe.wait_for(lambda: len(probe.poses) >= 30 and len(probe.twists) >= 30, 10.0,
                       "30 publications")
        probe.spin_for(0.5)
    finally:
        probe.destroy_node()
        assert sim.stop() == 0, sim.output()
        assert rec.stop() == 0, rec.output()
    live = states(tmp_path / "live_bag", ns)
    assert len(live) == 30  # publications 0 … 29 of 296 steps
    out = tmp_path / "replay_bag"
    params = tmp_path / "params.yaml"  # the same file the node was started with
    propagate("--params-file", params, "--commands", tmp_path / "live_bag",
              "--topics", f"{ns}/wrench", "--duration", 0.296, "--output", out)
    replay = states(out)
    assert replay == live
    assert len({w for _, w in live.values()}) > 20  # the commands did act


def test_a_realtime_run_under_load_replays_bit_for_bit_from_its_net_wrench(tmp_path):
    init_rclpy()
    ns = "/rp2"
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])  # one core busy
    rec = recorder(tmp_path, ns)
    sim = start_sim(tmp_path, BASE, extra=["-r", f"__ns:={ns}"])
    probe = ControlProbe("replay2_probe", ns)
    try:
        probe.wait_for_state(sim, count=5)
        wait_recorded(probe, [f"{ns}/pose", f"{ns}/twist", f"{ns}/net_wrench"])
        probe.wrench_publisher()
        wait_recorded(probe, [f"{ns}/wrench"])
        wait_recorded(probe, [f"{ns}/wrench"], node="attitude_sim_commands")
        rng = random.Random(11)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:  # commands at irregular wall-clock times
            frame = rng.choice(["thruster_yaw_pos", "thruster_yaw_neg", "thruster_pitch_pos"])
            probe.send_wrench(force=(rng.uniform(0, 1.5), 0.0, 0.0), frame_id=frame)
            probe.spin_for(rng.uniform(0.005, 0.15))
        probe.spin_for(0.5)
    finally:
        hog.kill()
        hog.wait()
        probe.destroy_node()
        assert sim.stop() == 0, sim.output()
        assert rec.stop() == 0, rec.output()
    bag = tmp_path / "live_bag"
    live = states(bag, ns)
    nets = [m for m in read_messages(bag, [f"{ns}/net_wrench"])]
    grid_start = nets[0].msg.header.stamp.sec * 1_000_000_000 + nets[0].msg.header.stamp.nanosec
    assert grid_start <= min(live)  # transient local: the recorder got the grid's start
    assert len(nets) > 10 and len(live) > 200
    last = max(live)
    out = tmp_path / "replay_bag"
    propagate("--params-file", tmp_path / "params.yaml", "--commands", bag,
              "--duration", (last - grid_start) / 1e9, "--output", out)
    replay = states(out)
    # every state the live node published (and the recorder kept) at the same stamp
    assert all(replay[t] == s for t, s in live.items()), \
        [t for t, s in live.items() if replay.get(t) != s][:5]
