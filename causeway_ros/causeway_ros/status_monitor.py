"""``ros2 run causeway_ros status_monitor``: print /causeway/status, one line per message.

For an operator watching a run from a terminal (there is no ros2 CLI in the pip-built
environment). ``--count N`` exits after N messages (scripts, tests); QoS matches the policy
node's status publisher (reliable, keep last 10).
"""

from __future__ import annotations

import argparse
import sys

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from causeway_msgs.msg import Status

STATUS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def format_status(msg: Status) -> str:
    """One human-readable line per status message."""
    gains = ", ".join(f"{n}={g:.3g}" for n, g in zip(msg.channel_names, msg.channel_gains))
    ep = sum(float(x) ** 2 for x in msg.position_error) ** 0.5
    task = msg.target_task or "<unknown>"
    line = (
        f"[{msg.mode}/{msg.phase}] task={task} |e_p|={ep * 1000:.1f}mm r={msg.roll_error:+.3f}rad "
        f"|delta|={msg.write_norm:.3g} latency={msg.decode_latency * 1000:.0f}ms"
    )
    if gains:
        line += f" gains({gains})"
    if msg.message:
        line += f" :: {msg.message}"
    return line


class StatusMonitor(Node):
    def __init__(self, count: int | None) -> None:
        super().__init__("causeway_status_monitor")
        self._remaining = count
        self.create_subscription(Status, "/causeway/status", self._on_status, STATUS_QOS)

    def _on_status(self, msg: Status) -> None:
        print(format_status(msg), flush=True)
        if self._remaining is not None:
            self._remaining -= 1

    @property
    def done(self) -> bool:
        return self._remaining is not None and self._remaining <= 0


def main(argv: list[str] | None = None) -> int:
    full = sys.argv if argv is None else ["status_monitor", *argv]
    argv = rclpy.utilities.remove_ros_args(full)
    parser = argparse.ArgumentParser(prog="status_monitor", description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=None, help="exit after this many messages")
    args = parser.parse_args(argv[1:])
    rclpy.init(args=full)  # --ros-args (the enclave, remappings) apply
    node = StatusMonitor(args.count)
    try:
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
