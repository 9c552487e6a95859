"""Headless MuJoCo twin: sim_node + policy_node + recorder, all on sim time.

    ros2 launch causeway_ros sim.launch.py policy:=checkpoints/sim/flow task:=button init_index:=0 \
        [objects:=ground_truth|scene|tags] [scene_file:=...] [tag_camera:=front|wrist]

objects:=scene runs the robot's object source in place of the sim's ground truth: sim_node with
ground_truth_objects:=false and scene_publisher on the scene file (whose poses are the layout of
init_index 0 unless taught: `causeway scene teach OBJECT` against the sim). objects:=tags runs
tag_localizer on sim_node's localization stream (/camera/<tag_camera>_hd, the AprilTag cards drawn,
2 Hz; 1600 px for the front camera, 800 px for the wrist: the sizes of camera_calibration.yaml).

Untested in the build environment (no ROS launch tools there); `causeway bringup --sim` starts the
same executables with the same parameters.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import EqualsSubstitution, LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    config = Path(get_package_share_directory("hardware_config")) / "config"
    arg = LaunchConfiguration
    return LaunchDescription([
        DeclareLaunchArgument("policy", description="policy bundle folder"),
        DeclareLaunchArgument("task", default_value="button", description="initial scene layout task"),
        DeclareLaunchArgument("init_index", default_value="0", description="initial-state index 0..7"),
        DeclareLaunchArgument("seed", default_value="0"),
        DeclareLaunchArgument("objects", default_value="ground_truth", choices=["ground_truth", "scene", "tags"],
                              description="source of /causeway/objects: the sim's ground truth, scene_publisher or "
                                          "tag_localizer"),
        DeclareLaunchArgument("scene_file", default_value=str(config / "scene.yaml"),
                              description="scene file scene_publisher publishes (objects:=scene)"),
        DeclareLaunchArgument("tag_camera", default_value="front", choices=["front", "wrist"],
                              description="the camera tag_localizer localizes the objects with (objects:=tags)"),
        Node(
            package="sim_bridge", executable="sim_node", output="screen",
            parameters=[{"use_sim_time": False, "task": arg("task"), "init_index": arg("init_index"), "seed": arg("seed"),
                         "ground_truth_objects": EqualsSubstitution(arg("objects"), "ground_truth"),
                         "tag_stream_rate_hz": PythonExpression(["2.0 if '", arg("objects"), "' == 'tags' else 0.0"]),
                         "tag_stream_camera": arg("tag_camera"),
                         "tag_stream_size": PythonExpression(["1600 if '", arg("tag_camera"), "' == 'front' else 800"])}],
        ),
        Node(
            package="causeway_ros", executable="tag_localizer", output="screen",
            parameters=[{"camera": arg("tag_camera"), "image_topic": ["/camera/", arg("tag_camera"), "_hd/image_raw"],
                         "use_sim_time": True}],
            condition=IfCondition(EqualsSubstitution(arg("objects"), "tags")),
        ),
        Node(
            package="causeway_ros", executable="scene_publisher", output="screen",
            parameters=[{"scene_file": arg("scene_file"), "use_sim_time": True}],
            condition=IfCondition(EqualsSubstitution(arg("objects"), "scene")),
        ),
        Node(
            package="causeway_ros", executable="policy_node", output="screen",
            parameters=[str(config / "policy_node.yaml"), {"policy": arg("policy"), "device": "cpu", "use_sim_time": True,
                                                              "unknown_instruction": "bare"}],
        ),
        Node(package="causeway_ros", executable="recorder", output="screen", parameters=[{"use_sim_time": True}]),
    ])
