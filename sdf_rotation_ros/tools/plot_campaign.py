"""``plot`` of a Monte Carlo campaign (``montecarlo``'s ``runs.parquet``), headless.

    plot OUTPUT/runs.parquet [--output DIR] [--prefix NAME] [--metric COL] [--against COL]
    plot --campaign OUTPUT ...

The figures (:mod:`sdf_rotation_ros.montecarlo.figures`): ``PREFIX_pointing_error.png``
(histogram of the final pointing error [rad], with its mean and 99th percentile; without
a target attitude in the campaign: of the final |omega_B| [rad/s]) and
``PREFIX_<metric>_vs_<column>.png`` (scatter of a metric against a dispersed value;
default ``pointing_error_max_rad`` or ``max_rate_rad_s`` against the dispersed column
that correlates most with it), every axis in its column's unit. Bad input: one
``error: …`` line, exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..montecarlo.figures import CampaignPlotError, draw


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point (``plot`` hands campaign tables here); exit code."""
    parser = argparse.ArgumentParser(prog="plot", description="Figures of a Monte Carlo "
                                     "campaign: pointing-error histogram, metric scatter.")
    parser.add_argument("input", nargs="?", help="runs.parquet")
    parser.add_argument("--campaign", help="a montecarlo output directory")
    parser.add_argument("--output", default=".", help="directory for the PNGs (default: .)")
    parser.add_argument("--prefix", default="campaign", help="file name prefix")
    parser.add_argument("--metric", help="the scatter's y column (default "
                        "pointing_error_max_rad, or max_rate_rad_s without a target)")
    parser.add_argument("--against", help="the scatter's x column (default: the "
                        "dispersed column most correlated with the metric)")
    args = parser.parse_args(argv)
    try:
        source = args.campaign or args.input
        if not source:
            raise CampaignPlotError("give runs.parquet or --campaign DIR")
        paths = draw(source, args.output, args.prefix, args.metric, args.against)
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
