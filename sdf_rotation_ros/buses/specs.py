"""Validated bus settings (what :func:`~sdf_rotation_ros.config.build_config` makes of the
``ccsds_udp.*``, ``uart_devices`` and ``uart.*`` parameters); no ROS, no sockets."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CcsdsUdpSpec:
    """CCSDS Space Packets over UDP (cFS conventions): telecommands in on
    ``listen_address:listen_port``, telemetry out to ``telemetry_address:telemetry_port``;
    ``header`` ``cfe7`` (16-byte telemetry header) or ``cfe6`` (12 bytes); payload
    ``byte_order`` ``little`` or ``big``."""

    listen_address: str = "127.0.0.1"
    listen_port: int = 47000
    telemetry_address: str = "127.0.0.1"
    telemetry_port: int = 47001
    header: str = "cfe7"
    byte_order: str = "little"


@dataclass(frozen=True)
class UartSpec:
    """One device UART over a pseudo-terminal: the device ``name`` (an IMU, a star tracker,
    a magnetometer, a sun sensor, ``wheels`` or ``magnetorquers``), the symlink ``path`` to
    its pty (``""``: under the node's run directory), ``baud`` (8N1: ``baud / 10`` bytes/s
    enforced) and the payload ``byte_order``."""

    name: str
    path: str = ""
    baud: int = 115200
    byte_order: str = "little"
