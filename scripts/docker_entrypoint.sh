#!/usr/bin/env bash
# Docker entrypoint: source ROS and the Causeway workspace, then run the command.
set -e
source /opt/ros/jazzy/setup.bash
source /causeway/ros2_ws/install/setup.bash
exec "$@"
