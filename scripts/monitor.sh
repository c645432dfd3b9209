#!/usr/bin/env bash
# Print what attitude_sim publishes, once a second (for machines without the ros2 CLI).
# Run it beside scripts/run_sim.sh, with the same ROS_DOMAIN_ID.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_env.sh runtime
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
exec .venv/bin/attitude_monitor "$@"
