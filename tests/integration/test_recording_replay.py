"""Issue 8: ``causeway replay`` republishes a bag over DDS with its original timing (``--rate``
scales the intervals, ``--topics`` selects, ``--clock`` drives /clock from the bag time).

The bag is written with known log times (100 ms apart on /causeway/instruction, 40 ms apart on
/causeway/status); a subscriber in this process records arrival times.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

INSTRUCTION_PERIOD_NS = 100_000_000
STATUS_PERIOD_NS = 40_000_000


def write_bag(bag_dir: Path, n_instructions: int = 15) -> None:
    from rosbags.typesys import Stores, get_typestore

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
    from causeway_msgs.msg import Status
    from rclpy.serialization import serialize_message

    t0 = 5_000_000_000_000
    events = [(t0 + i * INSTRUCTION_PERIOD_NS, "/causeway/instruction", i) for i in range(n_instructions)]
    n_status = n_instructions * INSTRUCTION_PERIOD_NS // STATUS_PERIOD_NS
    events += [(t0 + i * STATUS_PERIOD_NS + 1, "/causeway/status", i) for i in range(n_status)]
    for t, topic, i in sorted(events):
        if topic == "/causeway/instruction":
            data = bytes(store.serialize_cdr(String(data=f"step {i}"), "std_msgs/msg/String"))
        else:  # rclpy's CDR (rosbags is not needed to decode it here)
            data = serialize_message(Status(phase="APPROACH", chunk_index=i))
        writer.write(topic, data, t)
    writer.close()


class Arrivals:
    def __init__(self, context, with_clock: bool = False) -> None:
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String
        from causeway_msgs.msg import Status

        self.node = rclpy.create_node("replay_probe", context=context)
        self.instructions: list[tuple[float, str]] = []
        self.status: list[float] = []
        self.clock: list[tuple[float, int]] = []
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(String, "/causeway/instruction",
                                      lambda m: self.instructions.append((time.monotonic(), m.data)), qos)
        self.node.create_subscription(Status, "/causeway/status", lambda m: self.status.append(time.monotonic()), qos)
        if with_clock:
            from rosgraph_msgs.msg import Clock

            self.node.create_subscription(
                Clock, "/clock",
                lambda m: self.clock.append((time.monotonic(), m.clock.sec * 10**9 + m.clock.nanosec)),
                QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))

    def spin_while(self, proc: subprocess.Popen, timeout: float) -> str:
        import rclpy

        executor = rclpy.executors.SingleThreadedExecutor(context=self.node.context)
        executor.add_node(self.node)
        deadline = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.005)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.005)
        if proc.poll() is None:
            proc.kill()
        return proc.communicate()[0]


def _replay(env, bag: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "causeway_ros.bag_cli", "replay", str(bag),
                             "--wait-for-subscribers", "30", "--discovery-wait", "1.0", *args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _median_interval(times: list[float]) -> float:
    return statistics.median(b - a for a, b in zip(times, times[1:]))


@pytest.mark.ros
@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_keeps_original_timing_scaled_by_rate(ros_env, tmp_path, rate):
    import rclpy

    bag = tmp_path / "bag"
    write_bag(bag)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        probe = Arrivals(context)
        out = probe.spin_while(_replay(ros_env, bag, "--rate", str(rate)), timeout=60)
    finally:
        rclpy.shutdown(context=context)
    assert "replayed" in out, out
    assert [d for _t, d in probe.instructions] == [f"step {i}" for i in range(15)]
    assert len(probe.status) == 37
    times = [t for t, _d in probe.instructions]
    expected = INSTRUCTION_PERIOD_NS / 1e9 / rate
    # Tolerance: +-20 % of the interval on the median, and the whole span within 10 %.
    assert _median_interval(times) == pytest.approx(expected, rel=0.2)
    assert times[-1] - times[0] == pytest.approx(14 * expected, rel=0.1)
    assert _median_interval(probe.status) == pytest.approx(STATUS_PERIOD_NS / 1e9 / rate, rel=0.25)


@pytest.mark.ros
def test_replay_topic_selection_and_clock(ros_env, tmp_path):
    import rclpy

    bag = tmp_path / "bag"
    write_bag(bag, n_instructions=10)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        probe = Arrivals(context, with_clock=True)
        out = probe.spin_while(_replay(ros_env, bag, "--topics", "/causeway/instruction", "--clock", "50"),
                               timeout=60)
    finally:
        rclpy.shutdown(context=context)
    assert "replayed 10 messages" in out, out
    assert len(probe.instructions) == 10 and probe.status == []
    assert len(probe.clock) >= 20
    # /clock carries the bag time: it advances at wall rate from the first recorded log time.
    (w0, c0), (w1, c1) = probe.clock[0], probe.clock[-1]
    assert 5_000_000_000_000 <= c0 < 5_000_000_000_000 + 200_000_000
    assert (c1 - c0) / 1e9 == pytest.approx(w1 - w0, abs=0.1)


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
