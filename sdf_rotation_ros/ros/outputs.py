"""The node's one output sink: the simulator's outputs out as ROS messages.

The clock modes drive the :class:`~sdf_rotation_ros.simulator.Simulator` and hand what it
returns to :meth:`OutputSink.emit`; the node creates the sink and wires it to the mode, so
no mode calls back into the node. Each output's message mapping is in :mod:`.messages`.

Publications (QoS in this module)
    ``pose`` (geometry_msgs/PoseStamped): attitude body → inertial, frame
    ``inertial_frame_id``; ``twist`` (geometry_msgs/TwistStamped): omega_B [rad/s], frame
    ``body_frame_id``; ``net_wrench`` (geometry_msgs/WrenchStamped): net force and torque,
    body frame at the CoM, whenever it changes, stamped with the step it acts from.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from . import messages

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

    def __init__(self, node: Node, sim: Simulator, config: SimConfig, warn: Warn) -> None:
        self.node = node
        self.sim = sim
        self.warn = warn
        self.published = 0
        self._fault_logged: str | None = None
        self._dropped_logged = 0
        self._pose_pub = quiet_publisher(node, PoseStamped, "pose", STATE_QOS)
        self._twist_pub = quiet_publisher(node, TwistStamped, "twist", STATE_QOS)
        self._wrench_pub = quiet_publisher(node, WrenchStamped, "net_wrench", NET_WRENCH_QOS)
        self._pose = PoseStamped()
        self._pose.header.frame_id = config.inertial_frame_id
        self._twist = TwistStamped()
        self._twist.header.frame_id = config.body_frame_id
        self._wrench = WrenchStamped()
        self._wrench.header.frame_id = config.body_frame_id

    def emit(self, samples: list[Sample]) -> None:
        """Publish ``samples`` (oldest first) and the net-wrench changes up to them."""
        for s in samples:
            messages.fill_pose(self._pose, s.stamp_ns, s.q_NB)
            messages.fill_twist(self._twist, s.stamp_ns, s.omega_B)
            self._pose_pub.publish(self._pose)
            self._twist_pub.publish(self._twist)
        self.published += len(samples)
        for t_ns, w in self.sim.take_wrench_changes():
            messages.fill_wrench(self._wrench, t_ns, w.force_B, w.torque_B)
            self._wrench_pub.publish(self._wrench)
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
