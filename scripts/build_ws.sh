#!/usr/bin/env bash
# Build ros2_ws with colcon (symlink install: Python edits are live, no rebuild needed).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
source "$root/scripts/env.sh"
cd "$root/ros2_ws"
# Python used by ament_cmake/rosidl generators must be the venv's.
export Python3_EXECUTABLE="$VIRTUAL_ENV/bin/python"
colcon --log-base log build --symlink-install \
  --cmake-args -DPython3_EXECUTABLE="$VIRTUAL_ENV/bin/python" -DBUILD_TESTING=ON \
  --event-handlers console_direct- console_cohesion+ 2>&1 | tail -n 40
