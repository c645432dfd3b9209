"""The campaign's output directory: ``runs.parquet`` (one row per run, rewritten
atomically after every batch: a temporary file, fsync, rename), ``campaign.yaml`` (the
resolved campaign: ``--resume`` refuses a changed one) and, when asked for,
``trajectories/run_NNNNNN.parquet`` (one file per run, written before its row).
A crash at any instant leaves the last complete table; ``--resume`` skips its runs."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .campaign import Campaign, CampaignError, same_campaign
from .runner import RunResult

RUNS = "runs.parquet"
CAMPAIGN = "campaign.yaml"
TRAJECTORIES = "trajectories"


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.partial-{os.getpid()}")
    try:
        write(str(tmp))
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def read_runs(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The rows of a ``runs.parquet`` (sorted by run)."""
    import pyarrow.parquet as pq

    return pq.read_table(str(path)).to_pylist()


class Store:
    """``OUTPUT``: what is done, and the rows as batches finish."""

    def __init__(self, output: str, campaign: Campaign, resume: bool) -> None:
        import yaml

        from ..yaml_safe import safe_load

        self.dir = Path(output)
        self.campaign = campaign
        self.rows: dict[int, dict[str, Any]] = {}
        meta = self.dir / CAMPAIGN
        if meta.exists():
            if not resume:
                raise CampaignError(f"--output {output}: holds a campaign already (--resume "
                                    "continues it; or choose another directory)")
            with open(meta, encoding="utf-8") as fh:
                old = safe_load(fh) or {}
            if diff := same_campaign(old, campaign.resolved):
                raise CampaignError(f"--resume: the campaign changed since {meta} was "
                                    f"written (key {diff[0]!r}): give another --output")
            if (self.dir / RUNS).exists():
                for r in read_runs(self.dir / RUNS):
                    self.rows[int(r["run"])] = r
        elif self.dir.exists() and any(self.dir.iterdir()):
            raise CampaignError(f"--output {output}: exists and is not a campaign's output")
        self.dir.mkdir(parents=True, exist_ok=True)
        if campaign.trajectories:
            (self.dir / TRAJECTORIES).mkdir(exist_ok=True)
        text = yaml.safe_dump(campaign.resolved, sort_keys=True)
        _atomic(meta, lambda p: Path(p).write_text(text, encoding="utf-8"))

    def done(self) -> set[int]:
        """Indices of the runs with a row on disk."""
        return set(self.rows)

    def add(self, results: Iterable[RunResult]) -> int:
        """Write a finished batch (trajectories, then the table); the rows new to it."""
        new = 0
        for res in results:
            i = int(res.row["run"])
            if i in self.rows:
                continue  # a batch Dask ran twice: every row exactly once
            if res.trajectory is not None:
                self._trajectory(i, res.trajectory)
            self.rows[i] = res.row
            new += 1
        if new:
            self._write()
        return new

    def _write(self) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = [self.rows[i] for i in sorted(self.rows)]
        table = pa.Table.from_pylist(rows)
        _atomic(self.dir / RUNS, lambda p: pq.write_table(table, p))

    def _trajectory(self, i: int, tr: dict) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        q, w = tr["q"], tr["omega"]
        table = pa.table({"t": tr["t"], "qw": q[:, 0], "qx": q[:, 1], "qy": q[:, 2],
                          "qz": q[:, 3], "wx": w[:, 0], "wy": w[:, 1], "wz": w[:, 2]})
        _atomic(self.dir / TRAJECTORIES / f"run_{i:06d}.parquet",
                lambda p: pq.write_table(table, p))
