"""The campaign's output directory: ``runs.parquet`` (one row per run, rewritten
atomically after every batch: a temporary file, fsync, rename), ``campaign.yaml`` (the
resolved campaign: ``--resume`` refuses a changed one) and, when asked for,
``trajectories/run_NNNNNN.parquet`` (one file per run, written before its row).
A crash at any instant leaves the last complete table; ``--resume`` skips its runs.

``--resume`` trusts nothing in OUTPUT: ``campaign.yaml`` must be a mapping of YAML, and
``runs.parquet`` must be this campaign's table (:func:`check_table`: the schema of
:func:`.runner.arrow_schema`, names, types and version; run indices unique and in
``0 … runs-1``; every double finite where the column requires it; unit quaternions).
Anything else is refused in one line; nothing is repaired (a row that cannot be trusted
cannot be told from one that can). With a ``faults`` block, each ``fault_<k>_device`` must
be one of its entry's devices and ``fault_<k>_mode`` its mode."""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .campaign import PROPAGATORS, Campaign, CampaignError, same_campaign
from .runner import SCHEMA_KEY, SCHEMA_VERSION, RunResult, arrow_schema, columns

# |q| of a stored final attitude: normalised by both propagators to ~1e-15
Q_NORM_TOLERANCE = 1e-9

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


class TableError(CampaignError):
    """A ``runs.parquet`` that is not the campaign's table (one line, saying why)."""


def _read_table(path: Path) -> Any:
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not path.is_file():
        raise TableError("not a regular file")
    try:
        return pq.read_table(str(path))
    except (OSError, ValueError, pa.ArrowException) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        text = re.sub(r"^Could not open Parquet input source '.*?': ", "", text)
        raise TableError(f"not a readable Parquet file ({text[:200]})") from None


def check_table(table: Any, c: Campaign) -> None:
    """Refuse (:class:`TableError`, one line) a table that is not campaign ``c``'s: another
    schema (a column missing, extra, of another type, or the schema of another version),
    a null, a run index repeated or outside ``0 … runs-1``, a non-finite double in a
    column that requires it, a final attitude not of unit norm, an unknown propagator, a
    negative count or more redraws than ``max_redraws``."""
    import numpy as np
    import pyarrow.compute as pc

    cols = columns(c)
    want = arrow_schema(c)
    version = (table.schema.metadata or {}).get(SCHEMA_KEY, b"1").decode(errors="replace")
    if version != SCHEMA_VERSION:
        raise TableError(f"a table of schema version {version[:20]!r} (this montecarlo "
                         f"writes {SCHEMA_VERSION!r}: units in the column names)")
    have = {f.name: f for f in table.schema}
    for f in want:
        if f.name not in have:
            raise TableError(f"column {f.name!r} is missing")
        if have[f.name].type != f.type:
            raise TableError(f"column {f.name!r} is {have[f.name].type}, expected {f.type}")
    if extra := [n for n in table.column_names if want.get_field_index(n) < 0]:
        raise TableError(f"column {extra[0][:80]!r} is not one of this campaign's")
    if len(table.column_names) != len(want):
        raise TableError("a column appears twice")
    for f in want:
        if (n := table.column(f.name).null_count):
            raise TableError(f"column {f.name!r} has {n} null value(s)")
    runs = np.asarray(table.column("run").to_numpy())
    if runs.size:
        if (bad := runs[(runs < 0) | (runs >= c.runs)]).size:
            raise TableError(f"run {int(bad[0])} is outside 0 ... {c.runs - 1} (runs: "
                             f"{c.runs})")
        uniq, counts = np.unique(runs, return_counts=True)
        if (dup := uniq[counts > 1]).size:
            raise TableError(f"run {int(dup[0])} appears {int(counts[counts > 1][0])} times")
    for col in cols:
        if col.kind != "double":
            continue
        v = np.asarray(table.column(col.name).to_numpy(), dtype=float)
        bad = ~np.isfinite(v) & ~np.isnan(v) if col.nan else ~np.isfinite(v)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise TableError(f"column {col.name!r} is {float(v[k])!r} in the row of run "
                             f"{int(runs[k])}")
    q = np.column_stack([np.asarray(table.column(f"final_q{a}").to_numpy(), dtype=float)
                         for a in "xyzw"]) if runs.size else np.zeros((0, 4))
    if (bad := np.flatnonzero(np.abs(np.linalg.norm(q, axis=1) - 1.0)
                              > Q_NORM_TOLERANCE)).size:
        raise TableError(f"the final attitude of run {int(runs[bad[0]])} is not a unit "
                         "quaternion")
    props = set(pc.unique(table.column("propagator")).to_pylist())
    if unknown := sorted(props - (set(PROPAGATORS) - {"auto"})):
        raise TableError(f"propagator {unknown[0][:40]!r} is neither simulator nor compiled")
    for k, e in enumerate(c.faults):  # a fault drawn: one of its entry's devices, its mode
        for name, allowed in ((f"fault_{k}_device", set(e.devices)),
                              (f"fault_{k}_mode", {e.mode})):
            if stray := sorted(set(pc.unique(table.column(name)).to_pylist()) - allowed):
                raise TableError(f"column {name!r} holds {stray[0][:40]!r}, not one of the "
                                 f"campaign's faults[{k}] ({', '.join(sorted(allowed))})")
    for name, hi in (("redraws", c.max_redraws), ("commands_accepted", None),
                     ("commands_rejected", None)):
        v = np.asarray(table.column(name).to_numpy())
        if v.size and v.min() < 0:
            raise TableError(f"column {name!r} holds {int(v.min())} (a count: >= 0)")
        if v.size and hi is not None and v.max() > hi:
            raise TableError(f"column {name!r} holds {int(v.max())} (max_redraws: {hi})")


def load_table(path: Path, c: Campaign) -> list[dict[str, Any]]:
    """The rows of ``path`` once :func:`check_table` accepts it; a :class:`CampaignError`
    naming the file and what is wrong, and saying what to do, otherwise."""
    try:
        table = _read_table(path)
        check_table(table, c)
    except TableError as exc:
        raise CampaignError(f"--resume: {path}: {exc}: not this campaign's table (remove it "
                            "to compute every run again, or give a fresh --output)") from None
    return table.to_pylist()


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
            try:
                with open(meta, encoding="utf-8") as fh:
                    old = safe_load(fh)
            except (yaml.YAMLError, UnicodeDecodeError) as exc:
                first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                raise CampaignError(f"--resume: {meta}: not a campaign written by montecarlo "
                                    f"({first[:120]}): give a fresh --output") from None
            if not isinstance(old, dict):
                raise CampaignError(f"--resume: {meta}: not a campaign written by montecarlo "
                                    f"(a {type(old).__name__}, not a mapping): give a fresh "
                                    "--output")
            if diff := same_campaign(old, campaign.resolved):
                raise CampaignError(f"--resume: the campaign changed since {meta} was "
                                    f"written (key {diff[0]!r}): give another --output")
            if (self.dir / RUNS).exists():
                for r in load_table(self.dir / RUNS, campaign):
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
        schema = arrow_schema(self.campaign)
        if wrong := [r["run"] for r in rows if set(r) != set(schema.names)]:
            raise RuntimeError(f"run {wrong[0]}: its row's columns are not the campaign's "
                               "schema (runner.columns)")  # a bug, not an input
        table = pa.Table.from_pylist(rows, schema=schema)
        _atomic(self.dir / RUNS, lambda p: pq.write_table(table, p))

    def _trajectory(self, i: int, tr: dict) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        q, w = tr["q"], tr["omega"]
        table = pa.table({"t": tr["t"], "qw": q[:, 0], "qx": q[:, 1], "qy": q[:, 2],
                          "qz": q[:, 3], "wx": w[:, 0], "wy": w[:, 1], "wz": w[:, 2]})
        _atomic(self.dir / TRAJECTORIES / f"run_{i:06d}.parquet",
                lambda p: pq.write_table(table, p))
