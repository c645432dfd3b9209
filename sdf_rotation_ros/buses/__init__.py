"""Simulated buses for flight software that does not speak ROS (issue 13), with no ROS
import: ports of the :class:`~sdf_rotation_ros.simulator.Simulator`, one module per bus.

- ``ccsds_udp`` (:mod:`.ccsds_udp`, packets in :mod:`.ccsds`): CCSDS Space Packets over
  UDP with cFE headers, telecommands in and telemetry out.
- ``uart`` (:mod:`.uart`, frames in :mod:`.uart_frames`): one pseudo-terminal per device.

A port is given the simulator and a throttled warning. Whatever drives the simulator (the
node's clock modes, a test) calls :meth:`BusSet.poll` before it steps, so that what a
port received acts from that step (as a ROS command does), and hands every step's
samples and sensor readings to :meth:`BusSet.emit` (the node's output sink does it after
the ROS publications), so that in lockstep everything due in a step request is on the bus
before the request's response.
"""

from __future__ import annotations

from .base import BusPort, BusSet, Warn
from .ports import open_buses
from .private import RunDir, default_run_dir

__all__ = ["BusPort", "BusSet", "RunDir", "Warn", "default_run_dir", "open_buses"]
