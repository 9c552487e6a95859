"""The colcon install runs, messages cross real DDS between processes, doctor reports."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "ros2_ws" / "install"


@pytest.mark.ros
def test_status_message_crosses_to_installed_executable(ros_env):
    """A Status published here reaches `ros2 run causeway_ros status_monitor` (its installed exe)."""
    import rclpy
    from causeway_msgs.msg import Status

    exe = INSTALL / "causeway_ros" / "lib" / "causeway_ros" / "status_monitor"
    assert exe.is_file(), f"colcon did not install {exe}"
    child = subprocess.Popen(
        [str(exe), "--count", "3"], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("test_status_publisher", context=context)
        pub = node.create_publisher(Status, "/causeway/status", 10)
        msg = Status()
        msg.mode, msg.phase, msg.target_task = "causeway", "PREPOINT", "plate"
        msg.position_error = [0.03, 0.04, 0.0]
        msg.channel_names, msg.channel_gains = ["position", "approach"], [2.0, 0.5]
        deadline = time.monotonic() + 20
        while child.poll() is None and time.monotonic() < deadline:
            pub.publish(msg)
            time.sleep(0.1)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        if child.poll() is None:
            child.kill()
    out = child.communicate(timeout=5)[0]
    assert child.returncode == 0, out
    lines = [line for line in out.splitlines() if line.startswith("[causeway/PREPOINT]")]
    assert len(lines) == 3, out
    assert "task=plate" in lines[0] and "|e_p|=50.0mm" in lines[0] and "position=2" in lines[0]


def _doctor(only: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "causeway_core.cli", "doctor", "--only", only],
        env=env, capture_output=True, text=True, timeout=120,
    )


@pytest.mark.sim
def test_doctor_render_check_passes_and_explains_failure():
    env = dict(os.environ, MUJOCO_GL="egl")
    ok = _doctor("mujoco EGL render", env)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "[ok  ] mujoco EGL render" in ok.stdout

    env.pop("MUJOCO_GL")
    bad = _doctor("mujoco EGL render", env)
    assert bad.returncode == 1
    assert "[FAIL] mujoco EGL render" in bad.stdout
    assert "Set MUJOCO_GL=egl" in bad.stdout  # the advice, not just the error


@pytest.mark.ros
def test_doctor_dds_loopback(ros_env):
    res = _doctor("DDS loopback", ros_env)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "crossed processes" in res.stdout
