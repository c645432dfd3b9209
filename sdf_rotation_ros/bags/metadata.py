"""The ``metadata.yaml`` of a rosbag2 bag (bag format version 9), as rosbag2 Jazzy's YAML
encoder writes it: used by the writer (:mod:`.writer`) and by :mod:`.reindex`, which rebuilds
it for a bag whose writer did not finish."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .qos import INFINITE_NS

BAG_FORMAT_VERSION = 9
ROS_DISTRO = "jazzy"

_PLAIN = re.compile(r"^[A-Za-z0-9_/.][A-Za-z0-9_/.\-]*$")
_YAML_SPECIAL = {"true", "false", "yes", "no", "on", "off", "null", "~", "y", "n"}


def _yaml_str(s: str) -> str:
    if _PLAIN.match(s) and s.lower() not in _YAML_SPECIAL and not re.match(r"^[-+.\d]", s):
        return s
    return json.dumps(s)  # a JSON string is a valid double-quoted YAML scalar


def metadata_lines(topics: Sequence[Any], t_min_ns: int, t_max_ns: int,
                   file_name: str) -> list[str]:
    """BagMetadata (bag format 9) as rosbag2 Jazzy's YAML encoder writes it, without the
    outer key, for one storage file ``file_name``. ``topics`` have ``name``, ``msgtype``,
    ``qos`` (QosProfile list), ``type_hash`` and ``count``; log times in ns."""
    count = sum(t.count for t in topics)
    start = t_min_ns if count else INFINITE_NS
    duration = t_max_ns - t_min_ns if count else 0
    lines = [
        f"version: {BAG_FORMAT_VERSION}",
        "storage_identifier: mcap",
        "duration:", f"  nanoseconds: {duration}",
        "starting_time:", f"  nanoseconds_since_epoch: {start}",
        f"message_count: {count}",
    ]
    if topics:
        lines.append("topics_with_message_count:")
        for t in topics:
            lines += [
                "  - topic_metadata:",
                f"      name: {_yaml_str(t.name)}",
                f"      type: {t.msgtype}",
                "      serialization_format: cdr",
            ]
            if t.qos:
                lines.append("      offered_qos_profiles:")
                lines += ["        " + line for p in t.qos for line in p.yaml_lines()]
            else:
                lines.append("      offered_qos_profiles: []")
            lines += [f"      type_description_hash: {_yaml_str(t.type_hash or '')}",
                      f"    message_count: {t.count}"]
    else:
        lines.append("topics_with_message_count: []")
    lines += [
        'compression_format: ""',
        'compression_mode: ""',
        "relative_file_paths:", f"  - {file_name}",
        "files:",
        f"  - path: {file_name}",
        "    starting_time:", f"      nanoseconds_since_epoch: {start}",
        "    duration:", f"      nanoseconds: {duration}",
        f"    message_count: {count}",
        "custom_data: ~",
        f"ros_distro: {ROS_DISTRO}",
    ]
    return lines


def write_metadata_yaml(directory: Path, lines: Sequence[str]) -> Path:
    """Write ``directory/metadata.yaml`` from :func:`metadata_lines` and fsync it."""
    meta = directory / "metadata.yaml"
    with open(meta, "w", encoding="utf-8") as fh:
        fh.write("rosbag2_bagfile_information:\n")
        fh.write("".join(f"  {line}\n" for line in lines))
        fh.flush()
        os.fsync(fh.fileno())
    return meta
