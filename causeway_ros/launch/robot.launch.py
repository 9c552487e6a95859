"""Real xArm 6: policy_node (+ xarm_driver when xarm_ros2 is not running) + recorder + the object poses.

    ros2 launch causeway_ros robot.launch.py policy:=/path/to/bundle [driver:=true] [record:=true] \
        [objects:=scene|tags|none] [scene_file:=/path/to/scene.yaml] [tag_camera:=front|wrist] \
        [tag_image_topic:=/camera/front/image_raw]

driver:=true starts the own xarm_driver (a lifecycle node) configured, with motion disabled: run
`causeway arm enable` (its activation) to enable the arm, and again after any fault it latches.

objects:=scene (default) starts scene_publisher, which publishes the calibrated scene file on
/causeway/objects (default hardware_config/config/scene.yaml; `causeway scene teach OBJECT`
updates it); objects:=tags starts tag_localizer, which localizes the objects' AprilTags
(hardware_config/config/tags.yaml) in tag_camera's stream (tag_image_topic, default
/camera/<tag_camera>/image_raw) through the camera pose of camera_calibration.yaml (`causeway
calibrate extrinsics` for the fixed front camera; `causeway calibrate hand-eye` for the wrist
camera, posed at each frame by FK of /joint_states); objects:=none starts nothing for them
(another node publishes /causeway/objects).

Each node runs under its SROS2 enclave (/causeway/<executable>, causeway_ros/security.py): with
ROS_SECURITY_ENABLE=true and the keystore of scripts/make_keystore.sh, a node may use only what
hardware_config/security/policy.xml grants it.

Parameters come from hardware_config/config/*.yaml, the same files `causeway bringup` passes.
Untested in the build environment (no ROS launch tools there); `causeway bringup` starts the same
executables with the same parameter files.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import EqualsSubstitution, LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = Path(get_package_share_directory("hardware_config")) / "config"
    policy = LaunchConfiguration("policy")
    return LaunchDescription([
        DeclareLaunchArgument("policy", description="policy bundle folder"),
        DeclareLaunchArgument("driver", default_value="false", description="start causeway_ros xarm_driver"),
        DeclareLaunchArgument("record", default_value="true", description="record the run to MCAP"),
        DeclareLaunchArgument("objects", default_value="scene", choices=["scene", "tags", "none"],
                              description="source of /causeway/objects: scene (scene_publisher), tags (tag_localizer) "
                                          "or none"),
        DeclareLaunchArgument("scene_file", default_value=str(config / "scene.yaml"),
                              description="scene file scene_publisher publishes (objects:=scene)"),
        DeclareLaunchArgument("tag_camera", default_value="front", choices=["front", "wrist"],
                              description="the camera tag_localizer localizes the objects with (objects:=tags)"),
        DeclareLaunchArgument("tag_image_topic", default_value="",
                              description="its stream at full resolution ('' = /camera/<tag_camera>/image_raw)"),
        Node(
            package="causeway_ros", executable="policy_node", output="screen",
            ros_arguments=["--enclave", "/causeway/policy_node"],
            parameters=[str(config / "policy_node.yaml"), {"policy": policy}],
        ),
        Node(
            package="causeway_ros", executable="xarm_driver", output="screen",
            ros_arguments=["--enclave", "/causeway/xarm_driver"],
            parameters=[str(config / "xarm_driver.yaml")],
            condition=IfCondition(LaunchConfiguration("driver")),
        ),
        Node(
            package="causeway_ros", executable="recorder", output="screen",
            ros_arguments=["--enclave", "/causeway/recorder"],
            condition=IfCondition(LaunchConfiguration("record")),
        ),
        Node(
            package="causeway_ros", executable="scene_publisher", output="screen",
            ros_arguments=["--enclave", "/causeway/scene_publisher"],
            parameters=[{"scene_file": LaunchConfiguration("scene_file")}],
            condition=IfCondition(EqualsSubstitution(LaunchConfiguration("objects"), "scene")),
        ),
        Node(
            package="causeway_ros", executable="tag_localizer", output="screen",
            ros_arguments=["--enclave", "/causeway/tag_localizer"],
            parameters=[{"camera": LaunchConfiguration("tag_camera"), "image_topic": LaunchConfiguration("tag_image_topic")}],
            condition=IfCondition(EqualsSubstitution(LaunchConfiguration("objects"), "tags")),
        ),
    ])
