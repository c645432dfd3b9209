"""tf2_msgs, generated into the venv by scripts/build_interfaces.sh from interfaces/tf2_msgs
(PyPI has no wheel of it), is ROS 2 Jazzy's: its RIHS01 type hashes equal those rosbags
computes from its own copy of the Jazzy types, and a TFMessage goes through rclpy's
serialization."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

SHARE = Path(sys.prefix) / "share" / "tf2_msgs"


def _rosidl_hash(type_path: str) -> str:
    doc = json.loads((SHARE / f"{type_path}.json").read_text())
    name = f"tf2_msgs/{type_path}"
    (entry,) = [h for h in doc["type_hashes"] if h["type_name"] == name]
    return entry["hash_string"]


def test_types_come_from_the_venv():
    import tf2_msgs

    assert Path(tf2_msgs.__file__).is_relative_to(sys.prefix)
    assert (Path(sys.prefix) / "share/ament_index/resource_index/packages/tf2_msgs").is_file()
    assert "0.36.4" in (SHARE / "package.xml").read_text()


@pytest.mark.parametrize("msg", ["TFMessage", "TF2Error"])
def test_type_hash_equals_the_jazzy_one_rosbags_computes(msg):
    from rosbags.typesys import Stores, get_typestore

    expected = get_typestore(Stores.ROS2_JAZZY).hash_rihs01(f"tf2_msgs/msg/{msg}")
    assert expected.startswith("RIHS01_") and len(expected) == 7 + 64
    assert _rosidl_hash(f"msg/{msg}") == expected


def test_a_tf_message_round_trips_through_rclpy_serialization():
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from tf2_msgs.msg import TFMessage

    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = "inertial", "body"
    t.header.stamp.sec, t.header.stamp.nanosec = 12, 345
    t.transform.rotation.x, t.transform.rotation.w = 0.6, 0.8
    back = deserialize_message(serialize_message(TFMessage(transforms=[t, t])), TFMessage)
    assert len(back.transforms) == 2
    assert back.transforms[1].child_frame_id == "body"
    assert back.transforms[0].transform.rotation.x == 0.6
    assert TFMessage.get_fields_and_field_types() == {
        "transforms": "sequence<geometry_msgs/TransformStamped>"}
