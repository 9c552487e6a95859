"""``causeway view BAG`` writes a Rerun recording with the EE path, T0/T*, the basin box,
camera streams, phase timeline, gains, ‖δ‖ and instruction events; Rerun's own verifier loads it."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

HOME = [0.0, -0.63153, -0.83315, 0.0, 1.46468, 0.0]


def _write_run_bag(bag_dir):
    from rclpy.serialization import serialize_message
    from causeway_msgs.msg import Status
    from sensor_msgs.msg import Image, JointState
    from std_msgs.msg import String

    from causeway_ros.bag.writer import BagWriter, TopicInfo

    writer = BagWriter(bag_dir)
    for topic, type_name in [("/joint_states", "sensor_msgs/msg/JointState"),
                             ("/causeway/status", "causeway_msgs/msg/Status"),
                             ("/camera/front/image_raw", "sensor_msgs/msg/Image"),
                             ("/camera/wrist/image_raw", "sensor_msgs/msg/Image"),
                             ("/causeway/instruction", "std_msgs/msg/String")]:
        writer.add_topic(TopicInfo(topic, type_name))
    for i in range(20):
        t = 1_000_000_000 + i * 100_000_000
        js = JointState(name=[f"joint{k}" for k in range(1, 7)] + ["drive_joint"],
                        position=[h + 0.01 * i for h in HOME] + [0.0])
        writer.write("/joint_states", serialize_message(js), t)
        phase = "PREPOINT" if i < 8 else "APPROACH" if i < 16 else "HANDOFF"
        writer.write("/causeway/status", serialize_message(Status(
            mode="causeway", phase=phase, position_error=[0.05, 0.0, -0.02], channel_names=["position", "approach"],
            channel_gains=[2.0, 0.5], write_norm=0.3)), t + 1)
        for cam in ("front", "wrist"):
            writer.write(f"/camera/{cam}/image_raw", serialize_message(
                Image(height=4, width=4, encoding="rgb8", step=12, data=bytes([i]) * 48)), t + 2)
        if i in (0, 10):
            writer.write("/causeway/instruction", serialize_message(String(data=f"instruction {i}")), t + 3)
    writer.close()


@pytest.mark.ros
def test_view_writes_a_verifiable_rrd(tmp_path):
    from causeway_ros.bag_cli import main_view

    bag = tmp_path / "run" / "bag"
    _write_run_bag(bag)
    assert main_view([str(bag), "--image-every-n", "2"]) == 0
    rrd = tmp_path / "run" / "run.rrd"
    assert rrd.is_file()
    verify = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(rrd)], capture_output=True,
                            text=True, timeout=120)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    printed = subprocess.run([sys.executable, "-m", "rerun", "rrd", "print", str(rrd)], capture_output=True,
                             text=True, timeout=120).stdout
    for entity in ("/world/ee_path", "/world/ee", "/world/T0", "/world/T_star", "/world/entry_basin",
                   "/camera/front", "/camera/wrist", "/status/phase", "/status/gain/position",
                   "/status/gain/approach", "/status/write_norm", "/events/instruction"):
        assert entity in printed, entity


def test_view_counts_follow_the_phases(tmp_path):
    from causeway_ros.bag.view import ViewConfig, write_view

    bag = tmp_path / "bag"
    _write_run_bag(bag)
    result = write_view(bag, ViewConfig(output=tmp_path / "out.rrd", image_every_n=2))
    assert result.logged["ee"] == 20
    assert result.logged["T0"] == 8           # PREPOINT steps: the target is the pre-point
    assert result.logged["T_star"] == 12      # APPROACH + HANDOFF steps: the target is T*
    assert result.logged["images"] == 20      # 2 cameras x 20 frames, every 2nd
    assert result.logged["instructions"] == 2
    with pytest.raises(ValueError, match="image_every_n"):
        ViewConfig(image_every_n=0)
