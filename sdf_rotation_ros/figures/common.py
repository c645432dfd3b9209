"""What ``plot``'s run figures (``tools/plot``) and device figures (:mod:`.devices`)
share: the error they refuse input with, the largest values they draw, and the headless
figure, legend and PNG writer (matplotlib's Agg canvas, no pyplot, no display)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

# The largest values drawn, per axis. The node never exceeds |ω| = 0.5 × its highest
# physics rate (5e4 rad/s); far beyond, norms, energies and matplotlib's tick arithmetic
# overflow float64 (±1e308 rad/s ended in a traceback from numpy.arange).
MAX_RATE = 1e6  # rad/s
MAX_TORQUE = 1e9  # N m
MAX_TIME = 1e12  # s, about 30 000 years
MAX_FIELD = 1.0  # T per axis: 2e4 times the geomagnetic field, far beyond any magnetometer
MAX_DIPOLE = 1e6  # A m² per torquer (a cubesat's are ~0.2)
MAX_SUN_OUTPUT = 1e9  # a coarse sun sensor's output, in its scale's unit
# A quaternion is normalised before use: |q|² must neither underflow nor overflow.
Q_NORM_RANGE = (1e-100, 1e100)


class PlotError(ValueError):
    """An input that cannot be plotted (missing, malformed); the message says where."""


def new_figure(rows: int, title: str) -> tuple[Any, Any]:
    """A figure of ``rows`` axes stacked, sharing x; ``(figure, axes array)``."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.2 * rows + 0.6), layout="constrained")
    fig.suptitle(title, fontsize=12)
    return fig, fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]


def legend(ax: Any) -> None:
    """Legend to the right of the axes, where it never covers a line."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)


def save(fig: Any, path: Path) -> Path:
    """``fig`` with a light grid as a PNG at ``path`` (100 dpi); ``path``."""
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=100)
    return path
