"""The rotational model, pure Python: no ROS import anywhere below this package.

- :mod:`.quaternion`: scalar-first Hamilton quaternions (body → inertial).
- :mod:`.inertia`: validated inertia tensor.
- :mod:`.wrench`: application points, force → torque about the CoM, superposition.
- :mod:`.dynamics`: Euler's equation and quaternion kinematics.
- :mod:`.integrators`: fixed-step schemes chosen by name (``euler``, ``rk4``).
- :mod:`.propagator`: time and state of one body stepped with a held torque.
"""
