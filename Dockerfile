# Causeway on the robot PC: ROS 2 Jazzy (Ubuntu 24.04, Python 3.12) + the project's Python pins.
# UNTESTED in the build environment (no Docker engine there); kept deliberately plain.
#
#   docker build -t causeway .
#   docker run --rm -it --gpus all --network host --ipc host \
#       -v $PWD/runs:/causeway/runs causeway \
#       ros2 run causeway_ros policy_node --ros-args --params-file /causeway/hardware_config/config/policy_node.yaml
#
# --network host: DDS discovery with the arm's ros2_control / xarm_driver on the same LAN.
# --gpus all: needs the NVIDIA Container Toolkit on the host (pi05 at control rate needs a GPU).
FROM ros:jazzy

ENV DEBIAN_FRONTEND=noninteractive \
    PIP_BREAK_SYSTEM_PACKAGES=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    HF_HUB_OFFLINE=1 \
    MUJOCO_GL=egl

RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-venv python3-colcon-common-extensions \
        ros-jazzy-rclpy ros-jazzy-common-interfaces ros-jazzy-std-srvs \
        ros-jazzy-rosidl-default-generators ros-jazzy-rmw-fastrtps-cpp \
        libegl1 libgl1 libopengl0 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /causeway
COPY requirements/ requirements/
# The same lock as `make setup`, minus what apt already provides (ROS wheels, colcon).
RUN grep -vE '^(ros-|colcon-|rosidl|ament)' requirements/lock.txt > /tmp/python-pins.txt \
    && python3 -m pip install --ignore-installed -r /tmp/python-pins.txt

COPY . .
RUN python3 -m pip install --no-deps -e causeway_core \
    && . /opt/ros/jazzy/setup.sh \
    && cd ros2_ws && colcon build --symlink-install

COPY scripts/docker_entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["bash"]
