"""The ``causeway`` CLI's ROS verbs: ``instruct`` and ``bringup`` (replay/view/bag: bag_cli.py)."""

from __future__ import annotations

import argparse
import time

STATUS_TOPIC = "/causeway/status"
INSTRUCTION_TOPIC = "/causeway/instruction"


def instruct(argv: list[str]) -> int:
    """``causeway instruct "put the bowl on the plate"``: publish it, wait for the node's echo."""
    parser = argparse.ArgumentParser(prog="causeway instruct", description=instruct.__doc__)
    parser.add_argument("text", help="the instruction, in words")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the echo")
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.duration import Duration
    from std_msgs.msg import String

    from causeway_msgs.msg import Status
    from causeway_ros.policy_node import COMMAND_QOS, INSTRUCTION_QOS
    from causeway_ros.status_monitor import format_status

    rclpy.init()
    node = rclpy.create_node("causeway_instruct")
    echoes: list[Status] = []
    node.create_subscription(
        Status, STATUS_TOPIC, lambda m: echoes.append(m) if m.instruction == args.text[:256] else None, COMMAND_QOS
    )
    pub = node.create_publisher(String, INSTRUCTION_TOPIC, INSTRUCTION_QOS)
    deadline = time.monotonic() + args.timeout
    try:
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if pub.get_subscription_count() == 0:
            print(f"causeway instruct: no policy node subscribes to {INSTRUCTION_TOPIC} (is it running, same ROS_DOMAIN_ID?)")
            return 1
        # Let the other subscribers (the recorder) match too: a message they miss is missing from
        # the run's bag, and `causeway replay` of it.
        settle = min(deadline, time.monotonic() + 0.5)
        while time.monotonic() < settle:
            rclpy.spin_once(node, timeout_sec=0.05)
        pub.publish(String(data=args.text))
        while not echoes and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        pub.wait_for_all_acked(Duration(seconds=2))  # reliable delivery to all before exiting
        if not echoes:
            print(f"causeway instruct: published, but no status echo within {args.timeout:.0f} s")
            return 1
        msg = echoes[0]
        verdict = f"task '{msg.target_task}'" if msg.instruction_known else "UNKNOWN instruction (running bare)"
        print(f"received: {verdict}\n{format_status(msg)}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def bringup(argv: list[str]) -> int:
    from causeway_ros.bringup import main

    return main(argv)
