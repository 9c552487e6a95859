"""colcon test (ament_python): the installed configuration parses, and the safety envelope lies
inside the xArm 6's own limits from UFACTORY's URDF (units: m, rad, s)."""

from pathlib import Path

import pinocchio as pin
import pytest
import yaml

from hardware_config import source_dir

CONFIG = source_dir() / "config"
URDF = source_dir() / "urdf" / "xarm6_with_gripper.urdf"
ARM_JOINTS = [f"joint{i}" for i in range(1, 7)]


@pytest.mark.parametrize("path", sorted(CONFIG.glob("*.yaml")), ids=lambda p: p.name)
def test_every_config_file_parses_to_a_non_empty_mapping(path: Path):
    data = yaml.safe_load(path.read_text())
    assert isinstance(data, dict) and data, f"{path.name} is empty or not a mapping"


def test_the_safety_envelope_is_inside_the_urdf_limits():
    safety = yaml.safe_load((CONFIG / "safety.yaml").read_text())
    model = pin.buildModelFromUrdf(str(URDF))
    for name in ARM_JOINTS:
        j = model.getJointId(name)
        assert j < model.njoints, f"{name} missing from the URDF"
        q = model.joints[j].idx_q
        lower, upper = model.lowerPositionLimit[q], model.upperPositionLimit[q]
        assert upper - lower > 2 * safety["joint_limit_margin_rad"], name
        assert safety["max_joint_velocity_rad_s"] <= model.velocityLimit[model.joints[j].idx_v], name
    for axis in ("x", "y", "z"):
        lo, hi = safety["workspace"][axis]
        assert lo < hi, f"empty workspace along {axis}"
    assert safety["workspace"]["z"][0] > 0.0, "the TCP floor must be above the table (z = 0)"
