"""colcon test (ament_python): the installed configuration parses, and the safety envelope lies
inside the xArm 6's own limits from UFACTORY's URDF (units: m, rad, s). The envelope and the arm
model are read by the project's own loaders (causeway_core), the code that runs on the robot."""

from pathlib import Path

import pytest
import yaml

from causeway_core.kinematics import XArm6Kinematics
from causeway_core.safety import SafetyConfig
from hardware_config import source_dir

CONFIG = source_dir() / "config"


@pytest.mark.parametrize("path", sorted(CONFIG.glob("*.yaml")), ids=lambda p: p.name)
def test_every_config_file_parses_to_a_non_empty_mapping(path: Path):
    data = yaml.safe_load(path.read_text())
    assert isinstance(data, dict) and data, f"{path.name} is empty or not a mapping"


def test_the_safety_envelope_is_inside_the_urdf_limits():
    safety = SafetyConfig.load(CONFIG / "safety.yaml")  # validates each workspace range: low < high
    arm = XArm6Kinematics(source_dir() / "urdf" / "xarm6_with_gripper.urdf")  # joint1..joint6
    assert ((arm.upper - arm.lower) > 2 * safety.joint_limit_margin_rad).all()
    assert safety.max_joint_velocity_rad_s <= arm.velocity_limit.min()
    assert safety.workspace.z[0] > 0.0, "the TCP floor must be above the table (z = 0)"
