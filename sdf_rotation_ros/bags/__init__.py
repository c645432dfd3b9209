"""rosbag2 bags without rosbag2: write MCAP bags as ``ros2 bag record`` does, read any bag.

ROS-free (no rclpy import at module level), for the offline tools and the ``record`` node.

Writing (:class:`BagWriter`) uses the ``mcap`` library, the Python sibling of the C++ MCAP
library that rosbag2's own MCAP storage plugin is built on, so the file carries exactly what
``rosbag2_storage_mcap`` (ROS 2 Jazzy) writes: profile ``ros2``, one schema per type with
encoding ``ros2msg`` and the message definition assembled from the installed ``.msg`` files
as rosbag2's ``LocalMessageDefinitionSource`` does, one channel per topic with message
encoding ``cdr`` and the metadata ``offered_qos_profiles`` / ``topic_type_hash``, a
``rosbag2`` metadata record, and beside it the ``metadata.yaml`` of bag format version 9.
The type hash (RIHS01) is the one rosidl installs (``share/<pkg>/msg/<Type>.json``).

Reading (:func:`read_messages`, :func:`read_wrench_commands`, :func:`read_wheel_commands`,
:func:`read_magnetorquer_commands`, :func:`list_topics`) uses
``rosbags``, which reads rosbag2 bags in MCAP and sqlite3 storage and deserializes CDR into
objects with attribute access (``msg.header.stamp.sec``).

Times are integer nanoseconds. ROS messages order quaternions x, y, z, w.
"""

from __future__ import annotations

from .cdr import POSE_STAMPED, TWIST_STAMPED, WRENCH_STAMPED, state_cdr
from .errors import BagError
from .qos import QosProfile, qos_profiles
from .reader import (
    BagMessage,
    FaultRecord,
    MagnetorquerRecord,
    WheelRecord,
    WrenchRecord,
    list_topics,
    read_fault_changes,
    read_magnetorquer_commands,
    read_messages,
    read_wheel_commands,
    read_wrench_commands,
)
from .typehash import message_definition, type_hash
from .writer import BagWriter

__all__ = [
    "POSE_STAMPED",
    "TWIST_STAMPED",
    "WRENCH_STAMPED",
    "BagError",
    "BagMessage",
    "BagWriter",
    "FaultRecord",
    "MagnetorquerRecord",
    "QosProfile",
    "WheelRecord",
    "WrenchRecord",
    "list_topics",
    "message_definition",
    "qos_profiles",
    "read_fault_changes",
    "read_magnetorquer_commands",
    "read_messages",
    "read_wheel_commands",
    "read_wrench_commands",
    "state_cdr",
    "type_hash",
]
