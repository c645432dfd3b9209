"""The node's fault parameters (issue 23), with no ROS import: ``faults.<device>.mode`` and
``.value`` (declared from :func:`sdf_rotation_ros.config.fault_param_specs`) read into
faults and checked. Apart from ``config.py`` so that the configuration does not import the
fault table (which imports it)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from . import faults
from .config import FAULTS_PREFIX, ConfigError, SimConfig
from .core.checks import shown
from .faults import Fault, FaultError


def fault_numbers(device: str, value: Any) -> tuple[float, ...]:
    """``value`` (a fault parameter's, kept while the mode is none) as finite numbers;
    :class:`~sdf_rotation_ros.faults.FaultError` (one line) otherwise."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise FaultError(f"{device}: value {shown(value)} is not a list of numbers")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise FaultError(f"{device}: value {shown(list(value))} is not a list of numbers")
        if not math.isfinite(float(v)):
            raise FaultError(f"{device}: value {v!r} is not finite")
        out.append(float(v))
    return tuple(out)


def initial_faults(config: SimConfig, values: Mapping[str, Any]) -> tuple[Fault, ...]:
    """The faults ``values`` sets from the start (``faults.<device>.mode`` other than
    none), validated (:func:`sdf_rotation_ros.faults.check`); a bad one is a
    :class:`ConfigError` naming the parameter. A value given with mode none must be a list
    of finite numbers (kept for a later mode)."""
    out = []
    for device in faults.device_order(config):
        p = f"{FAULTS_PREFIX}.{device}"
        mode, value = values.get(f"{p}.mode", "none"), values.get(f"{p}.value", [])
        try:
            numbers = fault_numbers(device, [] if value is None else value)
            name = faults.mode_name(mode)
            if name == "none":
                continue  # a value kept for a later mode
            out.append(faults.check(config, device, name, numbers))
        except faults.FaultError as exc:
            raise ConfigError(f"parameters '{p}.mode' / '{p}.value': {exc}") from None
    return tuple(out)
