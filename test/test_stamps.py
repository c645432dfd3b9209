"""Stamp conversions (messages.py): what builtin_interfaces/Time can hold, and what a clock
can run on. rclpy does not check an int32 field when it is set: the C conversion wrapped
2**31 s to -2**31 s (issue 11)."""

from __future__ import annotations

import pytest
from builtin_interfaces.msg import Time

from sdf_rotation_ros.ros import messages


@pytest.mark.parametrize("t_ns", [0, 1, 10**9 - 1, 10**9, 5 * 10**17, messages.MAX_STAMP_NS,
                                  -1, messages.MIN_STAMP_NS])
def test_stamps_round_trip_over_the_whole_int32_range(t_ns):
    stamp = Time()
    messages.set_stamp(stamp, t_ns)
    assert 0 <= stamp.nanosec < 10**9 and -(2**31) <= stamp.sec < 2**31
    assert messages.stamp_to_ns(stamp) == t_ns
    assert messages.stamp_to_ns(messages.ns_to_stamp(t_ns)) == t_ns


@pytest.mark.parametrize("t_ns", [messages.MAX_STAMP_NS + 1, (2**31 - 1) * 10**9 + 4294967295,
                                  messages.MIN_STAMP_NS - 1, 10**30])
def test_a_time_beyond_int32_seconds_is_refused_not_wrapped(t_ns):
    stamp = Time(sec=7, nanosec=8)
    with pytest.raises(ValueError, match="does not fit"):
        messages.set_stamp(stamp, t_ns)
    assert (stamp.sec, stamp.nanosec) == (7, 8)  # untouched
    with pytest.raises(ValueError, match="does not fit"):
        messages.ns_to_stamp(t_ns)


@pytest.mark.parametrize("sec, nanosec, words", [
    (-1, 0, "negative time"), (-(2**31), 999, "negative time"),
    (0, 10**9, "not below 1e9"), (2**31 - 1, 4294967295, "not below 1e9"),
])
def test_a_clock_that_is_no_time_is_named(sec, nanosec, words):
    assert words in messages.time_error(Time(sec=sec, nanosec=nanosec))


@pytest.mark.parametrize("sec, nanosec", [(0, 0), (0, 999_999_999), (2**31 - 1, 999_999_999)])
def test_every_normalised_non_negative_time_is_a_clock(sec, nanosec):
    assert messages.time_error(Time(sec=sec, nanosec=nanosec)) is None
