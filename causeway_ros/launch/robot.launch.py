"""Real xArm 6: policy_node (+ xarm_driver when xarm_ros2 is not running) + recorder.

    ros2 launch causeway_ros robot.launch.py policy:=/path/to/bundle [driver:=true] [record:=true]

Parameters come from hardware_config/config/*.yaml, the same files `causeway bringup` passes.
Untested in the build environment (no ROS launch tools there); `causeway bringup` starts the same
executables with the same parameter files.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = Path(get_package_share_directory("hardware_config")) / "config"
    policy = LaunchConfiguration("policy")
    return LaunchDescription([
        DeclareLaunchArgument("policy", description="policy bundle folder"),
        DeclareLaunchArgument("driver", default_value="false", description="start causeway_ros xarm_driver"),
        DeclareLaunchArgument("record", default_value="true", description="record the run to MCAP"),
        Node(
            package="causeway_ros", executable="policy_node", output="screen",
            parameters=[str(config / "policy_node.yaml"), {"policy": policy}],
        ),
        Node(
            package="causeway_ros", executable="xarm_driver", output="screen",
            parameters=[str(config / "xarm_driver.yaml")],
            condition=IfCondition(LaunchConfiguration("driver")),
        ),
        Node(
            package="causeway_ros", executable="recorder", output="screen",
            condition=IfCondition(LaunchConfiguration("record")),
        ),
    ])
