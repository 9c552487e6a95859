#!/usr/bin/env bash
# Docker entrypoint: the image's environment is the development one (scripts/env.sh: the venv with
# the ROS wheels, the colcon install, EGL, offline hub); apt's /opt/ros/jazzy is not sourced.
set -e
source /causeway/scripts/env.sh
exec "$@"
