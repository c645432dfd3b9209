# attitude_sim parameters: a 100 kg class microsatellite, about 1 m across.
# Start with:  ros2 run sdf_rotation_ros attitude_sim --ros-args --params-file config/attitude_sim.yaml
# Frames: body = spacecraft body-fixed frame (SBF), origin at the centre of mass.
# Quaternions are ROS order x, y, z, w everywhere in this file.
# Keyed /** so that it applies whatever the node's name and namespace (a key
# 'attitude_sim:' would match only the node /attitude_sim).
/**:
  ros__parameters:
    # Inertia tensor about the centre of mass, body frame, row-major [kg m^2].
    # Must be symmetric, positive definite, principal moments obey the triangle inequality.
    inertia: [ 8.20, -0.35,  0.12,
              -0.35,  9.60,  0.21,
               0.12,  0.21,  6.40]
    # Initial attitude body -> inertial (x, y, z, w) and body rate [rad/s, body frame].
    initial_orientation: [0.0, 0.0, 0.0, 1.0]
    initial_angular_velocity: [0.0, 0.0, 0.0]
    # rk4 (default) or euler (the framework's first-order baseline, for reproducing it).
    integrator: rk4
    # physics_rate / publish_rate must be a whole number; 1e9 / physics_rate whole ns.
    physics_rate: 1000.0   # [Hz]
    publish_rate: 100.0    # [Hz]
    inertial_frame_id: inertial
    body_frame_id: body
    # Commands: geometry_msgs/WrenchStamped on each topic. header.frame_id names an
    # application point below (force/torque in that point's mount frame), or is the body
    # frame id or empty (applied at the centre of mass, body axes).
    wrench_topics: [wrench]
    command_timeout: 0.0   # [s] a source older than this stops acting; 0 = hold forever
    max_catch_up: 0.5      # [s] how far a late timer catches up before the grid slips
    # Application points: position [m, body frame, from the CoM] and mount orientation
    # (mount frame -> body, x, y, z, w). These four thrusters sit on the +x face and
    # thrust along their mount +x axis, so a force [F, 0, 0] at one gives 0.5 F N m.
    application_point_names: [thruster_yaw_pos, thruster_yaw_neg, thruster_pitch_neg, thruster_pitch_pos]
    application_points:
      thruster_yaw_pos:      # thrusts along body +y: torque +z
        position: [0.5, 0.4, 0.0]
        orientation: [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]
      thruster_yaw_neg:      # thrusts along body -y: torque -z
        position: [0.5, -0.4, 0.0]
        orientation: [0.0, 0.0, -0.7071067811865476, 0.7071067811865476]
      thruster_pitch_neg:    # thrusts along body +z: torque -y
        position: [0.5, 0.0, 0.4]
        orientation: [0.0, -0.7071067811865476, 0.0, 0.7071067811865476]
      thruster_pitch_pos:    # thrusts along body -z: torque +y
        position: [0.5, 0.0, -0.4]
        orientation: [0.0, 0.7071067811865476, 0.0, 0.7071067811865476]
