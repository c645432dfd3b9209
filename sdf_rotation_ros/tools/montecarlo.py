"""``montecarlo``: a Monte Carlo campaign of offline runs, on Dask distributed.

    montecarlo CAMPAIGN.yaml [--runs N] [--scheduler ADDRESS] [--workers N]
               [--output DIR] [--resume] [--propagator auto|simulator|compiled]
               [--batch-size N] [--no-figures] [--quiet]
    montecarlo CAMPAIGN.yaml --export-run I DIR

Runs the campaign's scenario ``runs`` times with dispersed parameters and commands
(``sdf_rotation_ros.montecarlo``), each run the same wherever it runs, and writes
``OUTPUT/runs.parquet`` (one row per run: final state q_NB x, y, z, w and omega_B
[rad/s], the dispersed values, metrics), rewritten atomically after every batch, so that
``--resume`` continues an interrupted campaign without recomputing its finished runs; at
the end, the campaign's figures (``montecarlo.figures``, as ``plot`` draws them) in OUTPUT.
``--export-run I DIR`` writes run I's ``DIR/params.yaml`` and ``DIR/commands.yaml``:
``propagate`` with them reproduces run I. Bad input: one line, exit code 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ..core.checks import shown
from ..montecarlo.campaign import CampaignError, load_campaign


def _export(c, index: int, out: str) -> None:
    from ..montecarlo.draw import draw_run, params_yaml

    if not 0 <= index < c.runs:
        raise CampaignError(f"--export-run {shown(index)}: the campaign's runs are 0 ... "
                            f"{c.runs - 1} (runs: {c.runs}; --runs N takes more)")
    d = draw_run(c, index)
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "params.yaml").write_text(
        f"# montecarlo: run {index} of campaign {c.name} ({d.redraws} redraws)\n"
        + params_yaml(d.values), encoding="utf-8")
    (Path(out) / "commands.yaml").write_text(d.commands_yaml, encoding="utf-8")
    print(f"run {index}: propagate --params-file {Path(out) / 'params.yaml'} --commands "
          f"{Path(out) / 'commands.yaml'} --duration {c.duration_s!r}")


def _check_compiled(c) -> None:
    """``propagator: compiled``: the kernel importable and running the nominal
    configuration and run 0's (one line otherwise, before any worker starts: a dispersed
    wheel friction is refused in nearly every run). Without numba the kernel's numpy
    backend runs the batches."""
    if c.propagator != "compiled":
        return
    from ..montecarlo.draw import draw_run
    from ..montecarlo.runner import _backend, refusal

    _backend(c)
    why = refusal([c.nominal])
    if why is not None:
        raise CampaignError(f"propagator compiled: {why[1]} (use auto or simulator)")
    if c.runs > 0:
        why = refusal([draw_run(c, 0).config])
        if why is not None:
            raise CampaignError(f"run 0: propagator compiled: {why[1]} (use auto or "
                                "simulator)")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(prog="montecarlo", description=__doc__.split("\n\n")[0])
    parser.add_argument("campaign", help="the campaign file (YAML)")
    parser.add_argument("--runs", type=int, help="number of runs (overrides the file's)")
    parser.add_argument("--scheduler", help="an existing Dask scheduler: tcp://HOST:PORT or "
                        "a scheduler file")
    parser.add_argument("--workers", type=int, help="embedded LocalCluster worker processes "
                        "(default: one per core); 0 runs in this process")
    parser.add_argument("--output", help="output directory (default: <campaign>_mc)")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted "
                        "campaign in --output, skipping its finished runs")
    parser.add_argument("--propagator", choices=("auto", "simulator", "compiled"),
                        help="auto (default): the compiled kernel with numba, else the "
                        "simulator; compiled: the kernel (numpy backend without numba)")
    parser.add_argument("--batch-size", type=int, help="runs per Dask task")
    parser.add_argument("--export-run", nargs=2, metavar=("I", "DIR"),
                        help="write run I's params.yaml and commands.yaml into DIR")
    parser.add_argument("--no-figures", action="store_true", help="no campaign figures in "
                        "OUTPUT at the end (plot draws them from runs.parquet at any time)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    args = parser.parse_args(argv)
    try:
        if args.workers is not None and args.workers < 0:
            raise CampaignError(f"--workers must be >= 0, got {args.workers}")
        if args.workers is not None and args.scheduler:
            raise CampaignError("--workers and --scheduler: the scheduler's cluster has its "
                                "own workers")
        if args.scheduler is not None:
            from ..montecarlo.engine import scheduler_address

            scheduler_address(args.scheduler)  # refused in one line before any work
        c = load_campaign(args.campaign, args.runs, args.propagator, args.batch_size)
        if args.export_run:
            try:
                index = int(args.export_run[0])
            except ValueError:
                raise CampaignError(f"--export-run: {args.export_run[0]!r} is not a run "
                                    "index") from None
            _export(c, index, args.export_run[1])
            return 0
        _check_compiled(c)
        return _campaign(c, args)
    except CampaignError as exc:
        print(f"montecarlo: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"montecarlo: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2


def _campaign(c, args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..montecarlo.engine import execute
    from ..montecarlo.store import Store

    output = args.output or f"{c.name}_mc"
    store = Store(output, c, args.resume)
    done = store.done()
    pending = [i for i in range(c.runs) if i not in done]
    workers = (os.cpu_count() or 1) if args.workers is None else args.workers
    if not args.quiet:
        where = (f"scheduler {args.scheduler}" if args.scheduler else
                 "in this process" if workers == 0 else f"LocalCluster of {workers} workers")
        print(f"montecarlo: {c.runs} runs of {c.duration_s:g} s ({c.n_steps} steps each), "
              f"{len(done)} done, {len(pending)} to run, {where}", file=sys.stderr)
    bar = tqdm(total=c.runs, initial=len(done), unit="run", disable=True if args.quiet
               else None, file=sys.stderr, desc="montecarlo", smoothing=0.1)
    computed = redraws = 0
    wall0 = time.perf_counter()

    def on_batch(results) -> None:
        nonlocal computed, redraws
        new = store.add(results)
        computed += new
        redraws += sum(int(r.row["redraws"]) for r in results)
        bar.update(new)

    try:
        execute(c, pending, on_batch, workers, args.scheduler, c.batch_size)
    finally:
        bar.close()
    wall = time.perf_counter() - wall0
    if not args.quiet:
        props = sorted({r["propagator"] for r in store.rows.values()})
        print(f"runs: {len(store.rows)} of {c.runs} in {Path(output) / 'runs.parquet'}; "
              f"computed now: {computed} in {wall:.2f} s ({computed / max(wall, 1e-9):.2f} "
              f"runs/s); redraws: {redraws}; propagator: {', '.join(props)}")
    if not args.no_figures and len(store.rows) == c.runs:
        _figures(output, args.quiet)
    return 0


def _figures(output: str, quiet: bool) -> None:
    """The campaign's figures (:mod:`..montecarlo.figures`, what ``plot`` draws) into
    ``output``; a failure is a note, not a failed campaign (the table is complete)."""
    from ..montecarlo.figures import CampaignPlotError, draw

    try:
        paths = draw(str(Path(output) / "runs.parquet"), output)
    except (CampaignPlotError, OSError) as exc:
        print(f"montecarlo: note: no figures: {exc}", file=sys.stderr)
        return
    if not quiet:
        print("figures: " + ", ".join(map(str, paths)))


if __name__ == "__main__":
    sys.exit(main())
