"""Parameters of the attitude simulator: one table, validated into a :class:`SimConfig`.

No ROS import: the node declares its ROS parameters from :data:`PARAMETERS` and hands the
values to :func:`build_config`; offline tools read the same YAML parameter files with
:func:`load_params_file`. Quaternion parameters are ROS order **x, y, z, w**; the config
holds them scalar first (w, x, y, z), like the core.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .core import quaternion as quat
from .core.checks import finite_numbers, shown
from .core.inertia import Inertia, InertiaError
from .core.integrators import INTEGRATORS
from .core.wrench import ApplicationPoint, WrenchError

NODE_NAME = "attitude_sim"
POINTS_PREFIX = "application_points"
MAX_PHYSICS_RATE_HZ = 100_000.0
# What the node can meet per second of wall-clock time (rate x real_time_factor in master
# mode; /clock is taken to run at about real time in sim_time mode):
# - publications: the node held 999.6 Hz at 1 kHz (README "Performance"); each one costs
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
            "m",
        ),
        ParamSpec(
            f"{POINTS_PREFIX}.{name}.orientation", default.get("orientation", [0.0, 0.0, 0.0, 1.0]),
            f"Mount orientation of {name!r}, point frame -> body, x, y, z, w; forces and "
            "torques sent with this frame_id are in the point frame.",
        ),
    )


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
    for name in _names(values, "application_point_names"):
        if not name or name in frames.values():
            raise ConfigError(f"application point name {shown(name)} is empty or a frame id "
                              "(body_frame_id or inertial_frame_id)")
        pos_spec, ori_spec = point_specs(name)
        pos = _numbers(values, pos_spec.name, 3)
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
    return SimConfig(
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
    )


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


def known_names(point_names: Any) -> list[str]:
    """Every parameter the node declares with application points ``point_names``."""
    names = [p.name for p in PARAMETERS]
    for name in dict.fromkeys(point_names if isinstance(point_names, list) else []):
        names.extend(spec.name for spec in point_specs(str(name)))
    return [*names, *ROS_OWN_PARAMETERS]


# A plain scalar that C's strtod reads whole but YAML 1.1 does not take for a float (no
# '.' in the mantissa or no sign in the exponent: 1e5, 1.0e308). rcl's parameter parser
# tries strtol, then strtod: for the node such a value is a double.
_RCL_FLOAT = re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$")


def _params_loader() -> type:
    """PyYAML's safe loader, reading numbers as rcl does (:data:`_RCL_FLOAT`)."""
    import yaml

    class ParamsLoader(yaml.SafeLoader):
        pass

    ParamsLoader.add_implicit_resolver("tag:yaml.org,2002:float", _RCL_FLOAT,
                                       list("-+0123456789."))
    return ParamsLoader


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
    import yaml  # only offline tools need it; the node gets parameters from rcl

    from .ros.startup import unapplied_section

    try:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.load(fh, Loader=_params_loader()) or {}
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{path}: expected a mapping of node names at the top level")
    check_like_rcl(path, doc)
    why = unapplied_section(path, f"/{node_name}", {node_name})
    if why is not None:
        raise ConfigError(why)
    values = default_values()
    given: dict[str, Any] = {}
    for key in ("/**", node_name, f"/{node_name}"):
        section = doc.get(key)
        if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"), Mapping):
            given.update(flatten(section["ros__parameters"]))
    values.update(given)
    names = values.get("application_point_names")
    known = known_names(names)
    if unknown := sorted(n for n in given if n not in set(known)):
        points = list(names) if isinstance(names, list) else []
        raise ConfigError(unknown_parameters_message(unknown, known, points, f"in {path}"))
    for name in names if isinstance(names, list) else []:
        for spec in point_specs(str(name)):
            values.setdefault(spec.name, spec.default)  # as the node declares them
    for name in ROS_OWN_PARAMETERS:
        values.pop(name, None)
    return values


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
    )
