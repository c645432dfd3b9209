# Example Monte Carlo campaign (docs/guide/montecarlo.md):
#   montecarlo examples/campaign/campaign.yaml --output /tmp/campaign_out
# The microsatellite of config/microsat.yaml (gravity gradient, four wheels, IMU, star
# tracker), 30 s of a wheel slew, 100 runs.
params_file: ../../config/microsat.yaml
commands: commands.yaml
duration: 30.0
runs: 100
seed: 20261217
sample_rate: 10.0                       # [Hz] metric samples (publish_rate / 10)
# the nominal initial attitude (x, y, z, w): the pointing error is measured from it
target_orientation: [0.045631232771287236, -0.705632900732224, -0.045631232771287236, 0.7056329007322241]
dispersions:
  # 2 % (1 sigma) on each of the 6 unique inertia entries, mirrored (stays symmetric)
  - {parameter: inertia, distribution: normal, sigma: 0.02, relative: true}
  - {parameter: initial_angular_velocity, distribution: normal, sigma: [0.001, 0.001, 0.001]}
  - {parameter: initial_orientation, distribution: random_rotation, max_angle: 0.01}
  - {parameter: wheels.rw_a.spin_inertia, distribution: uniform, low: -0.05, high: 0.05, relative: true}
  - {parameter: imus.imu.position, distribution: normal, sigma: 0.005}
  - {parameter: commands.scale, distribution: normal, sigma: 0.05}     # factor 1 + N(0, 0.05)
  - {parameter: commands.time, distribution: uniform, low: -0.01, high: 0.01}   # [s] per command
