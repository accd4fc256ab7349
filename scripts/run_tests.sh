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
# Bytecode goes to the venv, not the tree: every node process and command the suite starts then loads
# compiled modules instead of compiling stage_cell from source (0.1 s per process on this machine).
unset PYTHONDONTWRITEBYTECODE
export PYTHONPYCACHEPREFIX="$PWD/.venv/pycache"
echo "tests: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
.venv/bin/ruff check src test scripts
set +e
# Two workers (pytest-xdist), a test file per worker at a time: the ROS tests wait for processes and DDS much
# of their time, the unit tests compute; test/conftest.py gives each worker a range of ROS domains of its own.
.venv/bin/python -m pytest -n "${STAGECELL_TEST_WORKERS:-2}" --dist loadfile "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    echo "tests: FAILED, pytest collected no tests (exit 5)" >&2
    exit 1
fi
exit "$rc"
