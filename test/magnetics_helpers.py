"""The configuration of the magnetics node tests (test_magnetics_node.py,
test_replay_magnetics.py): a magnetometer, a coarse and a fine sun sensor and three
magnetorquers on a circular orbit in the dipole field, master mode, started paused."""

from __future__ import annotations

import math

S2 = math.sqrt(0.5)
TORQUERS = ["mtq_x", "mtq_y", "mtq_z"]
PARAMS = {
    "clock_mode": "master", "start_paused": True, "start_time": 1.0, "command_timing": "stamp",
    "physics_rate": 200.0, "publish_rate": 50.0, "initial_angular_velocity": [0.01, -0.02, 0.015],
    "orbit.radius": 6.9e6, "orbit.inclination": 1.2, "magnetic_field.model": "dipole",
    "sun_direction": [1.0, 0.0, 0.0],
    "magnetorquer_names": TORQUERS,
    "magnetorquers.mtq_x.axis": [1.0, 0.0, 0.0], "magnetorquers.mtq_x.max_dipole": 5.0,
    "magnetorquers.mtq_y.axis": [0.0, 1.0, 0.0], "magnetorquers.mtq_y.max_dipole": 5.0,
    "magnetorquers.mtq_z.axis": [0.0, 0.0, 1.0], "magnetorquers.mtq_z.max_dipole": 5.0,
    "magnetometer_names": ["mag"], "magnetometers.mag.rate": 10.0,
    "magnetometers.mag.noise": 5e-8, "magnetometers.mag.seed": 3,
    "magnetometers.mag.orientation": [0.0, 0.0, S2, S2],
    "sun_sensor_names": ["css_px", "fss"],
    "sun_sensors.css_px.rate": 10.0, "sun_sensors.css_px.noise": 0.01,
    "sun_sensors.css_px.orientation": [0.0, S2, 0.0, S2], "sun_sensors.css_px.seed": 4,
    "sun_sensors.fss.rate": 5.0, "sun_sensors.fss.type": "fine",
    "sun_sensors.fss.noise": 1e-4, "sun_sensors.fss.field_of_view": 0.6,
    "sun_sensors.fss.orientation": [0.0, S2, 0.0, S2], "sun_sensors.fss.seed": 5,
}
