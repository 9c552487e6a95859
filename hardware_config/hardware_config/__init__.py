"""Data-only package; see ``config/`` and ``urdf/``. ``share_dir()`` is where colcon installed it."""

from pathlib import Path


def source_dir() -> Path:
    """The package's source directory (holds ``config/`` and ``urdf/``)."""
    return Path(__file__).resolve().parents[1]
