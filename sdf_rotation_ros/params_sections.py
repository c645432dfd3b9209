"""Which sections of a ROS 2 parameter file rcl applies to a node (no ROS import).

Used by :func:`.config.load_params_file` (offline tools) and by the node's start-up checks
(:mod:`.ros.startup`), so that both refuse a file whose sections for a node of this name are
all keyed for another namespace, with the same one line.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from .core.checks import shown


def _section_applies(key: str, fqn: str) -> bool:
    """Whether rcl applies the params-file section ``key`` to the node ``fqn``: a leading
    '/' is implied, ``/*`` is one name token and ``/**`` any number (rclpy's node.cpp)."""
    pattern = (key if key.startswith("/") else "/" + key).replace("/*", r"(/\w+)")
    try:
        return re.fullmatch(pattern, fqn, re.ASCII) is not None
    except re.error:
        return False


def unapplied_section(path: str, fqn: str, names: Iterable[str]) -> str | None:
    """Why params file ``path`` misses this node: it has sections for nodes called one of
    ``names`` and rcl applies none of them to ``fqn``; None if it does not."""
    import yaml

    from .yaml_safe import NoAliasLoader, safe_load

    try:
        with open(path, encoding="utf-8") as fh:
            doc = safe_load(fh, NoAliasLoader)
    except (OSError, ValueError, yaml.YAMLError):
        return None  # rcl read it: its own parser decides what it holds
    if not isinstance(doc, dict):
        return None
    keys = [k for k in doc if isinstance(k, str)]
    named = [k for k in keys if k.rstrip("/").rpartition("/")[2] in set(names)]
    if not named or any(_section_applies(k, fqn) for k in named):
        return None
    key = named[0]
    return (f"--params-file {shown(path)}: its section {shown(key)} is for the node "
            f"{shown('/' + key.lstrip('/'))}, not this node {fqn}, so none of it applies; "
            f"key it '{fqn}:' (or '/**:' for every node)")
