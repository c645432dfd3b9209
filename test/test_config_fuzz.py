"""Property (issue 19): any value of any device parameter, extremes included (±1e308,
1e-308, 5e-324, 0, NaN, ±inf, integers without a float, wrong types), gives either a
ConfigError of one line naming a parameter, or a configuration with which a Simulator runs
steps with its devices and yields only finite samples and readings, with no numpy warning.

Before the bounds: ``star_trackers.<n>.cross_boresight_noise: 1e300`` passed and the first
tracker sample raised QuaternionError; ``mass: 1e-307`` gave non-finite Imu readings;
``wheels.<n>.axis: [1e308, 1e308, 0]`` raised ValueError ("must not be zero").
"""

from __future__ import annotations

import math
import os
import warnings

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from sdf_rotation_ros.config import (
    SPECS,
    ConfigError,
    build_config,
    default_values,
    imu_specs,
    magnetometer_specs,
    magnetorquer_specs,
    named_range,
    point_specs,
    star_tracker_specs,
    sun_sensor_specs,
    wheel_specs,
)
from sdf_rotation_ros.models.magnetometer import Magnetometer
from sdf_rotation_ros.models.magnetorquers import DipoleLimits, net_dipole_B
from sdf_rotation_ros.models.sun_sensor import SunSensor
from sdf_rotation_ros.simulator import Simulator

# a spacecraft with one of each device: every per-name parameter is declared
BASE = {
    "orbit.radius": 7.0e6, "mass": 50.0, "sun_direction": [1.0, 0.0, 0.0],
    "wheel_names": ["rw"], "wheels.rw.axis": [0.0, 0.0, 1.0], "wheels.rw.spin_inertia": 0.01,
    "wheels.rw.max_torque": 0.01,
    "imu_names": ["imu"], "imus.imu.rate": 1000.0, "imus.imu.position": [0.1, 0.2, 0.3],
    "star_tracker_names": ["st"], "star_trackers.st.rate": 100.0,
    "star_trackers.st.cross_boresight_noise": 1e-5,
    "star_trackers.st.sun_exclusion_angle": 0.3,
    "initial_angular_velocity": [0.01, -0.02, 0.03],
    # issue 22: the models the Simulator does not run yet are sampled below
    "magnetic_field.model": "dipole", "star_trackers.st.earth_exclusion_angle": 0.2,
    "magnetorquer_names": ["mtq"], "magnetorquers.mtq.axis": [1.0, 0.0, 0.0],
    "magnetorquers.mtq.max_dipole": 0.2,
    "magnetometer_names": ["mag"], "magnetometers.mag.rate": 100.0,
    "magnetometers.mag.noise": 1e-7, "magnetometers.mag.torquer_coupling": [1e-6, 0.0, 0.0],
    "sun_sensor_names": ["css", "fss"], "sun_sensors.css.rate": 100.0,
    "sun_sensors.fss.rate": 100.0, "sun_sensors.fss.type": "fine", "sun_sensors.fss.seed": 1,
    "sun_sensors.fss.noise": 1e-3,
}
SCALARS = {"mass", "orbit.radius", "orbit.gravitational_parameter", "orbit.inclination",
           "orbit.raan", "orbit.argument_of_latitude", "max_force", "max_torque",
           "max_angular_velocity"}
VECTORS = {"sun_direction": 3, "initial_angular_velocity": 3, "inertia": 9}
for spec in (*wheel_specs("rw"), *imu_specs("imu"), *star_tracker_specs("st"),
             *point_specs("thruster_yaw_pos"), *magnetometer_specs("mag"),
             *magnetorquer_specs("mtq"), *sun_sensor_specs("css"), *sun_sensor_specs("fss")):
    default = spec.default
    if isinstance(default, str):  # sun_sensors.<n>.type: test_config_magnetics
        continue
    if isinstance(default, list) or spec.name.endswith(".axis"):
        VECTORS[spec.name] = 4 if spec.name.endswith("orientation") else 3
    else:
        SCALARS.add(spec.name)

EXTREMES = [1e308, -1e308, 1.7976931348623157e308, 1e-308, -1e-308, 5e-324, 0.0, -0.0,
            math.nan, math.inf, -math.inf, 1e300, 1e160, 1e150, 1e-150, 1e-300, 1.0, -1.0,
            0.5, 1e3, 1e5, 1e9, 1e12]
numbers = st.one_of(
    st.sampled_from(EXTREMES),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-10.0, max_value=10.0),
    st.integers(-(2**70), 2**70),
    st.sampled_from([10**400, -(10**400), 2**1023, 2**1024]),
)
wrong = st.one_of(st.none(), st.booleans(), st.text(max_size=8),
                  st.lists(st.integers(), max_size=5), st.dictionaries(st.text(max_size=3),
                                                                       st.integers(),
                                                                       max_size=2))


def in_range(name: str) -> st.SearchStrategy:
    """Values a user would give: within the table's range (its ends included), or near."""
    lo, hi = named_range(name) or (SPECS[name].range if name in SPECS else None) or (-10, 10)
    lo, hi = max(lo, -1e12), min(hi, 1e12)
    return st.one_of(st.floats(min_value=lo, max_value=hi), st.sampled_from([lo, hi, 0.0]),
                     st.floats(min_value=lo, max_value=hi).map(lambda v: v * 1.000001))


def value_for(name: str) -> st.SearchStrategy:
    near = in_range(name)
    if name in VECTORS:
        n = VECTORS[name]
        return st.one_of(st.lists(near, min_size=n, max_size=n),
                         st.lists(near, min_size=n, max_size=n),
                         st.lists(st.one_of(near, numbers), min_size=n, max_size=n),
                         st.lists(numbers, max_size=n + 2), wrong)
    return st.one_of(near, near, near, near, near, numbers, numbers, wrong)


changes = st.lists(st.sampled_from(sorted(SCALARS | set(VECTORS))), min_size=1,
                   max_size=3, unique=True).flatmap(
    lambda names: st.fixed_dictionaries({n: value_for(n) for n in names}))


def finite(*vectors) -> bool:
    return all(math.isfinite(x) for v in vectors for x in v)


# CONFIG_FUZZ_EXAMPLES=5000 CONFIG_FUZZ_RANDOM=1 for a longer hunt; CI: 500, ~10 s, fixed.
@settings(max_examples=int(os.environ.get("CONFIG_FUZZ_EXAMPLES", "500")), deadline=None,
          derandomize=not os.environ.get("CONFIG_FUZZ_RANDOM"),
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(changes)
def test_build_config_refuses_or_the_devices_give_finite_outputs(change):
    values = default_values()
    values.update(BASE)
    values.update(change)
    try:
        config = build_config(values)
    except ConfigError as exc:
        event("refused")
        message = str(exc)
        assert "\n" not in message and len(message) < 600, message
        assert "parameter" in message or "'" in message, message
        return
    event("built and run")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning (overflow, invalid) fails
        sim = Simulator(config)
        sim.record_readings(True)
        sim.start(0)
        force = min(config.max_force, 100.0)
        sim.command(0, "wrench", "thruster_yaw_pos", (force, 0.0, 0.0), (0.0, 0.0, 0.0))
        if config.wheels:
            effort = min(config.wheels[0].max_torque, 0.01)
            sim.wheel_command(0, "wheels/command", ["rw"], [effort])
        samples = sim.step(120)
        readings = sim.take_readings()
    assert samples
    for s in samples:
        assert finite(s.q_NB, s.omega_B), (change, s)
        if s.q_LB is not None:
            assert finite(s.q_LB), change
        if s.wheels is not None:
            assert finite(s.wheels.angle_rad, s.wheels.speed_rad_s, s.wheels.torque_Nm), change
    for r in readings:
        parts = [getattr(r, f, ()) for f in ("rate_M", "accel_M", "q_NB")]
        parts += list(getattr(r, "covariance_N", ()))
        assert finite(*parts), (change, r)
    if config.imus:
        assert any(hasattr(r, "rate_M") for r in readings), change
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dipoles = DipoleLimits(config.magnetorquers).apply([1e9] * len(config.magnetorquers))
        assert finite(net_dipole_B(config.magnetorquers, dipoles)), change
        b_B = [(3e-5, -2e-5, 4e-5), (6.5e-5, 0.0, 0.0), (0.0, 0.0, 0.0)]
        for spec in config.magnetometers:
            out = Magnetometer(spec).sample(b_B, [dipoles] * 3 if dipoles else None)
            assert finite(*out, *spec.covariance()), change
        for spec in config.sun_sensors:
            sensor = SunSensor(spec)
            for sun_B, lit in (((0.0, 0.0, 1.0), 1.0), ((1.0, 2.0, 3.0), 0.5),
                               ((0.0, 0.0, -1.0), 1.0), ((1e-300, 0.0, 1e-300), 0.0)):
                out = sensor.sample(sun_B, lit)
                assert finite([out.output or 0.0], out.vector_S or ()), change
