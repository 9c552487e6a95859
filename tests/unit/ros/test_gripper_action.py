"""The policy node's GripperCommand client (gripper_interface:=action) against a server that keeps
xarm_ros2's rules (xarm_api/src/xarm_driver.cpp): every goal accepted and run to its end in its own
thread, position = drive_joint rad (0 open .. 0.85 closed, |850 - 1000 p| pulses), a cancelled
goal ends CANCELED, a gripper error makes the server cancel the goal itself. Real DDS, one process."""

from __future__ import annotations

import threading
import time

import pytest

pytestmark = [pytest.mark.ros]
pytest.importorskip("control_msgs.action")


class XArmGripperServer:
    """xarm_ros2's gripper action, on a gripper that moves 1.7 rad/s (850 pulses in 0.5 s)."""

    def __init__(self, node, name="/xarm_gripper/gripper_action"):
        from control_msgs.action import GripperCommand
        from rclpy.action import ActionServer, CancelResponse, GoalResponse
        from rclpy.callback_groups import ReentrantCallbackGroup

        self.position = 0.0
        self.goals: list[float] = []  # positions of the goals received
        self.pulses: list[float] = []
        self.fail_next = False  # the next goal hits a gripper error: the server cancels it
        self._lock = threading.Lock()
        self._type = GripperCommand
        self.server = ActionServer(node, GripperCommand, name, execute_callback=self._execute,
                                   goal_callback=lambda g: GoalResponse.ACCEPT,
                                   cancel_callback=lambda h: CancelResponse.ACCEPT,
                                   callback_group=ReentrantCallbackGroup())

    def _execute(self, handle):
        target = handle.request.command.position
        with self._lock:
            self.goals.append(target)
            self.pulses.append(abs(850 - 1000 * target))
            fail, self.fail_next = self.fail_next, False
        result = self._type.Result()
        if fail:
            handle.canceled()  # what xarm_ros2 does on get_gripper_err_code != 0
            return result
        while abs(self.position - target) > 1e-6:
            if handle.is_cancel_requested:
                handle.canceled()
                result.position = self.position
                return result
            step = max(-0.017, min(0.017, target - self.position))
            self.position += step
            time.sleep(0.01)
        handle.succeed()
        result.position, result.reached_goal = self.position, True
        return result


@pytest.fixture
def rig(ros_env):
    import rclpy
    from rclpy.executors import MultiThreadedExecutor

    from causeway_ros.gripper_command import ActionGripper

    context = rclpy.Context()
    rclpy.init(context=context)
    server_node = rclpy.create_node("xarm_driver_double", context=context)
    client_node = rclpy.create_node("policy_node_gripper", context=context)
    server = XArmGripperServer(server_node)
    gripper = ActionGripper(client_node, "/xarm_gripper/gripper_action", max_effort=10.0, deadband_rad=0.05)
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    executor.add_node(server_node)
    executor.add_node(client_node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    assert gripper.client.wait_for_server(timeout_sec=10.0)
    yield server, gripper
    executor.shutdown()
    rclpy.shutdown(context=context)
    spinner.join(timeout=5)


def _until(predicate, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not predicate():
        time.sleep(0.01)
    return predicate()


def test_a_goal_only_when_the_target_moves_beyond_the_deadband(rig):
    server, gripper = rig
    gripper.send(0.0)  # open: 850 pulses
    assert _until(lambda: server.goals == [0.0]) and server.pulses == [850.0]
    for closure in (0.01, 0.03, 0.05):  # within 0.05 rad of the last goal (0.85 * 0.05 = 0.0425)
        gripper.send(closure)
    time.sleep(0.3)
    assert server.goals == [0.0] and gripper.counts.goals_sent == 1
    gripper.send(1.0)  # closed: 0 pulses
    assert _until(lambda: len(server.goals) == 2) and server.goals[1] == pytest.approx(0.85)
    assert server.pulses[1] == pytest.approx(0.0)
    assert _until(lambda: gripper.counts.goals_succeeded == 2, timeout=5.0), gripper.counts
    assert server.position == pytest.approx(0.85)


def test_a_new_target_cancels_the_goal_in_flight_and_the_gripper_ends_at_the_last(rig):
    server, gripper = rig
    gripper.send(1.0)
    assert _until(lambda: server.goals == [pytest.approx(0.85)])
    time.sleep(0.1)  # moving, about 0.17 rad closed
    gripper.send(0.0)  # re-open before it closed
    assert _until(lambda: len(server.goals) == 2 and gripper.counts.goals_succeeded == 1, timeout=5.0), gripper.counts
    assert server.position == pytest.approx(0.0, abs=1e-6)
    assert gripper.counts.goals_failed == 0  # the preempted goal is not a failure


def test_a_goal_the_server_gives_up_is_counted_and_sent_again(rig):
    server, gripper = rig
    server.fail_next = True
    gripper.send(1.0)
    assert _until(lambda: gripper.counts.goals_failed == 1), gripper.counts
    gripper.send(1.0)  # the same target: sent again, since the last one never got there
    assert _until(lambda: gripper.counts.goals_succeeded == 1, timeout=5.0), gripper.counts
    assert server.goals == [pytest.approx(0.85), pytest.approx(0.85)]


def test_no_server_drops_commands_and_says_so_once(ros_env):
    import rclpy

    from causeway_ros.gripper_command import ActionGripper

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("policy_node_gripper_alone", context=context)
        gripper = ActionGripper(node, "/xarm_gripper/gripper_action", max_effort=10.0, deadband_rad=0.05)
        for closure in (0.0, 1.0, 0.0):
            gripper.send(closure)
        assert gripper.counts.goals_sent == 0 and gripper.counts.server_missing == 3
        assert gripper.last_sent is None
        with pytest.raises(ValueError):
            ActionGripper(node, "/x", max_effort=1.0, deadband_rad=0.0)
    finally:
        rclpy.shutdown(context=context)
