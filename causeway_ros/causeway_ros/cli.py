"""The ``causeway`` CLI's ROS verbs: ``instruct``, ``bringup`` and ``arm`` (replay/view/bag: bag_cli.py)."""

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

    from causeway_ros.security import operator_init_args

    rclpy.init(args=operator_init_args())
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


def arm(argv: list[str]) -> int:
    """``causeway arm enable|disable|status``: the operator's step for the own xArm driver. enable
    activates the ``xarm_driver`` lifecycle node (clean_error, motion_enable, servo mode; the only
    way motion resumes after a fault or a restart); disable deactivates it (set_state(4)); status
    prints its lifecycle state and /diagnostics line. Exit 0 on success, 1 otherwise."""
    parser = argparse.ArgumentParser(prog="causeway arm", description=arm.__doc__)
    parser.add_argument("action", choices=("enable", "disable", "status"))
    parser.add_argument("--node", default="/xarm_driver", help="the driver node's name (default /xarm_driver)")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the driver")
    args = parser.parse_args(argv)

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    from causeway_ros.xarm_driver import DIAGNOSTIC_NAME, DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC

    from causeway_ros.security import operator_init_args

    rclpy.init(args=operator_init_args())
    node = rclpy.create_node("causeway_arm")
    diagnostics: list = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        diagnostics.extend(st for st in msg.status if st.name == DIAGNOSTIC_NAME)

    node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on_diagnostics, DIAGNOSTICS_QOS)
    get_state = node.create_client(GetState, f"{args.node}/get_state")
    change = node.create_client(ChangeState, f"{args.node}/change_state")

    def call(client, request):
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=args.timeout)
        return future.result()

    def report() -> str:
        diagnostics.clear()
        deadline = time.monotonic() + 2.0
        while not diagnostics and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if not diagnostics:
            return "(no /diagnostics from the driver)"
        st = diagnostics[-1]
        level = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}.get(st.level[0] if isinstance(st.level, bytes) else st.level)
        return f"{level}: {st.message}"

    try:
        if not (get_state.wait_for_service(timeout_sec=args.timeout) and change.wait_for_service(timeout_sec=1.0)):
            print(f"causeway arm: no driver at {args.node} (is `causeway_ros xarm_driver` running, same ROS_DOMAIN_ID?)")
            return 1
        state = call(get_state, GetState.Request())
        label = state.current_state.label if state else "unknown"
        if args.action == "status":
            print(f"{args.node}: {label}; {report()}")
            return 0
        want = "active" if args.action == "enable" else "inactive"
        if label == want:
            print(f"{args.node}: already {label}; {report()}")
            return 0
        if label != ("inactive" if args.action == "enable" else "active"):
            print(f"causeway arm {args.action}: {args.node} is {label}, not "
                  f"{'inactive' if args.action == 'enable' else 'active'}")
            return 1
        transition = Transition.TRANSITION_ACTIVATE if args.action == "enable" else Transition.TRANSITION_DEACTIVATE
        result = call(change, ChangeState.Request(transition=Transition(id=transition)))
        ok = bool(result and result.success)
        verb = "enabled" if args.action == "enable" else "disabled"
        print(f"{args.node}: {verb if ok else args.action + ' FAILED'}; {report()}")
        return 0 if ok else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
