"""The ``main`` of the stack's nodes that spin on rclpy's default executor (policy_node, scene_publisher,
tag_localizer)."""

from __future__ import annotations

import sys
from collections.abc import Callable


def spin_node(factory: Callable[[], object], name: str, argv: list[str] | None = None) -> int:
    """Init rclpy, build the node and spin it until Ctrl-C or shutdown. A node that cannot start —
    a parameter out of range, a file that fails its checks — says why on stderr and exits 2."""
    import rclpy
    from rclpy.exceptions import ParameterException

    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        try:
            node = factory()
        except (ParameterException, ValueError, FileNotFoundError) as exc:
            print(f"{name}: refusing to start: {exc}", file=sys.stderr)
            return 2
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
