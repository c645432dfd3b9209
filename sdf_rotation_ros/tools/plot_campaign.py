"""Figures of a Monte Carlo campaign (``montecarlo``'s ``runs.parquet``), headless.

    plot OUTPUT/runs.parquet [--output DIR] [--prefix NAME] [--metric COL] [--against COL]
    plot --campaign OUTPUT ...

Writes ``PREFIX_pointing_error.png`` (histogram of the final pointing error [deg], with
its mean and 99th percentile; without a target attitude in the campaign: of the final
|omega_B| [rad/s]) and ``PREFIX_<metric>_vs_<column>.png`` (scatter of a metric against a
dispersed value; default ``pointing_error_max`` or ``max_rate`` against the dispersed
column that correlates most with it). Bad input: one ``error: …`` line, exit code 2.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

# the row's own columns; every column after them is a dispersed value
OWN = ("run", "propagator", "redraws", "final_qx", "final_qy", "final_qz", "final_qw",
       "final_wx", "final_wy", "final_wz", "max_rate", "pointing_error_final",
       "pointing_error_mean", "pointing_error_max", "pointing_error_mean_last_half",
       "wheel_momentum_peak", "energy_drift", "momentum_drift", "torque_free_s",
       "commands_accepted", "commands_rejected", "fault")


class CampaignPlotError(ValueError):
    """Input the figures cannot be drawn from: one line."""


def load(path: str) -> dict[str, np.ndarray]:
    """The columns of a ``runs.parquet`` (a file, or a campaign's output directory)."""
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
    return {name: np.asarray(table.column(name).to_pylist()) for name in table.column_names}


def dispersed_columns(cols: dict[str, np.ndarray]) -> list[str]:
    """The dispersed-value columns (numeric, not the row's own)."""
    return [c for c in cols if c not in OWN and cols[c].dtype.kind in "fi"]


def most_correlated(cols: dict[str, np.ndarray], metric: str, names: list[str]) -> str:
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


def histogram(cols: dict[str, np.ndarray], path: Path) -> Path:
    """Histogram of the final pointing error [deg] (or of the final |omega_B|)."""
    if "pointing_error_final" in cols:
        v, label = np.degrees(cols["pointing_error_final"].astype(float)), \
            "final pointing error [deg]"
    else:
        v = np.sqrt(sum(cols[k].astype(float) ** 2 for k in ("final_wx", "final_wy",
                                                              "final_wz")))
        label = "final |omega_B| [rad/s] (no target_orientation in the campaign)"
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise CampaignPlotError("no finite value to draw a histogram of")
    fig = _figure()
    ax = fig.add_subplot()
    ax.hist(v, bins=max(10, min(60, int(math.sqrt(v.size)) * 2)), color="tab:blue",
            alpha=0.8)
    mean, p99 = float(v.mean()), float(np.percentile(v, 99))
    ax.axvline(mean, color="k", ls="--", label=f"mean {mean:.4g}")
    ax.axvline(p99, color="tab:red", ls=":", label=f"99th percentile {p99:.4g}")
    ax.set_xlabel(label)
    ax.set_ylabel("runs")
    ax.set_title(f"{v.size} runs")
    ax.legend()
    fig.savefig(path, dpi=110)
    return path


def scatter(cols: dict[str, np.ndarray], metric: str, against: str, path: Path) -> Path:
    """Scatter of column ``metric`` against column ``against``."""
    for c in (metric, against):
        if c not in cols:
            raise CampaignPlotError(f"no column {c!r} in the table (columns: "
                                    f"{', '.join(list(cols)[:40])})")
        if cols[c].dtype.kind not in "fi":
            raise CampaignPlotError(f"column {c!r} is not numeric")
    x, y = cols[against].astype(float), cols[metric].astype(float)
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        raise CampaignPlotError(f"no run has finite {metric!r} and {against!r}")
    fig = _figure()
    ax = fig.add_subplot()
    ax.scatter(x[ok], y[ok], s=8, alpha=0.7)
    ax.set_xlabel(against)
    ax.set_ylabel(metric)
    if ok.sum() > 2 and np.std(x[ok]) > 0 and np.std(y[ok]) > 0:
        r = float(np.corrcoef(x[ok], y[ok])[0, 1])
        ax.set_title(f"{int(ok.sum())} runs, correlation {r:+.3f}")
    fig.savefig(path, dpi=110)
    return path


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point (``plot`` hands campaign tables here); exit code."""
    parser = argparse.ArgumentParser(prog="plot", description="Figures of a Monte Carlo "
                                     "campaign: pointing-error histogram, metric scatter.")
    parser.add_argument("input", nargs="?", help="runs.parquet")
    parser.add_argument("--campaign", help="a montecarlo output directory")
    parser.add_argument("--output", default=".", help="directory for the PNGs (default: .)")
    parser.add_argument("--prefix", default="campaign", help="file name prefix")
    parser.add_argument("--metric", help="the scatter's y column (default "
                        "pointing_error_max, or max_rate without a target)")
    parser.add_argument("--against", help="the scatter's x column (default: the "
                        "dispersed column most correlated with the metric)")
    args = parser.parse_args(argv)
    try:
        source = args.campaign or args.input
        if not source:
            raise CampaignPlotError("give runs.parquet or --campaign DIR")
        cols = load(source)
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)
        metric = args.metric or ("pointing_error_max" if "pointing_error_max" in cols
                                 else "max_rate")
        against = args.against
        if against is None:
            disp = dispersed_columns(cols)
            if not disp:
                raise CampaignPlotError("the campaign has no dispersed column (--against)")
            against = most_correlated(cols, metric, disp)
        paths = [histogram(cols, out / f"{args.prefix}_pointing_error.png"),
                 scatter(cols, metric, against,
                         out / f"{args.prefix}_{_safe(metric)}_vs_{_safe(against)}.png")]
    except CampaignPlotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: cannot write to {args.output}: {exc.strerror}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0


def wants_campaign(argv: Sequence[str]) -> bool:
    """Whether ``plot``'s arguments name a campaign (a .parquet input or --campaign)."""
    return any(a == "--campaign" or a.startswith("--campaign=") or a.endswith(".parquet")
               for a in argv)


if __name__ == "__main__":
    sys.exit(main())
