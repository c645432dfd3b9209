"""Parameters of the attitude simulator: one table, validated into a :class:`SimConfig`.

No ROS import: the node declares its ROS parameters from :data:`PARAMETERS` and hands the
values to :func:`build_config`; offline tools read the same YAML parameter files with
:func:`load_params_file`. Quaternion parameters are ROS order **x, y, z, w**; the config
holds them scalar first (w, x, y, z), like the core.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Any

from .buses.specs import CcsdsUdpSpec, UartSpec
from .core import quaternion as quat
from .core.checks import clip, finite_numbers, shown
from .core.inertia import Inertia, InertiaError
from .core.integrators import INTEGRATORS
from .core.wrench import ApplicationPoint, WrenchError
from .environment.epoch import DEFAULT_EPOCH, parse_epoch
from .environment.magnetic import FIELD_MODELS
from .environment.sun import SUN_MODELS
from .environment.tle import TleOrbit
from .models.imu import ImuSpec
from .models.magnetometer import MagnetometerSpec
from .models.magnetorquers import MagnetorquerSpec
from .models.noise import ChannelSpec
from .models.orbit import EARTH_MU, CircularOrbit
from .models.reaction_wheels import WheelSpec
from .models.star_tracker import StarTrackerSpec
from .models.sun_sensor import SUN_SENSOR_TYPES, SunSensorSpec

NODE_NAME = "attitude_sim"
POINTS_PREFIX = "application_points"
WHEELS_PREFIX = "wheels"
IMUS_PREFIX = "imus"
TRACKERS_PREFIX = "star_trackers"
MAGNETOMETERS_PREFIX = "magnetometers"
MAGNETORQUERS_PREFIX = "magnetorquers"
SUN_SENSORS_PREFIX = "sun_sensors"
UART_PREFIX = "uart"
UART_WHEELS = "wheels"  # the name in uart_devices of the wheel set's UART
UART_MAGNETORQUERS = "magnetorquers"  # ... and of the magnetorquers' (commands in)
BYTE_ORDERS = ("little", "big")
CCSDS_HEADERS = ("cfe7", "cfe6")
MIN_BAUD, MAX_BAUD = 1200, 4_000_000
# disturbance_torques: the torque sources evaluated at every integrator stage
DISTURBANCE_TORQUES = ("gravity_gradient",)
# Topics the node owns: a device (whose topic and frame is its name) may not take them.
RESERVED_TOPICS = ("pose", "twist", "net_wrench", "wheels", "attitude_lvlh", "diagnostics",
                   "clock", "tf", "tf_static", "rosout", "parameter_events", "faults")
# The frame the node publishes for the LVLH frame (with an orbit): <body_frame_id> + this.
LVLH_SUFFIX = "_lvlh"
# A device's name is its topic (relative, one token) and its frame id.
_DEVICE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
MAX_PHYSICS_RATE_HZ = 100_000.0
# What the node can meet per second of wall-clock time (rate x real_time_factor in master
# mode; /clock is taken to run at about real time in sim_time mode):
# - publications: the node held 999.6 Hz at 1 kHz (docs/development/benchmarks.md); each one costs
#   two publish() calls and an executor cycle (0.5-1 ms with a subscriber).
# - physics steps: an RK4 step under a held torque costs 5 us (quiet) to 12 us (loaded)
#   here (Simulator.step), so 20 kHz takes 10-25 % of a core and leaves the rest to the
#   executor and DDS; at 50 kHz on the loaded 2-core machine the node fell behind
#   (372 000 of 500 000 steps in 10 s, 5 slips).
MAX_WALL_PUBLISH_HZ = 1_000.0
MAX_WALL_PHYSICS_HZ = 20_000.0
# master mode at real_time_factor > 0: one publication at least this often in wall-clock
# time. A factor of 1e-12 (or 5e-324) would give the tick timer a period of ~1e13 s or
# inf, which overflowed rclpy's int64 ns; a day covers any slow motion worth running.
MAX_WALL_PUBLISH_PERIOD_S = 86_400.0
# The built-in publish_rate and max_angular_velocity, when physics_rate allows them (see
# default_of): every default is valid for every allowed value of physics_rate.
DEFAULT_PUBLISH_HZ = 100.0
DEFAULT_MAX_ANGULAR_VELOCITY = 100.0
# Parameters that act only in clock_mode master (a warning at start-up, refused at run time
# in the other modes).
MASTER_ONLY = ("real_time_factor", "start_time", "start_paused", "clock_rate")
CLOCK_MODES = ("realtime", "sim_time", "master")
# Physical bounds of the device parameters (issue 19): generous (far beyond any real
# spacecraft or sensor) but far below overflow, so that every quantity derived from them
# (noise x sqrt(rate), rotation angles, lever arm x omega^2, F / m, variances) is finite.
# Each is in the parameter's ParamSpec.range (a vector's: each component) and so in the
# generated parameter reference (docs/reference/parameters.md).
MAX_LENGTH_M = 1.0e4  # a position from the CoM, each component (the ISS is 109 m across)
MIN_MASS_KG = 1.0e-3  # a mass > 0 is at least this: F / m <= max_force / 1e-3 is finite
MIN_ORBIT_RADIUS_M = 1.0e2  # an orbit > 0 is at least this (Bennu's radius is 245 m)
MAX_ANGLE_NOISE_RAD = 0.1  # a star tracker's 1 sigma (5.7 deg; real ones: 1e-5 rad)
MAX_MISALIGNMENT_RAD = 0.1  # a small-angle misalignment (the model is I + [d x])
MAX_CORRELATION_TIME_S = 1.0e9  # ~32 years
MAX_WHEEL_SPEED = 1.0e5  # rad/s, ~10^6 rpm: beyond any rotor's burst speed
MAX_WHEEL_TORQUE = 1.0e6  # N m: a large CMG gives ~1e4
MAX_SPIN_INERTIA = 1.0e4  # kg m^2; and > 0 at least:
MIN_SPIN_INERTIA = 1.0e-9
MAX_FRICTION = 1.0e3  # N m (Coulomb) and N m s/rad (viscous)
MAX_TRACKER_RATE_LIMIT = 1.0e3  # rad/s, star_trackers.S.max_rate (real: ~0.1)
# magnetometers (issue 22), tesla: the geomagnetic field is at most 6.5e-5 T at the surface
# (a LEO magnetometer's range is ~1e-4 T, its noise ~1e-8 T); (noise, bias_sigma,
# constant_bias, range, resolution)
MAG_BOUNDS = (1.0e-3, 1.0e-2, 1.0e-2, 1.0, 1.0e-2)
MAX_TORQUER_COUPLING = 1.0  # T per A m^2: a dipole's field 1e-7 m / r^3 at r = 5 mm is 0.8
MAX_DIPOLE = 1.0e4  # A m^2, magnetorquers.M.max_dipole (a 100 kg class torquer: ~15-30)
# the fine sun sensors' CCSDS telemetry ids are 0x08D1 + k, below the next block at 0x08E0
MAX_FINE_SUN_SENSORS = 15
MAX_SUN_SCALE = 1.0e6  # sun_sensors.S.scale and a coarse cell's noise, in the scale's unit
# a direction given as a vector (wheel axis, sun_direction): components at most this and a
# norm at least 1 / this, so that its squared norm neither overflows nor underflows
MAX_DIRECTION_COMPONENT = 1.0e150
# gyro and accelerometer: (white, random walk, bias_sigma, constant_bias, range, resolution)
GYRO_BOUNDS = (1.0, 1.0, 100.0, 100.0, 1.0e4, 100.0)  # rad/s-based units
ACCEL_BOUNDS = (10.0, 10.0, 1.0e3, 1.0e3, 1.0e6, 1.0e3)  # m/s^2-based units
# The largest specific force an IMU may have to read (its truth, before its errors): finite
# with room for the errors. A bound, not a physical value: it refuses only what overflows.
MAX_SPECIFIC_FORCE = 1.0e100
# a quantisation step > 0 is at least this (of rad/s or m/s^2): reading / resolution must
# not overflow (5e-324 did)
MIN_RESOLUTION = 1.0e-12
# Device counts: what the node serves at its wall-clock ceilings (docs/guide/devices.md,
# "Device counts"):
# a physics step with 16 wheels costs 14 us here (8 us with none, 156 us with 1000), so at
# the 20 kHz ceiling 16 wheels take ~28 % of a core; 1000 wheels dropped the pose rate to
# 20/s. The bus has its own, smaller limits (14 IMUs, 16 star trackers).
MAX_DEVICES = {"application_point_names": 64, "wheel_names": 16, "imu_names": 16,
               "star_tracker_names": 16, "magnetometer_names": 16, "magnetorquer_names": 16,
               "sun_sensor_names": 32}
COMMAND_TIMINGS = ("receipt", "stamp")


class ConfigError(ValueError):
    """A parameter value that cannot be used; the message names the parameter."""


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: default (which fixes its type), meaning, unit, limits."""

    name: str
    default: Any
    description: str
    unit: str = ""
    constraints: str = ""
    range: tuple[float, float] | None = None
    read_only: bool = True
    # a list's element type when the default ([]) does not show it: "double" or "" (an
    # empty default then means a list of names, strings)
    list_type: str = ""
    # declared with dynamic typing: a value of another type reaches the node's own check
    # (a fault mode: YAML 1.1 reads an unquoted off as the boolean false)
    dynamic_typing: bool = False


# A 100 kg class microsatellite, about 1 m across, with products of inertia.
DEFAULT_INERTIA = [8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4]

# Four 1 N-class attitude thrusters on the +x face; each thrusts along its mount +x axis.
# Orientation is mount → body, x, y, z, w (a rotation of ±90° about body z or y).
_S = math.sqrt(0.5)
DEFAULT_POINTS: dict[str, dict[str, list[float]]] = {
    "thruster_yaw_pos": {"position": [0.5, 0.4, 0.0], "orientation": [0.0, 0.0, _S, _S]},
    "thruster_yaw_neg": {"position": [0.5, -0.4, 0.0], "orientation": [0.0, 0.0, -_S, _S]},
    "thruster_pitch_neg": {"position": [0.5, 0.0, 0.4], "orientation": [0.0, -_S, 0.0, _S]},
    "thruster_pitch_pos": {"position": [0.5, 0.0, -0.4], "orientation": [0.0, _S, 0.0, _S]},
}

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "inertia", DEFAULT_INERTIA,
        "Inertia tensor about the centre of mass, body frame, 9 values row-major.",
        "kg m^2", "symmetric, positive definite, principal moments obey the triangle inequality",
    ),
    ParamSpec(
        "initial_orientation", [0.0, 0.0, 0.0, 1.0],
        "Initial attitude, body -> inertial, as a quaternion in ROS order x, y, z, w.",
        "", "4 finite values, not all zero (normalised on use)",
    ),
    ParamSpec(
        "initial_angular_velocity", [0.0, 0.0, 0.0],
        "Initial angular velocity of the body relative to inertial, body frame.", "rad/s",
    ),
    ParamSpec(
        "integrator", "rk4",
        "Integration scheme: rk4 (classical RK4, default) or euler (the framework's baseline).",
        constraints="one of: " + ", ".join(sorted(INTEGRATORS)), read_only=False,
    ),
    ParamSpec(
        "physics_rate", 1000.0, "Physics steps per second of simulation time.", "Hz",
        "1e9 / physics_rate must be a whole number of nanoseconds; at most 20 kHz of "
        "wall-clock time (x real_time_factor in master mode)",
        (1.0, MAX_PHYSICS_RATE_HZ),
    ),
    ParamSpec(
        "publish_rate", DEFAULT_PUBLISH_HZ,
        "Pose and twist publications per second; default 100, or physics_rate / n with the "
        "smallest whole n that gives at most 100.", "Hz",
        "physics_rate / publish_rate must be a whole number; at most 1 kHz of wall-clock "
        "time (x real_time_factor in master mode)", (0.1, MAX_PHYSICS_RATE_HZ),
    ),
    ParamSpec("inertial_frame_id", "inertial", "frame_id of the pose (the inertial frame)."),
    ParamSpec("body_frame_id", "body", "frame_id of the twist; wrenches in it act at the CoM."),
    ParamSpec(
        "application_point_names", list(DEFAULT_POINTS),
        "Names of the force application points; each N has application_points.N.position "
        "and optionally application_points.N.orientation.",
        constraints=f"at most {MAX_DEVICES['application_point_names']}",
    ),
    ParamSpec(
        "wrench_topics", ["wrench"],
        "geometry_msgs/WrenchStamped command topics; each (topic, frame_id) is one source.",
    ),
    ParamSpec(
        "command_timeout", 0.0,
        "A source whose latest command is this old stops contributing; 0 disables.", "s",
        range=(0.0, 3600.0), read_only=False,
    ),
    ParamSpec(
        "max_catch_up", 0.5,
        "How far behind the clock a late timer may catch up; beyond, the grid slips forward.",
        "s", range=(0.0, 60.0),
    ),
    ParamSpec(
        "max_force", 1.0e5,
        "Command envelope: a command whose force, or the net force over all sources, is "
        "larger in norm is rejected.", "N", range=(0.0, 1.0e12), read_only=False,
    ),
    ParamSpec(
        "max_torque", 1.0e4,
        "Command envelope: a command whose torque about the CoM (body frame, moment of the "
        "force included), or the net torque over all sources, is larger in norm is rejected.",
        "N m", range=(0.0, 1.0e12), read_only=False,
    ),
    ParamSpec(
        "max_angular_velocity", DEFAULT_MAX_ANGULAR_VELOCITY,
        "State envelope: a step that would make |omega_B| larger (or the state non-finite) is "
        "not taken; integration stops at the last good state until reset; default the "
        "smaller of 100 and 0.5 * physics_rate.", "rad/s",
        "at most 0.5 * physics_rate (RK4 stays accurate)", (1.0e-6, 1.0e6), read_only=False,
    ),
    ParamSpec(
        "clock_mode", "realtime",
        "realtime: the system clock; sim_time: follow /clock from another time master; "
        "master: this node is the time master and publishes /clock.",
        constraints="one of: " + ", ".join(CLOCK_MODES),
    ),
    ParamSpec(
        "real_time_factor", 1.0,
        "master mode: simulated seconds per wall-clock second; 0 runs as fast as possible.",
        constraints="0, or at least one publication per wall-clock day "
        "(publish_rate x real_time_factor >= 1 / 86400 Hz)",
        range=(0.0, 1.0e4), read_only=False,
    ),
    ParamSpec(
        "start_time", 0.0, "master mode: simulation time of the first step and /clock.", "s",
        range=(0.0, 1.0e9),
    ),
    ParamSpec(
        "start_paused", False,
        "master mode: start paused (a test harness then steps it or sets it playing).",
    ),
    ParamSpec(
        "command_timing", "receipt",
        "receipt: a command acts from the first step at or after its receipt; stamp: from "
        "the first step at or after its header.stamp on the simulation clock.",
        constraints="one of: " + ", ".join(COMMAND_TIMINGS),
    ),
    ParamSpec(
        "clock_rate", 0.0,
        "master mode: /clock messages per second of simulation time, at the physics steps "
        "whose start is a multiple of 1 / clock_rate, and after every step request; 0: with "
        "every publication.", "Hz", "0, or physics_rate / clock_rate a whole number",
        (0.0, MAX_PHYSICS_RATE_HZ), read_only=False,
    ),
    ParamSpec(
        "orbit.radius", 0.0,
        "Radius of the circular orbit; 0 means no orbit (no LVLH frame, no gravity gradient).",
        "m", f"0, or {MIN_ORBIT_RADIUS_M:g} ... 1e12 with a mean motion sqrt(mu / R^3) at "
        "most max_angular_velocity", (0.0, 1.0e12),
    ),
    ParamSpec(
        "orbit.gravitational_parameter", EARTH_MU,
        "Gravitational parameter mu of the central body (default Earth).", "m^3/s^2",
        "> 0", (0.0, 1.0e22),
    ),
    ParamSpec("orbit.inclination", 0.0, "Orbit inclination.", "rad", range=(-10.0, 10.0)),
    ParamSpec("orbit.raan", 0.0, "Right ascension of the ascending node.", "rad",
              range=(-10.0, 10.0)),
    ParamSpec(
        "orbit.argument_of_latitude", 0.0,
        "Argument of latitude at the grid's first step (the epoch); u = u0 + n t with t the "
        "integrated time since the epoch (the last reset).", "rad", range=(-10.0, 10.0),
    ),
    ParamSpec(
        "orbit.tle", [],
        "A two-line element set (line 1, line 2), propagated with SGP4; [] means the "
        "circular orbit of orbit.radius (or none).", "",
        "[] or 2 strings of 69 characters, lines 1 and 2 of one satellite; not with "
        "orbit.radius > 0",
    ),
    ParamSpec(
        "epoch", DEFAULT_EPOCH,
        "The UTC instant of simulation time 0, ISO 8601 (the Earth's rotation, the Sun's "
        "ephemeris, the magnetic field and a TLE orbit follow it).", "",
        "YYYY-MM-DDTHH:MM:SS[.fraction] then Z or +00:00",
    ),
    ParamSpec(
        "magnetic_field.model", "none",
        "Geomagnetic field: none, dipole (IGRF's degree-1 tilted dipole at the epoch) or "
        "igrf (IGRF-14); dipole and igrf need an orbit (the spacecraft's position).",
        constraints="one of: " + ", ".join(FIELD_MODELS),
    ),
    ParamSpec(
        "sun.model", "fixed",
        "The Sun: fixed (sun_direction) or ephemeris (its position at the epoch plus the "
        "simulation time; needs no orbit, but eclipses need one: without an orbit the "
        "spacecraft is always lit).", constraints="one of: " + ", ".join(SUN_MODELS),
    ),
    ParamSpec(
        "disturbance_torques", [],
        "Torque sources evaluated at every integrator stage: gravity_gradient (needs an "
        "orbit).", constraints="names from: " + ", ".join(DISTURBANCE_TORQUES),
    ),
    ParamSpec(
        "mass", 0.0,
        "Spacecraft mass, for the accelerometers' F/m term; 0 means unknown (only the "
        "rotational terms).", "kg", f"0, or {MIN_MASS_KG:g} ... 1e9", (0.0, 1.0e9),
    ),
    ParamSpec(
        "wheel_names", [],
        "Names of the reaction wheels (topic-name tokens, unique among devices); each N has "
        "wheels.N.axis, .spin_inertia and optionally .max_torque, .max_speed, "
        ".viscous_friction, .coulomb_friction, .initial_speed.",
        constraints=f"at most {MAX_DEVICES['wheel_names']}",
    ),
    ParamSpec(
        "imu_names", [],
        "Names of the IMUs (each its topic and frame id); each N has imus.N.rate and "
        "optionally .orientation, .position, .seed, .gyro.*, .accel.*.",
        constraints=f"at most {MAX_DEVICES['imu_names']}",
    ),
    ParamSpec(
        "star_tracker_names", [],
        "Names of the star trackers (each its topic); each N has star_trackers.N.rate and "
        "optionally .orientation, .cross_boresight_noise, .about_boresight_noise, .max_rate, "
        ".sun_exclusion_angle, .seed.",
        constraints=f"at most {MAX_DEVICES['star_tracker_names']}",
    ),
    ParamSpec(
        "magnetometer_names", [],
        "Names of the magnetometers (each its topic and frame id); each N has "
        "magnetometers.N.rate and optionally .orientation, .noise, .constant_bias, "
        ".bias_sigma, .bias_correlation_time, .scale_factor, .misalignment, .range, "
        ".resolution, .torquer_coupling, .seed.",
        constraints=f"at most {MAX_DEVICES['magnetometer_names']}",
    ),
    ParamSpec(
        "magnetorquer_names", [],
        "Names of the magnetorquers (needs magnetic_field.model dipole or igrf); each N has "
        "magnetorquers.N.axis and .max_dipole.",
        constraints=f"at most {MAX_DEVICES['magnetorquer_names']}",
    ),
    ParamSpec(
        "sun_sensor_names", [],
        "Names of the sun sensors (each its topic and frame id); each N has "
        "sun_sensors.N.rate and optionally .type, .orientation, .field_of_view, .scale, "
        ".noise, .seed.",
        constraints=f"at most {MAX_DEVICES['sun_sensor_names']}, of which at most "
        f"{MAX_FINE_SUN_SENSORS} fine",
    ),
    ParamSpec(
        "sun_direction", [0.0, 0.0, 0.0],
        "Direction of the Sun, inertial frame (normalised on use); zero means no Sun.", "",
        f"3 finite values, zero or each within ±{MAX_DIRECTION_COMPONENT:g} with a norm of "
        f"at least {1 / MAX_DIRECTION_COMPONENT:g}",
    ),
    ParamSpec("publish_tf", True, "Publish /tf (inertial -> body) and /tf_static (devices)."),
    # buses (issue 13): off by default
    ParamSpec("ccsds_udp.enabled", False,
              "Serve CCSDS Space Packets over UDP (cFS conventions): telecommands in, "
              "telemetry out."),
    ParamSpec("ccsds_udp.listen_address", "127.0.0.1",
              "IPv4 address the telecommand socket binds to.", "",
              "a unicast IPv4 address, or 0.0.0.0 (every local address)"),
    ParamSpec("ccsds_udp.listen_port", 47000, "UDP port of the telecommands in; 0: the OS "
              "picks one (logged and in the diagnostics).", "", "0 to 65535"),
    ParamSpec("ccsds_udp.telemetry_address", "127.0.0.1",
              "IPv4 address telemetry is sent to (only there).", "",
              "a unicast IPv4 address (not multicast, broadcast, reserved or 0.0.0.0)"),
    ParamSpec("ccsds_udp.telemetry_port", 47001, "UDP port telemetry is sent to.", "",
              "1 to 65535; not listen_port on the listen address or a loopback address"),
    ParamSpec("ccsds_udp.header", "cfe7", "cFE header layout: cfe7 (16-byte telemetry "
              "header, 4 spare bytes after the time) or cfe6 (12 bytes).", "", "cfe7 or cfe6"),
    ParamSpec("ccsds_udp.byte_order", "little", "Byte order of the packet payloads (the "
              "CCSDS headers are always big-endian).", "", "little or big"),
    ParamSpec("uart_devices", [],
              "Devices with a UART over a pseudo-terminal: IMU, star tracker, magnetometer "
              "or sun sensor names, 'wheels' or 'magnetorquers'; each N has optionally "
              "uart.N.path and uart.N.baud."),
    ParamSpec("uart.byte_order", "little", "Byte order of the UART frame payloads (the "
              "CRC is always big-endian).", "", "little or big"),
)

SPECS: dict[str, ParamSpec] = {p.name: p for p in PARAMETERS}
DERIVED_DEFAULTS = ("publish_rate", "max_angular_velocity")  # see default_of


def point_specs(name: str) -> tuple[ParamSpec, ParamSpec]:
    """The two parameters of application point ``name``: position and orientation."""
    default = DEFAULT_POINTS.get(name, {})
    return (
        ParamSpec(
            f"{POINTS_PREFIX}.{name}.position", default.get("position"),
            f"Position of application point {name!r} from the centre of mass, body frame.",
            "m", f"each within ±{MAX_LENGTH_M:g}", (-MAX_LENGTH_M, MAX_LENGTH_M),
        ),
        ParamSpec(
            f"{POINTS_PREFIX}.{name}.orientation", default.get("orientation", [0.0, 0.0, 0.0, 1.0]),
            f"Mount orientation of {name!r}, point frame -> body, x, y, z, w; forces and "
            "torques sent with this frame_id are in the point frame.",
        ),
    )


_GYRO_WHITE, _ACCEL_WHITE = "angle_random_walk", "velocity_random_walk"
_GYRO_RW, _ACCEL_RW = "rate_random_walk", "acceleration_random_walk"


def wheel_specs(name: str) -> tuple[ParamSpec, ...]:
    """The parameters of reaction wheel ``name`` (axis and spin inertia required)."""
    p = f"{WHEELS_PREFIX}.{name}"
    return (
        ParamSpec(f"{p}.axis", None, f"Spin axis of wheel {name!r}, body frame (normalised "
                  "on use; zero refused).", "", f"3 finite values, not all zero, each within "
                  f"±{MAX_DIRECTION_COMPONENT:g}, norm at least {1 / MAX_DIRECTION_COMPONENT:g}"),
        ParamSpec(f"{p}.spin_inertia", None, f"Spin inertia J of wheel {name!r} about its "
                  "axis (inertia is the spacecraft with its wheels locked).", "kg m^2",
                  f"{MIN_SPIN_INERTIA:g} ... {MAX_SPIN_INERTIA:g}",
                  (MIN_SPIN_INERTIA, MAX_SPIN_INERTIA)),
        ParamSpec(f"{p}.max_torque", 0.0, f"Motor torque limit of {name!r} (commands are "
                  "clipped, counted); 0 means no limit.", "N m", f"0 ... {MAX_WHEEL_TORQUE:g}",
                  (0.0, MAX_WHEEL_TORQUE)),
        ParamSpec(f"{p}.max_speed", 0.0, f"Speed limit of {name!r}: at it, motor torque that "
                  "would spin it faster is cut to zero (counted); 0 means no limit.", "rad/s",
                  f"0 ... {MAX_WHEEL_SPEED:g}", (0.0, MAX_WHEEL_SPEED)),
        ParamSpec(f"{p}.viscous_friction", 0.0, f"Viscous friction of {name!r}.",
                  "N m s/rad", f"0 ... {MAX_FRICTION:g}, and at most spin_inertia x "
                  "physics_rate (its time constant J / c at least one step)",
                  (0.0, MAX_FRICTION)),
        ParamSpec(f"{p}.coulomb_friction", 0.0, f"Coulomb friction of {name!r}.", "N m",
                  f"0 ... {MAX_FRICTION:g}", (0.0, MAX_FRICTION)),
        ParamSpec(f"{p}.initial_speed", 0.0, f"Initial speed of {name!r} relative to the "
                  "body.", "rad/s", f"within max_speed and ±{MAX_WHEEL_SPEED:g}",
                  (-MAX_WHEEL_SPEED, MAX_WHEEL_SPEED)),
    )


def _channel_specs(p: str, what: str, white: str, walk: str, unit: str,
                   bounds: tuple[float, ...]) -> tuple[ParamSpec, ...]:
    b_white, b_walk, b_sigma, b_bias, b_range, b_res = bounds
    return (
        ParamSpec(f"{p}.{white}", 0.0, f"{what}: white noise density (Allan -1/2 slope).",
                  f"{unit}*sqrt(s)", f"0 ... {b_white:g}", (0.0, b_white)),
        ParamSpec(f"{p}.{walk}", 0.0, f"{what}: bias random walk (Allan +1/2 slope).",
                  f"{unit}/sqrt(s)", f"0 ... {b_walk:g}", (0.0, b_walk)),
        ParamSpec(f"{p}.bias_sigma", 0.0, f"{what}: Gauss-Markov bias standard deviation.",
                  unit, f"0 ... {b_sigma:g}", (0.0, b_sigma)),
        ParamSpec(f"{p}.bias_correlation_time", 0.0, f"{what}: Gauss-Markov correlation "
                  "time.", "s", f"0 ... {MAX_CORRELATION_TIME_S:g}; > 0 when bias_sigma > 0",
                  (0.0, MAX_CORRELATION_TIME_S)),
        ParamSpec(f"{p}.constant_bias", [0.0, 0.0, 0.0], f"{what}: constant bias, mount axes.",
                  unit, f"each within ±{b_bias:g}", (-b_bias, b_bias)),
        ParamSpec(f"{p}.scale_factor", [0.0, 0.0, 0.0], f"{what}: scale-factor errors "
                  "(0 = exact).", "ratio", "each within (-1, 1)"),
        ParamSpec(f"{p}.misalignment", [0.0, 0.0, 0.0], f"{what}: misalignment, 3 small "
                  "angles.", "rad", f"each within ±{MAX_MISALIGNMENT_RAD:g}",
                  (-MAX_MISALIGNMENT_RAD, MAX_MISALIGNMENT_RAD)),
        ParamSpec(f"{p}.range", 0.0, f"{what}: saturation per axis; 0 means none.", unit,
                  f"0 ... {b_range:g}", (0.0, b_range)),
        ParamSpec(f"{p}.resolution", 0.0, f"{what}: quantisation step; 0 means none.", unit,
                  f"0, or {MIN_RESOLUTION:g} ... {b_res:g}", (0.0, b_res)),
    )


def _rate_spec(p: str, what: str) -> ParamSpec:
    """``{p}.rate``: the required sample rate [Hz] of device ``what`` (e.g. "IMU 'imu0'")."""
    return ParamSpec(f"{p}.rate", None, f"Sample rate of {what}.", "Hz",
                     "physics_rate / rate a whole number")


def _orientation_spec(p: str, name: str, frame: str, note: str) -> ParamSpec:
    """``{p}.orientation``: the mount quaternion ``frame`` → body (x, y, z, w) of ``name``."""
    return ParamSpec(f"{p}.orientation", [0.0, 0.0, 0.0, 1.0], f"Mount of {name!r}, {frame} -> "
                     f"body, x, y, z, w; {note}")


def _seed_spec(p: str, name: str, kind: str) -> ParamSpec:
    """``{p}.seed``: the seed of ``name``'s noise stream, unique among the ``kind``."""
    return ParamSpec(f"{p}.seed", 0, f"Seed of {name!r}'s noise stream.", "",
                     f"integer >= 0, unique among the {kind}")


def imu_specs(name: str) -> tuple[ParamSpec, ...]:
    """The parameters of IMU ``name`` (rate required)."""
    p = f"{IMUS_PREFIX}.{name}"
    return (
        _rate_spec(p, f"IMU {name!r}"),
        _orientation_spec(p, name, "mount", "its readings are in the mount axes."),
        ParamSpec(f"{p}.position", [0.0, 0.0, 0.0], f"Position of {name!r} from the centre "
                  "of mass, body frame.", "m", f"each within ±{MAX_LENGTH_M:g}; with the "
                  f"envelopes, a specific force of at most {MAX_SPECIFIC_FORCE:g} m/s^2",
                  (-MAX_LENGTH_M, MAX_LENGTH_M)),
        _seed_spec(p, name, "IMUs"),
        *_channel_specs(f"{p}.gyro", f"gyro of {name!r}", _GYRO_WHITE, _GYRO_RW, "rad/s",
                        GYRO_BOUNDS),
        *_channel_specs(f"{p}.accel", f"accelerometer of {name!r}", _ACCEL_WHITE, _ACCEL_RW,
                        "m/s^2", ACCEL_BOUNDS),
    )


def star_tracker_specs(name: str) -> tuple[ParamSpec, ...]:
    """The parameters of star tracker ``name`` (rate required)."""
    p = f"{TRACKERS_PREFIX}.{name}"
    return (
        _rate_spec(p, f"star tracker {name!r}"),
        _orientation_spec(p, name, "sensor", "the boresight is the sensor's +z."),
        ParamSpec(f"{p}.cross_boresight_noise", 0.0, f"Noise of {name!r} about the sensor x "
                  "and y axes, 1 sigma.", "rad", f"0 ... {MAX_ANGLE_NOISE_RAD:g}",
                  (0.0, MAX_ANGLE_NOISE_RAD)),
        ParamSpec(f"{p}.about_boresight_noise", 0.0, f"Noise of {name!r} about its "
                  "boresight, 1 sigma.", "rad", f"0 ... {MAX_ANGLE_NOISE_RAD:g}",
                  (0.0, MAX_ANGLE_NOISE_RAD)),
        ParamSpec(f"{p}.max_rate", 0.0, f"Above this |omega_B| {name!r} has no solution; 0 "
                  "means no limit.", "rad/s", f"0 ... {MAX_TRACKER_RATE_LIMIT:g}",
                  (0.0, MAX_TRACKER_RATE_LIMIT)),
        ParamSpec(f"{p}.sun_exclusion_angle", 0.0, f"{name!r} has no solution with the Sun "
                  "within this angle of its boresight (see sun_direction).", "rad", "0 ... pi",
                  (0.0, math.pi)),
        ParamSpec(f"{p}.earth_exclusion_angle", 0.0, f"{name!r} has no solution with its "
                  "boresight within this angle of the Earth's limb (or inside the disc); "
                  "0 means off.", "rad", "0 ... pi; > 0 needs an orbit", (0.0, math.pi)),
        _seed_spec(p, name, "star trackers"),
    )


def magnetometer_specs(name: str) -> tuple[ParamSpec, ...]:
    """The parameters of magnetometer ``name`` (rate required)."""
    p = f"{MAGNETOMETERS_PREFIX}.{name}"
    b_noise, b_sigma, b_bias, b_range, b_res = MAG_BOUNDS
    # the channel's bias, scale, misalignment, range and resolution (not its two densities)
    channel = _channel_specs(p, f"magnetometer {name!r}", "-", "-", "T",
                             (0.0, 0.0, b_sigma, b_bias, b_range, b_res))[2:]
    return (
        _rate_spec(p, f"magnetometer {name!r}"),
        _orientation_spec(p, name, "sensor", "its readings are in the sensor axes."),
        ParamSpec(f"{p}.noise", 0.0, f"magnetometer {name!r}: white noise per axis and "
                  "sample, 1 sigma.", "T", f"0 ... {b_noise:g}", (0.0, b_noise)),
        *channel,
        ParamSpec(f"{p}.torquer_coupling", [], f"magnetometer {name!r}: the field the "
                  "magnetorquers put on it per unit dipole, sensor axes, 3 x "
                  "len(magnetorquer_names) row-major (row i: axis i of the sensor, one column "
                  "per magnetorquer); [] means zeros.", "T/(A m^2)",
                  f"[] or 3 x len(magnetorquer_names) values, each within "
                  f"±{MAX_TORQUER_COUPLING:g}", (-MAX_TORQUER_COUPLING, MAX_TORQUER_COUPLING),
                  list_type="double"),
        _seed_spec(p, name, "magnetometers"),
    )


def magnetorquer_specs(name: str) -> tuple[ParamSpec, ...]:
    """The parameters of magnetorquer ``name`` (both required)."""
    p = f"{MAGNETORQUERS_PREFIX}.{name}"
    return (
        ParamSpec(f"{p}.axis", None, f"Dipole axis of magnetorquer {name!r}, body frame "
                  "(normalised on use; zero refused).", "", f"3 finite values, not all zero, "
                  f"each within ±{MAX_DIRECTION_COMPONENT:g}, norm at least "
                  f"{1 / MAX_DIRECTION_COMPONENT:g}"),
        ParamSpec(f"{p}.max_dipole", None, f"Largest dipole of {name!r}: commands beyond it "
                  "are clipped (counted).", "A m^2", f"> 0 and <= {MAX_DIPOLE:g}",
                  (0.0, MAX_DIPOLE)),
    )


def sun_sensor_specs(name: str) -> tuple[ParamSpec, ...]:
    """The parameters of sun sensor ``name`` (rate required)."""
    p = f"{SUN_SENSORS_PREFIX}.{name}"
    return (
        ParamSpec(f"{p}.type", "coarse", f"Kind of sun sensor {name!r}: coarse (a photocell, "
                  "scale cos(theta) x the illuminated fraction) or fine (the Sun's unit vector "
                  "in sensor axes).", constraints="one of: " + ", ".join(SUN_SENSOR_TYPES)),
        _rate_spec(p, f"sun sensor {name!r}"),
        _orientation_spec(p, name, "sensor",
                          "the cell's normal or the boresight is the sensor's +z."),
        ParamSpec(f"{p}.field_of_view", math.pi / 2.0, f"Field of view of {name!r}, the "
                  "half-angle about +z; outside it a coarse cell reads 0 (+ noise), a fine "
                  "sensor has no solution.", "rad", "> 0 and <= pi", (0.0, math.pi)),
        ParamSpec(f"{p}.scale", 1.0, f"coarse {name!r}: the output at normal incidence in "
                  "full Sun (its unit is the output's).", "", f"0 ... {MAX_SUN_SCALE:g}",
                  (0.0, MAX_SUN_SCALE)),
        ParamSpec(f"{p}.noise", 0.0, f"Noise of {name!r}, 1 sigma: coarse, of the output "
                  "(the unit of scale); fine, an angle about each of the two axes normal to "
                  "the Sun [rad].", "", f"0 ... {MAX_SUN_SCALE:g}; fine: at most "
                  f"{MAX_ANGLE_NOISE_RAD:g} rad", (0.0, MAX_SUN_SCALE)),
        _seed_spec(p, name, "sun sensors"),
    )


def uart_specs(name: str) -> tuple[ParamSpec, ...]:
    """The parameters of device ``name``'s UART (``uart_devices``)."""
    p = f"{UART_PREFIX}.{name}"
    return (
        ParamSpec(f"{p}.path", "", f"Symlink the node creates to {name!r}'s pty (removed at "
                  f"exit); empty: $XDG_RUNTIME_DIR/sdf_rotation_ros/<node name>/{name} if that "
                  f"is private, else /tmp/sdf_rotation_ros-<uid>/<node name>/{name}."),
        ParamSpec(f"{p}.baud", 115200, f"Line rate of {name!r}'s UART, 8N1 (baud / 10 bytes "
                  "per second, enforced: a frame that does not fit is an overrun).", "bit/s",
                  "integer, 1200 to 4000000"),
    )


NAMED_DEVICES = (("application_point_names", point_specs), ("wheel_names", wheel_specs),
                 ("imu_names", imu_specs), ("star_tracker_names", star_tracker_specs),
                 ("magnetometer_names", magnetometer_specs),
                 ("magnetorquer_names", magnetorquer_specs),
                 ("sun_sensor_names", sun_sensor_specs), ("uart_devices", uart_specs))
# a device's parameter prefix -> its spec function (the ranges and units of the table)
_SPECS_OF_PREFIX = {POINTS_PREFIX: point_specs, WHEELS_PREFIX: wheel_specs,
                    IMUS_PREFIX: imu_specs, TRACKERS_PREFIX: star_tracker_specs,
                    MAGNETOMETERS_PREFIX: magnetometer_specs,
                    MAGNETORQUERS_PREFIX: magnetorquer_specs,
                    SUN_SENSORS_PREFIX: sun_sensor_specs}


def named_specs(values: Mapping[str, Any]) -> list[ParamSpec]:
    """The per-name parameters of every application point, wheel, IMU and star tracker
    listed in ``values`` (what the node declares after the table's); a list that is not a
    list of strings contributes nothing (:func:`build_config` refuses it)."""
    out: list[ParamSpec] = []
    for list_name, specs_of in NAMED_DEVICES:
        names = values.get(list_name)
        if not isinstance(names, (list, tuple)):
            continue
        for name in dict.fromkeys(n for n in names if isinstance(n, str)):
            out.extend(specs_of(name))
    return out


FAULTS_PREFIX = "faults"


def fault_specs(device: str) -> tuple[ParamSpec, ParamSpec]:
    """``faults.<device>.mode`` and ``.value`` (issue 23, ``faults.py``): the fault of
    ``device`` (a name of :func:`sdf_rotation_ros.faults.device_order`), settable at run
    time."""
    p = f"{FAULTS_PREFIX}.{device}"
    return (
        ParamSpec(f"{p}.mode", "none", f"Fault mode of {device!r}, from the first physics step "
                  "at or after the change (at start-up: from the first step); none clears. "
                  "Sensors and IMU channels: off, stuck, bias, noise, intermittent, delayed, "
                  "garbage; "
                  "wheels: off, stuck, seized, derated; magnetorquers: off, stuck, reversed; "
                  "application points: off, stuck; bus links: drop, delay, corrupt. An "
                  "unquoted off (YAML's false) is off; true is refused.", "",
                  "one of the device class's modes; checked with .value (faults.check)",
                  read_only=False, dynamic_typing=True),
        ParamSpec(f"{p}.value", [], f"The numbers of {device!r}'s fault mode: bias 3 (sensor "
                  "axes; a coarse sun sensor 1; a star tracker a rotation vector [rad]); "
                  "noise the factor on every noise sigma; intermittent, drop, corrupt a "
                  "probability; delayed, delay a time [s]; "
                  "seized the time [s] the wheel takes to stop; derated the new max_torque "
                  "[N m]; [] for the other modes. Set one at a time, a mode or value of the "
                  "wrong length for the other waits for it (the fault in force unchanged).",
                  "",
                  "length and range per mode; finite", read_only=False, list_type="double"),
    )


def fault_device_names(values: Mapping[str, Any]) -> list[str]:
    """The fault devices of the configuration ``values`` lists, in
    :func:`sdf_rotation_ros.faults.device_order` (computed from the name lists, so that the
    node can declare their parameters before the configuration is built)."""
    def names(key: str) -> list[str]:
        v = values.get(key)
        if not isinstance(v, (list, tuple)):
            return []
        return list(dict.fromkeys(n for n in v if isinstance(n, str)))

    out = [f"{n}.{ch}" for n in names("imu_names") for ch in ("gyro", "accel")]
    for key in ("star_tracker_names", "magnetometer_names", "sun_sensor_names", "wheel_names",
                "magnetorquer_names", "application_point_names"):
        out += names(key)
    if values.get("ccsds_udp.enabled") is True:
        out.append("ccsds_udp")
    out += [f"{UART_PREFIX}.{n}" for n in names("uart_devices")]
    return list(dict.fromkeys(out))


def fault_param_specs(values: Mapping[str, Any]) -> list[ParamSpec]:
    """The fault parameters the node declares for the devices ``values`` lists (after
    :func:`named_specs`)."""
    return [s for d in fault_device_names(values) for s in fault_specs(d)]


@dataclass(frozen=True)
class SimConfig:
    """Validated configuration; ``q0_NB`` is scalar first (w, x, y, z)."""

    inertia: Inertia
    q0_NB: quat.Quat
    omega0_B: tuple[float, float, float]
    integrator: str
    physics_rate: float
    publish_rate: float
    step_ns: int
    steps_per_publish: int
    inertial_frame_id: str
    body_frame_id: str
    points: dict[str, ApplicationPoint]
    wrench_topics: tuple[str, ...]
    command_timeout_ns: int
    max_catch_up_ns: int
    max_force: float
    max_torque: float
    max_angular_velocity: float
    clock_mode: str
    real_time_factor: float
    start_time_ns: int
    start_paused: bool
    command_timing: str
    clock_steps: int  # master mode: physics steps from one /clock to the next
    # devices (issue 12); the defaults are a plain rigid body
    orbit: CircularOrbit | None = None
    disturbance_torques: tuple[str, ...] = ()
    mass: float = 0.0
    wheels: tuple[WheelSpec, ...] = ()
    imus: tuple[ImuSpec, ...] = ()
    star_trackers: tuple[StarTrackerSpec, ...] = ()
    sun_direction_N: tuple[float, float, float] = (0.0, 0.0, 0.0)  # unit, or zero: no Sun
    publish_tf: bool = True
    # physics steps per sample of each IMU and star tracker, in their order
    imu_steps: tuple[int, ...] = ()
    star_tracker_steps: tuple[int, ...] = ()
    # buses (issue 13): None / () when off
    ccsds_udp: CcsdsUdpSpec | None = None
    uarts: tuple[UartSpec, ...] = ()
    # the environment and its devices (issue 22)
    epoch: str = DEFAULT_EPOCH  # ISO 8601 UTC, as given
    magnetic_field_model: str = "none"
    sun_model: str = "fixed"
    tle: tuple[str, str] | tuple[()] = ()  # line 1, line 2; () without a TLE
    magnetometers: tuple[MagnetometerSpec, ...] = ()
    magnetometer_steps: tuple[int, ...] = ()  # physics steps per sample, in their order
    magnetorquers: tuple[MagnetorquerSpec, ...] = ()
    sun_sensors: tuple[SunSensorSpec, ...] = ()
    sun_sensor_steps: tuple[int, ...] = ()
    # the orbit of orbit.tle (SGP4), None without one; ``orbit`` stays the circular one
    tle_orbit: TleOrbit | None = dc_field(default=None, compare=False)

    @property
    def has_orbit(self) -> bool:
        """A circular orbit or a TLE: the spacecraft has a position."""
        return self.orbit is not None or bool(self.tle)

    @property
    def any_orbit(self) -> CircularOrbit | TleOrbit | None:
        """The orbit, whichever kind: the circular one or the TLE's (both give
        ``positions_N(t)``, ``position_N``, ``q_NL``, ``mean_motion``, ``period``)."""
        return self.orbit if self.orbit is not None else self.tle_orbit

    @property
    def magnetorquer_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.magnetorquers)

    @property
    def wheel_names(self) -> tuple[str, ...]:
        return tuple(w.name for w in self.wheels)

    @property
    def has_dynamics_devices(self) -> bool:
        """Wheels, a torque source or magnetorquers: the gyrostat path, not the rigid
        body's fast path."""
        return bool(self.wheels or self.disturbance_torques or self.magnetorquers)


def _numbers(values: Mapping[str, Any], name: str, n: int) -> list[float]:
    v = values.get(name)
    if v is None:
        raise ConfigError(f"parameter '{name}' is required ({n} numbers)")
    return list(finite_numbers(v, n, f"parameter '{name}'", ConfigError))


def num(v: float) -> str:
    """``v`` with every digit it has (``100.0000001``, not ``100``), for error messages: a
    value refused as "above 100" must not read as 100."""
    return repr(float(v))


def check_number(name: str, v: Any) -> float:
    """``v`` as the value of number parameter ``name``, within its range."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) <= 2**1023:
        v = float(v)  # a larger int (a YAML literal) has no float: refused below
    if not isinstance(v, float) or not math.isfinite(v):
        raise ConfigError(f"parameter '{name}' must be a finite number, got {shown(v)}")
    lo, hi = SPECS[name].range or (-math.inf, math.inf)
    if not lo <= v <= hi:
        raise ConfigError(f"parameter '{name}' = {num(v)} is outside [{lo:g}, {hi:g}]")
    return v


def _names(values: Mapping[str, Any], name: str) -> list[str]:
    v = values.get(name)
    if v is None:  # ROS gives an empty list (`names: []`, `-p names:=[]`) as "not set"
        v = []
    if not isinstance(v, (list, tuple)) or not all(isinstance(s, str) for s in v):
        raise ConfigError(f"parameter '{name}' must be a list of strings, got {shown(v)}")
    twice = sorted({s for s in v if v.count(s) > 1})
    if twice:
        raise ConfigError(f"parameter '{name}' lists a name twice: {shown(twice)}")
    return list(v)


def _whole(ratio: float, what: str, most: int = 10**12) -> int:
    """``ratio`` as a whole number in 1 … ``most``; a ratio of tiny numbers can be huge or
    inf (physics_rate / 5e-324), which ``round`` cannot take."""
    if not 0.5 <= ratio <= most + 0.5:  # also NaN
        raise ConfigError(f"{what} must be a whole number from 1 to {most}, got {ratio!r}")
    n = round(ratio)
    if abs(ratio - n) > 1e-6:
        raise ConfigError(f"{what} must be a whole number >= 1, got {ratio!r}")
    return n


def _choice(values: Mapping[str, Any], name: str, known: tuple[str, ...]) -> str:
    v = values.get(name)
    if not isinstance(v, str) or v not in known:
        raise ConfigError(
            f"parameter '{name}' must be one of {', '.join(known)}, got {shown(v)}")
    return v


def _check_wall_rates(values: Mapping[str, Any], physics_rate: float, publish_rate: float
                      ) -> None:
    """Refuse rates the node cannot meet per second of wall-clock time (see the limits)."""
    clock_mode = _choice(values, "clock_mode", CLOCK_MODES)
    factor, per = 1.0, ""
    if clock_mode == "master":
        factor = check_number("real_time_factor", values.get("real_time_factor"))
        per = f" x real_time_factor {num(factor)}"
    if publish_rate * factor > MAX_WALL_PUBLISH_HZ:
        raise ConfigError(
            f"parameter 'publish_rate' = {num(publish_rate)} Hz{per} is more than the "
            f"{MAX_WALL_PUBLISH_HZ:g} publications per wall-clock second the node can meet"
        )
    if physics_rate * factor > MAX_WALL_PHYSICS_HZ:
        raise ConfigError(
            f"parameter 'physics_rate' = {num(physics_rate)} Hz{per} is more than the "
            f"{MAX_WALL_PHYSICS_HZ:g} steps per wall-clock second the node can meet "
            "(an RK4 step costs 5-12 us here)"
        )


def _check_real_time_factor(factor: float, publish_rate: float) -> None:
    """Refuse a factor > 0 so small that the master's wall-clock period per publication
    (``1 / (publish_rate * factor)`` s, its tick timer) is beyond any use or rclpy's int64
    ns."""
    if factor != 0.0 and publish_rate * factor * MAX_WALL_PUBLISH_PERIOD_S < 1.0:
        raise ConfigError(
            f"parameter 'real_time_factor' = {num(factor)} is too small: one publication "
            f"(publish_rate {num(publish_rate)} Hz) would take more than "
            f"{MAX_WALL_PUBLISH_PERIOD_S:g} s of wall-clock time; use 0 (as fast as possible) "
            f"or at least {1.0 / (publish_rate * MAX_WALL_PUBLISH_PERIOD_S):.3g}")


def default_of(name: str, values: Mapping[str, Any]) -> Any:
    """The built-in default of parameter ``name`` given the values of the others: those of
    ``publish_rate`` and ``max_angular_velocity`` follow ``physics_rate`` (so that a file
    that sets only ``physics_rate`` is valid), the others are the table's."""
    rate = values.get("physics_rate")
    ok = isinstance(rate, (int, float)) and not isinstance(rate, bool) and 1.0 <= rate <= 1e5
    if name == "publish_rate" and ok:
        # physics_rate / n for the smallest whole n giving at most 100 Hz: a whole ratio
        return rate / max(1, math.ceil(rate / DEFAULT_PUBLISH_HZ - 1e-9))
    if name == "max_angular_velocity" and ok:
        return min(DEFAULT_MAX_ANGULAR_VELOCITY, 0.5 * rate)
    return SPECS[name].default


def validate_integrator(name: Any) -> str:
    """``name`` if it is a known integrator; :class:`ConfigError` otherwise."""
    return _choice({"integrator": name}, "integrator", tuple(sorted(INTEGRATORS)))


def build_config(values: Mapping[str, Any]) -> SimConfig:
    """Validate flat parameter values (dotted names) into a :class:`SimConfig`."""
    try:
        inertia = Inertia.from_values(_numbers(values, "inertia", 9))
    except InertiaError as exc:
        raise ConfigError(f"parameter 'inertia': {exc}") from None
    try:
        q0 = quat.normalize(quat.from_xyzw(_numbers(values, "initial_orientation", 4)))
    except quat.QuaternionError as exc:
        raise ConfigError(f"parameter 'initial_orientation' (x, y, z, w): {exc}") from None
    w0 = _numbers(values, "initial_angular_velocity", 3)
    physics_rate = check_number("physics_rate", values.get("physics_rate"))
    publish_rate = check_number("publish_rate", _or_default(values, "publish_rate"))
    step_ns = _whole(1e9 / physics_rate, f"parameter 'physics_rate' = {num(physics_rate)}: "
                     "1e9 / physics_rate (the step in nanoseconds)")
    if publish_rate > physics_rate:
        raise ConfigError(
            f"publish_rate ({num(publish_rate)} Hz) must not exceed physics_rate "
            f"({num(physics_rate)} Hz)"
        )
    steps_per_publish = _whole(physics_rate / publish_rate, f"parameter 'publish_rate' = "
                               f"{num(publish_rate)}: physics_rate / publish_rate")
    frames = {}
    for key in ("inertial_frame_id", "body_frame_id"):
        v = values.get(key)
        if not isinstance(v, str) or not v:
            raise ConfigError(f"parameter '{key}' must be a non-empty string, got {shown(v)}")
        frames[key] = v
    if frames["inertial_frame_id"] == frames["body_frame_id"]:
        raise ConfigError(
            f"parameters 'inertial_frame_id' and 'body_frame_id' are both "
            f"{shown(frames['body_frame_id'])}: the pose (inertial) and the twist (body) need "
            "two frames"
        )
    points = {}
    point_names = _names(values, "application_point_names")
    _check_count("application_point_names", point_names)
    for name in point_names:
        if not name or name in frames.values():
            raise ConfigError(f"application point name {shown(name)} is empty or a frame id "
                              "(body_frame_id or inertial_frame_id)")
        pos_spec, ori_spec = point_specs(name)
        pos = _vector(values, pos_spec.name, 3)
        ori = _numbers(values, ori_spec.name, 4)
        try:
            points[name] = ApplicationPoint(name, tuple(pos), quat.from_xyzw(ori))
        except WrenchError as exc:
            raise ConfigError(f"parameter '{ori_spec.name}' (x, y, z, w): {exc}") from None
    timeout = check_number("command_timeout", values.get("command_timeout"))
    if 0.0 < timeout * 1e9 < step_ns:
        raise ConfigError(
            f"parameter 'command_timeout' = {num(timeout)} s is shorter than one physics step "
            f"({step_ns / 1e9:g} s): commands are resolved to a step, so it would act as 0 "
            "(hold forever); use 0 to hold forever, or at least one step"
        )
    catch_up = check_number("max_catch_up", values.get("max_catch_up"))
    topics = _names(values, "wrench_topics")
    if not topics or not all(topics):
        raise ConfigError(
            f"parameter 'wrench_topics' needs at least one non-empty name, got {shown(topics)}")
    max_w = check_number("max_angular_velocity", _or_default(values, "max_angular_velocity"))
    if max_w > 0.5 * physics_rate:  # as documented; max_w * step_ns could round above 0.5
        raise ConfigError(
            f"parameter 'max_angular_velocity' = {num(max_w)} rad/s is above 0.5 * "
            f"physics_rate = {num(0.5 * physics_rate)} rad/s: a step would turn the body by "
            "more than 0.5 rad"
        )
    if math.hypot(*w0) > max_w:
        raise ConfigError(
            f"parameter 'initial_angular_velocity' has |omega| above max_angular_velocity "
            f"({num(max_w)} rad/s)"
        )
    clock_rate = check_number("clock_rate", values.get("clock_rate"))
    clock_steps = (steps_per_publish if clock_rate == 0.0
                   else _whole(physics_rate / clock_rate, f"parameter 'clock_rate' = "
                                  f"{num(clock_rate)}: physics_rate / clock_rate"))
    _check_wall_rates(values, physics_rate, publish_rate)
    factor = check_number("real_time_factor", values.get("real_time_factor"))
    _check_real_time_factor(factor, publish_rate)
    start_paused = values.get("start_paused")
    if not isinstance(start_paused, bool):
        raise ConfigError(
            f"parameter 'start_paused' must be true or false, got {shown(start_paused)}")
    taken = {frames["inertial_frame_id"]: "inertial_frame_id",
             frames["body_frame_id"]: "body_frame_id",
             frames["body_frame_id"] + LVLH_SUFFIX: "the LVLH frame (body_frame_id + "
             f"'{LVLH_SUFFIX}') of the node's /tf",
             **{t: "a topic of the node" for t in RESERVED_TOPICS},
             **{t: "a wrench topic" for t in topics},
             **{p: "an application point" for p in points}}
    devices = _devices(values, physics_rate, inertia, taken, max_w)
    devices.update(_buses(values, devices))
    config = SimConfig(
        inertia=inertia,
        q0_NB=q0,
        omega0_B=(w0[0], w0[1], w0[2]),
        integrator=validate_integrator(values.get("integrator")),
        physics_rate=physics_rate,
        publish_rate=publish_rate,
        step_ns=step_ns,
        steps_per_publish=steps_per_publish,
        inertial_frame_id=frames["inertial_frame_id"],
        body_frame_id=frames["body_frame_id"],
        points=points,
        wrench_topics=tuple(topics),
        command_timeout_ns=seconds_to_ns(timeout),
        max_catch_up_ns=seconds_to_ns(catch_up),
        max_force=check_number("max_force", values.get("max_force")),
        max_torque=check_number("max_torque", values.get("max_torque")),
        max_angular_velocity=max_w,
        clock_mode=_choice(values, "clock_mode", CLOCK_MODES),
        real_time_factor=factor,
        start_time_ns=seconds_to_ns(check_number("start_time", values.get("start_time"))),
        start_paused=start_paused,
        command_timing=_choice(values, "command_timing", COMMAND_TIMINGS),
        clock_steps=clock_steps,
        **devices,
    )
    return config


@functools.cache
def _generic_range(prefix: str, rest: str) -> tuple[float, float] | None:
    specs_of = _SPECS_OF_PREFIX.get(prefix)
    if specs_of is None:
        return None
    for spec in specs_of("N"):
        if spec.name == f"{prefix}.N.{rest}":
            return spec.range
    return None


def named_range(name: str) -> tuple[float, float] | None:
    """The range of per-name parameter ``name`` (``imus.I.gyro.range``) in its
    :class:`ParamSpec` (the one table), or None; a vector's applies to each component."""
    prefix, _, tail = name.partition(".")
    _, _, rest = tail.partition(".")
    return _generic_range(prefix, rest)


def _named_number(values: Mapping[str, Any], name: str, lo: float = 0.0,
                  positive: bool = False, hi: float = math.inf) -> float:
    """A per-name number parameter: finite, ``>= lo`` (``> lo`` if ``positive``), ``<= hi``,
    and within its range in the table (:func:`named_range`)."""
    table = named_range(name)
    if table is not None:
        lo, hi = max(lo, table[0]), min(hi, table[1])
    v = values.get(name)
    if v is None:
        raise ConfigError(f"parameter '{name}' is required (a number)")
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) <= 2**1023:
        v = float(v)
    if not isinstance(v, float) or not math.isfinite(v):
        raise ConfigError(f"parameter '{name}' must be a finite number, got {shown(v)}")
    if (v <= lo if positive else v < lo) or v > hi:
        bound = f"> {lo:g}" if positive else f">= {lo:g}"
        top = f" and <= {hi:g}" if hi < math.inf else ""
        raise ConfigError(f"parameter '{name}' = {num(v)} must be {bound}{top}"
                          f"{_unit_of(name)}")
    return v


def _vector(values: Mapping[str, Any], name: str, n: int = 3) -> tuple[float, ...]:
    """A per-name vector parameter of ``n`` finite numbers, each within its range in the
    table (:func:`named_range`)."""
    out = tuple(_numbers(values, name, n))
    table = named_range(name)
    if table is not None and not all(table[0] <= c <= table[1] for c in out):
        unit = _unit_of(name)
        raise ConfigError(f"parameter '{name}' = {shown(list(out))}: each component must be "
                          f"within [{table[0]:g}, {table[1]:g}]{unit}")
    return out


def _unit_of(name: str) -> str:
    prefix, _, tail = name.partition(".")
    _, _, rest = tail.partition(".")
    specs_of = _SPECS_OF_PREFIX.get(prefix)
    for spec in specs_of("N") if specs_of else ():
        if spec.name == f"{prefix}.N.{rest}" and spec.unit and spec.unit != "ratio":
            return f" {spec.unit}"
    return ""


def _direction(values: Mapping[str, Any], name: str, zero_ok: bool) -> tuple[float, ...]:
    """A direction parameter (3 numbers, normalised on use): each component within
    ±:data:`MAX_DIRECTION_COMPONENT` and a norm of at least its inverse (or zero when
    ``zero_ok``), so that its squared norm neither overflows nor underflows."""
    v = tuple(_numbers(values, name, 3))
    big = max(abs(c) for c in v)
    if big > MAX_DIRECTION_COMPONENT:
        raise ConfigError(f"parameter '{name}' = {shown(list(v))} is out of bounds: a "
                          f"direction's components must be within ±{MAX_DIRECTION_COMPONENT:g} "
                          "(its squared norm would overflow); scale it to about unit norm")
    n = math.hypot(*v)
    if n == 0.0:
        if zero_ok:
            return v
        raise ConfigError(f"parameter '{name}' must not be zero")
    if n < 1.0 / MAX_DIRECTION_COMPONENT:
        raise ConfigError(f"parameter '{name}' = {shown(list(v))} is too small to normalise "
                          f"(norm {n:g}, below {1.0 / MAX_DIRECTION_COMPONENT:g}); scale it to "
                          "about unit norm")
    return v


def _seed(values: Mapping[str, Any], name: str) -> int:
    return _integer(values, name, 0, 2**63 - 1)


def _quat_param(values: Mapping[str, Any], name: str) -> quat.Quat:
    try:
        return quat.normalize(quat.from_xyzw(_numbers(values, name, 4)))
    except quat.QuaternionError as exc:
        raise ConfigError(f"parameter '{name}' (x, y, z, w): {exc}") from None


def _steps_per_sample(values: Mapping[str, Any], name: str, physics_rate: float) -> int:
    rate = _named_number(values, name, positive=True, hi=physics_rate)
    return _whole(physics_rate / rate, f"parameter '{name}' = {num(rate)}: physics_rate / "
                  "rate (a sample every whole number of physics steps)")


def _device_names(values: Mapping[str, Any], taken: dict[str, str]) -> dict[str, list[str]]:
    """The device name lists, each name a topic-name token unique among devices, points,
    frames and the node's own topics (``taken``: name → what it is)."""
    out = {}
    for list_name in ("wheel_names", "imu_names", "star_tracker_names", "magnetometer_names",
                      "magnetorquer_names", "sun_sensor_names"):
        names = _names(values, list_name)
        _check_count(list_name, names)
        for n in names:
            if not _DEVICE_NAME.match(n) or "__" in n:
                raise ConfigError(
                    f"parameter '{list_name}': {shown(n)} is not a valid name (a device's "
                    "name is its topic and frame id: a letter, then letters, digits or single "
                    "underscores)")
            if n in taken:
                raise ConfigError(f"parameter '{list_name}': the name {shown(n)} is already "
                                  f"{taken[n]}")
            taken[n] = f"a device in {list_name}"
        out[list_name] = names
    return out


def _check_count(list_name: str, names: Sequence[str]) -> None:
    most = MAX_DEVICES[list_name]
    if len(names) > most:
        raise ConfigError(f"parameter '{list_name}' lists {len(names)} names: at most {most} "
                          "(what the node serves at its rates; docs/guide/devices.md, "
                          "\"Device counts\")")


def _channel(values: Mapping[str, Any], p: str, white: str, walk: str | None) -> ChannelSpec:
    """A channel's error parameters under ``p``; ``walk`` None: no bias random walk."""
    num3 = {k: _vector(values, f"{p}.{k}", 3)
            for k in ("constant_bias", "scale_factor", "misalignment")}
    if any(abs(c) >= 1.0 for c in num3["scale_factor"]):
        raise ConfigError(f"parameter '{p}.scale_factor' = {list(num3['scale_factor'])}: "
                          "each must be within (-1, 1)")
    sigma = _named_number(values, f"{p}.bias_sigma")
    tc = _named_number(values, f"{p}.bias_correlation_time")
    if sigma > 0.0 and tc <= 0.0:
        raise ConfigError(f"parameter '{p}.bias_correlation_time' must be > 0 when "
                          f"'{p}.bias_sigma' is > 0")
    resolution = _named_number(values, f"{p}.resolution")
    if 0.0 < resolution < MIN_RESOLUTION:
        raise ConfigError(f"parameter '{p}.resolution' = {num(resolution)} is below "
                          f"{MIN_RESOLUTION:g} (0 means none): a reading / resolution would "
                          "overflow")
    return ChannelSpec(
        white=_named_number(values, f"{p}.{white}"),
        random_walk=_named_number(values, f"{p}.{walk}") if walk is not None else 0.0,
        bias_sigma=sigma, bias_correlation_time=tc, range=_named_number(values, f"{p}.range"),
        resolution=resolution, **num3)


def _check_specific_force(name: str, r_B: Sequence[float], values: Mapping[str, Any],
                          inertia: Inertia, mass: float, max_w: float) -> None:
    """Refuse an IMU position whose specific force ``F / m + omega_dot x r + omega x
    (omega x r)`` [m/s^2] could exceed :data:`MAX_SPECIFIC_FORCE` within the envelopes:
    ``|F| <= max_force``, ``|omega| <= max_angular_velocity``, and ``|omega_dot| <=
    (max_torque + max_angular_velocity^2 I_max) / I_min`` (Euler's equation)."""
    r = math.hypot(*r_B)
    moments = inertia.principal_moments
    f_max = check_number("max_force", values.get("max_force"))
    t_max = check_number("max_torque", values.get("max_torque"))
    alpha = (t_max + max_w * max_w * max(moments)) / min(moments)
    bound = (f_max / mass if mass > 0.0 else 0.0) + (alpha + max_w * max_w) * r
    if not bound <= MAX_SPECIFIC_FORCE:  # also inf, NaN
        raise ConfigError(
            f"parameter '{name}' = {shown(list(r_B))} m: the specific force it could read, "
            f"max_force / mass + (max_torque / I_min + ...) x |r|, is {bound:.3g} m/s^2, "
            f"above {MAX_SPECIFIC_FORCE:g} (an inertia or mass too small for the envelopes)")


def _devices(values: Mapping[str, Any], physics_rate: float, inertia: Inertia,
             taken: dict[str, str], max_w: float) -> dict[str, Any]:
    """The device fields of :class:`SimConfig` (issue 12), validated; a per-name parameter
    not given takes its declared default (as the node declares it)."""
    defaults = {s.name: s.default for s in named_specs(values) if s.default is not None}
    values = {**defaults, **{k: v for k, v in values.items() if v is not None}}
    radius = check_number("orbit.radius", values.get("orbit.radius"))
    orbit = None
    if radius > 0.0:
        mu = check_number("orbit.gravitational_parameter",
                          values.get("orbit.gravitational_parameter"))
        if mu <= 0.0:
            raise ConfigError("parameter 'orbit.gravitational_parameter' must be > 0")
        angles = [check_number(f"orbit.{k}", values.get(f"orbit.{k}"))
                  for k in ("inclination", "raan", "argument_of_latitude")]
        if radius < MIN_ORBIT_RADIUS_M:
            raise ConfigError(f"parameter 'orbit.radius' = {num(radius)} m is below "
                              f"{MIN_ORBIT_RADIUS_M:g} m (0 means no orbit)")
        try:
            orbit = CircularOrbit(radius, mu, *angles)
        except ValueError as exc:
            raise ConfigError(f"parameter 'orbit.radius': {exc}") from None
        if orbit.mean_motion > max_w:
            raise ConfigError(
                f"parameter 'orbit.radius' = {num(radius)} m: the mean motion sqrt(mu / R^3) "
                f"= {orbit.mean_motion:.6g} rad/s is above max_angular_velocity "
                f"({num(max_w)} rad/s)")
    torques = _names(values, "disturbance_torques")
    for t in torques:
        if t not in DISTURBANCE_TORQUES:
            raise ConfigError(f"parameter 'disturbance_torques': unknown torque source "
                              f"{shown(t)} (known: {', '.join(DISTURBANCE_TORQUES)})")
    if "gravity_gradient" in torques and orbit is None and not _tle(values):
        raise ConfigError("parameter 'disturbance_torques': gravity_gradient needs an orbit "
                          "(set orbit.radius > 0 or orbit.tle)")
    mass = check_number("mass", values.get("mass"))
    if 0.0 < mass < MIN_MASS_KG:
        raise ConfigError(f"parameter 'mass' = {num(mass)} kg is below {MIN_MASS_KG:g} kg "
                          "(0 means unknown): F / mass would overflow an accelerometer")
    sun = _direction(values, "sun_direction", zero_ok=True)
    sun_norm = math.hypot(*sun)
    sun_N = tuple(c / sun_norm for c in sun) if sun_norm > 0.0 else (0.0, 0.0, 0.0)
    publish_tf = values.get("publish_tf")
    if not isinstance(publish_tf, bool):
        raise ConfigError(f"parameter 'publish_tf' must be true or false, got "
                          f"{shown(publish_tf)}")
    names = _device_names(values, taken)
    wheels = []
    for n in names["wheel_names"]:
        p = f"{WHEELS_PREFIX}.{n}"
        axis = _direction(values, f"{p}.axis", zero_ok=False)
        j = _named_number(values, f"{p}.spin_inertia")
        max_t = _named_number(values, f"{p}.max_torque") or math.inf
        max_s = _named_number(values, f"{p}.max_speed") or math.inf
        speed = _named_number(values, f"{p}.initial_speed", lo=-math.inf)
        if abs(speed) > max_s:
            raise ConfigError(f"parameter '{p}.initial_speed' = {num(speed)} rad/s is beyond "
                              f"'{p}.max_speed' = {num(max_s)}")
        viscous = _named_number(values, f"{p}.viscous_friction")
        if viscous > j * physics_rate:
            raise ConfigError(
                f"parameter '{p}.viscous_friction' = {num(viscous)} N m s/rad is above "
                f"spin_inertia x physics_rate = {j * physics_rate:.6g}: the wheel's friction "
                "time constant J / c would be shorter than one physics step (RK4 unstable)")
        wheels.append(WheelSpec(
            n, axis, j, max_t, max_s, viscous,
            _named_number(values, f"{p}.coulomb_friction"), speed))
    if wheels:
        import numpy as np

        i_w = np.array(inertia.matrix, dtype=float)
        for w in wheels:
            i_w -= w.spin_inertia * np.outer(w.unit_axis_B, w.unit_axis_B)
        if np.linalg.eigvalsh(i_w).min() <= 0.0:
            raise ConfigError("parameter 'wheel_names': the wheels' spin inertias are too large "
                              "for 'inertia' (the spacecraft with its wheels locked): "
                              "inertia - sum J a a^T is not positive definite")
    imus, imu_steps = [], []
    for n in names["imu_names"]:
        p = f"{IMUS_PREFIX}.{n}"
        imu_steps.append(_steps_per_sample(values, f"{p}.rate", physics_rate))
        position = _vector(values, f"{p}.position", 3)
        _check_specific_force(f"{p}.position", position, values, inertia, mass, max_w)
        imus.append(ImuSpec(
            n, float(values[f"{p}.rate"]), _quat_param(values, f"{p}.orientation"),
            position, _seed(values, f"{p}.seed"),
            _channel(values, f"{p}.gyro", _GYRO_WHITE, _GYRO_RW),
            _channel(values, f"{p}.accel", _ACCEL_WHITE, _ACCEL_RW)))
    trackers, tracker_steps = [], []
    for n in names["star_tracker_names"]:
        p = f"{TRACKERS_PREFIX}.{n}"
        tracker_steps.append(_steps_per_sample(values, f"{p}.rate", physics_rate))
        trackers.append(StarTrackerSpec(
            n, float(values[f"{p}.rate"]), _quat_param(values, f"{p}.orientation"),
            _named_number(values, f"{p}.cross_boresight_noise"),
            _named_number(values, f"{p}.about_boresight_noise"),
            _named_number(values, f"{p}.max_rate"),
            _named_number(values, f"{p}.sun_exclusion_angle", hi=math.pi),
            _seed(values, f"{p}.seed"),
            _named_number(values, f"{p}.earth_exclusion_angle", hi=math.pi)))
    env = _environment(values, orbit)
    has_orbit = orbit is not None or bool(env["tle"])
    for t in trackers:
        if t.earth_exclusion_angle > 0.0 and not has_orbit:
            raise ConfigError(f"parameter '{TRACKERS_PREFIX}.{t.name}.earth_exclusion_angle' "
                              f"= {num(t.earth_exclusion_angle)} needs an orbit (the Earth's "
                              "direction): set orbit.radius > 0 or orbit.tle, or 0 (off)")
    torquers = _magnetorquers(values, names["magnetorquer_names"], env)
    mags, mag_steps = _magnetometers(values, names["magnetometer_names"], len(torquers),
                                     physics_rate)
    suns, sun_steps = _sun_sensors(values, names["sun_sensor_names"], physics_rate)
    for kind, specs, prefix in (("IMUs", imus, IMUS_PREFIX),
                                ("star trackers", trackers, TRACKERS_PREFIX),
                                ("magnetometers", mags, MAGNETOMETERS_PREFIX),
                                ("sun sensors", suns, SUN_SENSORS_PREFIX)):
        seen: dict[int, str] = {}
        for d in specs:
            if d.seed in seen:
                raise ConfigError(
                    f"parameter '{prefix}.{d.name}.seed' = {d.seed} is also "
                    f"'{prefix}.{seen[d.seed]}.seed': two {kind} with one seed have the same "
                    "noise")
            seen[d.seed] = d.name
    return dict(orbit=orbit, disturbance_torques=tuple(torques), mass=mass,
                wheels=tuple(wheels), imus=tuple(imus), star_trackers=tuple(trackers),
                sun_direction_N=sun_N, publish_tf=publish_tf, imu_steps=tuple(imu_steps),
                star_tracker_steps=tuple(tracker_steps), **env, magnetometers=tuple(mags),
                magnetometer_steps=tuple(mag_steps), magnetorquers=tuple(torquers),
                sun_sensors=tuple(suns), sun_sensor_steps=tuple(sun_steps))


def _epoch(values: Mapping[str, Any]) -> str:
    """The ``epoch`` parameter, an ISO 8601 UTC instant (as given;
    :func:`~.environment.epoch.parse_epoch` checks it)."""
    v = values.get("epoch")
    try:
        parse_epoch(v)  # type: ignore[arg-type]
    except ValueError as exc:
        why = str(exc).removeprefix("epoch: ")
        raise ConfigError(f"parameter 'epoch' = {shown(v)} is not an ISO 8601 UTC instant: "
                          f"{why}") from None
    return v  # type: ignore[return-value]


def _tle(values: Mapping[str, Any]) -> tuple[str, str] | tuple[()]:
    """The ``orbit.tle`` parameter: () or its two lines (their form checked here; SGP4
    checks the elements when the orbit is built)."""
    # the elements: checked by environment.tle.TleOrbit at merge
    v = values.get("orbit.tle")
    if v is None or (isinstance(v, (list, tuple)) and len(v) == 0):
        return ()
    if (not isinstance(v, (list, tuple)) or len(v) != 2
            or not all(isinstance(x, str) for x in v)):
        raise ConfigError(f"parameter 'orbit.tle' must be [] or two strings (line 1, line 2), "
                          f"got {shown(v)}")
    lines = tuple(x.rstrip() for x in v)
    for i, line in enumerate(lines, 1):
        if len(line) != 69 or not line.startswith(f"{i} "):
            raise ConfigError(f"parameter 'orbit.tle': line {i} must be 69 characters "
                              f"starting with '{i} ', got {shown(line)}")
    if lines[0][2:7] != lines[1][2:7]:
        raise ConfigError(f"parameter 'orbit.tle': the two lines are for two satellites "
                          f"({shown(lines[0][2:7])} and {shown(lines[1][2:7])})")
    return (lines[0], lines[1])


def _environment(values: Mapping[str, Any], orbit: CircularOrbit | None) -> dict[str, Any]:
    """The epoch, the orbit's TLE and the environment's models (issue 22), validated."""
    epoch = _epoch(values)
    tle = _tle(values)
    if tle and orbit is not None:
        raise ConfigError("parameters 'orbit.tle' and 'orbit.radius' are both set: give one "
                          "orbit (orbit.radius 0 with a TLE)")
    field = _choice(values, "magnetic_field.model", FIELD_MODELS)
    if field != "none" and orbit is None and not tle:
        raise ConfigError(f"parameter 'magnetic_field.model' = {shown(field)} needs an orbit "
                          "(the field at the spacecraft's position): set orbit.radius > 0 or "
                          "orbit.tle, or use none")
    tle_orbit = None
    if tle:
        try:
            tle_orbit = TleOrbit(tle[0], tle[1], parse_epoch(epoch))
        except ValueError as exc:  # SGP4 fails at the start (decayed, bad elements)
            msg = str(exc).splitlines()[0].removeprefix("orbit.tle: ")
            raise ConfigError(f"parameter 'orbit.tle': {msg}") from None
    return dict(epoch=epoch, tle=tle, magnetic_field_model=field,
                sun_model=_choice(values, "sun.model", SUN_MODELS), tle_orbit=tle_orbit)


def _magnetorquers(values: Mapping[str, Any], names: Sequence[str],
                   env: Mapping[str, Any]) -> list[MagnetorquerSpec]:
    if names and env["magnetic_field_model"] == "none":
        raise ConfigError("parameter 'magnetorquer_names': magnetorquers need a magnetic "
                          "field (set magnetic_field.model to dipole or igrf)")
    out = []
    for n in names:
        p = f"{MAGNETORQUERS_PREFIX}.{n}"
        out.append(MagnetorquerSpec(n, _direction(values, f"{p}.axis", zero_ok=False),
                                    _named_number(values, f"{p}.max_dipole", positive=True)))
    return out


def _magnetometers(values: Mapping[str, Any], names: Sequence[str], torquers: int,
                   physics_rate: float) -> tuple[list[MagnetometerSpec], list[int]]:
    out, steps = [], []
    for n in names:
        p = f"{MAGNETOMETERS_PREFIX}.{n}"
        steps.append(_steps_per_sample(values, f"{p}.rate", physics_rate))
        ch = _channel(values, p, "noise", None)  # white: the per-sample sigma here
        coupling = values.get(f"{p}.torquer_coupling")
        if coupling is None or (isinstance(coupling, (list, tuple)) and len(coupling) == 0):
            flat: tuple[float, ...] = (0.0,) * (3 * torquers)
        else:
            if not isinstance(coupling, (list, tuple)) or len(coupling) != 3 * torquers:
                got = (f"{len(coupling)} values" if isinstance(coupling, (list, tuple))
                       else shown(coupling))
                raise ConfigError(
                    f"parameter '{p}.torquer_coupling' has {got}: it must be [] (zeros) or 3 x "
                    f"len(magnetorquer_names) = {3 * torquers} numbers, row-major (3 rows, "
                    "one column per magnetorquer)")
            flat = _vector(values, f"{p}.torquer_coupling", 3 * torquers)
        rows = tuple(tuple(flat[i * torquers:(i + 1) * torquers]) for i in range(3))
        out.append(MagnetometerSpec(
            n, float(values[f"{p}.rate"]), _quat_param(values, f"{p}.orientation"),
            ch.white, ch.constant_bias, ch.bias_sigma, ch.bias_correlation_time,
            ch.scale_factor, ch.misalignment, ch.range, ch.resolution, rows,
            _seed(values, f"{p}.seed")))
    return out, steps


def _sun_sensors(values: Mapping[str, Any], names: Sequence[str], physics_rate: float
                 ) -> tuple[list[SunSensorSpec], list[int]]:
    out, steps = [], []
    for n in names:
        p = f"{SUN_SENSORS_PREFIX}.{n}"
        kind = _choice(values, f"{p}.type", SUN_SENSOR_TYPES)
        steps.append(_steps_per_sample(values, f"{p}.rate", physics_rate))
        fov = _named_number(values, f"{p}.field_of_view", positive=True)
        noise = _named_number(values, f"{p}.noise")
        if kind == "fine" and noise > MAX_ANGLE_NOISE_RAD:
            raise ConfigError(f"parameter '{p}.noise' = {num(noise)} rad is above "
                              f"{MAX_ANGLE_NOISE_RAD:g} rad (a fine sensor's noise is an "
                              "angle)")
        out.append(SunSensorSpec(
            n, kind, float(values[f"{p}.rate"]), _quat_param(values, f"{p}.orientation"),
            fov, _named_number(values, f"{p}.scale"), noise, _seed(values, f"{p}.seed")))
    fine = [s.name for s in out if s.type == "fine"]
    if len(fine) > MAX_FINE_SUN_SENSORS:
        raise ConfigError(f"parameter 'sun_sensor_names' has {len(fine)} fine sun sensors: at "
                          f"most {MAX_FINE_SUN_SENSORS} (their telemetry ids 0x08D1 + k end at "
                          "0x08DF)")
    return out, steps


def _integer(values: Mapping[str, Any], name: str, lo: int, hi: int) -> int:
    v = values.get(name)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(f"parameter '{name}' must be an integer from {lo} to {hi}, got "
                          f"{shown(v)}")
    return v


def _ipv4(values: Mapping[str, Any], name: str, any_ok: bool = False) -> str:
    """An IPv4 unicast address (``any_ok``: or 0.0.0.0, every local address, to bind to):
    a multicast, broadcast (255.255.255.255), reserved (240/4) or unspecified address is
    refused, as the bus sends without SO_BROADCAST and joins no group."""
    import ipaddress

    v = values.get(name)
    try:
        addr = ipaddress.IPv4Address(v if isinstance(v, str) else "")
    except ValueError:
        raise ConfigError(f"parameter '{name}' must be an IPv4 address (such as 127.0.0.1), "
                          f"got {shown(v)}") from None
    if addr.is_unspecified and any_ok:
        return str(addr)
    why = ("multicast" if addr.is_multicast else "the limited broadcast address"
           if addr == ipaddress.IPv4Address("255.255.255.255") else "reserved (240.0.0.0/4)"
           if addr.is_reserved else "unspecified" if addr.is_unspecified else None)
    if why is not None:
        raise ConfigError(f"parameter '{name}' = {shown(v)} is {why}: it must be a unicast "
                          "address (such as 127.0.0.1)")
    return str(addr)


def _check_own_telemetry(spec: CcsdsUdpSpec) -> None:
    """Refuse telemetry sent to the node's own telecommand socket: the same port on the
    listen address, on a loopback address, or on any address when listening on 0.0.0.0
    (the node would read its own telemetry as unknown-id telecommands)."""
    import ipaddress

    if spec.telemetry_port != spec.listen_port:
        return
    tm = ipaddress.IPv4Address(spec.telemetry_address)
    if (spec.telemetry_address == spec.listen_address or tm.is_loopback
            or ipaddress.IPv4Address(spec.listen_address).is_unspecified):
        raise ConfigError(
            f"parameter 'ccsds_udp.telemetry_port' = {spec.telemetry_port} is "
            f"'ccsds_udp.listen_port' on {spec.telemetry_address}: the node would receive its "
            "own telemetry as telecommands; use another port")


def _buses(values: Mapping[str, Any], devices: Mapping[str, Any]) -> dict[str, Any]:
    """The bus fields of :class:`SimConfig` (issue 13), validated."""
    defaults = {s.name: s.default for s in named_specs(values)}
    values = {**defaults, **{k: v for k, v in values.items() if v is not None}}
    enabled = values.get("ccsds_udp.enabled")
    if not isinstance(enabled, bool):
        raise ConfigError(f"parameter 'ccsds_udp.enabled' must be true or false, got "
                          f"{shown(enabled)}")
    ccsds = None
    if enabled:
        ccsds = CcsdsUdpSpec(
            listen_address=_ipv4(values, "ccsds_udp.listen_address", any_ok=True),
            listen_port=_integer(values, "ccsds_udp.listen_port", 0, 65535),
            telemetry_address=_ipv4(values, "ccsds_udp.telemetry_address"),
            telemetry_port=_integer(values, "ccsds_udp.telemetry_port", 1, 65535),
            header=_choice(values, "ccsds_udp.header", CCSDS_HEADERS),
            byte_order=_choice(values, "ccsds_udp.byte_order", BYTE_ORDERS))
        _check_own_telemetry(ccsds)
    order = _choice(values, "uart.byte_order", BYTE_ORDERS)
    known = [s.name for kind in ("imus", "star_trackers", "magnetometers", "sun_sensors")
             for s in devices[kind]]
    if devices["wheels"]:
        known.append(UART_WHEELS)
    sensors = set(known)
    if devices["magnetorquers"] and UART_MAGNETORQUERS not in known:
        known.append(UART_MAGNETORQUERS)
    uarts = []
    for n in _names(values, "uart_devices"):
        if n == UART_MAGNETORQUERS and n in sensors and devices["magnetorquers"]:
            raise ConfigError(f"parameter 'uart_devices': {shown(n)} is both a sensor's name "
                              "and the magnetorquers' UART: rename the sensor")
        if n not in known:
            raise ConfigError(f"parameter 'uart_devices': {shown(n)} is not a configured IMU, "
                              "star tracker, magnetometer, sun sensor, 'wheels' (with wheels) "
                              f"or 'magnetorquers' (with magnetorquers); known: {shown(known)}")
        path = values.get(f"{UART_PREFIX}.{n}.path")
        if not isinstance(path, str) or "\0" in path:
            raise ConfigError(f"parameter '{UART_PREFIX}.{n}.path' must be a path, got "
                              f"{shown(path)}")
        baud = _integer(values, f"{UART_PREFIX}.{n}.baud", MIN_BAUD, MAX_BAUD)
        uarts.append(UartSpec(n, path, baud, order))
    paths = [u.path for u in uarts if u.path]
    if len(set(paths)) != len(paths):
        raise ConfigError(f"parameters 'uart.*.path': two devices share a path: {shown(paths)}")
    return dict(ccsds_udp=ccsds, uarts=tuple(uarts))


def seconds_to_ns(seconds: float) -> int:
    """Seconds → integer nanoseconds (rounded)."""
    return round(seconds * 1e9)


def _or_default(values: Mapping[str, Any], name: str) -> Any:
    v = values.get(name)
    return default_of(name, values) if v is None else v


def default_values() -> dict[str, Any]:
    """Every parameter at its built-in default, application points included; ``None`` for
    a default that follows other parameters (:data:`DERIVED_DEFAULTS`), which
    :func:`build_config` derives from the values it is given."""
    values = {p.name: None if p.name in DERIVED_DEFAULTS else p.default for p in PARAMETERS}
    for name in DEFAULT_POINTS:
        for spec in point_specs(name):
            values[spec.name] = spec.default
    return values


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested YAML mapping → dotted parameter names, as ROS reads a parameter file."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


# Parameters rclpy declares on every node: a params file may set them for the node too.
ROS_OWN_PARAMETERS = ("use_sim_time", "start_type_description_service")


def _suggestion(name: str, known: Sequence[str], points: Sequence[str]) -> str:
    """What an unknown parameter ``name`` was probably meant to be, as `` (…)`` or ''."""
    import difflib

    prefix, _, rest = name.partition(".")
    if prefix == POINTS_PREFIX and "." in rest:
        point = rest.partition(".")[0]
        if point not in points:
            return (f" (application point {shown(point)} is not in application_point_names "
                    f"{shown(list(points))})")
    close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_parameters_message(unknown: Sequence[str], known: Sequence[str],
                               points: Sequence[str] = (),
                               where: str = "set in a params file or with -p") -> str:
    """One line naming ``unknown`` parameters (at most five), each with the closest of
    ``known`` or the application point it needs: the node's refusal, and every offline
    tool's (:func:`load_params_file`)."""
    shown_names = [f"{shown(n)}{_suggestion(n, known, points)}" for n in unknown[:5]]
    more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
    return (f"unknown parameter{'s' if len(unknown) > 1 else ''} ({where}): "
            f"{', '.join(shown_names)}{more}")


def known_names(point_names: Any, values: Mapping[str, Any] | None = None) -> list[str]:
    """Every parameter the node declares with application points ``point_names`` and the
    devices listed in ``values`` (:func:`named_specs`)."""
    names = [p.name for p in PARAMETERS]
    for name in dict.fromkeys(point_names if isinstance(point_names, list) else []):
        names.extend(spec.name for spec in point_specs(str(name)))
    if values is not None:
        names.extend(s.name for s in named_specs({k: v for k, v in values.items()
                                                  if k != "application_point_names"}))
    return [*names, *ROS_OWN_PARAMETERS]


# A plain scalar that C's strtod reads whole but YAML 1.1 does not take for a float (no
# '.' in the mantissa or no sign in the exponent: 1e5, 1.0e308). rcl's parameter parser
# tries strtol, then strtod: for the node such a value is a double.
_RCL_FLOAT = re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$")


def _params_loader() -> type:
    """PyYAML's safe loader, reading numbers as rcl does (:data:`_RCL_FLOAT`), refusing
    every alias as rcl does (:mod:`.yaml_safe`)."""

    from .yaml_safe import NoAliasLoader

    class ParamsLoader(NoAliasLoader):  # no alias: rcl refuses every one
        pass

    ParamsLoader.add_implicit_resolver("tag:yaml.org,2002:float", _RCL_FLOAT,
                                       list("-+0123456789."))
    return ParamsLoader


def parse_assignments(assignments: Sequence[str]) -> dict[str, Any]:
    """``name:=value`` strings (as after ``-p``) as flat values, each value read as rcl
    reads it (YAML; ``1e-05`` is a double); :class:`ConfigError` for one without ``:=``."""
    import yaml

    out: dict[str, Any] = {}
    for text in assignments:
        name, sep, value = text.partition(":=")
        if not sep or not name:
            raise ConfigError(f"{clip(text, 120)!r}: expected name:=value")
        try:
            out[name] = yaml.load(value, Loader=_params_loader())
        except yaml.YAMLError as exc:
            raise ConfigError(f"{shown(name)}: not valid YAML: "
                              f"{clip(' '.join(str(exc).split()), 200)}") from None
    return out


def _rcl_kind(value: Any) -> str | None:
    """The rcl parameter type of a list element (None: rcl refuses it in a list)."""
    if isinstance(value, bool):
        return "bool"
    return {int: "integer", float: "double", str: "string"}.get(type(value))


def check_like_rcl(path: str, tree: Mapping[str, Any], keys: tuple[str, ...] = ()) -> None:
    """Refuse what rcl's parser refuses in a whole params file, for every node in it (the
    node then does not start): a value where a node name or ``ros__parameters`` belongs,
    and a list whose elements are not all of one type (``[2, 0.0]`` mixes integer and
    double)."""
    for key, value in tree.items():
        where = "/".join((*keys, str(key)))
        if key == "ros__parameters":
            if not isinstance(value, Mapping):
                raise ConfigError(f"{path}: {shown(where)} must be a mapping of parameters "
                                  "(rcl refuses the file)")
            for name, v in flatten(value).items():
                kinds = {_rcl_kind(x) for x in v} if isinstance(v, list) else set()
                if None in kinds or len(kinds) > 1:
                    raise ConfigError(
                        f"{path}: parameter {shown(name)} = {shown(v)}: rcl refuses a list "
                        "whose elements are not all of one type (write 2.0, not 2, among "
                        "doubles); the node would not start")
        elif isinstance(value, Mapping):
            check_like_rcl(path, value, (*keys, str(key)))
        else:
            raise ConfigError(f"{path}: {shown(where)}: a value before ros__parameters (rcl "
                              "refuses the file; parameters go under <node>: ros__parameters:)")


def load_params_file(path: str, node_name: str = NODE_NAME) -> dict[str, Any]:
    """Defaults overlaid with a ROS 2 parameter file's ``ros__parameters`` for the node.

    Sections for ``/**``, ``node_name`` and ``/node_name`` apply, in that order; numbers
    are read as rcl reads them (``1e5`` is a double). What the node refuses at start-up
    is refused here too (:class:`ConfigError`): what rcl's parser refuses
    (:func:`check_like_rcl`), a name it does not declare (with the closest known name),
    and a file whose sections for a node of this name are all for another namespace.
    """
    return load_params_files([path], node_name)


def load_params_files(paths: Sequence[str], node_name: str = NODE_NAME) -> dict[str, Any]:
    """Defaults overlaid with each file of ``paths`` in turn (a later file wins, as with
    ``--params-file`` given several times), each read and checked as by
    :func:`load_params_file`; an unknown name is reported with the file it is in."""
    values = default_values()
    given_in: dict[str, str] = {}  # name -> the last file that gave it
    for path in paths:
        given = _file_parameters(path, node_name)
        values.update(given)
        given_in.update(dict.fromkeys(given, path))
    names = values.get("application_point_names")
    known = known_names(names, values)
    if unknown := sorted(n for n in given_in if n not in set(known)):
        points = list(names) if isinstance(names, list) else []
        where = sorted({given_in[n] for n in unknown})
        if all(n.startswith(FAULTS_PREFIX + ".") for n in unknown):
            raise ConfigError(
                f"{shown(unknown[0])} (in {', '.join(where)}): faults.* parameters are the "
                "node's; the offline tools take faults from the schedule (rows {t: …, "
                "fault: {device: …, mode: …, value: […]}}) or a campaign's faults block")
        raise ConfigError(unknown_parameters_message(unknown, known, points,
                                                     f"in {', '.join(where)}"))
    for spec in named_specs(values):
        values.setdefault(spec.name, spec.default)  # as the node declares them
    for name in ROS_OWN_PARAMETERS:
        values.pop(name, None)
    return values


def _file_parameters(path: str, node_name: str) -> dict[str, Any]:
    """The flat ``ros__parameters`` a parameter file gives the node (no defaults)."""
    import yaml  # only offline tools need it; the node gets parameters from rcl

    from .params_sections import unapplied_section

    try:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.load(fh, Loader=_params_loader()) or {}
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {clip(' '.join(str(exc).split()), 300)}"
                          ) from None
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{path}: expected a mapping of node names at the top level")
    check_like_rcl(path, doc)
    why = unapplied_section(path, f"/{node_name}", {node_name})
    if why is not None:
        raise ConfigError(why)
    given: dict[str, Any] = {}
    for key in ("/**", node_name, f"/{node_name}"):
        section = doc.get(key)
        if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"), Mapping):
            given.update(flatten(section["ros__parameters"]))
    return given


def describe(config: SimConfig) -> str:
    """One line summarising the configuration, for the start-up log."""
    m = config.inertia.principal_moments
    return (
        f"integrator={config.integrator} physics={config.physics_rate:g} Hz "
        f"publish={config.publish_rate:g} Hz ({config.steps_per_publish} steps each) "
        f"principal moments=[{m[0]:.6g}, {m[1]:.6g}, {m[2]:.6g}] kg m^2 "
        f"points={sorted(config.points)} topics={list(config.wrench_topics)} "
        f"frames={config.inertial_frame_id}/{config.body_frame_id} "
        f"command_timeout={config.command_timeout_ns / 1e9:g} s "
        f"max_angular_velocity={config.max_angular_velocity:g} rad/s "
        f"clock_mode={config.clock_mode} command_timing={config.command_timing}"
        + _describe_devices(config)
    )


def _describe_devices(config: SimConfig) -> str:
    """`` orbit=… wheels=…`` for what is configured; '' for a plain rigid body."""
    parts = []
    if config.orbit is not None:
        parts.append(f"orbit={config.orbit.radius:g} m ({config.orbit.period:.1f} s)")
    if config.disturbance_torques:
        parts.append(f"disturbance_torques={list(config.disturbance_torques)}")
    if config.tle:
        parts.append(f"orbit=TLE {config.tle[0][2:7].strip()}")
    if config.magnetic_field_model != "none" or config.sun_model != "fixed":
        parts.append(f"epoch={config.epoch} magnetic_field={config.magnetic_field_model} "
                     f"sun={config.sun_model}")
    for what, specs in (("wheels", config.wheels), ("imus", config.imus),
                        ("star_trackers", config.star_trackers),
                        ("magnetometers", config.magnetometers),
                        ("magnetorquers", config.magnetorquers),
                        ("sun_sensors", config.sun_sensors)):
        if specs:
            parts.append(f"{what}={[d.name for d in specs]}")
    return "".join(f" {p}" for p in parts)
