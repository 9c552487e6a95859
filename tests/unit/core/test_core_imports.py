"""The core math imports with numpy (+ PyYAML) only: no torch, rclpy or pinocchio."""

from __future__ import annotations

import json
import os
import subprocess
import sys

CODE = """
import json, sys
import causeway_core.geometry, causeway_core.state, causeway_core.targets
import causeway_core.schedule, causeway_core.config, causeway_core.tasks
import causeway_core.write.composition
from causeway_core.config import load_schedule_config, load_basin_config, load_gain_profiles
from causeway_core.tasks import load_task_library
load_schedule_config(); load_basin_config(); load_gain_profiles(); load_task_library()
heavy = [m for m in ("torch", "rclpy", "pinocchio", "lerobot", "mujoco") if m in sys.modules]
print(json.dumps(heavy))
"""


def test_core_math_imports_nothing_heavy():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, env=dict(os.environ), check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []
