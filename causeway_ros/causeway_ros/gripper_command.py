"""The gripper command path of the policy node: a JTC topic or xarm_ros2's GripperCommand action.

* ``trajectory`` — a one-point ``trajectory_msgs/JointTrajectory`` of ``drive_joint`` on
  ``/xarm_gripper_traj_controller/joint_trajectory`` every control tick: what the sim's follower
  and the own ``xarm_driver`` take. Under UFACTORY's xarm_ros2 that controller is a fake one
  (simulation only): the real gripper does not move.
* ``action`` — ``control_msgs/action/GripperCommand`` on xarm_ros2's ``xarm_gripper/gripper_action``
  (``xarm_api/src/xarm_driver.cpp``): the goal's ``command.position`` is the drive_joint angle in
  rad, 0 open … 0.85 closed (the server sets ``|850 − 1000·position|`` pulses), and the server runs
  every accepted goal to its end in a thread of its own. So a goal goes out only when the target
  moves by more than ``deadband_rad`` from the last one sent, the goal in flight is cancelled
  first, and a goal the server rejects, aborts or cancels by itself is counted, logged and sent
  again at the next command.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from causeway_ros import ros_conversions as conv

GRIPPER_TOPIC = "/xarm_gripper_traj_controller/joint_trajectory"
INTERFACES = ("trajectory", "action")


@dataclass
class GripperCounts:
    goals_sent: int = 0
    goals_rejected: int = 0
    goals_failed: int = 0  # aborted, or cancelled by the server (not by us)
    goals_succeeded: int = 0
    server_missing: int = 0  # commands dropped while no action server was there


class TrajectoryGripper:
    """``send(closure)`` publishes the JTC topic's one-point trajectory, reached in ``dt`` s."""

    def __init__(self, node, qos, dt: float) -> None:
        from trajectory_msgs.msg import JointTrajectory

        self.dt = float(dt)
        self.publisher = node.create_publisher(JointTrajectory, GRIPPER_TOPIC, qos)
        self.counts = GripperCounts()

    def send(self, closure: float) -> None:
        self.publisher.publish(conv.gripper_trajectory(closure, self.dt))


class ActionGripper:
    """``send(closure)`` → a GripperCommand goal when the target has moved (see module doc)."""

    def __init__(self, node, action_name: str, max_effort: float, deadband_rad: float) -> None:
        from control_msgs.action import GripperCommand
        from rclpy.action import ActionClient

        if not deadband_rad > 0.0:
            raise ValueError(f"gripper deadband must be > 0 rad, got {deadband_rad}")
        self._type = GripperCommand
        self._node = node
        self.client = ActionClient(node, GripperCommand, action_name)
        self.action_name = action_name
        self.max_effort = float(max_effort)
        self.deadband_rad = float(deadband_rad)
        self.counts = GripperCounts()
        self.last_sent: float | None = None  # drive_joint rad of the last goal sent (None: send the next)
        self._in_flight = None  # the accepted goal's handle, until its result
        self._cancelled_by_us: set[bytes] = set()

    def send(self, closure: float) -> None:
        target = float(np.clip(closure, 0.0, 1.0)) * conv.DRIVE_JOINT_CLOSED
        if self.last_sent is not None and abs(target - self.last_sent) < self.deadband_rad:
            return
        if not self.client.server_is_ready():
            if self.counts.server_missing == 0:
                self._node.get_logger().warn(f"no GripperCommand server on {self.action_name}: gripper commands "
                                             "are dropped until one appears")
            self.counts.server_missing += 1
            return
        if self._in_flight is not None:  # preempt: the server would otherwise run both goals at once
            self._cancelled_by_us.add(bytes(self._in_flight.goal_id.uuid))
            self._in_flight.cancel_goal_async()
            self._in_flight = None
        goal = self._type.Goal()
        goal.command.position = target
        goal.command.max_effort = self.max_effort
        self.client.send_goal_async(goal).add_done_callback(self._on_goal_response)
        self.last_sent = target
        self.counts.goals_sent += 1

    def _on_goal_response(self, future) -> None:
        handle = future.result()
        if handle is None or not handle.accepted:
            self.counts.goals_rejected += 1
            self.last_sent = None
            self._node.get_logger().warn(f"{self.action_name} rejected a gripper goal: sending again next command")
            return
        self._in_flight = handle
        handle.get_result_async().add_done_callback(lambda f, h=handle: self._on_result(h, f))

    def _on_result(self, handle, future) -> None:
        from action_msgs.msg import GoalStatus

        if self._in_flight is handle:
            self._in_flight = None
        uuid = bytes(handle.goal_id.uuid)
        response = future.result()
        status = response.status if response is not None else GoalStatus.STATUS_UNKNOWN
        if status == GoalStatus.STATUS_SUCCEEDED:
            self.counts.goals_succeeded += 1
        elif uuid in self._cancelled_by_us:
            pass  # preempted by the next goal
        else:  # aborted, or cancelled by the server (xarm_ros2 does so on a gripper error)
            self.counts.goals_failed += 1
            if self._in_flight is None:
                self.last_sent = None
            self._node.get_logger().warn(f"gripper goal on {self.action_name} ended with status {status}: "
                                         "sending again next command")
        self._cancelled_by_us.discard(uuid)
