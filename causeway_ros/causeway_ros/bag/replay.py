"""``causeway replay BAG``: republish a bag's topics over DDS with their original timing (issue 8).

Message i is published at wall time ``t_start + (log_time_i - log_time_0) / rate`` (the recorded
reception times, scaled by ``--rate``), as the CDR bytes that were recorded, on a publisher whose
QoS follows the recorded offered QoS (reliable if any recorded publisher was reliable, transient
local if all were). ``--clock HZ`` publishes ``/clock`` at HZ carrying the bag time
(``log_time_0 + rate * elapsed``) for nodes run with ``use_sim_time``; the recorded ``/clock`` is
then not republished. ``--loop`` starts over at the end.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .reader import BagTopic, bag_topics, iter_messages, resolve_files


@dataclass(frozen=True)
class ReplayConfig:
    """``rate`` > 0 scales time (2 = twice as fast); ``clock_hz`` 0 = no generated /clock."""

    rate: float = 1.0
    topics: tuple[str, ...] | None = None
    loop: bool = False
    clock_hz: float = 0.0
    discovery_wait_s: float = 1.0   # before the first message, let subscribers match
    max_loops: int | None = None    # with loop: stop after this many passes (None = until interrupted)
    wait_for_subscribers_s: float = 0.0  # > 0: first wait (up to this long) until every topic has a subscriber

    def __post_init__(self) -> None:
        if not self.rate > 0:
            raise ValueError(f"--rate must be > 0, got {self.rate}")
        if self.clock_hz < 0:
            raise ValueError(f"--clock must be >= 0 Hz, got {self.clock_hz}")


@dataclass
class ReplayReport:
    published: Counter = field(default_factory=Counter)
    clock_ticks: int = 0
    passes: int = 0
    wall_s: float = 0.0


def replay_qos(topic: BagTopic) -> QoSProfile:
    """Publisher QoS from the recorded offered QoS (rosbag2 play's rule); reliable when none recorded."""
    profiles = topic.offered_qos_profiles
    reliable = not profiles or any(p.get("reliability") in ("reliable", 1) for p in profiles)
    transient = bool(profiles) and all(p.get("durability") in ("transient_local", 1) for p in profiles)
    return QoSProfile(
        depth=100, history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


def _msg_class(type_name: str) -> type:
    package, _, name = type_name.split("/")
    return getattr(__import__(f"{package}.msg", fromlist=[name]), name)


def replay(
    bag: str | Path,
    config: ReplayConfig = ReplayConfig(),
    context: rclpy.context.Context | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> ReplayReport:
    """Republish ``bag`` (see module docstring). Needs ``rclpy.init`` done on ``context``."""
    files = resolve_files(bag)
    topics = bag_topics(files)
    if config.topics:
        missing = [t for t in config.topics if t not in topics]
        if missing:
            raise ValueError(f"topics {missing} are not in {bag}; it has {sorted(topics)}")
        selected: Sequence[str] = list(config.topics)
    else:
        selected = list(topics)
    if config.clock_hz > 0:
        selected = [t for t in selected if t != "/clock"]
    node = rclpy.create_node("causeway_replay", context=context)
    report = ReplayReport()
    try:
        publishers = {t: node.create_publisher(_msg_class(topics[t].type), t, replay_qos(topics[t]))
                      for t in selected}
        clock_pub = None
        if config.clock_hz > 0:
            from rosgraph_msgs.msg import Clock

            clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        if config.wait_for_subscribers_s > 0:
            deadline = time.monotonic() + config.wait_for_subscribers_s
            while time.monotonic() < deadline and not should_stop():
                if all(p.get_subscription_count() > 0 for p in publishers.values()):
                    break
                time.sleep(0.05)
            else:
                lonely = [t for t, p in publishers.items() if p.get_subscription_count() == 0]
                if lonely:
                    node.get_logger().warn(f"no subscriber on {lonely} after {config.wait_for_subscribers_s} s; "
                                           "replaying anyway")
        time.sleep(config.discovery_wait_s)
        wall0 = time.monotonic()
        while not should_stop():
            _one_pass(files, selected, publishers, clock_pub, config, report, should_stop)
            report.passes += 1
            if not config.loop or (config.max_loops is not None and report.passes >= config.max_loops):
                break
        report.wall_s = time.monotonic() - wall0
        # Reliable messages still in flight are lost if the process exits first: wait for the
        # subscribers' acknowledgements (bounded) before tearing the publishers down.
        for pub in publishers.values():
            try:
                pub.wait_for_all_acked(Duration(seconds=2))
            except Exception:  # noqa: BLE001 - best effort; some RMWs do not support it
                pass
    finally:
        node.destroy_node()
    return report


def _one_pass(files, selected, publishers, clock_pub, config: ReplayConfig, report: ReplayReport,
              should_stop: Callable[[], bool]) -> None:
    from builtin_interfaces.msg import Time

    start_wall: float | None = None
    bag_t0 = 0
    clock_period = 1.0 / config.clock_hz if clock_pub is not None else None
    next_clock = 0.0

    def bag_now_ns() -> int:
        return bag_t0 + int((time.monotonic() - start_wall) * config.rate * 1e9)

    def tick_clock() -> None:
        nonlocal next_clock
        from rosgraph_msgs.msg import Clock

        now_ns = bag_now_ns()
        clock_pub.publish(Clock(clock=Time(sec=now_ns // 1_000_000_000, nanosec=now_ns % 1_000_000_000)))
        report.clock_ticks += 1
        next_clock += clock_period

    for msg in iter_messages(files, selected):
        if start_wall is None:
            start_wall, bag_t0 = time.monotonic(), msg.log_time_ns
            next_clock = start_wall
        due = start_wall + (msg.log_time_ns - bag_t0) / 1e9 / config.rate
        while True:
            if should_stop():
                return
            now = time.monotonic()
            if clock_period is not None and next_clock <= now:
                tick_clock()
                continue
            wake = due if clock_period is None else min(due, next_clock)
            if wake <= now:
                break
            time.sleep(min(wake - now, 0.05))
        publishers[msg.topic].publish(msg.data)
        report.published[msg.topic] += 1
