#!/usr/bin/env bash
# Set up .venv if needed and start attitude_sim, the no-ROS twin of
#   ros2 run sdf_rotation_ros attitude_sim --ros-args ARGS
# Usage: scripts/run_sim.sh [ARGS]   ARGS: what goes after --ros-args (--params-file FILE,
# -p name:=value, -r __ns:=/sat1, ...), e.g.  scripts/run_sim.sh -p publish_rate:=50.0
# Without a --params-file in ARGS the node gets config/attitude_sim.yaml first (as the
# launch file does); with one, only the files given, exactly as with ros2 run. Relative
# paths in ARGS are the caller's (this script does not change the directory).
# DDS stays on this machine unless you say otherwise (ROS_AUTOMATIC_DISCOVERY_RANGE);
# run your flight software with the same ROS_DOMAIN_ID.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
"$repo/scripts/setup_env.sh" runtime
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
defaults=(--params-file "$repo/config/attitude_sim.yaml")
for arg in "$@"; do
  if [ "$arg" = --params-file ]; then
    defaults=()
    break
  fi
done
echo "attitude_sim: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE (Ctrl-C stops it)" >&2
exec "$repo/.venv/bin/attitude_sim" --ros-args "${defaults[@]}" "$@"
