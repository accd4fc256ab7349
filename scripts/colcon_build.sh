#!/usr/bin/env bash
# Build the stage cell's two ROS packages (stage_interfaces, stage_cell) in a colcon workspace, on the
# pip-installed ROS 2 of this repository's venv.
#
#   scripts/colcon_build.sh WORKSPACE [COLCON BUILD ARGUMENTS...]
#
# WORKSPACE holds the packages under src/ (e.g. a clone of this repository in WORKSPACE/src/stage-cell, or copies
# of stage_interfaces/ and src/stage_cell/ with config/ two levels above src/stage_cell/ as in the repository:
# setup.py installs it into share/stage_cell/config). colcon's build/, install/ and log/ go into WORKSPACE.
# Then use the install space:
#
#   export PATH="$VENV/bin:$PATH"; . WORKSPACE/install/setup.sh
#   WORKSPACE/install/stage_cell/lib/stage_cell/stagecell run gantry_multirate_vsptc --engine ros
#
# (with a full ROS 2 install: `ros2 run stage_cell stagecell ...`; the console scripts are installed where
# `ros2 run` and launch_ros look, lib/stage_cell/, not bin/).
#
# The venv is this repository's .venv (made by `make setup`), or $VENV. What the build needs there (DESIGN.md,
# "Building on pip-installed ROS 2"): colcon from PyPI (requirements-dev.txt) run by the venv's interpreter, so
# that ament_python's `setup.py install` and the console scripts' shebangs use it; AMENT_PREFIX_PATH and
# CMAKE_PREFIX_PATH = the venv, where the ROS wheels put share/<package>/ (ament_cmake, rosidl) and lib/; and, as
# the Makefile's plain CMake build has them, the venv's bin/ first on PATH, Python3_EXECUTABLE = the venv's
# interpreter and BUILD_TESTING=OFF. The wheels' exported CMake targets must already name this venv
# (scripts/repair_cmake_exports.py, run by `make setup`).
# colcon warns that the venv "doesn't contain any 'local_setup.*' files": expected, it is no colcon prefix.
# Only the sequential executor is installed (no colcon-parallel-executor), and no package selection options
# (no colcon-package-selection): every package of the workspace is built, in order. Extra arguments go to
# `colcon build` as they are.
set -euo pipefail

if [ $# -lt 1 ] || [ "$1" = "-h" ] || [ "$1" = "--help" ]; then
  sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//' >&2
  [ $# -ge 1 ] && exit 0 || exit 2
fi
workspace=$(cd "$1" 2>/dev/null && pwd) || { echo "error: workspace $1 not found" >&2; exit 2; }
shift
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=$(cd "${VENV:-$repo/.venv}" 2>/dev/null && pwd) || { echo "error: no venv at ${VENV:-$repo/.venv}; run make setup" >&2; exit 2; }
if [ ! -x "$venv/bin/colcon" ]; then
  echo "error: $venv/bin/colcon not found: install requirements-dev.txt (make setup)" >&2
  exit 2
fi
if [ ! -d "$workspace/src" ]; then
  echo "error: $workspace has no src/ folder holding the packages" >&2
  exit 2
fi

cd "$workspace"
exec env PATH="$venv/bin:$PATH" AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv" \
  "$venv/bin/colcon" build --event-handlers console_direct- "$@" \
  --cmake-args -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF
