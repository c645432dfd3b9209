# attitude_sim parameters: a 3-axis stabilised ~50 kg microsatellite (0.6 x 0.6 x 0.8 m)
# in a 500 km dawn-dusk sun-synchronous circular orbit, with gravity gradient, four
# reaction wheels in a pyramid, an IMU, a star tracker, three magnetorquers, a
# magnetometer and six coarse sun sensors, in the IGRF field and the ephemeris Sun.
# Start with:  ros2 run sdf_rotation_ros attitude_sim --ros-args --params-file config/microsat.yaml
# Frames: body = spacecraft body-fixed frame, origin at the centre of mass; at the start
# the body is aligned with LVLH (z to nadir, y against the orbit normal, x along track).
# Quaternions are ROS order x, y, z, w everywhere in this file. Keyed /** like
# attitude_sim.yaml, so that it applies whatever the node's name and namespace.
#
# Device values are taken from public data sheets (rounded; check the current revision
# before relying on them):
# - wheels: Rocket Lab (Sinclair Interplanetary) RW-0.03: 0.030 N m s nominal momentum at
#   6000 rpm (628.3 rad/s), 2 mN m maximum torque; rotor spin inertia J = H / Omega =
#   0.030 / 628.3 = 4.77e-5 kg m^2. No friction figure is given: friction 0 here.
# - IMU: Safran Sensonor STIM300 (gyro; 10 g accelerometer option): gyro ARW 0.15 deg/sqrt(h),
#   bias instability 0.3 deg/h, range +-400 deg/s, resolution 0.22 deg/h; accelerometer
#   VRW 0.07 m/s/sqrt(h), bias instability 0.05 mg, range +-10 g, resolution 1.9 ug.
#   Bias instability (the Allan floor) is modelled as a first-order Gauss-Markov bias with
#   sigma = floor / 0.62 (the Allan peak of a Gauss-Markov process is ~0.62 sigma, at
#   tau ~ 1.9 T) and T = 100 s: an approximation. Sampled at 200 Hz (the STIM300 runs at
#   125-2000 Hz; take 200 Hz as decimated).
# - star tracker: Sodern Auriga: 10 Hz; noise ~2 arcsec (1 sigma) cross-boresight and
#   ~12 arcsec about the boresight; valid up to ~3 deg/s; Sun exclusion half-angle ~30 deg.
# - magnetorquers: ZARM Technik MT15-2: 15 A m^2 linear dipole moment, one per body axis.
# - magnetometer: Honeywell HMC5883L (3-axis AMR): range +-8 gauss (8e-4 T), resolution
#   5 milligauss (5e-7 T, at the default gain), noise floor 2 milligauss (2e-7 T, 1 sigma);
#   sampled at 10 Hz (it outputs up to 75 Hz). No torquer coupling figure (it depends on
#   the layout): 0 here.
# - coarse sun sensors: one cosine photocell per face (+-x, +-y, +-z), a cosine response
#   over the hemisphere as a Bradford Space Coarse Sun Sensor (CSS) detector; output
#   normalised to 1 at normal incidence in full Sun (scale 1); noise 1 % of that (an
#   assumption, not a data-sheet figure); field of view half-angle 85 deg (the cell's
#   response near grazing is not modelled); 10 Hz.
# The epoch is a December solstice: the Sun's declination (-23.4 deg) puts it ~16 deg from
# the orbit normal of this RAAN 0 orbit, so the orbit is in full Sun (beta ~74 deg), as
# the fixed sun_direction below (kept for a run with sun.model: fixed) assumes.
/**:
  ros__parameters:
    # Inertia of the spacecraft with its wheels locked, about the CoM, body frame [kg m^2]
    # (50 kg, 0.6 x 0.6 x 0.8 m box-like with appendages; x > z, so gravity gradient
    # restores pitch in LVLH).
    inertia: [ 4.20, -0.05,  0.03,
              -0.05,  3.90,  0.02,
               0.03,  0.02,  2.80]
    mass: 50.0                      # [kg], for the accelerometer's F/m term
    # Aligned with LVLH at the epoch (q_NL(0) of the orbit below) and turning with it
    # (omega_LN = -n about y_L, n = sqrt(mu / R^3) = 1.10678e-3 rad/s).
    initial_orientation: [0.045631232771287236, -0.705632900732224, -0.045631232771287236, 0.7056329007322241]
    initial_angular_velocity: [0.0, -0.0011067834463349407, 0.0]
    integrator: rk4
    physics_rate: 1000.0            # [Hz]
    publish_rate: 100.0             # [Hz]
    inertial_frame_id: inertial
    body_frame_id: body
    wrench_topics: [wrench]
    command_timeout: 0.0
    # 500 km circular orbit (R = 6378137 + 500000 m), sun-synchronous inclination 97.4 deg.
    orbit:
      radius: 6878137.0             # [m]
      gravitational_parameter: 3.986004418e14   # [m^3/s^2] Earth
      inclination: 1.6999506914424771  # [rad] 97.4 deg
      raan: 0.0                     # [rad]
      argument_of_latitude: 0.0     # [rad] at the grid's first step
    disturbance_torques: [gravity_gradient]
    # Sun near the orbit normal (a dawn-dusk sun-synchronous orbit), inertial frame; used
    # with sun.model: fixed. The ephemeris Sun (below) at the epoch is ~16 deg from it.
    sun_direction: [0.0, -0.991706, -0.128796]
    epoch: "2027-12-21T12:00:00Z"   # UTC at simulation time 0
    sun:
      model: ephemeris
    magnetic_field:
      model: igrf                   # IGRF-14 at the spacecraft's position
    publish_tf: true
    # Four RW-0.03 in a pyramid about body +z, each 54.74 deg from z (any three span 3-D).
    wheel_names: [rw_a, rw_b, rw_c, rw_d]
    wheels:
      rw_a:
        axis: [0.816496476964, 0.0, 0.577350416216]
        spin_inertia: 4.77e-5       # [kg m^2]
        max_torque: 0.002           # [N m]
        max_speed: 628.3            # [rad/s] 6000 rpm
        initial_speed: 0.0          # [rad/s]
      rw_b:
        axis: [0.0, 0.816496476964, 0.577350416216]
        spin_inertia: 4.77e-5
        max_torque: 0.002
        max_speed: 628.3
        initial_speed: 0.0
      rw_c:
        axis: [-0.816496476964, 0.0, 0.577350416216]
        spin_inertia: 4.77e-5
        max_torque: 0.002
        max_speed: 628.3
        initial_speed: 0.0
      rw_d:
        axis: [0.0, -0.816496476964, 0.577350416216]
        spin_inertia: 4.77e-5
        max_torque: 0.002
        max_speed: 628.3
        initial_speed: 0.0
    imu_names: [imu]
    imus:
      imu:
        rate: 200.0                 # [Hz]
        orientation: [0.0, 0.0, 0.0, 1.0]   # mount -> body
        position: [0.10, -0.05, 0.20]       # [m] from the CoM
        seed: 1
        gyro:
          angle_random_walk: 4.3633e-5      # [rad/sqrt(s)] 0.15 deg/sqrt(h)
          rate_random_walk: 0.0             # [rad/s/sqrt(s)] not specified
          bias_sigma: 2.35e-6               # [rad/s] 0.3 deg/h / 0.62
          bias_correlation_time: 100.0      # [s]
          range: 6.9813                     # [rad/s] 400 deg/s
          resolution: 1.0666e-6             # [rad/s] 0.22 deg/h
        accel:
          velocity_random_walk: 1.1667e-3   # [m/s/sqrt(s)] 0.07 m/s/sqrt(h)
          acceleration_random_walk: 0.0     # [m/s^2/sqrt(s)] not specified
          bias_sigma: 7.9e-4                # [m/s^2] 0.05 mg / 0.62
          bias_correlation_time: 100.0      # [s]
          range: 98.0665                    # [m/s^2] 10 g
          resolution: 1.8633e-5             # [m/s^2] 1.9 ug
    star_tracker_names: [star_tracker]
    star_trackers:
      star_tracker:
        rate: 10.0                  # [Hz]
        orientation: [1.0, 0.0, 0.0, 0.0]   # sensor -> body: boresight (+z_S) to zenith (-z_B)
        cross_boresight_noise: 9.7e-6       # [rad] 2 arcsec, 1 sigma
        about_boresight_noise: 5.8e-5       # [rad] 12 arcsec, 1 sigma
        max_rate: 0.05236                   # [rad/s] 3 deg/s
        sun_exclusion_angle: 0.5236         # [rad] 30 deg
        seed: 2
    # Three MT15-2 along the body axes (dipole = effort of magnetorquers/command).
    magnetorquer_names: [mtq_x, mtq_y, mtq_z]
    magnetorquers:
      mtq_x:
        axis: [1.0, 0.0, 0.0]
        max_dipole: 15.0            # [A m^2]
      mtq_y:
        axis: [0.0, 1.0, 0.0]
        max_dipole: 15.0
      mtq_z:
        axis: [0.0, 0.0, 1.0]
        max_dipole: 15.0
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
