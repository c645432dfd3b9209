"""The command-line tools, on the same :class:`~sdf_rotation_ros.simulator.Simulator` and
parameter files as the node: ``propagate`` (a command line on :mod:`sdf_rotation_ros.offline`),
``record``, ``plot``, ``montecarlo`` and the scenario runner (:mod:`.scenario`). Leaves:
only :mod:`sdf_rotation_ros.entry` imports them."""
