"""The ROS-free Simulator: command and state envelopes, stamped commands, lockstep, state
setting, determinism (no ROS; the node tests check the same over DDS)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sim_helpers import make_simulator

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.propagator import Propagator
from sdf_rotation_ros.simulator import Simulator

EPOCH = 7_000_000_000
STEP = 1_000_000  # default physics 1 kHz, publish 100 Hz


def make(**overrides) -> Simulator:
    return make_simulator(EPOCH, **overrides)


def reference(cfg, q0=None, w0=None) -> Propagator:
    return Propagator(cfg.inertia, q0 or cfg.q0_NB, w0 or cfg.omega0_B, dt=cfg.step_ns * 1e-9,
                      integrator=cfg.integrator)


def finite(sample) -> bool:
    return all(math.isfinite(x) for x in (*sample.q_NB, *sample.omega_B))


# -- command envelope (issue 6, defect 1) ------------------------------------------------
@pytest.mark.parametrize("frame, force, torque", [
    ("thruster_yaw_pos", (1.7e308, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ("thruster_yaw_pos", (1e308, 1e308, 1e308), (0.0, 0.0, 0.0)),
    ("", (0.0, 0.0, 0.0), (1e308, 1e308, 1e308)),
    ("body", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0001e4)),  # just over max_torque
    ("thruster_pitch_pos", (1.0e5 * 1.0001, 0.0, 0.0), (0.0, 0.0, 0.0)),  # over max_force
])
def test_overflowing_or_oversized_commands_are_rejected_and_change_nothing(frame, force, torque):
    sim = make()
    before = sim.advance_to(EPOCH + 50 * STEP)[-1]
    rejection = sim.command(EPOCH + 50 * STEP, "wrench", frame, force, torque)
    assert rejection is not None and rejection.reason == "over_limit", rejection
    after = sim.advance_to(EPOCH + 100 * STEP)
    assert sim.counters["rejected_over_limit"] == 1 and sim.counters["commands_accepted"] == 0
    assert all(finite(s) and s.omega_B == before.omega_B for s in after)
    assert sim.net_wrench.torque_B == (0.0, 0.0, 0.0)


def test_the_sum_over_sources_is_bounded_too():
    sim = make(max_torque=10.0)
    assert sim.command(EPOCH, "wrench", "", (0, 0, 0), (0, 0, 6.0)) is None
    rejected = sim.command(EPOCH, "wrench_b", "", (0, 0, 0), (0, 0, 6.0))
    assert rejected is not None and "net over all sources" in rejected.message
    # replacing a source's own command is judged without its previous one
    assert sim.command(EPOCH, "wrench", "", (0, 0, 0), (0, 0, 9.0)) is None
    assert sim.command(EPOCH, "wrench_b", "", (0, 0, 0), (0, 0, -5.0)) is None
    sim.advance_to(EPOCH + 10 * STEP)
    assert sim.net_wrench.torque_B == (0.0, 0.0, 4.0)


def test_non_finite_and_unknown_frames_are_rejected_with_a_reason():
    sim = make()
    assert sim.command(EPOCH, "w", "", (math.nan, 0, 0), (0, 0, 0)).reason == "non_finite"
    assert sim.command(EPOCH, "w", "", (0, 0, 0), (0, math.inf, 0)).reason == "non_finite"
    r = sim.command(EPOCH, "w", "x" * 1_000_000, (0, 0, 0), (0, 0, 0))
    assert r.reason == "unknown_frame" and len(r.message) < 400  # echo truncated


# -- state envelope (issue 6, defect 2) --------------------------------------------------
def test_leaving_the_rate_envelope_stops_at_the_last_good_state_and_reset_recovers():
    sim = make()  # max_angular_velocity 100 rad/s, principal moments ~6.4 … 9.7 kg m²
    assert sim.command(EPOCH, "wrench", "", (0, 0, 0), (0, 0, 1e4)) is None
    out = sim.step(2000)
    assert sim.fault is not None and "max_angular_velocity" in sim.fault
    assert all(finite(s) for s in out)
    held = out[-1]
    assert math.hypot(*held.omega_B) <= 100.0
    # the last good state is one step short of the envelope: the next step would leave it
    steps_done = sim.physics_steps
    ref = reference(sim.config)
    ref.set_torque((0, 0, 1e4))
    ref.step(steps_done)
    assert held.omega_B == ref.omega_B
    ref.step(1)
    assert math.hypot(*ref.omega_B) > 100.0
    # publications go on with the held state, stamps advancing
    later = sim.advance_to(EPOCH + 2_400_000_000)
    assert len(later) == 40 and {s.omega_B for s in later} == {held.omega_B}
    assert later[-1].stamp_ns == EPOCH + 2_400_000_000
    sim.reset()
    assert sim.fault is None
    assert sim.advance_to(EPOCH + 2_410_000_000)[-1].omega_B == sim.config.omega0_B


def test_a_step_to_a_non_finite_state_is_not_taken():
    cfg = build_config(default_values())
    prop = Propagator(cfg.inertia, dt=1e-3)  # no envelope: only the non-finite check
    prop.set_torque((1e300, 1e300, 1e300))
    taken = prop.step(10_000)
    assert taken < 10_000 and not math.isfinite(prop.refused_omega)
    assert all(math.isfinite(x) for x in (*prop.q_NB, *prop.omega_B))


# -- stamped commands (issue 7) ----------------------------------------------------------
def test_stamped_burn_lasts_exactly_its_stamps_whatever_the_receipt():
    sim = make(command_timing="stamp", inertia=[2.0, 0, 0, 0, 3.0, 0, 0, 0, 4.0])
    on, off = EPOCH + 123 * STEP, EPOCH + 623 * STEP  # a 0.5 s burn
    # received early, at arbitrary times: they still act at their stamps
    assert sim.command(EPOCH, "wrench", "", (0, 0, 0), (0, 0, 0.8), stamp_ns=on) is None
    assert sim.command(EPOCH + 5, "wrench", "", (0, 0, 0), (0, 0, 0.0), stamp_ns=off) is None
    for k in range(1, 101):  # a clock ticking at the publish rate
        sim.advance_to(EPOCH + k * 10 * STEP)
    # torque about principal z: omega_z = alpha * burn exactly to rounding
    assert sim.state()[1][2] == pytest.approx(0.8 / 4.0 * 0.5, rel=1e-12, abs=0)
    assert sim.counters["late_commands"] == 0


def test_late_stale_and_far_future_stamps():
    sim = make(command_timing="stamp")
    sim.advance_to(EPOCH + 100 * STEP)
    assert sim.command(EPOCH, "wrench", "", (0, 0, 0), (0, 0, 1.0), stamp_ns=EPOCH + 50 * STEP) \
        is None
    assert sim.counters["late_commands"] == 1  # already past: acts at the next step
    stale = sim.command(EPOCH, "wrench", "", (0, 0, 0), (0, 0, 1.0), stamp_ns=EPOCH)
    assert stale.reason == "stale_stamp"
    future = sim.command(EPOCH, "wrench", "", (0, 0, 0), (0, 0, 1.0),
                         stamp_ns=EPOCH + 3601 * 1_000_000_000)
    assert future.reason == "future_stamp"


def test_commands_for_one_source_and_time_coalesce_so_a_stopped_clock_keeps_memory_flat():
    sim = make()
    for i in range(20_000):
        assert sim.command(EPOCH, "wrench", "", (0, 0, 0), (0, 0, i * 1e-3)) is None
    assert sim.queued_commands == 1
    sim.advance_to(EPOCH + 10 * STEP)
    assert sim.net_wrench.torque_B[2] == pytest.approx(19.999)


# -- lockstep, state setting, determinism ------------------------------------------------
def test_stepping_runs_exactly_n_steps_and_returns_what_falls_due():
    sim = make()
    out = sim.step(25)  # publications 0, 1, 2 (steps 0, 10, 20) fall due
    assert [s.stamp_ns for s in out] == [EPOCH, EPOCH + 10 * STEP, EPOCH + 20 * STEP]
    assert sim.physics_steps == 25 and sim.time_ns == EPOCH + 25 * STEP
    assert [s.stamp_ns for s in sim.step(5)] == [EPOCH + 30 * STEP]
    assert sim.step(0) == []


def test_set_state_then_stepping_matches_the_core_started_from_that_state():
    sim = make()
    sim.step(40)
    q = quat.normalize((0.3, -0.5, 0.2, 0.7))
    w = (0.02, -0.4, 0.15)
    sim.set_state(q, w)
    out = sim.step(60)
    ref = reference(sim.config, q, w)
    ref.step(60)
    assert (out[-1].q_NB, out[-1].omega_B) == ref.state
    with pytest.raises(ValueError, match="max_angular_velocity"):
        sim.set_state(q, (1e3, 0, 0))
    with pytest.raises(ValueError):
        sim.set_state((0, 0, 0, 0), w)
    assert sim.state() == ref.state  # refused requests change nothing


def test_identical_command_sequences_give_bit_identical_runs():
    def run():
        sim = make(initial_angular_velocity=[0.1, -0.05, 0.2])
        out = []
        for k in range(50):
            if k % 7 == 0:
                sim.command(sim.time_ns, "wrench", "thruster_yaw_pos", (1.0 * k, 0, 0), (0, 0, 0))
            out += sim.step(10)
        return [(s.stamp_ns, s.q_NB, s.omega_B) for s in out]

    assert run() == run()


# -- random commands never raise (issue 6, property test) ---------------------------------
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
frames = st.one_of(st.sampled_from(["", "body", "thruster_yaw_pos", "thruster_pitch_neg"]),
                   st.text(max_size=50))


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(frames, st.tuples(floats, floats, floats),
                          st.tuples(floats, floats, floats)), min_size=1, max_size=8))
def test_random_wrench_messages_are_applied_or_counted_never_raised(commands):
    sim = make()
    for i, (frame, force, torque) in enumerate(commands):
        sim.command(EPOCH + i * STEP, "wrench", frame, force, torque)
    out = sim.advance_to(EPOCH + 200 * STEP)
    counted = sum(v for k, v in sim.counters.items()
                  if k.startswith("rejected_") or k == "commands_accepted")
    assert counted == len(commands)
    assert all(finite(s) for s in out)
    w = sim.net_wrench
    assert math.hypot(*w.torque_B) <= 1e4 * (1 + 1e-12) and math.hypot(*w.force_B) <= 1e5 * 1.0001
