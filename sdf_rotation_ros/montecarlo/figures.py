"""Figures of a Monte Carlo campaign's ``runs.parquet``, headless (no ROS import).

``PREFIX_pointing_error.png``: histogram of the final pointing error [rad], with its mean
and 99th percentile (without a target attitude in the campaign: of the final |omega_B|
[rad/s]); ``PREFIX_<metric>_vs_<column>.png``: scatter of a metric against a dispersed
value (default ``pointing_error_max_rad``, or ``max_rate_rad_s`` without a target,
against the dispersed column that correlates most with it). One unit per quantity, the
table's (SI: angles rad, rates rad/s): every axis is labelled with the unit its column
carries in the table's schema (field metadata ``unit``, also in the own columns' names).
Used by ``montecarlo`` at the end of a campaign and by ``plot`` (``campaign_main`` in
``tools/plot.py``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .runner import FINAL_COLUMNS, POINTING_COLUMNS, SCHEMA_KEY, SCHEMA_VERSION

# the row's own columns; every numeric column after them is a dispersed value
OWN = ("run", "propagator", "redraws", *FINAL_COLUMNS, "max_rate_rad_s", *POINTING_COLUMNS,
       "wheel_momentum_peak_Nms", "energy_drift", "momentum_drift", "torque_free_s",
       "commands_accepted", "commands_rejected", "fault")
RATE_COLUMNS = FINAL_COLUMNS[4:]


class CampaignPlotError(ValueError):
    """Input the figures cannot be drawn from: one line."""


Columns = dict[str, np.ndarray]


def load(path: str) -> tuple[Columns, dict[str, str]]:
    """The columns of a ``runs.parquet`` (a file, or a campaign's output directory) and
    each column's unit (``"1"`` dimensionless, ``""`` none)."""
    p = Path(path)
    if p.is_dir():
        p = p / "runs.parquet"
    try:
        import pyarrow.parquet as pq

        table = pq.read_table(str(p))
    except (OSError, ValueError) as exc:
        raise CampaignPlotError(f"{p}: cannot read the campaign table: "
                                f"{str(exc).splitlines()[0]}") from None
    if "run" not in table.column_names or table.num_rows == 0:
        raise CampaignPlotError(f"{p}: not a campaign table (no 'run' column or no rows)")
    version = (table.schema.metadata or {}).get(SCHEMA_KEY, b"1").decode(errors="replace")
    if version != SCHEMA_VERSION:
        raise CampaignPlotError(f"{p}: a table of schema version {version[:20]!r}, not "
                                f"{SCHEMA_VERSION!r} (before units were in its column "
                                "names): run the campaign again")
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode(errors="replace")
             for f in table.schema}
    return ({name: np.asarray(table.column(name).to_pylist()) for name in table.column_names},
            units)


def label(name: str, units: dict[str, str]) -> str:
    """An axis label: the column and its unit (``[-]`` for a dimensionless number)."""
    unit = units.get(name, "")
    return f"{name} [{unit if unit not in ('', '1') else '-'}]"


def dispersed_columns(cols: Columns) -> list[str]:
    """The dispersed-value columns (numeric, not the row's own)."""
    return [c for c in cols if c not in OWN and cols[c].dtype.kind in "fi"]


def most_correlated(cols: Columns, metric: str, names: list[str]) -> str:
    """The column of ``names`` whose values correlate most (in absolute value) with
    ``metric`` over the runs where both are finite (the first if none varies)."""
    best, best_r = names[0], -1.0
    y = cols[metric].astype(float) if metric in cols else None
    for n in names if y is not None else ():
        x = cols[n].astype(float)
        ok = np.isfinite(x) & np.isfinite(y)
        if ok.sum() > 2 and np.std(x[ok]) > 0 and np.std(y[ok]) > 0:
            r = abs(float(np.corrcoef(x[ok], y[ok])[0, 1]))
            if r > best_r:
                best, best_r = n, r
    return best


def _figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def histogram(cols: Columns, units: dict[str, str], path: Path) -> Path:
    """Histogram of the final pointing error [rad] (or of the final |omega_B| [rad/s])."""
    if POINTING_COLUMNS[0] in cols:
        v, unit = cols[POINTING_COLUMNS[0]].astype(float), units.get(POINTING_COLUMNS[0])
        what = "final pointing error"
    else:
        v = np.sqrt(sum(cols[k].astype(float) ** 2 for k in RATE_COLUMNS))
        unit, what = units.get(RATE_COLUMNS[0]), "final |omega_B|"
        what += " (no target_orientation in the campaign)"
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise CampaignPlotError("no finite value to draw a histogram of")
    fig = _figure()
    ax = fig.add_subplot()
    ax.hist(v, bins=max(10, min(60, int(math.sqrt(v.size)) * 2)), color="tab:blue",
            alpha=0.8)
    mean, p99 = float(v.mean()), float(np.percentile(v, 99))
    ax.axvline(mean, color="k", ls="--", label=f"mean {mean:.4g} {unit}")
    ax.axvline(p99, color="tab:red", ls=":", label=f"99th percentile {p99:.4g} {unit}")
    ax.set_xlabel(f"{what} [{unit}]")
    ax.set_ylabel("runs [-]")
    ax.set_title(f"{v.size} runs")
    ax.legend()
    fig.savefig(path, dpi=110)
    return path


def _numeric(cols: Columns, *names: str) -> None:
    for c in names:
        if c not in cols:
            raise CampaignPlotError(f"no column {c!r} in the table (columns: "
                                    f"{', '.join(list(cols)[:40])})")
        if cols[c].dtype.kind not in "fi":
            raise CampaignPlotError(f"column {c!r} is not numeric")


def scatter(cols: Columns, units: dict[str, str], metric: str, against: str,
            path: Path) -> Path:
    """Scatter of column ``metric`` against column ``against``, each axis in its unit."""
    _numeric(cols, metric, against)
    x, y = cols[against].astype(float), cols[metric].astype(float)
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        raise CampaignPlotError(f"no run has finite {metric!r} and {against!r}")
    fig = _figure()
    ax = fig.add_subplot()
    ax.scatter(x[ok], y[ok], s=8, alpha=0.7)
    ax.set_xlabel(label(against, units))
    ax.set_ylabel(label(metric, units))
    if ok.sum() > 2 and np.std(x[ok]) > 0 and np.std(y[ok]) > 0:
        r = float(np.corrcoef(x[ok], y[ok])[0, 1])
        ax.set_title(f"{int(ok.sum())} runs, correlation {r:+.3f}")
    fig.savefig(path, dpi=110)
    return path


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")


def draw(source: str, output: str, prefix: str = "campaign", metric: str | None = None,
         against: str | None = None) -> Sequence[Path]:
    """The histogram and the scatter of the table ``source`` (a ``runs.parquet`` or a
    campaign's output directory) into ``output``; their paths."""
    cols, units = load(source)
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    metric = metric or (POINTING_COLUMNS[2] if POINTING_COLUMNS[2] in cols
                        else "max_rate_rad_s")
    if against is None:
        disp = dispersed_columns(cols)
        if not disp:
            raise CampaignPlotError("the campaign has no dispersed column (--against)")
        against = most_correlated(cols, metric, disp)
    _numeric(cols, metric, against)  # before the first figure is written
    return [histogram(cols, units, out / f"{prefix}_pointing_error.png"),
            scatter(cols, units, metric, against,
                    out / f"{prefix}_{_safe(metric)}_vs_{_safe(against)}.png")]
