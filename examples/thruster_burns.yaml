# A command schedule for `propagate` (see docs/guide/recording.md, "propagate"): the shipped spacecraft (config/attitude_sim.yaml) spun up about +z with the
# yaw thruster, then a pitch burn, then braked with the opposite yaw thruster.
# t [s] of simulation time; force [N] and torque [N m] in the named frame; each entry
# holds for its (topic, frame_id) source until replaced.
- {t: 5.0,  frame_id: thruster_yaw_pos,   force: [1.0, 0.0, 0.0]}
- {t: 25.0, frame_id: thruster_yaw_pos,   force: [0.0, 0.0, 0.0]}
- {t: 40.0, frame_id: thruster_pitch_pos, force: [0.5, 0.0, 0.0]}
- {t: 50.0, frame_id: thruster_pitch_pos, force: [0.0, 0.0, 0.0]}
- {t: 80.0, frame_id: thruster_yaw_neg,   force: [1.0, 0.0, 0.0]}
- {t: 100.0, frame_id: thruster_yaw_neg,  force: [0.0, 0.0, 0.0]}
