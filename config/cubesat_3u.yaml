# attitude_sim parameters: a ~4 kg 3U CubeSat (0.1 x 0.1 x 0.34 m) in a 500 km
# sun-synchronous circular orbit, the classic detumble and safe-mode spacecraft: a
# magnetometer, three magnetorquers, six coarse sun sensors and a MEMS gyro IMU; no
# wheels, no star tracker. Gravity gradient on, the IGRF field and the ephemeris Sun.
# Start with:  ros2 run sdf_rotation_ros attitude_sim --ros-args --params-file config/cubesat_3u.yaml
# Frames: body = spacecraft body-fixed frame, origin at the centre of mass, z along the
# long axis, +x the face of the deployable solar panel. Quaternions are ROS order
# x, y, z, w everywhere in this file. Keyed /** as the other configs.
#
# Device values are taken from public data sheets (rounded; check the current revision
# before relying on them):
# - inertia: a homogeneous 4.0 kg box 0.1 x 0.1 x 0.34 m: I_xx = I_yy = m (a^2 + c^2) / 12
#   = 4 (0.01 + 0.1156) / 12 = 0.0419 kg m^2, I_zz = m (a^2 + b^2) / 12 = 0.00667 kg m^2.
# - magnetorquers: ISIS iMTQ magnetorquer board: 0.2 A m^2 per axis (three axes).
# - magnetometer: Honeywell HMC5883L (3-axis AMR, as on many CubeSat boards): range
#   +-8 gauss (8e-4 T), resolution 5 milligauss (5e-7 T), noise floor 2 milligauss (2e-7 T,
#   1 sigma); 10 Hz. The torquers' field on it depends on the layout: torquer_coupling 0
#   here (set it to make flight software duty-cycle the torquers).
# - IMU: Analog Devices ADIS16460 (MEMS): gyro angle random walk 0.12 deg/sqrt(h), in-run
#   bias stability 8 deg/h, range +-100 deg/s, 16-bit resolution 0.005 deg/s;
#   accelerometer velocity random walk 0.008 m/s/sqrt(h), in-run bias stability 0.2 mg,
#   range +-5 g, 16-bit resolution 0.25 mg. Bias instability as a Gauss-Markov bias with
#   sigma = floor / 0.62 and T = 100 s (as in microsat.yaml); 100 Hz (decimated).
# - coarse sun sensors: one cosine photocell per face (+-x, +-y, +-z), a cosine response
#   over the hemisphere as a Bradford Space Coarse Sun Sensor (CSS) detector; output
#   normalised to 1 at normal incidence in full Sun; noise 1 % of that (an assumption, not
#   a data-sheet figure); field of view half-angle 85 deg; 10 Hz.
# The epoch is a March equinox and the RAAN 0: the Sun (along +x_N) lies in the orbit
# plane (beta ~ 0), so every orbit has its longest eclipse (~36 min of ~95).
# The initial rate is a ~10 deg/s tip-off after separation, about a skew axis.
/**:
  ros__parameters:
    inertia: [0.0419, 0.0,    0.0,
              0.0,    0.0419, 0.0,
              0.0,    0.0,    0.00667]
    mass: 4.0                       # [kg], for the accelerometer's F/m term
    # Aligned with LVLH at the epoch (q_NL(0) of the orbit below), tumbling.
    initial_orientation: [0.045631232771287236, -0.705632900732224, -0.045631232771287236, 0.7056329007322241]
    initial_angular_velocity: [0.1, -0.08, 0.12]   # [rad/s], |w| = 0.176 rad/s = 10.1 deg/s
    integrator: rk4
    physics_rate: 100.0             # [Hz]
    publish_rate: 10.0              # [Hz]
    inertial_frame_id: inertial
    body_frame_id: body
    wrench_topics: [wrench]
    application_point_names: []     # no thrusters
    command_timeout: 0.0
    # 500 km circular orbit (R = 6378137 + 500000 m), sun-synchronous inclination 97.4 deg.
    orbit:
      radius: 6878137.0             # [m]
      gravitational_parameter: 3.986004418e14   # [m^3/s^2] Earth
      inclination: 1.6999506914424771  # [rad] 97.4 deg
      raan: 0.0                     # [rad]
      argument_of_latitude: 0.0     # [rad] at the grid's first step
    disturbance_torques: [gravity_gradient]
    epoch: "2027-03-20T12:00:00Z"   # UTC at simulation time 0
    sun:
      model: ephemeris
    magnetic_field:
      model: igrf                   # IGRF-14 at the spacecraft's position
    publish_tf: true
    imu_names: [imu]
    imus:
      imu:
        rate: 100.0                 # [Hz]
        orientation: [0.0, 0.0, 0.0, 1.0]   # mount -> body
        position: [0.0, 0.0, 0.05]          # [m] from the CoM
        seed: 1
        gyro:
          angle_random_walk: 3.4907e-5      # [rad/sqrt(s)] 0.12 deg/sqrt(h)
          rate_random_walk: 0.0             # [rad/s/sqrt(s)] not specified
          bias_sigma: 6.2557e-5             # [rad/s] 8 deg/h / 0.62
          bias_correlation_time: 100.0      # [s]
          range: 1.7453                     # [rad/s] 100 deg/s
          resolution: 8.7266e-5             # [rad/s] 0.005 deg/s
        accel:
          velocity_random_walk: 1.3333e-4   # [m/s/sqrt(s)] 0.008 m/s/sqrt(h)
          acceleration_random_walk: 0.0     # [m/s^2/sqrt(s)] not specified
          bias_sigma: 3.1634e-3             # [m/s^2] 0.2 mg / 0.62
          bias_correlation_time: 100.0      # [s]
          range: 49.033                     # [m/s^2] 5 g
          resolution: 2.4517e-3             # [m/s^2] 0.25 mg
    # Three iMTQ axes along the body axes (dipole = effort of magnetorquers/command).
    magnetorquer_names: [mtq_x, mtq_y, mtq_z]
    magnetorquers:
      mtq_x:
        axis: [1.0, 0.0, 0.0]
        max_dipole: 0.2             # [A m^2]
      mtq_y:
        axis: [0.0, 1.0, 0.0]
        max_dipole: 0.2
      mtq_z:
        axis: [0.0, 0.0, 1.0]
        max_dipole: 0.2
    magnetometer_names: [magnetometer]
    magnetometers:
      magnetometer:
        rate: 10.0                  # [Hz]
        orientation: [0.0, 0.0, 0.0, 1.0]   # sensor -> body
        noise: 2.0e-7               # [T] 2 mG, 1 sigma per axis
        range: 8.0e-4               # [T] 8 G
        resolution: 5.0e-7          # [T] 5 mG
        seed: 3
    # One cell per face; each cell's normal (+z_S) along the face's outward normal.
    sun_sensor_names: [css_px, css_mx, css_py, css_my, css_pz, css_mz]
    sun_sensors:
      css_px:
        type: coarse
        rate: 10.0                  # [Hz]
        orientation: [0.0, 0.7071067811865476, 0.0, 0.7071067811865476]    # +z_S -> +x_B
        field_of_view: 1.4835       # [rad] 85 deg half-angle
        scale: 1.0
        noise: 0.01
        seed: 11
      css_mx:
        type: coarse
        rate: 10.0
        orientation: [0.0, -0.7071067811865476, 0.0, 0.7071067811865476]   # +z_S -> -x_B
        field_of_view: 1.4835
        scale: 1.0
        noise: 0.01
        seed: 12
      css_py:
        type: coarse
        rate: 10.0
        orientation: [-0.7071067811865476, 0.0, 0.0, 0.7071067811865476]   # +z_S -> +y_B
        field_of_view: 1.4835
        scale: 1.0
        noise: 0.01
        seed: 13
      css_my:
        type: coarse
        rate: 10.0
        orientation: [0.7071067811865476, 0.0, 0.0, 0.7071067811865476]    # +z_S -> -y_B
        field_of_view: 1.4835
        scale: 1.0
        noise: 0.01
        seed: 14
      css_pz:
        type: coarse
        rate: 10.0
        orientation: [0.0, 0.0, 0.0, 1.0]    # +z_S -> +z_B
        field_of_view: 1.4835
        scale: 1.0
        noise: 0.01
        seed: 15
      css_mz:
        type: coarse
        rate: 10.0
        orientation: [1.0, 0.0, 0.0, 0.0]    # +z_S -> -z_B
        field_of_view: 1.4835
        scale: 1.0
        noise: 0.01
        seed: 16
