"""Device and environment models, no ROS: one module each.

Each model is a pure function of simulation time [s] and the spacecraft state (``q_NB``
scalar first, body → inertial; ``omega_B`` [rad/s], body frame), with its parameters fixed
at construction, in the manner of Basilisk's effectors and 42's sensor models:

- :mod:`.orbit`: a circular Keplerian orbit, position ``r_N(t)`` and the LVLH frame.
- :mod:`.gravity_gradient`: the gravity-gradient torque about the CoM, body frame.
- :mod:`.noise`: seeded error models of a 3-axis inertial channel (random walks,
  Gauss–Markov bias, scale factor, misalignment, saturation, quantisation).
- :mod:`.imu`: gyro and accelerometer on a mount, at a position in the body.
- :mod:`.star_tracker`: measured attitude with noise about the sensor axes, rate and Sun
  exclusion limits.
- :mod:`.magnetometer`: the measured field in sensor axes, an IMU-like channel of
  :mod:`.noise`, with the magnetorquers' coupling.
- :mod:`.sun_sensor`: a coarse photocell (cosine law) or a fine two-axis sensor.
- :mod:`.magnetorquers`: the torquers' axes, their net dipole and its limit.
"""
