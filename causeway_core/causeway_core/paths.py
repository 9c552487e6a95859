"""Where the project's data lives: the ``hardware_config`` package and the run directory.

Resolution order for ``hardware_config``: the ``CAUSEWAY_HARDWARE_CONFIG`` environment variable,
then the source tree next to this package (editable installs, the repo checkout), then the ament
index ``share/hardware_config`` of a colcon install (the robot PC / Docker image).
"""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def hardware_config_dir() -> Path:
    """Directory holding ``config/*.yaml`` and the xArm 6 description."""
    env = os.environ.get("CAUSEWAY_HARDWARE_CONFIG")
    if env:
        path = Path(env)
        if not (path / "config").is_dir():
            raise FileNotFoundError(f"CAUSEWAY_HARDWARE_CONFIG={env} has no config/ folder")
        return path
    source = REPO_ROOT / "hardware_config"
    if (source / "config").is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("hardware_config"))
    except Exception as exc:  # noqa: BLE001 - any failure means "not found"
        raise FileNotFoundError(
            "hardware_config not found: set CAUSEWAY_HARDWARE_CONFIG or source the colcon install"
        ) from exc


def config_file(name: str) -> Path:
    """Path of ``hardware_config/config/<name>``; raises if it does not exist."""
    path = hardware_config_dir() / "config" / name
    if not path.is_file():
        raise FileNotFoundError(f"no config file {path}")
    return path


def runs_dir() -> Path:
    """Root of ``runs/<timestamp>-<name>/`` (DESIGN.md §6); ``CAUSEWAY_RUNS`` overrides."""
    return Path(os.environ.get("CAUSEWAY_RUNS", REPO_ROOT / "runs"))
