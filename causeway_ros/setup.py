"""ament_python package causeway_ros; executables are what `ros2 run causeway_ros <exe>` starts."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "causeway_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    zip_safe=True,
    description="Causeway ROS 2 nodes for the UFACTORY xArm 6.",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},  # colcon test runs test/ with pytest
    entry_points={
        "console_scripts": [
            "policy_node = causeway_ros.policy_node:main",
            "xarm_driver = causeway_ros.xarm_driver:main",
            "recorder = causeway_ros.recorder:main",
            "status_monitor = causeway_ros.status_monitor:main",
            "scene_publisher = causeway_ros.scene_publisher:main",
            "tag_localizer = causeway_ros.tag_localizer:main",
        ],
    },
)
