"""Held commands and the clock-locked grid of steps and publications (no ROS)."""

import itertools

import pytest

from sdf_rotation_ros.core.clocked import ClockedSimulation
from sdf_rotation_ros.core.commands import WrenchCommands
from sdf_rotation_ros.core.inertia import Inertia
from sdf_rotation_ros.core.propagator import Propagator
from sdf_rotation_ros.core.wrench import Wrench

STEP_NS = 1_000_000  # 1 kHz physics
SPP = 10  # 100 Hz publications
EPOCH = 5_000_000_000
INERTIA = Inertia.from_principal(2.0, 3.0, 4.0, ixy=0.1)


def make(timeout_ns=0, max_catch_up_ns=500_000_000):
    prop = Propagator(INERTIA, omega0_B=(0.1, -0.2, 0.3), dt=STEP_NS * 1e-9)
    return ClockedSimulation(prop, WrenchCommands(timeout_ns), STEP_NS, SPP, EPOCH,
                             max_catch_up_ns)


def torque(tz):
    return Wrench((0.0, 0.0, 0.0), (0.0, 0.0, tz))


def test_irregular_late_calls_still_give_every_publication_on_the_grid():
    sim = make()
    ref = Propagator(INERTIA, omega0_B=(0.1, -0.2, 0.3), dt=STEP_NS * 1e-9)
    stamps, states = [], []
    # calls late by up to 3.7 periods, and some early/double calls
    for t in [0, 3_000_000, 10_000_000, 47_000_000, 47_500_000, 51_000_000, 120_000_000]:
        for s in sim.advance(EPOCH + t):
            stamps.append(s.stamp_ns)
            states.append((s.q_NB, s.omega_B))
    assert stamps == [EPOCH + k * 10_000_000 for k in range(13)]
    for k, state in enumerate(states):
        if k:
            ref.step(SPP)
        assert state == ref.state  # bit for bit: the grid, not the call times, decides
    assert sim.late_calls == 2 and sim.caught_up == (3 - 1) + (7 - 1)
    assert sim.slips == 0


def test_command_takes_effect_at_the_step_of_its_receipt():
    sim = make()
    sim.advance(EPOCH)
    # received 23.4 ms after the epoch: acts from step 24 (the first starting after it)
    sim.commands.push(EPOCH + 23_400_000, ("wrench", ""), torque(0.5))
    out = sim.advance(EPOCH + 40_000_000)
    ref = Propagator(INERTIA, omega0_B=(0.1, -0.2, 0.3), dt=STEP_NS * 1e-9)
    ref.step(24)
    ref.set_torque((0.0, 0.0, 0.5))
    ref.step(16)
    assert out[-1].stamp_ns == EPOCH + 40_000_000
    assert (out[-1].q_NB, out[-1].omega_B) == ref.state
    assert out[-1].wrench.torque_B == (0.0, 0.0, 0.5)


def test_sources_hold_superpose_replace_and_time_out():
    sim = make(timeout_ns=30_000_000)
    sim.advance(EPOCH)
    sim.commands.push(EPOCH + 1_000_000, ("a", ""), torque(1.0))
    sim.commands.push(EPOCH + 2_000_000, ("b", "p"), torque(0.25))
    assert sim.advance(EPOCH + 10_000_000)[-1].wrench.torque_B[2] == 1.25  # sum of both
    sim.commands.push(EPOCH + 12_000_000, ("a", ""), torque(-1.0))  # replaces a's command
    assert sim.advance(EPOCH + 20_000_000)[-1].wrench.torque_B[2] == -0.75
    # b received at 2 ms times out at 32 ms, a (12 ms) at 42 ms
    assert sim.advance(EPOCH + 40_000_000)[-1].wrench.torque_B[2] == -1.0
    assert sim.advance(EPOCH + 50_000_000)[-1].wrench.torque_B[2] == 0.0
    assert sim.commands.expired == 2 and sim.commands.active_sources == 0


def test_timeout_is_exact_to_the_physics_step():
    sim = make(timeout_ns=15_000_000)
    sim.advance(EPOCH)
    sim.commands.push(EPOCH, ("a", ""), torque(2.0))
    sim.advance(EPOCH + 50_000_000)
    ref = Propagator(INERTIA, omega0_B=(0.1, -0.2, 0.3), dt=STEP_NS * 1e-9)
    ref.set_torque((0.0, 0.0, 2.0))
    ref.step(15)
    ref.set_torque((0.0, 0.0, 0.0))
    ref.step(35)
    assert sim.propagator.state == ref.state


def test_a_stall_beyond_max_catch_up_slips_whole_periods_and_is_counted():
    sim = make(max_catch_up_ns=100_000_000)
    sim.advance(EPOCH)
    out = sim.advance(EPOCH + 2_000_000_000)  # 2 s stall, 0.1 s may be caught up
    # behind by 1.99 s: keep the newest 0.1 s (11 publications), slip the other 1.89 s
    assert sim.slips == 1 and sim.slipped_ns == 1_890_000_000
    assert len(out) == 11
    assert out[-1].stamp_ns == EPOCH + 2_000_000_000  # stamps stay on the clock
    assert all(b.stamp_ns - a.stamp_ns == 10_000_000 for a, b in itertools.pairwise(out))
    assert sim.propagator.steps == 110  # only what was caught up was integrated
    assert sim.advance(EPOCH + 2_010_000_000)[0].stamp_ns == EPOCH + 2_010_000_000


def test_pause_holds_the_state_but_publications_go_on():
    sim = make()
    sim.advance(EPOCH + 10_000_000)
    sim.paused = True
    held = sim.advance(EPOCH + 50_000_000)
    assert len(held) == 4 and len({(s.q_NB, s.omega_B) for s in held}) == 1
    sim.paused = False
    after = sim.advance(EPOCH + 60_000_000)
    assert after[0].omega_B != held[-1].omega_B
    assert sim.propagator.steps == 20  # 10 before the pause, 10 after


def test_reset_restores_the_initial_state_and_drops_commands():
    sim = make()
    first = sim.advance(EPOCH)[0]
    sim.commands.push(EPOCH, ("a", ""), torque(3.0))
    sim.advance(EPOCH + 30_000_000)
    sim.reset()
    out = sim.advance(EPOCH + 30_000_000 + 10_000_000)
    ref = Propagator(INERTIA, omega0_B=(0.1, -0.2, 0.3), dt=STEP_NS * 1e-9)
    ref.step(10)
    assert (out[0].q_NB, out[0].omega_B) == ref.state
    assert out[0].wrench.torque_B == (0.0, 0.0, 0.0)
    assert first.omega_B == pytest.approx((0.1, -0.2, 0.3))
