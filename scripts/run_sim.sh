#!/usr/bin/env bash
# Set up .venv if needed and start attitude_sim on config/attitude_sim.yaml.
# Extra arguments go to the node, e.g.  scripts/run_sim.sh -p publish_rate:=50.0
# DDS stays on this machine unless you say otherwise (ROS_AUTOMATIC_DISCOVERY_RANGE);
# run your flight software with the same ROS_DOMAIN_ID.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_env.sh runtime
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
echo "attitude_sim: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE (Ctrl-C stops it)" >&2
exec .venv/bin/attitude_sim --ros-args --params-file config/attitude_sim.yaml "$@"
