"""Batches of runs spread over Dask distributed (or run in this process).

- ``workers == 0`` and no scheduler: in this process, batch after batch;
- no scheduler: an embedded ``LocalCluster`` of ``workers`` single-threaded worker
  processes on 127.0.0.1 (no dashboard), started and stopped here;
- ``scheduler``: an existing cluster (``tcp://HOST:PORT`` or a scheduler file).

A task is a batch of runs (:func:`.runner.run_batch`); its rows come back to this client,
which writes them (workers need no shared disk). A worker that dies costs its batch only:
Dask runs it again on another worker, and a row that arrives twice is kept once.
"""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Callable, Sequence

from ..core.checks import shown
from . import runner
from .campaign import Campaign, CampaignError
from .runner import RunResult

MAX_SCHEDULER_FILE = 1 << 20  # bytes: a scheduler file is a small JSON object

# Physics steps per task, about 3 s here: a rigid body runs ~200 000 steps/s through
# propagate.run; with wheels, a disturbance torque or sensors (the gyrostat path and the
# device models) about 4 times fewer.
TASK_STEPS = 600_000
DEVICE_COST = 4
# A run through the compiled kernel costs about a tenth of one through the simulator
# (bench/campaign.py: 13.5x at 1000 x 600 s, the draw included): ten times the runs a task.
KERNEL_GAIN = 10


def batch_size(c: Campaign, pending: int, workers: int) -> int:
    """Runs per task: ``c.batch_size``, else about :data:`TASK_STEPS` physics steps
    through the simulator (:data:`DEVICE_COST` times fewer with devices;
    :data:`KERNEL_GAIN` times more when the compiled kernel runs the campaign), and at
    least two tasks per worker while there are enough runs."""
    if c.batch_size is not None:
        return c.batch_size
    nominal = c.nominal
    cost = DEVICE_COST if (nominal.has_dynamics_devices or nominal.imus
                           or nominal.star_trackers) else 1
    gain = KERNEL_GAIN if runner.uses_kernel(c) else 1
    size = max(1, gain * TASK_STEPS // (cost * max(1, c.n_steps)))
    if workers > 0:
        size = min(size, max(1, math.ceil(pending / (2 * workers))))
    return size


def batches(pending: Sequence[int], size: int) -> list[list[int]]:
    """``pending`` run indices cut into consecutive batches of ``size``."""
    return [list(pending[k:k + size]) for k in range(0, len(pending), size)]


def _address(text: str) -> str | None:
    """Why ``text`` is not a Dask address (``tcp://HOST:PORT``, ``HOST:PORT``, another
    protocol's ``PROTO://...``), or None."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        proto, loc = parse_address(text, strict=False)
        if proto in ("tcp", "tls", "ucx"):
            host, port = parse_host_port(loc)
            if not host or not 0 < int(port) < 65536:
                return "no host or a port outside 1 ... 65535"
    except (ValueError, TypeError) as exc:
        return str(exc).splitlines()[0] if str(exc) else "not an address"
    return None


def scheduler_address(scheduler: str) -> str:
    """The address ``--scheduler`` names: an address (``tcp://HOST:PORT``) as given, or a
    scheduler file's (the JSON a ``dask scheduler --scheduler-file`` writes, its
    ``address``); a :class:`CampaignError` naming the option otherwise."""
    import json

    where = f"--scheduler {shown(scheduler)}"
    if os.path.exists(scheduler):
        if not os.path.isfile(scheduler):
            raise CampaignError(f"{where}: not a scheduler file (a directory?)")
        try:
            with open(scheduler, "rb") as fh:
                raw = fh.read(MAX_SCHEDULER_FILE + 1)
        except OSError as exc:
            raise CampaignError(f"{where}: cannot read the scheduler file: "
                                f"{exc.strerror}") from None
        try:
            if len(raw) > MAX_SCHEDULER_FILE:
                raise ValueError(f"over {MAX_SCHEDULER_FILE} bytes")
            doc = json.loads(raw.decode("utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise CampaignError(f"{where}: not a scheduler file (JSON with an 'address'): "
                                f"{str(exc).splitlines()[0][:120]}") from None
        address = doc.get("address") if isinstance(doc, dict) else None
        if not isinstance(address, str):
            raise CampaignError(f"{where}: not a scheduler file: no 'address' string in "
                                "its JSON object")
        if (why := _address(address)) is not None:
            raise CampaignError(f"{where}: the scheduler file's address {shown(address)} "
                                f"is not usable: {why}")
        return address
    if "://" not in scheduler and ("/" in scheduler or scheduler.endswith(".json")):
        raise CampaignError(f"{where}: no such scheduler file")
    if (why := _address(scheduler)) is not None:
        raise CampaignError(f"{where}: neither a scheduler address (tcp://HOST:PORT) nor a "
                            f"scheduler file ({why})")
    return scheduler


def _run_batch(c: Campaign, indices: list[int]) -> list[RunResult]:
    return runner.run_batch(c, indices)


def execute(c: Campaign, pending: Sequence[int], on_batch: Callable[[list[RunResult]], None],
            workers: int, scheduler: str | None = None, size: int | None = None) -> None:
    """Run ``pending`` in batches, calling ``on_batch`` with each finished batch's results
    (in the order they finish)."""
    if not pending:
        return
    if scheduler is None and workers == 0:
        for b in batches(pending, size or batch_size(c, len(pending), 0)):
            on_batch(runner.run_batch(c, b))  # looked up per call: tests wrap it
        return
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    else:
        address = scheduler_address(scheduler)
        try:
            client = Client(address)
        except (OSError, TimeoutError, ValueError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise CampaignError(f"--scheduler {shown(scheduler)}: cannot connect to "
                                f"{shown(address)}: {first[:200]}") from None
    try:
        n = workers or max(1, len(client.scheduler_info().get("workers", {})))
        parts = batches(pending, size or batch_size(c, len(pending), n))
        tag = uuid.uuid4().hex[:12]
        futures = [client.submit(_run_batch, c, b, pure=False,
                                 key=f"montecarlo-{tag}-{b[0]}-{b[-1]}") for b in parts]
        for fut in as_completed(futures):
            on_batch(fut.result())
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
