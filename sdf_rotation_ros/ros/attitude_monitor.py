"""The ``attitude_monitor`` node: prints what attitude_sim publishes, once a second.

For a machine without the ``ros2`` CLI (``ros2 topic echo`` does the same and more).

Inputs
    ``pose`` (geometry_msgs/PoseStamped), ``twist`` (geometry_msgs/TwistStamped).
Output
    One line a second on stdout: stamp [s], attitude (x, y, z, w, body → inertial) and its
    rotation angle from identity [deg], omega_B [rad/s], and the message rate [Hz].
"""

from __future__ import annotations

import math
import sys

from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ..core import quaternion as quat
from . import spinning


class AttitudeMonitor(Node):
    """Keeps the latest pose and twist and prints a summary line every second."""

    def __init__(self) -> None:
        super().__init__("attitude_monitor")
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pose: PoseStamped | None = None
        self.twist: TwistStamped | None = None
        self.count = 0
        self.create_subscription(PoseStamped, "pose", self._on_pose, qos)
        self.create_subscription(TwistStamped, "twist", self._on_twist, qos)
        self.create_timer(1.0, self._print)

    def _on_pose(self, msg: PoseStamped) -> None:
        self.pose = msg
        self.count += 1

    def _on_twist(self, msg: TwistStamped) -> None:
        self.twist = msg

    def _print(self) -> None:
        if self.pose is None or self.twist is None:
            print("waiting for pose and twist …", flush=True)
            return
        o = self.pose.pose.orientation
        w = self.twist.twist.angular
        stamp = self.pose.header.stamp.sec + 1e-9 * self.pose.header.stamp.nanosec
        angle = math.degrees(quat.angle_between(quat.IDENTITY, (o.w, o.x, o.y, o.z)))
        print(
            f"t={stamp:.3f} s  q_xyzw=[{o.x:+.6f}, {o.y:+.6f}, {o.z:+.6f}, {o.w:+.6f}] "
            f"({angle:.3f} deg)  omega_B=[{w.x:+.6f}, {w.y:+.6f}, {w.z:+.6f}] rad/s  "
            f"{self.count} Hz",
            flush=True,
        )
        self.count = 0


def main(args: list[str] | None = None) -> int:
    """Entry point of ``attitude_monitor``."""
    spinning.run(AttitudeMonitor, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
