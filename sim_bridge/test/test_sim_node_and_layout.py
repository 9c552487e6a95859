"""colcon test (ament_python): sim_bridge's executable, and its scene layout against the safety
envelope the real arm runs under (hardware_config/config/safety.yaml)."""

import os
from importlib.metadata import distribution
from pathlib import Path

import pytest

from causeway_core.safety import SafetyConfig
from sim_bridge.config import LayoutConfig

LAYOUT = LayoutConfig.load()
WORKSPACE = SafetyConfig.load().workspace


def test_sim_node_is_the_one_executable_and_resolves_to_its_main():
    (script,) = [e for e in distribution("sim_bridge").entry_points if e.group == "console_scripts"]
    assert script.name == "sim_node" and callable(script.load())
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    assert any((Path(p) / "lib" / "sim_bridge" / "sim_node").is_file() for p in prefixes if p)


@pytest.mark.parametrize("name", sorted(LAYOUT.objects))
def test_every_object_stays_on_the_table_and_inside_the_tcp_workspace(name):
    """With its largest nominal offset an object's centre (m, link_base frame) is on the table
    top and inside the workspace box the safety envelope confines the TCP to, so no task needs a
    command the robot would refuse."""
    x, y = LAYOUT.objects[name]["nominal_xy"]
    reach = LAYOUT.nominal_offset[name]["xy"]
    (cx, cy), (hx, hy) = LAYOUT.table["center"], LAYOUT.table["half_size"]
    assert abs(x - cx) + reach < hx and abs(y - cy) + reach < hy, f"{name} off the table"
    for value, (lo, hi), axis in ((x, WORKSPACE.x, "x"), (y, WORKSPACE.y, "y")):
        assert lo < value - reach and value + reach < hi, f"{name} outside the workspace in {axis}"
