#!/usr/bin/env bash
# Set up .venv with the test dependencies, lint, and run the whole test suite.
# Needs ../shared (the validation references) beside the checkout. Arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_env.sh dev
# DDS on loopback only, and a domain of this run's own (test/conftest.py does the same).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 10 + $$ % 90 ))}
.venv/bin/ruff check sdf_rotation_ros test bench launch
exec .venv/bin/python -m pytest -q test "$@"
