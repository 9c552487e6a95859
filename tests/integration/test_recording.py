"""The recorder writes a rosbag2-compatible MCAP that an independent reader (rosbags
AnyReader, and the mcap reader) reads back with the counts and contents that were published.

The publisher is a separate process publishing known messages on the DESIGN.md §4 topics with
the QoS of the real publishers (sensor data for joint states / cameras / clock, reliable for
commands, status, instruction, objects); it writes what it published to a JSON file.
"""

from __future__ import annotations

import hashlib
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

# Publishes N rounds at 20 Hz once every publisher has matched a subscriber (the recorder).
PUBLISHER = r'''
import json, sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from causeway_msgs.msg import ObjectPoses, Status

rounds, out = int(sys.argv[1]), sys.argv[2]
rclpy.init()
node = rclpy.create_node("recording_test_publisher")
reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
sensor = QoSProfile(depth=100, reliability=qos_profile_sensor_data.reliability)
pubs = {
    "/joint_states": node.create_publisher(JointState, "/joint_states", sensor),
    "/camera/front/image_raw": node.create_publisher(Image, "/camera/front/image_raw", sensor),
    "/camera/front/camera_info": node.create_publisher(CameraInfo, "/camera/front/camera_info", sensor),
    "/camera/wrist/image_raw": node.create_publisher(Image, "/camera/wrist/image_raw", sensor),
    "/xarm6_traj_controller/joint_trajectory": node.create_publisher(JointTrajectory, "/xarm6_traj_controller/joint_trajectory", reliable),
    "/xarm_gripper_traj_controller/joint_trajectory": node.create_publisher(JointTrajectory, "/xarm_gripper_traj_controller/joint_trajectory", reliable),
    "/causeway/instruction": node.create_publisher(String, "/causeway/instruction", reliable),
    "/causeway/status": node.create_publisher(Status, "/causeway/status", reliable),
    "/causeway/objects": node.create_publisher(ObjectPoses, "/causeway/objects", reliable),
    "/clock": node.create_publisher(Clock, "/clock", sensor),
}
deadline = time.monotonic() + 30
while any(p.get_subscription_count() == 0 for p in pubs.values()):
    if time.monotonic() > deadline:
        sys.exit("recorder never subscribed")
    time.sleep(0.05)
time.sleep(0.5)
published = {t: 0 for t in pubs}
def send(topic, msg):
    pubs[topic].publish(msg); published[topic] += 1
for i in range(rounds):
    stamp = Time(sec=100 + i // 10, nanosec=(i % 10) * 100_000_000)
    js = JointState(name=[f"joint{k}" for k in range(1, 7)] + ["drive_joint"], position=[0.01 * i] * 6 + [0.85 * (i % 2)])
    js.header.stamp = stamp
    send("/joint_states", js)
    img = Image(height=4, width=4, encoding="rgb8", step=12, data=bytes([i % 256]) * 48)
    img.header.stamp = stamp
    img.header.frame_id = "front"
    send("/camera/front/image_raw", img)
    send("/camera/front/camera_info", CameraInfo(height=4, width=4))
    img2 = Image(height=4, width=4, encoding="rgb8", step=12, data=bytes([(i + 7) % 256]) * 48)
    img2.header.frame_id = "wrist"
    send("/camera/wrist/image_raw", img2)
    send("/xarm6_traj_controller/joint_trajectory", JointTrajectory(joint_names=[f"joint{k}" for k in range(1, 7)],
         points=[JointTrajectoryPoint(positions=[0.02 * i] * 6)]))
    send("/xarm_gripper_traj_controller/joint_trajectory", JointTrajectory(joint_names=["drive_joint"],
         points=[JointTrajectoryPoint(positions=[0.85 * (i % 2)])]))
    if i % 10 == 0:
        send("/causeway/instruction", String(data=f"instruction {i}"))
    st = Status(mode="causeway", phase=["PREPOINT", "APPROACH", "DWELL"][i % 3], target_task="plate",
                position_error=[0.001 * i, 0.0, -0.002 * i], channel_names=["position", "approach"],
                channel_gains=[2.0, 0.5 * i], write_norm=0.1 * i, chunk_index=i)
    send("/causeway/status", st)
    send("/causeway/objects", ObjectPoses(names=["bowl", "plate"], poses=[Pose(), Pose()]))
    send("/clock", Clock(clock=stamp))
    time.sleep(0.05)
time.sleep(1.0)
json.dump(published, open(out, "w"))
node.destroy_node()
rclpy.shutdown()
'''


def start_recorder(env, bag_dir: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "causeway_ros.recorder", "--bag-dir", str(bag_dir), *extra],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )


def stop(proc: subprocess.Popen, sig=signal.SIGINT, timeout=20) -> str:
    proc.send_signal(sig)
    out = proc.communicate(timeout=timeout)[0]
    return out


@pytest.mark.ros
def test_recorded_bag_reads_back_with_rosbags(ros_env, tmp_path):
    from rosbags.highlevel import AnyReader
    from mcap.reader import make_reader

    checkpoint = tmp_path / "ckpt.safetensors"
    checkpoint.write_bytes(b"weights" * 1000)
    bag_dir = tmp_path / "run" / "bag"
    rounds = 30
    recorder = start_recorder(ros_env, bag_dir, "--image-every-n", "2", "--policy-checkpoint", str(checkpoint),
                              "--run-parameters", json.dumps({"task": "plate", "seed": 3}))
    published_file = tmp_path / "published.json"
    try:
        pub = subprocess.run([sys.executable, "-c", PUBLISHER, str(rounds), str(published_file)],
                             env=ros_env, capture_output=True, text=True, timeout=90)
        assert pub.returncode == 0, pub.stdout + pub.stderr
    finally:
        out = stop(recorder, signal.SIGINT)
    assert recorder.returncode == 0, out
    published = json.loads(published_file.read_text())

    # metadata.yaml + one finished .mcap, readable by rosbags.
    assert (bag_dir / "metadata.yaml").is_file()
    expected = dict(published)
    for topic in ("/camera/front/image_raw", "/camera/front/camera_info", "/camera/wrist/image_raw"):
        expected[topic] = (published[topic] + 1) // 2  # every 2nd frame, starting with the first
    with AnyReader([bag_dir]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == expected
        qos = {c.topic: c.ext.offered_qos_profiles[0].reliability.name for c in reader.connections}
        assert qos["/joint_states"] == "BEST_EFFORT" and qos["/causeway/status"] == "RELIABLE"
        by_topic: dict[str, list] = {}
        for conn, _t, raw in reader.messages():
            by_topic.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    positions = [m.position[0] for m in by_topic["/joint_states"]]
    assert positions == pytest.approx([0.01 * i for i in range(rounds)])
    assert by_topic["/joint_states"][0].name[-1] == "drive_joint"
    assert [m.data for m in by_topic["/causeway/instruction"]] == [f"instruction {i}" for i in range(0, rounds, 10)]
    front = by_topic["/camera/front/image_raw"]
    assert [bytes(m.data)[0] for m in front] == [i for i in range(0, rounds, 2)]
    assert (front[0].width, front[0].encoding, len(front[0].data)) == (4, "rgb8", 48)
    status = by_topic["/causeway/status"]
    assert [s.phase for s in status[:3]] == ["PREPOINT", "APPROACH", "DWELL"]
    assert list(status[5].channel_names) == ["position", "approach"]
    assert list(status[5].channel_gains) == pytest.approx([2.0, 2.5])
    assert status[7].write_norm == pytest.approx(0.7) and status[7].chunk_index == 7
    assert list(status[4].position_error) == pytest.approx([0.004, 0.0, -0.008])
    assert [list(o.names) for o in by_topic["/causeway/objects"][:1]] == [["bowl", "plate"]]
    assert by_topic["/xarm_gripper_traj_controller/joint_trajectory"][1].points[0].positions[0] == pytest.approx(0.85)

    # The mcap reader sees ros2 profile, ros2msg schemas (with dependencies), zstd chunks, provenance.
    (mcap_file,) = sorted(bag_dir.glob("*.mcap"))
    with open(mcap_file, "rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    schemas = {s.name: s for s in summary.schemas.values()}
    assert schemas["causeway_msgs/msg/ObjectPoses"].encoding == "ros2msg"
    assert "MSG: geometry_msgs/Pose" in schemas["causeway_msgs/msg/ObjectPoses"].data.decode()
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    run = metadata["causeway_run"]
    assert run["policy_checkpoint_sha256"] == hashlib.sha256(checkpoint.read_bytes()).hexdigest()
    assert run["task_library"] == (REPO / "hardware_config" / "config" / "tasks.yaml").read_text()
    assert json.loads(run["parameters"])["task"] == "plate"
    # The revision recorded is a commit of this checkout (others may commit while the test runs).
    recorded_sha = run["git_revision"].removesuffix("-dirty")
    assert len(recorded_sha) == 40
    ancestor = subprocess.run(["git", "-C", str(REPO), "merge-base", "--is-ancestor", recorded_sha, "HEAD"])
    assert ancestor.returncode == 0, run["git_revision"]
    assert "serialized_metadata" in metadata["rosbag2"]
    summary_json = json.loads((bag_dir.parent / "recorder.json").read_text())
    assert summary_json["stopped_by"] == "normal stop"
    assert summary_json["message_count"] == sum(expected.values())


def test_split_files_each_readable_on_their_own(tmp_path):
    """max_bag_size splits the bag; every file opens alone; metadata.yaml lists them all."""
    import yaml
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from causeway_ros.bag.writer import BagWriter, BagWriterConfig, TopicInfo

    store = get_typestore(Stores.ROS2_JAZZY)
    String = store.types["std_msgs/msg/String"]
    bag_dir = tmp_path / "bag"
    writer = BagWriter(bag_dir, BagWriterConfig(chunk_size_bytes=2048, max_bag_size_bytes=8192))
    writer.add_topic(TopicInfo("/causeway/instruction", "std_msgs/msg/String"))
    n = 600
    for i in range(n):
        data = bytes(store.serialize_cdr(String(data=f"instruction {i:04d} " + "x" * 20), "std_msgs/msg/String"))
        writer.write("/causeway/instruction", data, 1_000_000_000 + i * 1_000_000)
    writer.close()
    files = sorted(bag_dir.glob("*.mcap"))
    assert len(files) >= 3
    seen = []
    for f in files:
        with AnyReader([f]) as reader:
            seen += [reader.deserialize(raw, c.msgtype).data for c, _t, raw in reader.messages()]
    assert seen == [f"instruction {i:04d} " + "x" * 20 for i in range(n)]
    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [f.name for f in files]
    assert sum(f["message_count"] for f in meta["files"]) == n == meta["message_count"]
    with AnyReader([bag_dir]) as reader:
        assert sum(c.msgcount for c in reader.connections) == n


def test_writer_rejects_bad_input(tmp_path):
    from causeway_ros.bag.schema import MessageDefinitionNotFound
    from causeway_ros.bag.writer import BagWriter, BagWriterConfig, TopicInfo

    with pytest.raises(ValueError, match="chunk_size_bytes"):
        BagWriterConfig(chunk_size_bytes=0)
    with pytest.raises(ValueError, match="absolute"):
        TopicInfo("joint_states", "sensor_msgs/msg/JointState")
    writer = BagWriter(tmp_path / "bag")
    with pytest.raises(MessageDefinitionNotFound, match="no_such_pkg"):
        writer.add_topic(TopicInfo("/x", "no_such_pkg/msg/Thing"))
    with pytest.raises(KeyError, match="not declared"):
        writer.write("/y", b"", 0)
    writer.close()
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / "bag")
