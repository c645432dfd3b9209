"""Console-script entry points: quiet on SIGINT/SIGTERM from the very first instant.

Importing rclpy and the message packages takes about a second; a Ctrl-C in that time
would otherwise print a KeyboardInterrupt traceback. Until the node's own handlers take
over (:mod:`.spinning`), either signal ends the process with exit code 0.
"""

from __future__ import annotations

import signal
from typing import NoReturn


def _exit_quietly(_signum: int, _frame: object) -> NoReturn:
    raise SystemExit(0)


def _quiet_start() -> None:
    signal.signal(signal.SIGINT, _exit_quietly)
    signal.signal(signal.SIGTERM, _exit_quietly)


def attitude_sim() -> int:
    """``attitude_sim``: the simulator node."""
    _quiet_start()
    from .attitude_sim import main

    return main()


def attitude_monitor() -> int:
    """``attitude_monitor``: prints what attitude_sim publishes."""
    _quiet_start()
    from .attitude_monitor import main

    return main()


def record() -> int:
    """``record``: records topics into a rosbag2 bag (MCAP)."""
    _quiet_start()
    from .record import main

    return main()


def propagate() -> int:
    """``propagate``: the simulator offline, from a schedule or a bag."""
    _quiet_start()
    from .propagate import main

    return main()


def plot() -> int:
    """``plot``: PNG figures of a run (scenario CSV or bag), offline, no ROS node."""
    _quiet_start()
    from .plot import main

    return main()
