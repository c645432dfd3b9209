"""What the bag tests expect, read from rosidl's install (not from sdf_rotation_ros.bags): type
hashes and the infinite duration as rosbag2 writes it."""

from __future__ import annotations

import json
import sys
from pathlib import Path

SHARE = Path(sys.prefix) / "share"  # rosidl's share/<pkg>/msg/ of the installed wheels
INF = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE as rosbag2 writes it


def rosidl_hash(msgtype: str) -> str:
    """RIHS01 hash of ``pkg/msg/Type`` from rosidl's ``share/<pkg>/msg/<Type>.json``."""
    pkg, _, name = msgtype.split("/")
    entries = json.loads((SHARE / pkg / "msg" / f"{name}.json").read_text())["type_hashes"]
    return next(e["hash_string"] for e in entries if e["type_name"] == msgtype)
