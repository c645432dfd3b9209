"""Issue 22's parameters in the one table (config.py; no ROS): the epoch, the field and Sun
models, the TLE, magnetometers, magnetorquers, sun sensors and the star tracker's Earth
exclusion, validated into SimConfig; every start-up error one line naming its key; every
new bound in the table and enforced; the new devices share the one namespace of names."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdf_rotation_ros.config import (
    DEFAULT_EPOCH,
    MAG_BOUNDS,
    MAX_DIPOLE,
    ConfigError,
    SimConfig,
    build_config,
    default_values,
    magnetometer_specs,
    magnetorquer_specs,
    named_range,
    sun_sensor_specs,
)
from sdf_rotation_ros.models.magnetometer import Magnetometer

# the ISS, from the sgp4 library's documentation
TLE = ["1 25544U 98067A   19343.69339541  .00001764  00000-0  38792-4 0  9991",
       "2 25544  51.6439 211.2001 0007417  17.6667  85.6398 15.50103472202482"]

DEVICES = {
    "orbit.radius": 7.0e6, "magnetic_field.model": "dipole",
    "magnetorquer_names": ["mtq_x", "mtq_y"],
    "magnetorquers.mtq_x.axis": [2.0, 0.0, 0.0], "magnetorquers.mtq_x.max_dipole": 0.2,
    "magnetorquers.mtq_y.axis": [0.0, 1.0, 1.0], "magnetorquers.mtq_y.max_dipole": 0.3,
    "magnetometer_names": ["mag"], "magnetometers.mag.rate": 10.0,
    "sun_sensor_names": ["css_px", "fss"], "sun_sensors.css_px.rate": 10.0,
    "sun_sensors.fss.rate": 5.0, "sun_sensors.fss.type": "fine", "sun_sensors.fss.seed": 1,
}


def values(**changes):
    v = default_values()
    v.update(DEVICES)
    v.update(changes)
    return v


def refused(changes: dict, key: str, *words: str) -> str:
    """build_config refuses ``changes`` with one line naming ``key`` (and ``words``)."""
    with pytest.raises(ConfigError) as info:
        build_config(values(**changes))
    message = str(info.value)
    assert "\n" not in message and len(message) < 400, message
    assert key in message, message
    for w in words:
        assert w in message, message
    return message


def test_the_defaults_are_today_s_plain_body():
    cfg = build_config(default_values())
    assert (cfg.epoch, cfg.magnetic_field_model, cfg.sun_model, cfg.tle) == (
        DEFAULT_EPOCH, "none", "fixed", ())
    assert (cfg.magnetometers, cfg.magnetorquers, cfg.sun_sensors) == ((), (), ())
    assert not cfg.has_orbit
    assert cfg.star_trackers == ()
    # SimConfig's own defaults are the table's
    f = SimConfig.__dataclass_fields__
    assert f["epoch"].default == DEFAULT_EPOCH and f["magnetic_field_model"].default == "none"


def test_the_devices_are_built_with_their_values():
    cfg = build_config(values(**{
        "epoch": "2027-03-20T12:00:00.25Z", "sun.model": "ephemeris",
        "magnetometers.mag.noise": 1e-7, "magnetometers.mag.constant_bias": [1e-6, 0.0, -1e-6],
        "magnetometers.mag.orientation": [0.0, 0.0, 1.0, 0.0],
        "magnetometers.mag.torquer_coupling": [1e-6, 0.0, 0.0, -2e-6, 3e-7, 0.0],
        "sun_sensors.fss.noise": 1e-3, "sun_sensors.fss.field_of_view": 1.0,
        "sun_sensors.css_px.scale": 2.0}))
    assert cfg.epoch == "2027-03-20T12:00:00.25Z" and cfg.sun_model == "ephemeris"
    m = cfg.magnetometers[0]
    assert (m.name, m.rate, m.noise, m.constant_bias) == ("mag", 10.0, 1e-7, (1e-6, 0.0, -1e-6))
    assert m.q_BS == (0.0, 0.0, 0.0, 1.0)  # ROS x, y, z, w -> w, x, y, z
    # row-major: row i is sensor axis i, one column per torquer
    assert m.torquer_coupling == ((1e-6, 0.0), (0.0, -2e-6), (3e-7, 0.0))
    assert cfg.magnetometer_steps == (100,) and cfg.sun_sensor_steps == (100, 200)
    x, y = cfg.magnetorquers
    assert x.unit_axis_B == (1.0, 0.0, 0.0) and x.max_dipole == 0.2
    assert y.unit_axis_B == pytest.approx((0.0, math.sqrt(0.5), math.sqrt(0.5)))
    css, fss = cfg.sun_sensors
    assert (css.type, css.scale, css.field_of_view) == ("coarse", 2.0, math.pi / 2)
    assert (fss.type, fss.noise, fss.field_of_view, fss.seed) == ("fine", 1e-3, 1.0, 1)
    # the coupling as given acts in the model: dipoles (0.1, 0.2) add (1e-7, -4e-7, 3e-8)
    got = Magnetometer(m).truth_S((0.0, 0.0, 0.0), [0.1, 0.2])[0]
    assert got == pytest.approx([1e-7, -4e-7, 3e-8], abs=1e-22)


def test_no_coupling_means_zeros_of_the_right_size():
    m = build_config(values()).magnetometers[0]
    assert m.torquer_coupling == ((0.0, 0.0),) * 3


def test_a_tle_orbit():
    cfg = build_config(values(**{"orbit.radius": 0.0, "orbit.tle": TLE}))
    assert cfg.tle == tuple(TLE) and cfg.orbit is None and cfg.has_orbit


@pytest.mark.parametrize("epoch", [
    "2027-01-01", "2027-01-01T00:00:00", "2027-01-01T00:00:00+01:00", "2027-02-30T00:00:00Z",
    "2027-01-01T24:00:00Z", "2027-01-01 00:00:00Z", "yesterday", "", 2027, None,
])
def test_a_bad_epoch_is_refused(epoch):
    refused({"epoch": epoch}, "'epoch'", "ISO 8601 UTC")


@pytest.mark.parametrize("key, bad", [
    ("magnetic_field.model", "wmm"), ("sun.model", "vsop87"),
    ("sun_sensors.fss.type", "digital"), ("sun_sensors.fss.type", "Fine"),
])
def test_unknown_model_names_are_refused(key, bad):
    refused({key: bad}, key, "must be one of")


def test_magnetorquers_without_a_field_model_are_refused():
    refused({"magnetic_field.model": "none"}, "'magnetorquer_names'", "magnetic field")


@pytest.mark.parametrize("model", ["dipole", "igrf"])
def test_a_field_model_without_an_orbit_is_refused(model):
    refused({"orbit.radius": 0.0, "magnetic_field.model": model, "magnetorquer_names": []},
            "'magnetic_field.model'", "needs an orbit")
    # with a TLE it has one
    build_config(values(**{"orbit.radius": 0.0, "orbit.tle": TLE,
                           "magnetic_field.model": model}))


def test_the_ephemeris_sun_needs_no_orbit():
    cfg = build_config(values(**{"orbit.radius": 0.0, "sun.model": "ephemeris",
                                 "magnetic_field.model": "none", "magnetorquer_names": []}))
    assert cfg.sun_model == "ephemeris" and not cfg.has_orbit


def test_a_tle_with_a_radius_is_refused():
    refused({"orbit.tle": TLE}, "'orbit.tle' and 'orbit.radius'")


@pytest.mark.parametrize("tle", [
    [TLE[0]], [TLE[1], TLE[0]], [TLE[0], TLE[1][:60]], "1 25544U", [TLE[0], 2.0],
    [TLE[0], TLE[1].replace("25544", "25545")],
])
def test_a_malformed_tle_is_refused(tle):
    refused({"orbit.radius": 0.0, "orbit.tle": tle}, "'orbit.tle'")


def test_an_earth_exclusion_without_an_orbit_is_refused():
    base = {"orbit.radius": 0.0, "magnetic_field.model": "none", "magnetorquer_names": [],
            "star_tracker_names": ["st"], "star_trackers.st.rate": 10.0}
    refused({**base, "star_trackers.st.earth_exclusion_angle": 0.3},
            "'star_trackers.st.earth_exclusion_angle'", "needs an orbit")
    assert build_config(values(**base)).star_trackers[0].earth_exclusion_angle == 0.0
    cfg = build_config(values(**{"star_tracker_names": ["st"], "star_trackers.st.rate": 10.0,
                                 "star_trackers.st.earth_exclusion_angle": 0.3}))
    assert cfg.star_trackers[0].earth_exclusion_angle == 0.3
    refused({"star_tracker_names": ["st"], "star_trackers.st.rate": 10.0,
             "star_trackers.st.earth_exclusion_angle": 3.2},
            "'star_trackers.st.earth_exclusion_angle'")


@pytest.mark.parametrize("coupling, words", [
    ([1e-6] * 3, "has 3 values"), ([1e-6] * 9, "has 9 values"), ("zeros", "has 'zeros'"),
    ([1e-6, 0.0, 0.0, 0.0, 0.0, 2.0], "within [-1, 1]"),
    ([1e-6, 0.0, 0.0, 0.0, 0.0, math.nan], "finite"),
])
def test_a_coupling_of_the_wrong_size_or_value_is_refused(coupling, words):
    refused({"magnetometers.mag.torquer_coupling": coupling},
            "'magnetometers.mag.torquer_coupling'", words)


@pytest.mark.parametrize("key, bad", [
    ("magnetometers.mag.noise", MAG_BOUNDS[0] * 1.001),
    ("magnetometers.mag.bias_sigma", MAG_BOUNDS[1] * 1.001),
    ("magnetometers.mag.constant_bias", [0.0, -MAG_BOUNDS[2] * 1.001, 0.0]),
    ("magnetometers.mag.range", MAG_BOUNDS[3] * 1.001),
    ("magnetometers.mag.resolution", MAG_BOUNDS[4] * 1.001),
    ("magnetometers.mag.resolution", 1e-300),
    ("magnetometers.mag.misalignment", [0.0, 0.0, 0.11]),
    ("magnetometers.mag.scale_factor", [1.0, 0.0, 0.0]),
    ("magnetometers.mag.bias_sigma", 1e-6),  # without a correlation time
    ("magnetometers.mag.bias_correlation_time", 2e9),
    ("magnetometers.mag.rate", 3.0),  # 1000 / 3 steps
    ("magnetometers.mag.rate", 0.0),
    ("magnetometers.mag.orientation", [0.0, 0.0, 0.0, 0.0]),
    ("magnetometers.mag.seed", -1),
    ("magnetorquers.mtq_x.max_dipole", 0.0),
    ("magnetorquers.mtq_x.max_dipole", MAX_DIPOLE * 1.001),
    ("magnetorquers.mtq_x.max_dipole", None),
    ("magnetorquers.mtq_x.axis", [0.0, 0.0, 0.0]),
    ("magnetorquers.mtq_x.axis", None),
    ("sun_sensors.fss.field_of_view", 0.0),
    ("sun_sensors.fss.field_of_view", 3.2),
    ("sun_sensors.fss.noise", 0.11),  # fine: an angle, at most 0.1 rad
    ("sun_sensors.css_px.noise", 2e6),
    ("sun_sensors.css_px.scale", -1.0),
    ("sun_sensors.css_px.rate", None),
    ("sun_sensors.css_px.seed", 1),  # fss's
])
def test_each_bad_device_value_is_refused_naming_its_key(key, bad):
    refused({key: bad}, key)


def test_a_coarse_noise_above_the_fine_bound_is_taken():
    cfg = build_config(values(**{"sun_sensors.css_px.noise": 0.5}))
    assert cfg.sun_sensors[0].noise == 0.5


def test_every_new_bound_is_in_the_table():
    """Every noise, bias, angle and limit of the new devices has a finite range in its
    ParamSpec, and named_range (what build_config enforces) gives it."""
    free = {"rate", "orientation", "seed", "scale_factor", "axis", "type"}
    for specs in (magnetometer_specs("M"), magnetorquer_specs("Q"), sun_sensor_specs("S")):
        for s in specs:
            if s.name.rsplit(".", 1)[1] in free:
                continue
            assert s.range is not None and math.isfinite(s.range[1]), s.name
            assert named_range(s.name) == s.range, s.name
            assert f"{s.range[1]:g}" in s.constraints or "pi" in s.constraints, s.name


@pytest.mark.parametrize("list_name, key", [
    ("magnetometer_names", "magnetometers.{}.rate"),
    ("sun_sensor_names", "sun_sensors.{}.rate"),
])
def test_the_new_devices_share_the_one_namespace_of_names(list_name, key):
    refused({"imu_names": ["imu"], "imus.imu.rate": 10.0, list_name: ["imu"],
             key.format("imu"): 10.0}, "imu", "already")
    refused({list_name: ["pose"], key.format("pose"): 10.0}, "pose", "already")
    refused({list_name: ["bad name"]}, list_name, "not a valid name")
    # a magnetometer and a sun sensor (or a torquer) may not share a name either
    refused({"magnetorquer_names": ["mtq_x", "mag"], "magnetorquers.mag.axis": [0, 0, 1.0],
             "magnetorquers.mag.max_dipole": 0.1}, "mag", "already")


def test_the_magnetometer_noise_is_its_per_sample_sigma():
    """magnetometers.<n>.noise is 1 sigma per sample (not a density): the readings of a
    configured sensor have that standard deviation at any rate."""
    for rate in (1.0, 100.0):
        m = build_config(values(**{"magnetometers.mag.noise": 1e-7,
                                   "magnetometers.mag.rate": rate})).magnetometers[0]
        err = Magnetometer(m).sample(np.zeros((10_000, 3)))
        assert np.all(np.abs(err.std(axis=0) - 1e-7) < 4 * 1e-7 / math.sqrt(20_000))


def test_at_most_fifteen_fine_sun_sensors():
    """Their CCSDS telemetry ids are 0x08D1 + k: a sixteenth would be 0x08E0."""
    def fine(n):
        names = [f"f{i}" for i in range(n)]
        v = {"sun_sensor_names": names}
        for i, d in enumerate(names):
            v.update({f"sun_sensors.{d}.rate": 10.0, f"sun_sensors.{d}.type": "fine",
                      f"sun_sensors.{d}.seed": i})
        return v

    assert len(build_config(values(**fine(15))).sun_sensors) == 15
    refused(fine(16), "'sun_sensor_names'", "16 fine sun sensors: at most 15")
