"""Issue 22's devices for the bus tests: ``config/microsat.yaml`` with a dipole field,
three magnetorquers, two magnetometers at different rates, two coarse sun sensors at
different rates and two fine sun sensors, one looking at the Sun and one away from it
(every sample invalid), so that every packet and frame kind, valid and not, is sent."""

from __future__ import annotations

import math

import numpy as np

from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.core import quaternion as quat

TORQUERS = ("mtq_x", "mtq_y", "mtq_z")
MAX_DIPOLE = 10.0  # [A m^2]


def _boresight_to(v_B) -> list[float]:
    """The orientation (x, y, z, w, sensor -> body) that turns +z_S onto ``v_B``."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.asarray(v_B, dtype=float) / np.linalg.norm(v_B)
    axis = np.cross(z, v)
    w = 1.0 + float(z @ v)
    if w < 1e-9:  # opposite: half a turn about x
        return [1.0, 0.0, 0.0, 0.0]
    q = np.array([w, *axis]) / math.sqrt(w * w + axis @ axis)
    return [float(q[1]), float(q[2]), float(q[3]), float(q[0])]


def magnetics(base: str, **extra) -> dict:
    """The parameters: ``base`` (a params file) with the devices above, then ``extra``."""
    values = load_params_file(base)
    values.update({"start_time": 2.0, "initial_angular_velocity": [0.0, 0.0, 0.0]})
    plain = build_config(values)  # the attitude at the start: where the Sun is
    sun_B = quat.rotate_inertial_to_body(plain.q0_NB, plain.sun_direction_N)
    devices = {
        "magnetic_field.model": "dipole",
        "magnetorquer_names": list(TORQUERS),
        **{f"magnetorquers.{n}.axis": a for n, a in zip(
            TORQUERS, ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]), strict=True)},
        **{f"magnetorquers.{n}.max_dipole": MAX_DIPOLE for n in TORQUERS},
        "magnetometer_names": ["mag_a", "mag_b"],
        "magnetometers.mag_a.rate": 10.0, "magnetometers.mag_a.seed": 3,
        "magnetometers.mag_a.noise": 2.0e-8,
        "magnetometers.mag_b.rate": 20.0, "magnetometers.mag_b.seed": 4,
        "magnetometers.mag_b.orientation": [0.0, 0.0, 1.0, 0.0],
        "sun_sensor_names": ["css_a", "fss_sun", "css_b", "fss_dark"],
        "sun_sensors.css_a.rate": 10.0, "sun_sensors.css_a.seed": 5,
        "sun_sensors.css_a.orientation": _boresight_to(sun_B),
        "sun_sensors.css_a.noise": 0.01,
        "sun_sensors.css_b.rate": 20.0, "sun_sensors.css_b.seed": 6,
        "sun_sensors.css_b.orientation": _boresight_to([1.0, 1.0, 1.0]),
        "sun_sensors.fss_sun.type": "fine", "sun_sensors.fss_sun.rate": 10.0,
        "sun_sensors.fss_sun.seed": 7, "sun_sensors.fss_sun.noise": 1.0e-3,
        "sun_sensors.fss_sun.field_of_view": 0.5,
        "sun_sensors.fss_sun.orientation": _boresight_to(sun_B),
        "sun_sensors.fss_dark.type": "fine", "sun_sensors.fss_dark.rate": 10.0,
        "sun_sensors.fss_dark.seed": 8, "sun_sensors.fss_dark.field_of_view": 0.5,
        "sun_sensors.fss_dark.orientation": _boresight_to([-c for c in sun_B]),
    }
    return {**values, **devices, **extra}
