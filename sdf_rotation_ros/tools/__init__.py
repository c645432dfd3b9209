"""Offline tools on the same :class:`~sdf_rotation_ros.simulator.Simulator` and parameter
files as the node: ``propagate`` (with :mod:`.schedule`), ``record``, ``plot``, ``reindex``
and the scenario runner (:mod:`.scenario`)."""
