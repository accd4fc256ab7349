#!/usr/bin/env bash
# Run the whole test suite in the venv with an isolated ROS graph.
#
# A distinct ROS_DOMAIN_ID per run and localhost-only discovery keep parallel
# runs on one machine from hearing each other (DESIGN.md). The suite fails on
# any failing test and also when no test ran (pytest exit code 5).
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Domain IDs 1..101 are safe on Linux; derive one from the PID unless given.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}"
export PYTHONDONTWRITEBYTECODE=1
echo "tests: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
.venv/bin/ruff check src test scripts
set +e
.venv/bin/python -m pytest "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    echo "tests: FAILED, pytest collected no tests (exit 5)" >&2
    exit 1
fi
exit "$rc"
