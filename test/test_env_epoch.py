"""Epoch parsing and time scales (environment/epoch.py), against the published leap-second
table: TAI - UTC = 37 s since 2017-01-01 (IERS Bulletin C), so TT - UTC = 69.184 s."""

import erfa
import numpy as np
import pytest

from sdf_rotation_ros.config import ConfigError, build_config, default_values
from sdf_rotation_ros.environment.epoch import DEFAULT_EPOCH, parse_epoch


def _seconds(jd):
    return (jd[0] + jd[1]) * 86400.0


def test_tt_minus_utc_in_2027_is_69_184_s():
    e = parse_epoch("2027-03-20T12:00:00Z")
    tt, utc = e.jd_tt(0.0), e.jd_utc(0.0)
    assert ((tt[0] - utc[0]) + (tt[1] - utc[1])) * 86400.0 == pytest.approx(69.184, abs=1e-6)


def test_default_epoch_and_normalised_text():
    assert parse_epoch(DEFAULT_EPOCH).iso == "2027-01-01T00:00:00Z"
    assert parse_epoch("2027-01-01T00:00:00+00:00").iso == "2027-01-01T00:00:00Z"
    assert parse_epoch("2027-01-01T06:30:15.25Z").iso == "2027-01-01T06:30:15.25Z"


def test_leap_second_inside_a_run():
    """2016-12-31T23:59:60 was a leap second: 2 s of simulation from 23:59:59 reach
    2017-01-01T00:00:00 UTC, and TT - UTC goes from 68.184 s to 69.184 s."""
    e = parse_epoch("2016-12-31T23:59:59Z")
    u1, u2 = e.jd_utc(np.array([0.0, 2.0]))
    y, mo, d, hmsf = erfa.d2dtf("UTC", 3, u1, u2)
    assert (int(y[1]), int(mo[1]), int(d[1])) == (2017, 1, 1)
    assert tuple(int(v) for v in hmsf[1])[:3] == (0, 0, 0)
    tt = e.jd_tt(np.array([0.0, 2.0]))
    # TT advances uniformly: exactly 2 s
    assert _seconds((tt[0][1] - tt[0][0], tt[1][1] - tt[1][0])) == pytest.approx(2.0, abs=1e-6)
    assert parse_epoch("2016-12-31T23:59:60Z").iso == "2016-12-31T23:59:60Z"


@pytest.mark.parametrize("text", [
    "2027-01-01", "2027-01-01T00:00:00", "2027-01-01T00:00:00+01:00", "2027-01-01 00:00:00Z",
    "2027-02-30T00:00:00Z", "2027-01-01T24:00:01Z", "2027-01-01T00:00:60Z", "now", "",
    "2027-01-01T00:00:00z", "1800-01-01T00:00:00Z"])
def test_refusals_are_one_line_with_an_example(text):
    with pytest.raises(ValueError) as info:
        parse_epoch(text)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("epoch")
    assert repr(text) in msg


def test_non_string_refused():
    with pytest.raises(ValueError, match="2027-03-20T12:00:00Z"):
        parse_epoch(20270101)


@pytest.mark.parametrize("value", ["2" * 100_000, 10 ** 175, ["2027"] * 10_000])
def test_a_huge_epoch_is_refused_in_one_short_line(value):
    """Before: the refusal repeated the whole value (a 175-digit number made a 400-character
    line in test_config's hypothesis run; 100 kB of text, a 100 kB line)."""
    with pytest.raises(ValueError) as caught:
        parse_epoch(value)
    text = str(caught.value)
    assert "\n" not in text and len(text) < 300, text
    values = default_values()
    values["epoch"] = value
    with pytest.raises(ConfigError) as refused:
        build_config(values)
    assert "'epoch'" in str(refused.value) and len(str(refused.value)) < 400
