"""Fixtures of the ROS integration tests: a development policy bundle."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "ros2_ws" / "install"


@pytest.fixture(scope="session")
def dev_bundle(tmp_path_factory):
    """A policy bundle around an UNTRAINED SimVLA (node mechanics only, never behaviour)."""
    from causeway_core.eval.demos import make_dev_bundle

    return make_dev_bundle(tmp_path_factory.mktemp("bundle") / "dev-flow", head="flow", init_indices=range(3))
