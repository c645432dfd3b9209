"""The node's one output sink: the simulator's outputs out as ROS messages.

The clock modes drive the :class:`~sdf_rotation_ros.simulator.Simulator` and hand what it
returns to :meth:`OutputSink.emit`; the node creates the sink and wires it to the mode, so
no mode calls back into the node. Each output's message mapping is in :mod:`.messages`.

Publications (QoS in this module)
    ``pose`` (geometry_msgs/PoseStamped): attitude body → inertial, frame
    ``inertial_frame_id``; ``twist`` (geometry_msgs/TwistStamped): omega_B [rad/s], frame
    ``body_frame_id``; ``net_wrench`` (geometry_msgs/WrenchStamped): net force and torque,
    body frame at the CoM, whenever it changes, stamped with the step it acts from.
Devices (when configured)
    ``attitude_lvlh`` (PoseStamped): body → LVLH, frame ``<body_frame_id>_lvlh``, with every
    publication; ``wheels/state`` (sensor_msgs/JointState): angle, speed, applied motor
    torque per wheel, and ``magnetorquers/state`` (JointState): effort = applied dipole
    [A m²] per magnetorquer, both with every publication; each sensor under its own name
    at its rate (``<imu>`` sensor_msgs/Imu, ``<star tracker>``
    geometry_msgs/PoseWithCovarianceStamped, ``<magnetometer>`` sensor_msgs/MagneticField,
    ``<coarse sun sensor>`` sensor_msgs/Illuminance, ``<fine sun sensor>``
    geometry_msgs/Vector3Stamped: see :mod:`.device_publishers`); ``/tf``
    (tf2_msgs/TFMessage): inertial → body (and inertial → LVLH) with every publication;
    ``/tf_static``: body → each IMU, star tracker, wheel, magnetometer, sun sensor and
    magnetorquer frame, once.
Faults (issue 23)
    ``faults`` (diagnostic_msgs/DiagnosticArray, :data:`FAULTS_QOS`: latched): the active
    faults, one WARN status per faulted device (:func:`.messages.make_faults`), stamped
    with the simulation time the change acts from; republished with the whole set on every
    change (an empty array when the last is cleared, after a reset) and once when the
    simulation starts (:meth:`OutputSink.publish_faults`).
Buses (when configured)
    the same samples and readings go to :class:`~sdf_rotation_ros.buses.BusSet` after the
    ROS publications.
Last-line guard (issue 19)
    a sample or reading with a non-finite number is published nowhere (neither ROS nor the
    buses): it is dropped and counted (``dropped_non_finite_samples``,
    ``dropped_non_finite_readings`` in ``/diagnostics``, :meth:`OutputSink.snapshot`), with
    a warning at most once a second. Start-up validation (``config.py``) refuses the
    configurations known to produce one; the guard is for what it cannot foresee.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from ..buses import BusSet
from ..core import quaternion as quat
from ..faults import Fault, device_order
from ..output_guard import finite_outputs
from . import messages
from .device_publishers import MagnetorquerStatePublisher, reading_publishers, static_frames

if TYPE_CHECKING:
    from ..config import SimConfig
    from ..simulator import Sample, Simulator

# State out: reliable so that `ros2 bag record` and `ros2 topic echo` (both reliable by
# default) receive it; keep-last 10, and a catch-up burst is cut to that depth.
STATE_DEPTH = 10
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_DEPTH,
                       reliability=ReliabilityPolicy.RELIABLE)
# net_wrench: transient local too, so a late joiner (a translational model, a recorder)
# gets the net in force and the grid's start (published when the grid starts).
NET_WRENCH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_DEPTH,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /tf and /tf_static as tf2_ros's broadcasters offer them (keep-last 100; static: depth 1,
# transient local, so that a late listener gets them).
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE)
TF_STATIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
# faults: latched (a late joiner gets the set in force): reliable, transient local, depth 1
FAULTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
FAULTS_TOPIC = "faults"
QUIET_PUBLISHER = PublisherEventCallbacks(use_default_callbacks=False)

Warn = Callable[[str, str], None]  # (key, text): a warning logged at most once a second


def quiet_publisher(node: Node, msg_type: type, topic: str, qos: QoSProfile | int
                    ) -> Publisher:
    """A publisher without rclpy's default event handlers (incompatible QoS or type):
    each is a waitable the executor polls on every wait (12 of the node's 13), ~45 µs
    per callback in all; a mismatched subscriber still logs it on its side."""
    return node.create_publisher(msg_type, topic, qos, event_callbacks=QUIET_PUBLISHER)


class OutputSink:
    """Publishes the simulator's samples and net-wrench changes; logs a new fault once."""

    def __init__(self, node: Node, sim: Simulator, config: SimConfig, warn: Warn,
                 buses: BusSet | None = None) -> None:
        self.node = node
        self.buses = buses if buses is not None else BusSet()
        self.sim = sim
        self.warn = warn
        self.published = 0
        self._fault_logged: str | None = None
        self._dropped_logged = 0
        self.non_finite_samples = 0  # dropped by the last-line guard (finite_outputs)
        self.non_finite_readings = 0
        self._pose_pub = quiet_publisher(node, PoseStamped, "pose", STATE_QOS)
        self._twist_pub = quiet_publisher(node, TwistStamped, "twist", STATE_QOS)
        self._wrench_pub = quiet_publisher(node, WrenchStamped, "net_wrench", NET_WRENCH_QOS)
        self._pose = PoseStamped()
        self._pose.header.frame_id = config.inertial_frame_id
        self._twist = TwistStamped()
        self._twist.header.frame_id = config.body_frame_id
        self._wrench = WrenchStamped()
        self._wrench.header.frame_id = config.body_frame_id
        self.devices = DeviceOutputs(node, config)
        self._device_order = {d: i for i, d in enumerate(device_order(config))}
        self._faults_pub = quiet_publisher(node, DiagnosticArray, FAULTS_TOPIC, FAULTS_QOS)
        self._active_faults: dict[str, tuple[int, Fault]] = {}  # device -> (since, fault)
        self._faults_published = False
        self._resets_seen = sim.counters["resets"]
        self.fault_changes = 0  # faults-topic publications
        # called after a reset was seen (the node sets its faults.* parameters back)
        self.on_faults_reset: Callable[[], None] | None = None

    def snapshot(self) -> dict[str, int]:
        """The guard's counters, for ``/diagnostics``."""
        return {"dropped_non_finite_samples": self.non_finite_samples,
                "dropped_non_finite_readings": self.non_finite_readings}

    def publish_faults(self) -> None:
        """The fault changes since the last call on ``faults`` (one message per time a
        change acts from, with the whole set then in force); an empty or unchanged set once
        at the first call and after a reset; then :attr:`on_faults_reset` after a reset."""
        changes = self.sim.take_fault_changes()
        resets = self.sim.counters["resets"]
        reset, self._resets_seen = resets != self._resets_seen, resets
        for i, (t_ns, fault) in enumerate(changes):
            if fault.active:
                self._active_faults[fault.device] = (t_ns, fault)
            else:
                self._active_faults.pop(fault.device, None)
            if i + 1 == len(changes) or changes[i + 1][0] != t_ns:
                self._publish_fault_set(t_ns)
        if not self._faults_published or (reset and not changes):
            self._publish_fault_set(self.sim.time_ns)
        if reset and self.on_faults_reset is not None:
            self.on_faults_reset()

    def _publish_fault_set(self, t_ns: int) -> None:
        active = sorted(self._active_faults.values(), key=lambda e: self._order(e[1].device))
        self._faults_pub.publish(messages.make_faults(
            t_ns, active, self.node.get_fully_qualified_name()))
        self._faults_published = True
        self.fault_changes += 1

    def _order(self, device: str) -> int:
        order = self._device_order
        return order.get(device, len(order))

    def fault_lines(self) -> dict[str, str]:
        """``/diagnostics`` lines: one per active fault (``fault.<device>``)."""
        return {f"fault.{f.device}": f"{f.mode} {messages.fault_value_text(f.value)} since "
                f"{messages.seconds_text(t)} s"
                for t, f in sorted(self._active_faults.values(),
                                   key=lambda e: self._order(e[1].device))}

    def emit(self, samples: list[Sample]) -> None:
        """Publish ``samples`` (oldest first) and the net-wrench changes up to them; a
        sample or reading that is not finite is dropped and counted (:func:`finite_outputs`)."""
        samples, readings, bad_s, bad_r = finite_outputs(samples, self.sim.take_readings())
        if bad_s or bad_r:
            self.non_finite_samples += bad_s
            self.non_finite_readings += bad_r
            self.warn("non_finite", f"non-finite output dropped, not published: "
                      f"{self.non_finite_samples} samples and {self.non_finite_readings} "
                      "sensor readings so far (dropped_non_finite_* in /diagnostics)")
        for s in samples:
            messages.fill_pose(self._pose, s.stamp_ns, s.q_NB)
            messages.fill_twist(self._twist, s.stamp_ns, s.omega_B)
            self._pose_pub.publish(self._pose)
            self._twist_pub.publish(self._twist)
        self.published += len(samples)
        self.devices.emit(samples, readings)
        self.buses.emit(samples, readings)
        for t_ns, w in self.sim.take_wrench_changes():
            messages.fill_wrench(self._wrench, t_ns, w.force_B, w.torque_B)
            self._wrench_pub.publish(self._wrench)
        self.publish_faults()
        dropped = self.sim.dropped
        if dropped != self._dropped_logged:
            self.warn("dropped", f"fell behind the clock: {dropped} publications of catch-up "
                      f"bursts dropped so far (a burst keeps the newest {STATE_DEPTH}, what a "
                      f"keep-last-{STATE_DEPTH} subscriber keeps)")
            self._dropped_logged = dropped
        fault = self.sim.fault
        if fault != self._fault_logged:
            if fault is not None:
                self.node.get_logger().error(f"state envelope: {fault}; ~/reset recovers")
            self._fault_logged = fault


class DeviceOutputs:
    """The device layer's publications (none when no device is configured)."""

    def __init__(self, node: Node, config: SimConfig) -> None:
        cfg = config
        inertial, body = cfg.inertial_frame_id, cfg.body_frame_id
        self._lvlh_pub = self._wheels_pub = self._tf_pub = None
        if cfg.orbit is not None:
            self.lvlh_frame_id = f"{body}_lvlh"
            self._lvlh_pub = quiet_publisher(node, PoseStamped, "attitude_lvlh", STATE_QOS)
            self._lvlh = PoseStamped()
            self._lvlh.header.frame_id = self.lvlh_frame_id
        if cfg.wheels:
            self._wheels_pub = quiet_publisher(node, JointState, "wheels/state", STATE_QOS)
            self._wheels = JointState()
            self._wheels.name = list(cfg.wheel_names)
        # per-sample magnetorquers/state; a publisher per sensor, by its (unique) name
        self._torquers = (MagnetorquerStatePublisher(quiet_publisher, node, STATE_QOS, cfg)
                          if cfg.magnetorquers else None)
        self._sensors = reading_publishers(quiet_publisher, node, STATE_QOS, cfg)
        if cfg.publish_tf:
            self._tf_pub = quiet_publisher(node, TFMessage, "/tf", TF_QOS)
            self._tf_body = messages.make_transform(inertial, body, 0, quat.IDENTITY)
            self._tf = TFMessage(transforms=[self._tf_body])
            if self._lvlh_pub is not None:
                self._tf_lvlh = messages.make_transform(inertial, self.lvlh_frame_id, 0,
                                                        quat.IDENTITY)
                self._tf.transforms.append(self._tf_lvlh)
            static = static_frames(cfg)
            if static:
                # latched: published once, kept for late joiners (stamp 0: valid at all times)
                self._tf_static_pub = quiet_publisher(node, TFMessage, "/tf_static",
                                                      TF_STATIC_QOS)
                self._tf_static_pub.publish(TFMessage(transforms=static))

    def emit(self, samples: list[Sample], readings: list) -> None:
        """Per sample: attitude_lvlh, wheels/state, magnetorquers/state, /tf; then the
        sensor readings (each by its device's publisher, :mod:`.device_publishers`)."""
        for s in samples:
            if self._lvlh_pub is not None and s.q_LB is not None:
                messages.fill_pose(self._lvlh, s.stamp_ns, s.q_LB)
                self._lvlh_pub.publish(self._lvlh)
            if self._wheels_pub is not None and s.wheels is not None:
                w = s.wheels
                messages.fill_joint_state(self._wheels, s.stamp_ns, w.angle_rad,
                                          w.speed_rad_s, w.torque_Nm)
                self._wheels_pub.publish(self._wheels)
            if self._torquers is not None:
                self._torquers.emit(s)
            if self._tf_pub is not None:
                messages.fill_transform(self._tf_body, s.stamp_ns, s.q_NB)
                if self._lvlh_pub is not None and s.q_LB is not None:
                    q_NL = quat.multiply(s.q_NB, quat.conjugate(s.q_LB))
                    messages.fill_transform(self._tf_lvlh, s.stamp_ns, q_NL)
                self._tf_pub.publish(self._tf)
        for r in readings:
            self._sensors[r.name].publish(r)
