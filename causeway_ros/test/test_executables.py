"""colcon test (ament_python): the executables `ros2 run causeway_ros <exe>` starts.

Each console script of setup.py is installed under ``lib/causeway_ros/`` of a prefix on
``AMENT_PREFIX_PATH`` (where ``ros2 run`` looks) and its entry point resolves to a callable ``main``.
"""

import os
from importlib.metadata import distribution
from pathlib import Path

import pytest

SCRIPTS = [e for e in distribution("causeway_ros").entry_points if e.group == "console_scripts"]


def test_the_package_declares_its_nodes():
    assert sorted(e.name for e in SCRIPTS) == ["policy_node", "recorder", "scene_publisher", "status_monitor",
                                               "tag_localizer", "xarm_driver"]


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda e: e.name)
def test_an_executable_is_installed_where_ros2_run_looks_and_resolves_to_its_main(script):
    assert callable(script.load()), script.value
    candidates = [Path(p) / "lib" / "causeway_ros" / script.name
                  for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    assert any(c.is_file() and os.access(c, os.X_OK) for c in candidates), \
        f"{script.name} is not installed under lib/causeway_ros of any prefix in AMENT_PREFIX_PATH"
