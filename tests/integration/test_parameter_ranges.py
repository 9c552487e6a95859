"""Issue 27: the nodes' parameters carry ranges and are read-only. A value out of range stops the
node at start with the parameter's name and range (before, ``stale_joint_states_ms:=1e9`` turned
the watchdog off and ``control_rate_hz:=0`` crashed); a running node refuses a change."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest

from support.ros_process import stop

REPO = Path(__file__).resolve().parents[2]
LIB = REPO / "ros2_ws" / "install"

pytestmark = pytest.mark.ros


def _exe(package: str, name: str) -> Path:
    path = LIB / package / "lib" / package / name
    assert path.is_file(), f"{path} not installed (make setup)"
    return path


@pytest.mark.parametrize("package, exe, param, value, says", [
    ("causeway_ros", "policy_node", "control_rate_hz", "0.0", "out of range"),
    ("causeway_ros", "policy_node", "stale_joint_states_ms", "1e9", "out of range"),
    ("causeway_ros", "policy_node", "stale_images_ms", "600.0", "out of range"),  # looser than safety.yaml's 0.5 s
    ("causeway_ros", "policy_node", "n_action_steps", "-1", "out of range"),
    ("causeway_ros", "policy_node", "method", "yolo", "method must be one of ['causeway', 'bare']"),
    ("sim_bridge", "sim_node", "joint_state_rate_hz", "0.0", "out of range"),
    ("sim_bridge", "sim_node", "init_index", "8", "out of range"),
    ("causeway_ros", "xarm_driver", "servo_rate_hz", "1000.0", "out of range"),
    ("causeway_ros", "xarm_driver", "stale_command_ms", "1e9", "out of range"),
    ("causeway_ros", "xarm_driver", "max_tracking_error_rad", "5.0", "out of range"),  # 5 rad: no check at all
])
def test_out_of_range_parameter_is_refused_at_start(ros_env, package, exe, param, value, says):
    t0 = time.monotonic()
    proc = subprocess.run([str(_exe(package, exe)), "--ros-args", "-p", f"{param}:={value}",
                           "-p", "robot_ip:=192.0.2.10",  # xarm_driver: never reached; others ignore it
                           "-p", "api_factory:=causeway_ros.xarm_api_double:RecordingXArmAPI"],
                          env=ros_env, capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert "refusing to start" in out and param in out and says in out, out
    assert "Traceback" not in out, out
    assert time.monotonic() - t0 < 60


@pytest.mark.sim
def test_running_sim_node_reports_ranges_and_refuses_changes(ros_env, tmp_path):
    import rclpy
    import rclpy.executors
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, SetParameters

    log = open(tmp_path / "sim_node.log", "w")
    proc = subprocess.Popen([str(_exe("sim_bridge", "sim_node")), "--ros-args", "-p", "render:=false"],
                            env=ros_env, stdout=log, stderr=subprocess.STDOUT)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("param_probe", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        describe = node.create_client(DescribeParameters, "/sim_node/describe_parameters")
        setter = node.create_client(SetParameters, "/sim_node/set_parameters")
        assert describe.wait_for_service(timeout_sec=60) and setter.wait_for_service(timeout_sec=10), \
            (tmp_path / "sim_node.log").read_text()
        fut = describe.call_async(DescribeParameters.Request(names=["joint_state_rate_hz", "init_index"]))
        executor.spin_until_future_complete(fut, timeout_sec=10)
        rate, index = fut.result().descriptors
        assert rate.read_only and index.read_only
        assert (rate.floating_point_range[0].from_value, rate.floating_point_range[0].to_value) == (1.0, 1000.0)
        assert (index.integer_range[0].from_value, index.integer_range[0].to_value) == (0, 7)
        change = Parameter(name="joint_state_rate_hz",
                           value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=20.0))
        fut = setter.call_async(SetParameters.Request(parameters=[change]))
        executor.spin_until_future_complete(fut, timeout_sec=10)
        (result,) = fut.result().results
        assert not result.successful and "read-only" in result.reason.lower()
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        stop(proc)
        log.close()
