"""Monte Carlo campaigns (issue 14): one scenario run many times with dispersed parameters.

No ROS import. :mod:`.campaign` reads and checks a campaign file, :mod:`.draw` draws run
``i``'s dispersed configuration and commands from the campaign seed and ``i`` alone,
:mod:`.runner` propagates a batch of runs into result rows, :mod:`.store` keeps the
Parquet table (atomic writes, resume) and :mod:`.engine` spreads batches over Dask.
The command line is ``tools/montecarlo.py``.
"""
