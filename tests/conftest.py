"""Shared fixtures.

ROS isolation: every test that touches DDS gets its own ``ROS_DOMAIN_ID`` (derived from the pytest
worker and a counter, never 0), discovery limited to localhost and a private ``ROS_HOME`` so logs
and daemons of one test never meet another's. Child processes started by a test inherit these.
"""

from __future__ import annotations

import itertools
import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

_domain_counter = itertools.count()


def _next_domain_id() -> int:
    # 1..101 are valid for Fast DDS on Linux with default ports; spread by pid so that
    # concurrent pytest processes (CI, a developer's second shell) do not collide.
    return 1 + (os.getpid() * 7 + next(_domain_counter)) % 100


@pytest.fixture
def ros_env(tmp_path, monkeypatch):
    """Isolated ROS 2 environment for this test; returns the env dict for subprocesses."""
    domain = str(_next_domain_id())
    ros_home = tmp_path / "ros_home"
    ros_home.mkdir()
    monkeypatch.setenv("ROS_DOMAIN_ID", domain)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_HOME", str(ros_home))
    monkeypatch.setenv("ROS_LOG_DIR", str(ros_home / "log"))
    monkeypatch.setenv("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    return dict(os.environ)
