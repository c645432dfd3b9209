"""Console entry points: SIGINT and SIGTERM end the process with exit code 0 at any instant
(``propagate``: with one line and exit code 130 / 143, see :func:`propagate`).

A process started by the launcher (``bin/attitude_sim``) has both signals blocked from its
first instant: a signal sent while the interpreter starts stays pending. The process then
goes through three phases, each with its own way to honour a signal:

1. :func:`quiet_start`, first thing here: until rclpy is initialised nothing exists outside
   the process, so a signal ends it at once (``os._exit(0)``), whatever it is importing.
   The handlers are installed before the signals are unblocked, so a pending one arrives
   at a handler. A handler never raises: an exception raised inside an import (numpy's,
   say) left half-imported modules, misleading import errors, and was lost when the code
   it interrupted swallowed it.
2. :func:`.spinning.run` takes over: a signal sets a flag, the callback in progress
   finishes, the node is destroyed and rclpy shut down (other nodes see it leave).
3. :func:`finish`: with that done, the process ends with ``os._exit``. The interpreter's
   own finalization, skipped, took 0.17 s here (up to 1.3 s under load: it joins DDS's
   threads) and began by restoring the default action of both signals, so that a signal
   in it ended the process with -SIGINT / -SIGTERM.

Started without the launcher (``python -m``, a plain console script), phase 1 begins only
once the interpreter has started (about 40 ms here, twice: the ROS wheels re-exec Python).
"""

from __future__ import annotations

import os
import signal
import sys
from types import FrameType
from typing import NoReturn

from .interrupts import SIGNALS, Interrupted, interrupt


def _exit_now(_signum: int, _frame: FrameType | None) -> NoReturn:
    os._exit(0)


def quiet_start() -> None:
    """Phase 1: a signal ends the process at once with exit code 0; then unblock both
    signals (the launcher blocked them), delivering one that is pending."""
    for s in SIGNALS:
        signal.signal(s, _exit_now)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)


def finish(code: int) -> NoReturn:
    """Phase 3: flush what was printed and end the process with ``code``, skipping the
    interpreter's finalization (see the module docstring)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more to say
            pass
    try:  # and C's stdio buffers: rcutils logs through them (to stdout if so configured)
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
    os._exit(code)


def attitude_sim() -> NoReturn:
    """``attitude_sim``: the simulator node."""
    quiet_start()
    from .ros.startup import StartupError, check_rmw_implementation

    try:
        check_rmw_implementation()  # before rclpy loads rcl, which checks it and exits 102
    except StartupError as exc:
        print(f"[attitude_sim] {exc.heading}: {exc}", file=sys.stderr)
        finish(2)
    from .ros.attitude_sim import main

    finish(main())


def attitude_monitor() -> NoReturn:
    """``attitude_monitor``: prints what attitude_sim publishes."""
    quiet_start()
    from .ros.attitude_monitor import main

    finish(main())


# The offline tools write files (a bag, a CSV) and clean up on the way out: a signal
# before their own handling raises SystemExit there, as it did for every entry point
# (record, plot); propagate says it was interrupted (:class:`.interrupts.Interrupted`).
def _exit_quietly(_signum: int, _frame: FrameType | None) -> NoReturn:
    raise SystemExit(0)


def _quiet_start() -> None:
    for s in SIGNALS:
        signal.signal(s, _exit_quietly)


def record() -> int:
    """``record``: records topics into a rosbag2 bag (MCAP)."""
    _quiet_start()
    from .tools.record import main

    return main()


def propagate() -> int:
    """``propagate``: the simulator offline, from a schedule or a bag; SIGINT / SIGTERM end
    it with one line and exit code 130 / 143, nothing written."""
    for s in SIGNALS:
        signal.signal(s, interrupt)
    try:
        from .tools.propagate import main

        return main()
    except Interrupted as exc:
        name = signal.Signals(exc.signum).name
        print(f"propagate: interrupted by {name}: stopped, nothing written", file=sys.stderr)
        return 128 + exc.signum


def plot() -> int:
    """``plot``: PNG figures of a run (scenario CSV or bag), offline, no ROS node."""
    _quiet_start()
    from .tools.plot import main

    return main()


def montecarlo() -> int:
    """``montecarlo``: a Monte Carlo campaign of offline runs (Dask distributed); SIGINT /
    SIGTERM stop it with one line and exit code 130 / 143, the finished batches' rows kept
    (``--resume`` continues)."""
    for s in SIGNALS:
        signal.signal(s, interrupt)
    try:
        from .tools.montecarlo import main

        return main()
    except (Interrupted, KeyboardInterrupt) as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        print(f"montecarlo: interrupted by {signal.Signals(signum).name}: the finished "
              "batches are in runs.parquet (--resume continues)", file=sys.stderr)
        return 128 + signum


def reindex() -> int:
    """``reindex``: makes an unfinished MCAP bag (killed recording, full disk) readable."""
    _quiet_start()
    from .bags.reindex import main

    return main()
