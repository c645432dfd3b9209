"""Suite-wide set-up: DDS stays on loopback, and this run gets its own ROS domain.

Both variables are set here, before any test module imports rclpy, and are inherited by
every node the tests start as a subprocess.
"""

import os
import sys
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# One domain per run (0..101 are the valid ids with the default port mapping); CI can pin it.
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))

sys.path.insert(0, str(Path(__file__).resolve().parent))


def pytest_sessionfinish(session, exitstatus):
    """Shut rclpy down before the interpreter tears its modules down: an orderly context
    shutdown instead of native destructors running in whatever order finalization picks."""
    rclpy = sys.modules.get("rclpy")
    if rclpy is not None and rclpy.ok():
        rclpy.shutdown()
