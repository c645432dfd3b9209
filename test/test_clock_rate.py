"""``clock_rate`` in ``clock_mode: master``: ``/clock`` on its own grid of simulation time
(over loopback DDS, stepped and at factor 0), and the parameter's validation (no ROS)."""

from __future__ import annotations

import itertools

import pytest
from simulation_interfaces.msg import Result, SimulationState
from test_clock_modes import START, STEP, start, stop

from sdf_rotation_ros.config import ConfigError, build_config, default_values

from ros_helpers import stamp_ns

CLOCK_STEPS = 25  # clock_rate 40 Hz at physics 1 kHz; publications every 10 steps


@pytest.mark.parametrize("rate, steps", [(0.0, 10), (40.0, 25), (1000.0, 1), (2.0, 500)])
def test_clock_rate_sets_the_physics_steps_between_clocks(rate, steps):
    # default physics 1 kHz, publish 100 Hz: 0 means with every publication (10 steps)
    assert build_config({**default_values(), "clock_rate": rate}).clock_steps == steps


@pytest.mark.parametrize("rate", [300.0, 2000.0, -1.0])
def test_a_clock_rate_off_the_physics_grid_is_refused(rate):
    with pytest.raises(ConfigError, match="clock_rate"):
        build_config({**default_values(), "clock_rate": rate})


def _distinct(values: list[int]) -> list[int]:
    """Consecutive repeats dropped (paused, /clock repeats the time reached at 10 Hz)."""
    return [v for i, v in enumerate(values) if i == 0 or v != values[i - 1]]


def test_clock_on_its_grid_after_each_step_request_and_playing(tmp_path):
    sim, probe = start(tmp_path, "clockrate",
                       {"clock_mode": "master", "start_paused": True, "start_time": 5.0,
                        "clock_rate": 40.0}, "/clockrate")
    try:
        probe.wait_for(lambda: probe.clocks, 20.0, "the first /clock")
        probe.spin_for(0.3)
        probe.clear()
        probe.clocks.clear()
        assert probe.step(60) == Result.RESULT_OK
        # publication 0 went out at the start: (START, START + 60 dt] holds publications 1 … 6
        probe.wait_for(lambda: len(probe.poses) >= 6 and probe.clocks[-1:] == [START + 60 * STEP],
                       10.0, "6 poses and /clock at step 60")
        assert probe.step(40) == Result.RESULT_OK
        probe.wait_for(lambda: len(probe.poses) >= 10
                       and probe.clocks[-1:] == [START + 100 * STEP], 10.0, "/clock at step 100")
        probe.spin_for(0.3)
        # on the 25-step grid (25, 50, 75, 100) and at the end of each request (60); the
        # start time may be repeated first (paused)
        clocks = _distinct([c for c in probe.clocks if c != START])
        assert clocks == [START + j * STEP for j in (25, 50, 60, 75, 100)]
        # pose and twist are what they are without clock_rate: every publication
        assert [stamp_ns(p) for p in probe.poses] == [START + 10 * k * STEP for k in range(1, 11)]

        # playing at factor 0: /clock only on its grid, until paused (then the time reached)
        probe.clocks.clear()
        assert probe.set_state(SimulationState.STATE_PLAYING) == Result.RESULT_OK
        probe.spin_for(0.5)
        assert probe.set_state(SimulationState.STATE_PAUSED) == Result.RESULT_OK
        probe.spin_for(0.3)
        playing = _distinct(probe.clocks)[:-1]  # the last: the time reached when paused
        assert len(playing) >= 3, probe.clocks[:20]
        assert all((c - START) % (CLOCK_STEPS * STEP) == 0 for c in playing), playing[:20]
        assert all(b > a for a, b in itertools.pairwise(_distinct(probe.clocks)))
    finally:
        stop(sim, probe)
