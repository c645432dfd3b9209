"""The ``attitude_sim`` node: wrench commands in, attitude and body rate out at a fixed rate.

Inputs
    ``<wrench_topics>`` (geometry_msgs/WrenchStamped): force [N] and torque [N m] in the
    frame of the application point named by ``header.frame_id`` (body frame at the CoM
    when it is empty or ``body_frame_id``). Each (topic, frame_id) is one held source.
    ``wheels/command`` (sensor_msgs/JointState, with wheels): ``name[]`` and ``effort[]`` =
    motor torques [N m] of any subset of the wheels, each held until changed or timed out.
    ``magnetorquers/command`` (sensor_msgs/JointState, with magnetorquers): ``name[]`` and
    ``effort[]`` = dipoles [A m²] of any subset of the magnetorquers, by the wheels' rules
    (held, clipped to ``max_dipole`` and counted, timeout, ``command_timing``); a rejected
    command is logged (at most once a second per reason) and counted in ``/diagnostics``.
Outputs
    ``pose``, ``twist``, ``net_wrench`` and the device topics: see :mod:`.outputs`.
    ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, 1 Hz of wall time): counters, timing.
    ``/clock`` (rosgraph_msgs/Clock) in ``clock_mode: master``.
Buses (off by default)
    CCSDS Space Packets over UDP and device UARTs over ptys: :mod:`sdf_rotation_ros.buses`.
Services
    ``~/reset`` (std_srvs/Trigger), ``~/pause`` (std_srvs/SetBool); in master mode also the
    ROS 2 Simulation Interfaces (see :mod:`.sim_control`).

The simulation is a :class:`~sdf_rotation_ros.simulator.Simulator`; the clock that drives
it is one module of :mod:`.clock_modes`, given a :class:`~.clock_modes.ModeHost`; what it
returns goes out through the one :class:`~.outputs.OutputSink`; message conversions are in
:mod:`.messages`. The node wires these together and holds parameters, command
subscriptions, ``~/reset``, ``~/pause`` and diagnostics.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from ..buses import default_run_dir, open_buses
from ..config import (
    MASTER_ONLY,
    NODE_NAME,
    PARAMETERS,
    SPECS,
    ConfigError,
    ParamSpec,
    SimConfig,
    build_config,
    default_of,
    describe,
    fault_param_specs,
    named_specs,
)
from ..core.checks import clip, shown
from ..fault_params import fault_numbers, initial_faults
from ..faults import Fault, FaultError, check, mode_name, value_length
from ..simulator import Simulator
from . import messages, spinning, startup
from .clock_modes import ModeHost, make_clock
from .clock_modes.sim_time import TimeSourceGuard
from .outputs import STATE_DEPTH, OutputSink, quiet_publisher

WHEEL_COMMAND_TOPIC = "wheels/command"
MAGNETORQUER_COMMAND_TOPIC = "magnetorquers/command"
# Commands in: reliable, so that a "thruster off" is not lost; keep-last 10.
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE)

DIAGNOSTICS_PERIOD_S = 1.0
LOG_EVERY_S = 1.0  # at most one log line per rejection reason and second
# A node still shutting down this long after SIGINT/SIGTERM ends itself (spinning.ShutdownWatchdog).
SHUTDOWN_GRACE_S = 5.0

_PARAM_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    d = spec.default
    if isinstance(d, list):
        # every list parameter whose default is empty is a list of names
        kind = (ParameterType.PARAMETER_STRING_ARRAY
                if (not d and spec.list_type != "double") or (d and isinstance(d[0], str))
                else ParameterType.PARAMETER_DOUBLE_ARRAY)
    else:
        kind = _PARAM_TYPES[type(d)] if d is not None else ParameterType.PARAMETER_DOUBLE_ARRAY
    unit = f" [{spec.unit}]" if spec.unit else ""
    desc = ParameterDescriptor(
        name=spec.name, type=kind, description=spec.description + unit,
        additional_constraints=spec.constraints, read_only=spec.read_only,
    )
    if kind in (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY) or (
            isinstance(d, list) and not d):  # rclpy types an empty list as a byte array
        # Accept integers too (`-p physics_rate:=1000`, `inertia: [2, 0, 0, …]`): the type
        # stays documented as double and build_config checks and converts every value.
        desc.dynamic_typing = True
    if spec.dynamic_typing:  # a fault mode: YAML's boolean of an unquoted off reaches check
        desc.dynamic_typing = True
    if spec.range is not None:
        desc.floating_point_range = [
            FloatingPointRange(from_value=spec.range[0], to_value=spec.range[1], step=0.0)
        ]
    return desc


class AttitudeSim(Node):
    """ROS shell around :class:`~sdf_rotation_ros.simulator.Simulator`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._names: list[str] = []
        self.config = self._read_config()
        cfg = self.config
        self.sim = Simulator(cfg, max_burst=STATE_DEPTH)
        self.sim.record_wrench_changes()
        for fault in self._initial_faults:  # a start-up parameter file's: from the first step
            self.sim.set_fault(fault.device, fault.mode, fault.value)
        self._resetting_faults = False  # the parameters follow a reset (_faults_reset)
        self._rejected_parameter = 0
        self._last_log: dict[str, float] = {}
        self._diag_seen = (0, 0)  # slips and dropped publications at the last diagnostics

        # Buses first: a port that cannot open (in use) is a start-up error.
        self.buses = open_buses(cfg, self.sim, self._log_throttled,
                                run_dir=default_run_dir(self.get_name()))
        for line in self.buses.start_lines():
            self.get_logger().info(line)
        startup.log_overrides(self, self._overrides)
        startup.warn_mode_only(self, self._overrides, cfg.clock_mode, MASTER_ONLY)
        self.sink = OutputSink(self, self.sim, cfg, self._log_throttled, self.buses)
        self.sink.on_faults_reset = self._faults_reset
        self._diag_pub = self.publisher(DiagnosticArray, "/diagnostics", 10)
        # Commands on a DDS participant of their own, so that a command flood cannot crowd
        # out service and parameter requests (spinning.make_input_node).
        self._command_node = spinning.make_input_node(self)
        self.input_nodes = [self._command_node]
        for topic in cfg.wrench_topics:
            self._command_node.create_subscription(
                WrenchStamped, spinning.resolve_input_topic(self, topic),
                lambda msg, t=topic: self._on_wrench(t, msg), COMMAND_QOS
            )
        if cfg.wheels:
            self._command_node.create_subscription(
                JointState, spinning.resolve_input_topic(self, WHEEL_COMMAND_TOPIC),
                self._on_wheels, COMMAND_QOS)
        if cfg.magnetorquers:
            self._command_node.create_subscription(
                JointState, spinning.resolve_input_topic(self, MAGNETORQUER_COMMAND_TOPIC),
                self._on_magnetorquers, COMMAND_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.add_pre_set_parameters_callback(self._count_bad_changes)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Diagnostics on the wall clock: a stopped /clock still shows.
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._host = ModeHost(self, self.sim, self.sink, cfg, self._log_throttled,
                              self.buses)
        self.clock = make_clock(cfg.clock_mode, self._host)
        # From here on the clock mode owns the time source (use_sim_time is refused).
        self._clock_guard = TimeSourceGuard(self, self._log_throttled,
                                            counting=cfg.clock_mode != "sim_time")
        self._namesakes = startup.NamesakeWatch(self)
        self.get_logger().info(f"attitude_sim ready: {describe(cfg)}")

    def publisher(self, msg_type: type, topic: str, qos: QoSProfile | int) -> Publisher:
        """A publisher without rclpy's default event handlers (see :func:`.quiet_publisher`)."""
        return quiet_publisher(self, msg_type, topic, qos)

    def destroy_node(self) -> None:
        """Destroy the command node (and its context), then this node."""
        for node in getattr(self, "input_nodes", []):
            spinning.destroy_input_node(node)
        self.input_nodes = []
        buses = getattr(self, "buses", None)
        if buses is not None:
            buses.close()
        super().destroy_node()

    # -- parameters ---------------------------------------------------------------------
    def _declare(self, spec: ParamSpec, default: Any = None) -> Any:
        # A spec without default (a point's position) is declared unset: required.
        self._names.append(spec.name)
        default = spec.default if default is None else default
        return self.declare_parameter(spec.name, default, _descriptor(spec)).value

    def _read_config(self) -> SimConfig:
        try:
            values: dict[str, Any] = {}
            for spec in PARAMETERS:  # a default may follow those declared before it
                values[spec.name] = self._declare(spec, default_of(spec.name, values))
            # per-name parameters of points and devices (ROS gives `[]` as None; a name
            # listed twice is build_config's to refuse)
            for spec in named_specs(values):
                values[spec.name] = self._declare(spec)
            # faults.<device>.mode / .value of every fault device (issue 23)
            self._fault_params: dict[str, str] = {}  # parameter -> its device
            for spec in fault_param_specs(values):
                values[spec.name] = self._declare(spec)
                self._fault_params[spec.name] = spec.name[len("faults."):].rsplit(".", 1)[0]
        except (ParameterException, TypeError, ValueError) as exc:
            raise ConfigError(f"invalid parameter: {startup.one_line(exc)}") from None
        overrides = startup.check_overrides(self)
        config = build_config(values)
        self._initial_faults = initial_faults(config, values)
        # YAML 1.1's unquoted off (false) reads back as the mode it is: "off"
        self.set_parameters([Parameter(n, value="off") for n in self._fault_params
                             if n.endswith(".mode") and values[n] is False])
        startup.check_wrench_topics(self, config.wrench_topics)
        self._overrides = overrides  # logged once the buses are open (a start-up error is one line)
        return config

    def _change_error(self, params: list[Parameter]) -> tuple[str | None, SimConfig | None]:
        """Why a runtime change is refused (or None), and the configuration it gives (None
        if no parameter of the request is this node's: rclpy's own, or unknown)."""
        mine = []
        for p in params:
            if p.name == "use_sim_time" and getattr(self, "_clock_guard", None) is not None:
                return ("parameter 'use_sim_time' is the clock mode's (clock_mode "
                        f"{self.config.clock_mode}): set it at start-up; at run time it would "
                        "stop or restart the clock under the running grid"), None
            if p.name not in self._names or p.name in self._fault_params:
                continue  # not this node's, or a fault's (_fault_changes)
            spec = SPECS.get(p.name)
            if spec is None or spec.read_only:
                return f"parameter {shown(p.name)} is read-only: set it at start-up", None
            if p.type_ == Parameter.Type.NOT_SET:  # rclpy would undeclare it
                return f"parameter {shown(p.name)} cannot be unset", None
            if p.name in MASTER_ONLY and self.config.clock_mode != "master":
                return (f"parameter {shown(p.name)} acts only in clock_mode master; this node "
                        f"runs {self.config.clock_mode}"), None
            mine.append(p)
        if not mine:
            return None, None
        # get_parameter raises for `application_point_names: []` (uninitialised to rclpy)
        # (the faults.* parameters are not the configuration's at run time: _fault_changes)
        values = {n: self.get_parameter_or(n).value for n in self._names
                  if n not in self._fault_params}
        values.update({p.name: p.value for p in mine})
        try:
            return None, build_config(values)
        except ConfigError as exc:
            return str(exc), None
        except Exception as exc:  # a validator bug must not end the node: refuse instead
            return f"cannot use {shown([p.name for p in mine])}: {type(exc).__name__}: " \
                   f"{startup.one_line(exc, 200)}", None

    def _param_value(self, name: str) -> Any:
        value = self.get_parameter(name).value
        return list(value) if name.endswith(".value") and value is not None else value

    def _fault_changes(self, params: list[Parameter]
                       ) -> tuple[str | None, list[Fault], list[str]]:
        """Why the ``faults.*`` changes of a request are refused (or None), the faults they
        give, and the notes of halves that wait for the other (``waiting``).

        Rules (``faults.<device>.mode`` and ``.value``): set in one atomic request, they are
        checked together. ``ros2 param set`` and the SetParameters service set one at a time:
        a lone mode is checked with the value in force, a lone value with the mode in force;
        a pair of the wrong length only (a new mode whose value is still to come, a value
        for a mode still to come, a value while the mode is none) is kept and waits, with
        the fault in force unchanged, until the other half makes it whole. Every other bad
        change (an unknown mode, a non-finite or out-of-range number, not numbers, YAML's
        true) is refused. Mode none clears the fault at once."""
        given: dict[str, dict[str, Any]] = {}
        for p in params:
            device = self._fault_params.get(p.name)
            if device is None:
                continue
            if p.type_ == Parameter.Type.NOT_SET:
                return f"parameter {shown(p.name)} cannot be unset", [], []
            given.setdefault(device, {})[p.name.rsplit(".", 1)[1]] = p.value
        out, waiting = [], []
        for device, g in given.items():
            p = f"faults.{device}"
            mode = g["mode"] if "mode" in g else self._param_value(f"{p}.mode")
            value = g["value"] if "value" in g else self._param_value(f"{p}.value")
            try:
                numbers = fault_numbers(device, [] if value is None else value)
                name = mode_name(mode)
                if name == "none":
                    if "mode" in g:
                        out.append(Fault(device, "none"))
                    else:
                        waiting.append(f"{p}.value kept for the next mode")
                    continue
                try:
                    out.append(check(self.config, device, name, numbers))
                except FaultError:
                    n = value_length(self.config, device, name)  # unknown mode: refused
                    if len(g) == 2 or n == len(numbers):
                        raise
                    other = f"{p}.value ({n} number{'s' if n != 1 else ''})" \
                        if "mode" in g else f"{p}.mode"
                    waiting.append(f"{p} {name} {shown(list(numbers))} waits for {other}; "
                                   "the fault in force is unchanged")
            except FaultError as exc:
                return str(exc), [], []
        return None, out, waiting

    def _count_bad_changes(self, params: list[Parameter]) -> list[Parameter]:
        """Pre-set hook: sees every request, before rclpy's own checks, to count refusals;
        a fault mode of YAML's false (an unquoted off) becomes "off"."""
        params = [Parameter(p.name, value="off")
                  if p.name in self._fault_params and p.name.endswith(".mode")
                  and p.value is False else p for p in params]
        if self._resetting_faults:
            return params
        error, _ = self._change_error(params)
        if error is None:
            error, _, _ = self._fault_changes(params)
            if error is not None:
                self.sim.counters["faults_rejected"] += 1
        unknown = [p.name for p in params if not self.has_parameter(p.name)]
        if error is None and unknown:
            error = f"parameter {clip(unknown[0])} does not exist"
        if error is not None:
            self._rejected_parameter += 1
            self.get_logger().warn(f"parameter change rejected: {clip(error, 200)}")
        return params

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Runtime changes: validated as a whole configuration, then applied."""
        if self._resetting_faults:  # the parameters following a reset: nothing to apply
            return SetParametersResult(successful=True)
        error, config = self._change_error(params)
        if error is None:
            error, faults, waiting = self._fault_changes(params)
        if error is not None:
            return SetParametersResult(successful=False, reason=error)
        for note in waiting:
            self.get_logger().warn(note)
        for fault in faults:  # from the first physics step at or after now
            self.sim.set_fault(fault.device, fault.mode, fault.value)
        if faults:
            self.sink.publish_faults()
        if config is None:  # none of this node's: rclpy's own (use_sim_time at start-up)
            return SetParametersResult(successful=True)
        self.sim.apply_config(config)
        self._host.config = config
        self.clock.apply_config(config)
        self.config = config
        return SetParametersResult(successful=True)

    def _faults_reset(self) -> None:
        """After a reset (which clears every fault): every ``faults.*`` parameter back to
        none / [], so that the parameters say what is in force."""
        stale = [n for n in self._fault_params
                 if self._param_value(n) != ("none" if n.endswith(".mode") else [])]
        if not stale:
            return
        self._resetting_faults = True
        try:
            self.set_parameters([Parameter(n, value="none") if n.endswith(".mode") else
                                 Parameter(n, Parameter.Type.DOUBLE_ARRAY, [])
                                 for n in stale])
        finally:
            self._resetting_faults = False

    # -- commands -----------------------------------------------------------------------
    def _on_wrench(self, topic: str, msg: WrenchStamped) -> None:
        force, torque = messages.wrench_vectors(msg)
        rejection = self.sim.command(self.clock.now_ns(), topic, msg.header.frame_id, force,
                                     torque, messages.stamp_to_ns(msg.header.stamp))
        if rejection is not None:
            self._log_throttled(rejection.reason, rejection.message)

    def _on_wheels(self, msg: JointState) -> None:
        names, efforts = messages.joint_efforts(msg)
        rejection = self.sim.wheel_command(self.clock.now_ns(), WHEEL_COMMAND_TOPIC, names,
                                           efforts, messages.stamp_to_ns(msg.header.stamp))
        if rejection is not None:
            self._log_throttled(rejection.reason, rejection.message)

    def _on_magnetorquers(self, msg: JointState) -> None:
        names, dipoles = messages.joint_efforts(msg)
        rejection = self.sim.magnetorquer_command(
            self.clock.now_ns(), MAGNETORQUER_COMMAND_TOPIC, names, dipoles,
            messages.stamp_to_ns(msg.header.stamp))
        if rejection is not None:
            self._log_throttled(rejection.reason, rejection.message)

    def _log_throttled(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last_log.get(key, -LOG_EVERY_S) >= LOG_EVERY_S:
            self._last_log[key] = now
            self.get_logger().warn(text)

    # -- diagnostics ------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        sim = self.sim
        snap = sim.snapshot()
        tau = sim.net_wrench.torque_B
        values = {
            **snap,
            "publications": self.sink.published,
            "commands_accepted": snap.get("commands_accepted", 0),
            "rejected_unknown_frame": snap.get("rejected_unknown_frame", 0),
            "rejected_non_finite": snap.get("rejected_non_finite", 0),
            "rejected_over_limit": snap.get("rejected_over_limit", 0),
            "rejected_parameter": self._rejected_parameter,
            "paused": sim.paused,
            "fault": sim.fault or "",
            "integrator": sim.integrator_name,
            "clock_mode": self.config.clock_mode,
            "command_timing": self.config.command_timing,
            "net_torque_B": f"[{tau[0]:.9g}, {tau[1]:.9g}, {tau[2]:.9g}]",
            **self.clock.diagnostics(),
        }
        values.update(self.buses.snapshot())
        values.update(self.sink.snapshot())  # the last-line guard's drops (issue 19)
        values.update(self._namesakes.diagnostics())
        values.update(self._clock_guard.diagnostics())
        values.update(self.sink.fault_lines())
        seen = (sim.slips, sim.dropped)
        if sim.fault:
            level, message = DiagnosticStatus.ERROR, f"stopped: {sim.fault}"
        elif seen != self._diag_seen:
            level, message = DiagnosticStatus.WARN, "slipped behind the clock"
        else:
            level, message = DiagnosticStatus.OK, "paused" if sim.paused else "running"
        level, message = self._namesakes.status(level, message)
        self._diag_seen = seen
        status = DiagnosticStatus(
            level=level, name=f"{self.get_name()}: simulation",
            hardware_id=self.get_fully_qualified_name(), message=message,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)

    # -- services -----------------------------------------------------------------------
    def _on_reset(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        resp.message = self.clock.reset()
        self.sink.publish_faults()  # a reset clears every fault
        resp.success = True
        self.get_logger().info(resp.message)
        return resp

    def _on_pause(self, req: SetBool.Request, resp: SetBool.Response) -> SetBool.Response:
        resp.message = self.clock.pause(bool(req.data))
        resp.success = True
        self.get_logger().info(resp.message)
        return resp


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sdf_rotation_ros attitude_sim``; returns the exit code:
    2 when it cannot start, with one line on stderr saying why (:mod:`.startup`)."""
    try:
        startup.check_environment(spinning.EXECUTORS)
        startup.check_argv(sys.argv if args is None else args)
        spinning.run(startup.guarded(AttitudeSim), args, shutdown_grace_s=SHUTDOWN_GRACE_S)
    except (ConfigError, startup.StartupError) as exc:
        print(f"[attitude_sim] {startup.heading(exc)}: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
