"""Opening the ports a configuration enables (:func:`open_buses`), re-exported by the
package; its own module so that a driver inside the package (``lockstep.py``) imports it
downward, not from the package."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .base import BusPort, BusSet, Warn
from .private import RunDir

if TYPE_CHECKING:
    from ..config import SimConfig
    from ..simulator import Simulator


def open_buses(config: SimConfig, sim: Simulator, warn: Warn,
               run_dir: str | RunDir) -> BusSet:
    """The ports ``config`` enables, open (sockets bound, ptys created) on ``sim``;
    ``run_dir`` holds the default pty symlinks (made private: :mod:`.private`).
    ``ConfigError`` (one line) if one cannot open (a port in use, a path that cannot be
    made or is not safe, two devices on one file); the ports opened are closed again."""
    # The ports are imported here, not above: config imports .specs, which runs this file
    # first, and the ports import config.
    from ..config import ConfigError
    from ..core.checks import clip
    from .ccsds_udp import CcsdsUdpPort
    from .private import real_link_path
    from .uart import UartPort, link_path

    taken: dict[str, tuple[str, str]] = {}  # real file of a link -> (device, its path)
    for spec in config.uarts:
        path = link_path(spec, run_dir)
        real = real_link_path(path)
        if real in taken:
            other, other_path = taken[real]
            raise ConfigError(f"parameter 'uart.{spec.name}.path': {clip(path, 120)!r} is the "
                              f"same file as uart.{other}.path {clip(other_path, 120)!r} "
                              f"({clip(real, 120)!r}): one link per device")
        taken[real] = (spec.name, path)
    ports: list[BusPort] = []
    try:
        if config.ccsds_udp is not None:
            ports.append(CcsdsUdpPort(config.ccsds_udp, sim, warn))
        if config.uarts:
            ports.extend(UartPort(spec, sim, warn, run_dir) for spec in config.uarts)
    except BaseException:
        BusSet(ports).close()
        raise
    return BusSet(ports)

