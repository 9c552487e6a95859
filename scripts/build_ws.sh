#!/usr/bin/env bash
# Build ros2_ws with colcon (symlink install: Python edits are live, no rebuild needed).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
source "$root/scripts/env.sh"
cd "$root/ros2_ws"
# Python used by ament_cmake/rosidl generators must be the venv's.
export Python3_EXECUTABLE="$VIRTUAL_ENV/bin/python"
# control_msgs_gripper_command is a stand-in for control_msgs (CI has no wheel of it): never build
# it over a real one (the robot PC's apt Jazzy, another underlay).
skip=()
IFS=: read -ra prefixes <<< "${AMENT_PREFIX_PATH:-}"
for prefix in "${prefixes[@]}"; do
  if [ "$prefix" != "$root/ros2_ws/install/control_msgs" ] && [ -f "$prefix/share/control_msgs/package.xml" ]; then
    skip=(--packages-skip control_msgs)
    echo "build_ws: control_msgs installed at $prefix: the stand-in is not built"
    break
  fi
done
colcon --log-base log build --symlink-install "${skip[@]}" \
  --cmake-args -DPython3_EXECUTABLE="$VIRTUAL_ENV/bin/python" -DBUILD_TESTING=ON \
  --event-handlers console_direct- console_cohesion+ 2>&1 | tail -n 40
