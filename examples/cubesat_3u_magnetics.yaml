# attitude_sim parameters for the magnetorquer examples (examples/fsw_ccsds_bdot.py,
# examples/magnetic_closed_loop.py): a 3U cubesat (4 kg, 0.1 x 0.1 x 0.34 m box, long axis
# body z; +X carries the solar panel) in a 500 km sun-synchronous circular orbit with the
# IGRF-14 field, three 0.2 A m^2 magnetorquers on x, y, z and a magnetometer, tumbling at
# 10 deg/s about a random axis (numpy default_rng(7): the axis, then the attitude).
# The same values as examples/magnetic_closed_loop.py's CUBESAT_*.
/**:
  ros__parameters:
    inertia: [0.04186666666666667, 0.0, 0.0,
              0.0, 0.04186666666666667, 0.0,
              0.0, 0.0, 0.006666666666666667]   # [kg m^2] 4/12 (b^2 + c^2) of the box
    mass: 4.0
    initial_orientation: [-0.32256219972362615, -0.7035149487495779, 0.04266835122429569, -0.6318225668644118]
    initial_angular_velocity: [0.0005295209058047291, 0.12859535493227844, -0.11800295028567083]
    integrator: rk4
    physics_rate: 10.0              # [Hz]: 1 deg a step at 10 deg/s
    publish_rate: 1.0               # [Hz]: the truth packet once per control period
    command_timeout: 0.8            # [s]: the duty cycle: a dipole held 0.8 s of every 1 s
    epoch: "2027-01-01T00:00:00Z"
    magnetic_field:
      model: igrf
    orbit:
      radius: 6878137.0             # [m] 500 km
      gravitational_parameter: 3.986004418e14
      inclination: 1.6999506914424771  # [rad] 97.4 deg
      raan: 0.0
      argument_of_latitude: 0.0
    disturbance_torques: [gravity_gradient]
    sun_direction: [0.9396926207859084, -0.33917151309019705, -0.04405068840117307]  # beta 20 deg
    magnetorquer_names: [mtq_x, mtq_y, mtq_z]
    magnetorquers:
      mtq_x: {axis: [1.0, 0.0, 0.0], max_dipole: 0.2}   # [A m^2]
      mtq_y: {axis: [0.0, 1.0, 0.0], max_dipole: 0.2}
      mtq_z: {axis: [0.0, 0.0, 1.0], max_dipole: 0.2}
    magnetometer_names: [mag]
    magnetometers:
      mag:
        rate: 10.0                  # [Hz]; the flight software uses the 0.9 s sample
        noise: 5.0e-8               # [T] 50 nT
        # 2 uT per A m^2 on its own axis: what the off window avoids
        torquer_coupling: [2.0e-6, 0.0, 0.0, 0.0, 2.0e-6, 0.0, 0.0, 0.0, 2.0e-6]
        seed: 8
    imu_names: [gyro]
    imus:
      gyro:
        rate: 10.0                  # [Hz]; the flight software uses the 0.9 s sample
        orientation: [0.0, 0.0, 0.0, 1.0]
        seed: 9
        gyro:
          angle_random_walk: 3.0e-5      # [rad/sqrt(s)]: 1e-4 rad/s at 10 Hz
    sun_sensor_names: [css_px, css_mx, css_py, css_my, css_pz, css_mz]
    sun_sensors:
      css_px:
        type: coarse
        rate: 10.0
        orientation: [0.0, 0.707106781186547, 0.0, 0.707106781186548]
        noise: 0.005
        seed: 20
      css_mx:
        type: coarse
        rate: 10.0
        orientation: [0.0, -0.707106781186547, 0.0, 0.707106781186548]
        noise: 0.005
        seed: 21
      css_py:
        type: coarse
        rate: 10.0
        orientation: [-0.707106781186547, 0.0, 0.0, 0.707106781186548]
        noise: 0.005
        seed: 22
      css_my:
        type: coarse
        rate: 10.0
        orientation: [0.707106781186547, 0.0, -0.0, 0.707106781186548]
        noise: 0.005
        seed: 23
      css_pz:
        type: coarse
        rate: 10.0
        orientation: [0.0, 0.0, 0.0, 1.0]
        noise: 0.005
        seed: 24
      css_mz:
        type: coarse
        rate: 10.0
        orientation: [1.0, 0.0, 0.0, 0.0]
        noise: 0.005
        seed: 25
