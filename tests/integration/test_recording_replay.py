"""Issue 8: ``causeway replay`` republishes a bag over DDS with its original timing (``--rate``
scales the intervals, ``--topics`` selects, ``--clock`` drives /clock from the bag time).
Issue 27: it cannot drive the arm — by default only the sensor topics are republished; named
command, joint-state and instruction topics go under ``/replay/...`` unless ``--live``, and with
``--live`` a command topic is refused while anything subscribes to it.

The bag is written with known log times (100 ms apart on /causeway/instruction, /joint_states and
the arm command topic, 40 ms apart on /causeway/objects and /causeway/status); a subscriber in
this process records arrival times on the live names and on the /replay/... names.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

PERIOD_NS = 100_000_000  # instruction, joint states, arm commands
FAST_PERIOD_NS = 40_000_000  # objects, status
ARM = "/xarm6_traj_controller/joint_trajectory"
GUARDED = ("/causeway/instruction", "/joint_states", ARM)


def write_bag(bag_dir: Path, n_instructions: int = 15) -> None:
    from builtin_interfaces.msg import Duration
    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from causeway_msgs.msg import ObjectPoses, Status
    from causeway_ros.bag.writer import BagWriter, TopicInfo

    store = get_typestore(Stores.ROS2_JAZZY)
    String = store.types["std_msgs/msg/String"]
    reliable = [{"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
                 "deadline": {"sec": 0, "nsec": 0}, "lifespan": {"sec": 0, "nsec": 0},
                 "liveliness": "automatic", "liveliness_lease_duration": {"sec": 0, "nsec": 0},
                 "avoid_ros_namespace_conventions": False}]
    writer = BagWriter(bag_dir)
    writer.add_topic(TopicInfo("/causeway/instruction", "std_msgs/msg/String", reliable))
    writer.add_topic(TopicInfo("/causeway/status", "causeway_msgs/msg/Status", reliable))
    writer.add_topic(TopicInfo("/causeway/objects", "causeway_msgs/msg/ObjectPoses", reliable))
    writer.add_topic(TopicInfo("/joint_states", "sensor_msgs/msg/JointState", reliable))
    writer.add_topic(TopicInfo(ARM, "trajectory_msgs/msg/JointTrajectory", reliable))

    t0 = 5_000_000_000_000
    events = [(t0 + i * PERIOD_NS, topic, i) for i in range(n_instructions) for topic in GUARDED]
    n_fast = n_instructions * PERIOD_NS // FAST_PERIOD_NS
    events += [(t0 + i * FAST_PERIOD_NS + 1, topic, i) for i in range(n_fast)
               for topic in ("/causeway/objects", "/causeway/status")]
    for t, topic, i in sorted(events):
        if topic == "/causeway/instruction":
            data = bytes(store.serialize_cdr(String(data=f"step {i}"), "std_msgs/msg/String"))
        elif topic == "/causeway/status":  # rclpy's CDR (rosbags is not needed to decode it here)
            data = serialize_message(Status(phase="APPROACH", chunk_index=i))
        elif topic == "/causeway/objects":
            data = serialize_message(ObjectPoses(names=[f"obj{i}"]))
        elif topic == "/joint_states":
            data = serialize_message(JointState(name=["joint1"], position=[0.01 * i]))
        else:
            point = JointTrajectoryPoint(positions=[0.01 * i] * 6, time_from_start=Duration(nanosec=100_000_000))
            data = serialize_message(JointTrajectory(joint_names=[f"joint{k}" for k in range(1, 7)], points=[point]))
        writer.write(topic, data, t)
    writer.close()


class Arrivals:
    """Arrival times per topic, on the live names and (``/replay/...``) the remapped ones."""

    def __init__(self, context, with_clock: bool = False, topics=("/causeway/objects", "/causeway/status",
                                                                   *GUARDED, *("/replay" + t for t in GUARDED))) -> None:
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.node = rclpy.create_node("replay_probe", context=context)
        self.got: dict[str, list[tuple[float, object]]] = {}
        self.qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        for topic in topics:
            self.listen(topic)
        self.clock: list[tuple[float, int]] = []
        if with_clock:
            from rosgraph_msgs.msg import Clock

            self.node.create_subscription(
                Clock, "/clock",
                lambda m: self.clock.append((time.monotonic(), m.clock.sec * 10**9 + m.clock.nanosec)),
                QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))

    def listen(self, topic: str) -> None:
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String
        from trajectory_msgs.msg import JointTrajectory

        from causeway_msgs.msg import ObjectPoses, Status

        base = topic.removeprefix("/replay")
        kind = {"/causeway/instruction": String, "/causeway/status": Status, "/causeway/objects": ObjectPoses,
                "/joint_states": JointState, ARM: JointTrajectory}[base]
        self.got[topic] = []
        self.node.create_subscription(kind, topic, lambda m, t=topic: self.got[t].append((time.monotonic(), m)),
                                      self.qos)

    def times(self, topic: str) -> list[float]:
        return [t for t, _m in self.got[topic]]

    def spin_while(self, proc: subprocess.Popen, timeout: float, until=None, then=None) -> str:
        """Spin until ``proc`` exits (``then()`` once, the first time ``until()`` holds)."""
        import rclpy

        executor = rclpy.executors.SingleThreadedExecutor(context=self.node.context)
        executor.add_node(self.node)
        deadline = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.005)
            if until is not None and until():
                then()
                until = None
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.005)
        if proc.poll() is None:
            proc.kill()
        return proc.communicate()[0]


def _replay(env, bag: Path, *args: str, wait: float = 30) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "causeway_ros.bag_cli", "replay", str(bag),
                             "--wait-for-subscribers", str(wait), "--discovery-wait", "1.0", *args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _median_interval(times: list[float]) -> float:
    return statistics.median(b - a for a, b in zip(times, times[1:]))


def _probe_run(ros_env, bag: Path, *args: str, timeout: float = 60, wait: float = 30, **probe_kw):
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        probe = Arrivals(context, **{k: v for k, v in probe_kw.items() if k in ("with_clock", "topics")})
        proc = _replay(ros_env, bag, *args, wait=wait)
        out = probe.spin_while(proc, timeout=timeout, until=probe_kw.get("until") and (lambda: probe_kw["until"](probe)),
                               then=probe_kw.get("then") and (lambda: probe_kw["then"](probe)))
    finally:
        rclpy.shutdown(context=context)
    return probe, out, proc.returncode


@pytest.mark.ros
@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_by_default_keeps_timing_of_sensor_topics_and_publishes_nothing_else(ros_env, tmp_path, rate):
    bag = tmp_path / "bag"
    write_bag(bag)
    probe, out, code = _probe_run(ros_env, bag, "--rate", str(rate))
    assert code == 0 and "replayed 37 messages" in out, out
    assert [m.names[0] for _t, m in probe.got["/causeway/objects"]] == [f"obj{i}" for i in range(37)]
    times = probe.times("/causeway/objects")
    expected = FAST_PERIOD_NS / 1e9 / rate
    # Tolerance: +-25 % of the interval on the median, and the whole span within 10 %.
    assert _median_interval(times) == pytest.approx(expected, rel=0.25)
    assert times[-1] - times[0] == pytest.approx(36 * expected, rel=0.1)
    # Commands, joint states, instructions (live or remapped) and the status were not republished.
    assert {t: len(v) for t, v in probe.got.items() if t != "/causeway/objects"} == \
        {t: 0 for t in probe.got if t != "/causeway/objects"}


@pytest.mark.ros
def test_named_guarded_topics_go_under_replay_with_their_timing_and_clock(ros_env, tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, n_instructions=10)
    probe, out, code = _probe_run(ros_env, bag, "--topics", *GUARDED, "--clock", "50", with_clock=True)
    assert code == 0 and "replayed 30 messages" in out, out
    for topic in GUARDED:
        assert probe.got[topic] == [], f"{topic} was published on its live name without --live"
        assert len(probe.got["/replay" + topic]) == 10, topic
    assert [m.data for _t, m in probe.got["/replay/causeway/instruction"]] == [f"step {i}" for i in range(10)]
    assert _median_interval(probe.times("/replay/causeway/instruction")) == pytest.approx(0.1, rel=0.2)
    assert probe.got["/causeway/objects"] == [] and probe.got["/causeway/status"] == []
    assert len(probe.clock) >= 20
    # /clock carries the bag time: it advances at wall rate from the first recorded log time.
    (w0, c0), (w1, c1) = probe.clock[0], probe.clock[-1]
    assert 5_000_000_000_000 <= c0 < 5_000_000_000_000 + 200_000_000
    assert (c1 - c0) / 1e9 == pytest.approx(w1 - w0, abs=0.1)


@pytest.mark.ros
def test_live_publishes_named_topics_on_their_own_names(ros_env, tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, n_instructions=5)
    probe, out, code = _probe_run(ros_env, bag, "--topics", "/causeway/instruction", "/joint_states", "--live",
                                  topics=("/causeway/instruction", "/joint_states", "/replay/causeway/instruction"))
    assert code == 0, out
    assert [m.data for _t, m in probe.got["/causeway/instruction"]] == [f"step {i}" for i in range(5)]
    assert len(probe.got["/joint_states"]) == 5 and probe.got["/replay/causeway/instruction"] == []


@pytest.mark.ros
def test_live_refuses_a_command_topic_a_driver_subscribes_to(ros_env, tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, n_instructions=5)
    probe, out, code = _probe_run(ros_env, bag, "--topics", ARM, "--live", topics=(ARM,))  # the probe is the driver
    assert code == 2 and "refusing to replay " + ARM in out and "replay_probe" in out, out
    assert probe.got[ARM] == []


@pytest.mark.ros
def test_live_stops_when_a_driver_appears_mid_replay(ros_env, tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, n_instructions=30)
    probe, out, code = _probe_run(
        ros_env, bag, "--topics", "/causeway/instruction", ARM, "--live", wait=3,
        topics=("/causeway/instruction",),
        until=lambda p: len(p.got["/causeway/instruction"]) >= 5, then=lambda p: p.listen(ARM))
    assert code == 2 and "refusing to replay " + ARM in out, out
    assert probe.got[ARM] == [], "a command reached the driver that appeared mid-replay"
    assert 5 <= len(probe.got["/causeway/instruction"]) < 30


def test_replay_refuses_unfinished_bag_and_unknown_topic(tmp_path):
    from causeway_ros.bag.reader import resolve_files
    from causeway_ros.bag.replay import ReplayConfig

    bag = tmp_path / "bag"
    write_bag(bag, n_instructions=3)
    (f,) = sorted(bag.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[:-100])
    with pytest.raises(ValueError, match="bag repair"):
        resolve_files(bag)
    with pytest.raises(ValueError, match="rate"):
        ReplayConfig(rate=0)


def test_topic_roles_and_default_selection(tmp_path):
    from causeway_ros.bag.reader import bag_topics, resolve_files
    from causeway_ros.bag.replay import ReplayConfig, output_topic, select_topics, topic_role

    assert topic_role(ARM, "trajectory_msgs/msg/JointTrajectory") == "command"
    assert topic_role("/my_arm/joint_trajectory", "trajectory_msgs/msg/JointTrajectory") == "command"
    assert topic_role("/xarm_gripper_traj_controller/joint_trajectory", "x/msg/Y") == "command"
    assert topic_role("/joint_states", "sensor_msgs/msg/JointState") == "state"
    assert topic_role("/causeway/instruction", "std_msgs/msg/String") == "instruction"
    assert topic_role("/camera/front/image_raw", "sensor_msgs/msg/Image") == "sensor"
    assert topic_role("/camera/front/camera_info", "sensor_msgs/msg/CameraInfo") == "sensor"
    assert topic_role("/causeway/objects", "causeway_msgs/msg/ObjectPoses") == "sensor"
    assert topic_role("/clock", "rosgraph_msgs/msg/Clock") == "clock"
    assert output_topic("/joint_states", "state", live=False) == "/replay/joint_states"
    assert output_topic("/joint_states", "state", live=True) == "/joint_states"
    assert output_topic("/causeway/objects", "sensor", live=False) == "/causeway/objects"
    bag = tmp_path / "bag"
    write_bag(bag, n_instructions=3)
    topics = bag_topics(resolve_files(bag))
    assert select_topics(topics, ReplayConfig(), bag) == ["/causeway/objects"]
    assert select_topics(topics, ReplayConfig(topics=(ARM,)), bag) == [ARM]
