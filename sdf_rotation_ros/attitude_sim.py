"""The ``attitude_sim`` node: wrench commands in, attitude and body rate out at a fixed rate.

Inputs
    ``<wrench_topics>`` (geometry_msgs/WrenchStamped): force [N] and torque [N m] in the
    frame of the application point named by ``header.frame_id`` (body frame at the CoM
    when it is empty or ``body_frame_id``). Each (topic, frame_id) is one held source.
Outputs
    ``pose`` (geometry_msgs/PoseStamped): attitude body → inertial, frame ``inertial_frame_id``.
    ``twist`` (geometry_msgs/TwistStamped): angular = omega_B [rad/s], frame ``body_frame_id``.
    ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, 1 Hz): counters and timing.
Services
    ``~/reset`` (std_srvs/Trigger), ``~/pause`` (std_srvs/SetBool).

All physics is in :mod:`sdf_rotation_ros.core`; this file only converts. ROS messages order
quaternions x, y, z, w; the core is scalar first (w, x, y, z): converted here only.
"""

from __future__ import annotations

import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import SetBool, Trigger

from . import spinning
from .config import (
    NODE_NAME,
    PARAMETERS,
    SPECS,
    ConfigError,
    ParamSpec,
    SimConfig,
    build_config,
    check_number,
    describe,
    point_specs,
    seconds_to_ns,
    validate_integrator,
)
from .core.clocked import ClockedSimulation, Sample
from .core.commands import WrenchCommands
from .core.integrators import get_integrator
from .core.propagator import Propagator
from .core.wrench import CENTRE_OF_MASS, WrenchError

# State out: reliable so that `ros2 bag record` and `ros2 topic echo` (both reliable by
# default) receive it; keep-last 10 absorbs a catch-up burst.
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE)
# Commands in: reliable, so that a "thruster off" is not lost; keep-last 10.
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE)

DIAGNOSTICS_PERIOD_NS = 1_000_000_000

_PARAM_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    d = spec.default
    if isinstance(d, list):
        kind = (ParameterType.PARAMETER_STRING_ARRAY if d and isinstance(d[0], str)
                else ParameterType.PARAMETER_DOUBLE_ARRAY)
    else:
        kind = _PARAM_TYPES[type(d)] if d is not None else ParameterType.PARAMETER_DOUBLE_ARRAY
    unit = f" [{spec.unit}]" if spec.unit else ""
    desc = ParameterDescriptor(
        name=spec.name, type=kind, description=spec.description + unit,
        additional_constraints=spec.constraints, read_only=spec.read_only,
    )
    if kind in (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY):
        # Accept integers too (`-p physics_rate:=1000`, `inertia: [2, 0, 0, …]`): the type
        # stays documented as double and build_config checks and converts every value.
        desc.dynamic_typing = True
    if spec.range is not None:
        desc.floating_point_range = [
            FloatingPointRange(from_value=spec.range[0], to_value=spec.range[1], step=0.0)
        ]
    return desc


class AttitudeSim(Node):
    """ROS shell around :class:`~sdf_rotation_ros.core.clocked.ClockedSimulation`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.config = self._read_config()
        cfg = self.config
        prop = Propagator(cfg.inertia, cfg.q0_NB, cfg.omega0_B,
                          dt=cfg.step_ns * 1e-9, integrator=cfg.integrator)
        publish_ns = cfg.step_ns * cfg.steps_per_publish
        tick = self.create_timer(publish_ns * 1e-9, self._on_tick)
        # The grid starts at the timer's first due time: every tick then finds exactly one
        # publication due, however it jitters (a timer never fires early).
        epoch_ns = self.get_clock().now().nanoseconds + tick.time_until_next_call()
        self.sim = ClockedSimulation(prop, WrenchCommands(cfg.command_timeout_ns), cfg.step_ns,
                                     cfg.steps_per_publish, epoch_ns, cfg.max_catch_up_ns)
        self.rejected = {"unknown_frame": 0, "non_finite": 0, "parameter": 0}
        self.received = 0
        self.published = 0

        self._pose_pub = self.create_publisher(PoseStamped, "pose", STATE_QOS)
        self._twist_pub = self.create_publisher(TwistStamped, "twist", STATE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._pose = PoseStamped()
        self._pose.header.frame_id = cfg.inertial_frame_id
        self._twist = TwistStamped()
        self._twist.header.frame_id = cfg.body_frame_id
        # Commands on a DDS participant of their own, so that a command flood cannot crowd
        # out service and parameter requests (spinning.make_input_node).
        self._command_node = spinning.make_input_node(self)
        self.input_nodes = [self._command_node]
        for topic in cfg.wrench_topics:
            self._command_node.create_subscription(
                WrenchStamped, spinning.resolve_input_topic(self, topic),
                lambda msg, t=topic: self._on_wrench(t, msg), COMMAND_QOS
            )
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.add_pre_set_parameters_callback(self._count_bad_changes)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._next_diagnostics_ns = epoch_ns
        self.get_logger().info(f"attitude_sim ready: {describe(cfg)}")

    def destroy_node(self) -> None:
        """Destroy the command node (and its context), then this node."""
        for node in getattr(self, "input_nodes", []):
            spinning.destroy_input_node(node)
        self.input_nodes = []
        super().destroy_node()

    # -- parameters ---------------------------------------------------------------------
    def _declare(self, spec: ParamSpec) -> Any:
        # A spec without default (a point's position) is declared unset: required.
        return self.declare_parameter(spec.name, spec.default, _descriptor(spec)).value

    def _read_config(self) -> SimConfig:
        try:
            values = {spec.name: self._declare(spec) for spec in PARAMETERS}
            for name in values["application_point_names"]:
                for spec in point_specs(name):
                    values[spec.name] = self._declare(spec)
        except (ParameterException, TypeError, ValueError) as exc:
            raise ConfigError(f"invalid parameter: {exc}") from None
        return build_config(values)

    def _change_error(self, param: Parameter) -> str | None:
        """Why a runtime change of ``param`` is refused, or None if it is fine."""
        spec = SPECS.get(param.name)
        if spec is None or spec.read_only:
            return f"parameter '{param.name}' is read-only: set it at start-up"
        try:
            if param.name == "integrator":
                validate_integrator(param.value)
            elif param.name == "command_timeout":
                check_number(param.name, param.value)
        except ConfigError as exc:
            return str(exc)
        return None

    def _count_bad_changes(self, params: list[Parameter]) -> list[Parameter]:
        """Pre-set hook: sees every request, before rclpy's own checks, to count refusals."""
        for p in params:
            error = self._change_error(p)
            if error is not None:
                self.rejected["parameter"] += 1
                self.get_logger().warn(f"parameter change rejected: {error}")
        return params

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Runtime changes: integrator and command_timeout; everything else is read-only."""
        for p in params:
            error = self._change_error(p)
            if error is not None:
                return SetParametersResult(successful=False, reason=error)
        for p in params:
            if p.name == "integrator":
                self.sim.propagator.integrator = get_integrator(p.value)
            elif p.name == "command_timeout":
                self.sim.commands.set_timeout(seconds_to_ns(float(p.value)))
        return SetParametersResult(successful=True)

    # -- commands -----------------------------------------------------------------------
    def _on_wrench(self, topic: str, msg: WrenchStamped) -> None:
        frame = msg.header.frame_id
        point = (CENTRE_OF_MASS if frame in ("", self.config.body_frame_id)
                 else self.config.points.get(frame))
        if point is None:
            self.rejected["unknown_frame"] += 1
            self.get_logger().warn(
                f"rejected wrench on '{topic}': unknown frame_id {frame!r} (known: body frame "
                f"{self.config.body_frame_id!r}, '' or {sorted(self.config.points)})",
                throttle_duration_sec=1.0,
            )
            return
        f, t = msg.wrench.force, msg.wrench.torque
        try:
            wrench = point.to_body((f.x, f.y, f.z), (t.x, t.y, t.z))
        except WrenchError as exc:
            self.rejected["non_finite"] += 1
            self.get_logger().warn(f"rejected wrench on '{topic}': {exc}",
                                   throttle_duration_sec=1.0)
            return
        self.received += 1
        self.sim.commands.push(self.get_clock().now().nanoseconds, (topic, frame), wrench)

    # -- stepping and output ------------------------------------------------------------
    def _on_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        for sample in self.sim.advance(now_ns):
            self._publish(sample)
        # Diagnostics right after a publication, never in the way of the next tick.
        if now_ns >= self._next_diagnostics_ns:
            self._next_diagnostics_ns = now_ns + DIAGNOSTICS_PERIOD_NS
            self._publish_diagnostics(now_ns)

    def _publish(self, s: Sample) -> None:
        sec, nanosec = divmod(s.stamp_ns, 1_000_000_000)
        pose, twist = self._pose, self._twist
        pose.header.stamp.sec = twist.header.stamp.sec = sec
        pose.header.stamp.nanosec = twist.header.stamp.nanosec = nanosec
        o = pose.pose.orientation
        o.w, o.x, o.y, o.z = s.q_NB  # core is scalar first; the message field names say it
        a = twist.twist.angular
        a.x, a.y, a.z = s.omega_B
        self._pose_pub.publish(pose)
        self._twist_pub.publish(twist)
        self.published += 1

    def _publish_diagnostics(self, now_ns: int) -> None:
        sim = self.sim
        prop = sim.propagator
        tau = sim.commands.net.torque_B
        values = {
            "sim_time_s": f"{prop.t:.6f}",
            "physics_steps": prop.steps,
            "publications": self.published,
            "commands_accepted": self.received,
            "rejected_unknown_frame": self.rejected["unknown_frame"],
            "rejected_non_finite": self.rejected["non_finite"],
            "rejected_parameter": self.rejected["parameter"],
            "active_sources": sim.commands.active_sources,
            "timed_out_sources": sim.commands.expired,
            "late_ticks": sim.late_calls,
            "caught_up_publications": sim.caught_up,
            "slips": sim.slips,
            "slipped_s": f"{sim.slipped_ns / 1e9:.6f}",
            "paused": sim.paused,
            "integrator": prop.integrator.name,
            "net_torque_B": f"[{tau[0]:.9g}, {tau[1]:.9g}, {tau[2]:.9g}]",
        }
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if sim.slips else DiagnosticStatus.OK,
            name=f"{self.get_name()}: simulation",
            hardware_id=self.get_fully_qualified_name(),
            message="paused" if sim.paused else ("slipped behind the clock" if sim.slips
                                                 else "running"),
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
        self._diag_pub.publish(msg)

    # -- services -----------------------------------------------------------------------
    def _on_reset(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        self.sim.reset()
        resp.success = True
        resp.message = "state reset to the initial attitude and rate; held commands cleared"
        self.get_logger().info(resp.message)
        return resp

    def _on_pause(self, req: SetBool.Request, resp: SetBool.Response) -> SetBool.Response:
        self.sim.paused = bool(req.data)
        resp.success = True
        resp.message = "paused: state held" if req.data else "running"
        self.get_logger().info(resp.message)
        return resp


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sdf_rotation_ros attitude_sim``; returns the exit code."""
    try:
        spinning.run(AttitudeSim, args)
    except ConfigError as exc:
        print(f"[attitude_sim] configuration error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
