"""The ROS 2 shell around the :class:`~sdf_rotation_ros.simulator.Simulator`.

- :mod:`.attitude_sim`: the node (parameters in, commands in, outputs out);
- :mod:`.outputs`: the one output sink the clock modes hand the simulator's outputs to;
- :mod:`.clock_modes`: what drives the simulator (realtime, sim_time, master);
- :mod:`.sim_control`: the ROS 2 Simulation Interfaces (master mode);
- :mod:`.messages`: every conversion between the simulator's values and ROS messages;
- :mod:`.startup`, :mod:`.spinning`: start-up checks, executors and shutdown;
- :mod:`.harness`: a test client that steps the node; :mod:`.attitude_monitor`.
"""
