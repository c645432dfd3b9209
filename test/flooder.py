"""Test helper process: send WrenchStamped on ``wrench`` as fast as it can until SIGINT.

Reliable, keep-last 10 (the ROS default a flight software would use), frame_id "" (body
axes at the centre of mass), a tiny torque about z alternating in sign. Prints
``FLOODING`` once a subscription is matched and ``SENT <n>`` when it stops. The DDS
environment (loopback, this run's ROS_DOMAIN_ID) is inherited from the test process.
"""

import os
import signal
import sys
import threading

if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST" or not os.environ.get(
        "ROS_DOMAIN_ID"):
    sys.exit("flooder: DDS environment not set up; refusing to start rclpy")

import rclpy  # after the environment check
from geometry_msgs.msg import WrenchStamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions


def main() -> int:
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"test_flooder_{os.getpid()}")
    pub = node.create_publisher(WrenchStamped, sys.argv[1] if len(sys.argv) > 1 else "wrench",
                                QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                           reliability=ReliabilityPolicy.RELIABLE))
    while pub.get_subscription_count() == 0 and not stop.wait(0.01):
        pass
    print("FLOODING", flush=True)
    msg = WrenchStamped()
    sent = 0
    while not stop.is_set():
        msg.wrench.torque.z = 1e-6 if sent & 1 else -1e-6
        pub.publish(msg)
        sent += 1
    print(f"SENT {sent}", flush=True)
    node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
