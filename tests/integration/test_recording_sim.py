"""Record a short run of the real ``sim_node`` (MuJoCo twin publishing the hardware topics)
and read it back with rosbags: joint names, camera image geometry, object names, and the bag's
counts equal what the recorder received (recorder.json). Skipped while sim_bridge has no sim_node.
"""

from __future__ import annotations

import importlib.util
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SIM_NODE = REPO / "ros2_ws" / "install" / "sim_bridge" / "lib" / "sim_bridge" / "sim_node"


@pytest.mark.ros
@pytest.mark.sim
@pytest.mark.slow
def test_record_short_sim_run(ros_env, tmp_path):
    if importlib.util.find_spec("sim_bridge.sim_node") is None or not SIM_NODE.is_file():
        pytest.skip("sim_bridge.sim_node does not exist yet")
    from rosbags.highlevel import AnyReader

    bag_dir = tmp_path / "run" / "bag"
    recorder = subprocess.Popen([sys.executable, "-m", "causeway_ros.recorder", "--bag-dir", str(bag_dir)],
                                env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sim = subprocess.Popen([str(SIM_NODE)], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(15.0)  # MuJoCo scene build + a few seconds of publishing on 2 shared cores
        assert sim.poll() is None, sim.communicate()[0]
    finally:
        sim.send_signal(signal.SIGINT)
        try:
            sim.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            sim.kill()
        recorder.send_signal(signal.SIGINT)
        rec_out = recorder.communicate(timeout=30)[0]
    assert recorder.returncode == 0, rec_out
    received = json.loads((bag_dir.parent / "recorder.json").read_text())["received_counts"]
    with AnyReader([bag_dir]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        first = {}
        for conn, _t, raw in reader.messages():
            first.setdefault(conn.topic, reader.deserialize(raw, conn.msgtype))
    assert counts == {t: n for t, n in received.items() if n}  # image_every_n = 1: nothing dropped
    assert counts.get("/joint_states", 0) > 10
    assert list(first["/joint_states"].name) == [f"joint{i}" for i in range(1, 7)] + ["drive_joint"]
    for cam in ("front", "wrist"):
        img = first[f"/camera/{cam}/image_raw"]
        assert (img.width, img.height, img.encoding, len(img.data)) == (224, 224, "rgb8", 224 * 224 * 3)
    if "/causeway/objects" in first:
        assert set(first["/causeway/objects"].names) <= {"button", "bowl", "plate", "shelf", "corn", "drawer"}
