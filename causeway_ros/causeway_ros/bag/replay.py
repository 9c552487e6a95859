"""``causeway replay BAG``: republish a bag's topics over DDS with their original timing.

Replay never moves a live arm by default (DESIGN.md §4). Topics fall in roles
(:func:`topic_role`):

* ``sensor`` — cameras, ``camera_info``, ``/causeway/objects``: the only topics republished when
  ``--topics`` is not given;
* ``command`` (the arm and gripper JointTrajectory topics), ``state`` (``/joint_states``) and
  ``instruction`` (``/causeway/instruction``) — *guarded*: republished only when named in
  ``--topics``, and then under ``/replay/…`` (``/replay/joint_states``) unless ``live`` is set;
  with ``live``, a command topic is refused while anything subscribes to it (a driver, a
  controller): checked after discovery, before the first message, and again before each command
  message (:class:`ReplayRefused`, nothing more is published);
* ``clock`` (the recorded ``/clock``) and ``other`` (``/causeway/status``, ...) — only when named,
  under their own names.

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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .reader import BagTopic, bag_topics, iter_messages, resolve_files

REPLAY_PREFIX = "/replay"
SENSOR_TYPES = frozenset({"sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/CameraInfo",
                          "causeway_msgs/msg/ObjectPoses"})
COMMAND_TOPICS = frozenset({"/xarm6_traj_controller/joint_trajectory", "/xarm_gripper_traj_controller/joint_trajectory"})
COMMAND_TYPES = frozenset({"trajectory_msgs/msg/JointTrajectory", "trajectory_msgs/msg/JointTrajectoryPoint"})
STATE_TOPICS = frozenset({"/joint_states"})
STATE_TYPES = frozenset({"sensor_msgs/msg/JointState"})
INSTRUCTION_TOPICS = frozenset({"/causeway/instruction"})
GUARDED_ROLES = frozenset({"command", "state", "instruction"})


class ReplayRefused(ValueError):
    """Publishing would command a live arm (a command topic has a subscriber under --live)."""


def topic_role(name: str, type_name: str) -> str:
    """``command``, ``state``, ``instruction``, ``sensor``, ``clock`` or ``other`` (module docstring).

    By name and by type, so a remapped command topic (any JointTrajectory) is still a command."""
    if name in COMMAND_TOPICS or type_name in COMMAND_TYPES:
        return "command"
    if name in STATE_TOPICS or type_name in STATE_TYPES:
        return "state"
    if name in INSTRUCTION_TOPICS:
        return "instruction"
    if name == "/clock":
        return "clock"
    if type_name in SENSOR_TYPES:
        return "sensor"
    return "other"


def output_topic(name: str, role: str, live: bool) -> str:
    """Where a selected topic is republished: guarded roles under ``/replay/…`` unless ``live``."""
    return name if live or role not in GUARDED_ROLES else REPLAY_PREFIX + name


@dataclass(frozen=True)
class ReplayConfig:
    """``rate`` > 0 scales time (2 = twice as fast); ``clock_hz`` 0 = no generated /clock;
    ``topics`` None = the bag's sensor topics (module docstring)."""

    rate: float = 1.0
    topics: tuple[str, ...] | None = None
    loop: bool = False
    clock_hz: float = 0.0
    discovery_wait_s: float = 1.0   # before the first message, let subscribers match
    max_loops: int | None = None    # with loop: stop after this many passes (None = until interrupted)
    wait_for_subscribers_s: float = 0.0  # > 0: first wait (up to this long) until every topic has a subscriber
    live: bool = False              # named command/state/instruction topics on their own names (else /replay/...)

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
    outputs: dict[str, str] = field(default_factory=dict)  # bag topic -> topic it was published on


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
    selected = select_topics(topics, config, bag)
    roles = {t: topic_role(t, topics[t].type) for t in selected}
    commands = [t for t in selected if roles[t] == "command" and config.live]
    node = rclpy.create_node("causeway_replay", context=context)
    report = ReplayReport(outputs={t: output_topic(t, roles[t], config.live) for t in selected})
    try:
        publishers = {t: node.create_publisher(_msg_class(topics[t].type), report.outputs[t], replay_qos(topics[t]))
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
        guard = _CommandGuard(node, {t: publishers[t] for t in commands})
        guard.check()  # after discovery, before the first message
        wall0 = time.monotonic()
        while not should_stop():
            _one_pass(files, selected, publishers, clock_pub, config, report, should_stop, guard)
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


def select_topics(topics: dict[str, BagTopic], config: ReplayConfig, bag) -> list[str]:
    """The bag topics to republish: the named ones, else the sensor topics; the recorded /clock
    only when named and no /clock is generated."""
    if config.topics:
        missing = [t for t in config.topics if t not in topics]
        if missing:
            raise ValueError(f"topics {missing} are not in {bag}; it has {sorted(topics)}")
        selected = list(dict.fromkeys(config.topics))
    else:
        selected = [t for t, info in topics.items() if topic_role(t, info.type) == "sensor"]
    if config.clock_hz > 0:
        selected = [t for t in selected if t != "/clock"]
    if not selected and config.clock_hz <= 0:
        raise ValueError(f"{bag} has no sensor topics (cameras, camera_info, /causeway/objects) to replay; "
                         f"name topics with --topics (it has {sorted(topics)})")
    return selected


class _CommandGuard:
    """Refuses (raises :class:`ReplayRefused`) while a live command topic has a subscriber."""

    def __init__(self, node, publishers: dict) -> None:
        self.node, self.publishers = node, publishers

    def check(self, topic: str | None = None) -> None:
        for name in ([topic] if topic is not None else list(self.publishers)):
            pub = self.publishers.get(name)
            # The graph's count and the DDS writer's own matched count (the one that decides delivery).
            if pub is not None and max(self.node.count_subscribers(name), pub.get_subscription_count()) > 0:
                who = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                              for i in self.node.get_subscriptions_info_by_topic(name)})
                raise ReplayRefused(
                    f"refusing to replay {name} with --live: {', '.join(who) or 'something'} subscribes to it "
                    f"(a driver or controller would move the arm); stop it, or replay without --live "
                    f"(commands go to {REPLAY_PREFIX}{name})")


def _one_pass(files, selected, publishers, clock_pub, config: ReplayConfig, report: ReplayReport,
              should_stop: Callable[[], bool], guard: _CommandGuard) -> None:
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
        guard.check(msg.topic)
        publishers[msg.topic].publish(msg.data)
        report.published[msg.topic] += 1
