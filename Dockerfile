# Causeway on the robot PC: Ubuntu 24.04 (Python 3.12) + the project's venv from requirements/lock.txt.
# UNTESTED in the build environment (no Docker engine there); tests/unit/deploy/test_dockerfile.py
# checks what can be checked without one (the base pin, the venv, exactly the lock, .dockerignore).
#
#   docker build -t causeway .
#   docker run --rm -it --gpus all --network host --ipc host \
#       -v $PWD/runs:/causeway/runs causeway \
#       ros2_ws/install/causeway_ros/lib/causeway_ros/policy_node \
#       --ros-args --params-file hardware_config/config/policy_node.yaml -p policy:=/causeway/runs/bundle
#
# (The ROS wheels bring no `ros2` CLI: run the installed executables, or `causeway bringup`.)
# --network host: DDS discovery with the arm's ros2_control / xarm_driver on the same LAN (discovery
#   range SUBNET here; scripts/env.sh's default for a development machine is LOCALHOST).
# --gpus all: needs the NVIDIA Container Toolkit on the host (pi05 at control rate needs a GPU);
#   NVIDIA_DRIVER_CAPABILITIES includes graphics so the toolkit mounts the driver's EGL library
#   (MuJoCo's headless rendering, causeway doctor's EGL check).
#
# ROS comes from the same PyPI wheels as `make setup` (ros-jazzy-rclpy & co., pinned in the lock),
# installed into /causeway/.venv: apt's Jazzy in /opt/ros/jazzy (part of the base) is never
# sourced, and nothing is pip-installed over apt's Python — message extensions built against apt's
# numpy 1 never meet the lock's numpy 2, and apt's empy/lark/cmake are not shadowed.
#
# Base: the official ros:jazzy image, pinned by the digest of its multi-platform index
# (docker-library/repo-info, repos/ros/remote/jazzy.md: ros:jazzy as built on 2026-09-09, ros-base
# 0.11.0 on Ubuntu 24.04). To move it: `docker buildx imagetools inspect ros:jazzy` and replace.
FROM ros:jazzy@sha256:386d06ec6d4188f731bae5678e07b4cb64a4e4d4152090c0bd1f881dcf7706f5

ENV DEBIAN_FRONTEND=noninteractive \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_CACHE_DIR=1 \
    NVIDIA_VISIBLE_DEVICES=all \
    NVIDIA_DRIVER_CAPABILITIES=compute,utility,graphics \
    MUJOCO_GL=egl \
    PYOPENGL_PLATFORM=egl \
    HF_HUB_OFFLINE=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET

# python3-venv: the venv; python3-dev: Python.h for building causeway_msgs' Python extension;
# libegl1/libgl1/libopengl0/libglvnd0: GLVND, through which the driver's EGL is found.
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-venv python3-dev \
        libegl1 libgl1 libopengl0 libglvnd0 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /causeway
# The lock alone first, so a code change does not re-download ~3 GiB of wheels. --no-deps: the lock
# is the complete transitive set (scripts/lock.sh), so pip installs exactly it and resolves nothing.
COPY requirements/lock.txt requirements/lock.txt
RUN python3 -m venv /causeway/.venv \
    && /causeway/.venv/bin/python -m pip install --no-deps -r requirements/lock.txt \
    && /causeway/.venv/bin/python -m pip check

COPY . .
# The project itself (editable, no index), the ROS-wheel CMake fix and the colcon build: what
# `make setup` does after the lock (scripts/bootstrap_venv.sh, scripts/build_ws.sh).
RUN /causeway/.venv/bin/python -m pip install --no-deps --no-build-isolation -e causeway_core \
    && /causeway/.venv/bin/python scripts/fix_ros_wheel_cmake.py \
    && scripts/build_ws.sh

COPY scripts/docker_entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["bash"]
