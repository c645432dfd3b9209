"""Without devices the Simulator runs the publications between two commands or events in
one compiled call (``ClockedSimulation._run_publications``, ``Propagator.step_runs``,
``formulas.rigid_runs``; issue 20): every sample, bit for bit, as stepping one physics step
at a time (which never takes that path), with commands, timeouts, resets, a refused step
inside a run, either integrator, and a body at rest (its state published as given)."""

from __future__ import annotations

import random

import pytest

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.core.clocked import ClockedSimulation
from sdf_rotation_ros.simulator import Simulator

BASE = {"initial_angular_velocity": [0.3, -0.2, 0.5],
        "inertia": [8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4]}


def _run(extra: dict, chunks: list[int], commands: dict[int, tuple], one_by_one: bool):
    """``chunks`` of steps, each in one call or one step a call; ``commands``: before
    chunk i, (delay [ns] after the time reached, torque) or "reset"."""
    sim = Simulator(build_config({**default_values(), **BASE, **extra}))
    sim.start(0)
    out = []
    for i, n in enumerate(chunks):
        c = commands.get(i)
        if c == "reset":
            sim.reset()
        elif c is not None:
            t = sim.time_ns + c[0]
            assert sim.command(t, "wrench", "", (0.0, 0.0, 0.0), c[1], stamp_ns=t) is None
        for _ in range(n if one_by_one else 1):
            out += [(s.stamp_ns, s.q_NB, s.omega_B, s.wrench)
                    for s in sim.step(1 if one_by_one else n)]
    return out, sim.state(), sim.fault, sim.physics_steps, sim.time_ns // sim.step_ns


@pytest.fixture
def runs_taken(monkeypatch):
    """How many times a run of publications went in one call (so a test sees it taken)."""
    taken = []
    inner = ClockedSimulation._run_publications

    def counted(self, *args):
        ok = inner(self, *args)
        taken.append(ok)
        return ok
    monkeypatch.setattr(ClockedSimulation, "_run_publications", counted)
    return taken


@pytest.mark.parametrize("extra", [{}, {"integrator": "euler"}, {"command_timeout": 0.37},
                                   {"command_timing": "stamp", "publish_rate": 50.0},
                                   {"initial_angular_velocity": [0.0, 0.0, 0.0]}])
def test_runs_of_publications_give_the_step_by_step_bits(extra, runs_taken):
    rng = random.Random(7)
    chunks = [rng.choice([3, 10, 250, 1000, 2500]) for _ in range(30)]
    commands = {i: (rng.choice([0, 5_000_000, 123_456_789, 2_000_000_000]),
                    tuple(rng.uniform(-0.2, 0.2) for _ in range(3)))
                for i in range(30) if rng.random() < 0.4}
    commands[17] = "reset"
    at_rest = extra.get("initial_angular_velocity") == [0.0, 0.0, 0.0]
    if at_rest:  # the first three chunks without a command: the state as given
        commands = {i: c for i, c in commands.items() if i >= 3}
    fast = _run(extra, chunks, commands, one_by_one=False)
    assert runs_taken.count(True) >= 10
    runs_taken.clear()
    slow = _run(extra, chunks, commands, one_by_one=True)
    assert True not in runs_taken
    assert fast == slow
    assert len(fast[0]) > 1000 and fast[2] is None
    if at_rest:
        before = [s for s in fast[0] if s[0] <= sum(chunks[:3]) * 1_000_000]
        assert len(before) > 2 and all(s[1:3] == ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
                                       for s in before)


def test_a_step_refused_inside_a_run_stops_where_step_by_step_does(runs_taken):
    """A held torque spins the body past max_angular_velocity halfway through one call of
    20 s: the same last good state, fault time and publications after it (the state held)."""
    extra = {"max_angular_velocity": 0.9}
    commands = {0: (0, (2.0, -1.0, 3.0))}
    fast = _run(extra, [20_000], commands, one_by_one=False)
    assert True in runs_taken
    slow = _run(extra, [20_000], commands, one_by_one=True)
    assert fast == slow
    samples, _, fault, steps, steps_reached = fast
    assert fault is not None and "above max_angular_velocity 0.9" in fault
    assert 0 < steps < 20_000 and steps_reached == 20_000  # time went on
    assert samples[-1][1:3] == samples[-2][1:3]  # held after the refusal
