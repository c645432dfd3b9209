#!/usr/bin/env bash
# Set up .venv with the test dependencies, lint, and run the whole test suite.
# Needs nothing outside the checkout: only the cross-checks in test/test_shared_validation.py
# read ../shared (or SDF_SHARED_DIR) and skip without it (fail when CI=true); conftest.py fails
# any other test that reads it. Arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_env.sh dev
# DDS on loopback only, and a domain of this run's own (test/conftest.py does the same).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 10 + $$ % 90 ))}
.venv/bin/ruff check sdf_rotation_ros test bench launch
# Two workers (pytest-xdist): the tests that start nodes run one after another in one, the
# ROS-free ones in the other (test/conftest.py, CPU_ONLY_FILES); PYTEST_WORKERS=0 runs the
# whole suite in this process.
exec .venv/bin/python -m pytest -q -n "${PYTEST_WORKERS:-2}" --dist loadgroup test "$@"
