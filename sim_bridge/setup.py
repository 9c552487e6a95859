from glob import glob

from setuptools import find_packages, setup

package_name = "sim_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Causeway",
    maintainer_email="causeway@example.com",
    description="MuJoCo xArm 6 twin of the Causeway cell and its ROS 2 sim_node.",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},  # colcon test runs test/ with pytest
    entry_points={
        "console_scripts": [
            "sim_node = sim_bridge.sim_node:main",
        ],
    },
)
