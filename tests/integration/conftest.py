"""Fixtures of the ROS integration tests: a development policy bundle, a ROS client node."""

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


@pytest.fixture
def ros_client(ros_env):
    """(node, executor) of the test process on the test's isolated ROS domain."""
    import rclpy
    import rclpy.executors

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("test_client", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)
