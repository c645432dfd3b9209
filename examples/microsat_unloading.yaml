# attitude_sim parameters on top of config/microsat.yaml for the momentum-unloading
# example (examples/fsw_ccsds_unloading.py): the microsat held 45 deg pitched about y_L off
# LVLH (its gravity gradient then a constant ~2.6 uN m about pitch), the IGRF-14 field,
# three 5 A m^2 magnetorquers on x, y, z and microsat's magnetometer at 1 Hz; 10 Hz physics, 1 Hz
# publications (the control period), IMU 10 Hz and star tracker 1 Hz; the six coarse sun
# sensors, which this flight software does not read, at 1 Hz.
# Start: ros2 run sdf_rotation_ros attitude_sim --ros-args --params-file config/microsat.yaml \
#            --params-file examples/microsat_unloading.yaml
/**:
  ros__parameters:
    initial_orientation: [0.059620078780617126, -0.38188577401112805, -0.02469544522068399, 0.9219538148950125]
    initial_angular_velocity: [0.0, -0.0011067834463349407, 0.0]
    physics_rate: 10.0
    publish_rate: 1.0
    epoch: "2027-01-01T00:00:00Z"
    magnetic_field:
      model: igrf
    imus:
      imu:
        rate: 10.0
    star_trackers:
      star_tracker:
        rate: 1.0
    magnetorquer_names: [mtq_x, mtq_y, mtq_z]
    magnetorquers:
      mtq_x: {axis: [1.0, 0.0, 0.0], max_dipole: 5.0}   # [A m^2]
      mtq_y: {axis: [0.0, 1.0, 0.0], max_dipole: 5.0}
      mtq_z: {axis: [0.0, 0.0, 1.0], max_dipole: 5.0}
    magnetometers:                  # microsat's own HMC5883L, sampled once per control period
      magnetometer:
        rate: 1.0
    sun_sensors:
      css_px: {rate: 1.0}
      css_mx: {rate: 1.0}
      css_py: {rate: 1.0}
      css_my: {rate: 1.0}
      css_pz: {rate: 1.0}
      css_mz: {rate: 1.0}
