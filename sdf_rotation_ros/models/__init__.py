"""Device and environment models, no ROS: one module each.

Each model is a pure function of simulation time [s] and the spacecraft state (``q_NB``
scalar first, body → inertial; ``omega_B`` [rad/s], body frame), with its parameters fixed
at construction, in the manner of Basilisk's effectors and 42's sensor models:

- :mod:`.orbit`: a circular Keplerian orbit, position ``r_N(t)`` and the LVLH frame.
- :mod:`.gravity_gradient`: the gravity-gradient torque about the CoM, body frame.
"""
