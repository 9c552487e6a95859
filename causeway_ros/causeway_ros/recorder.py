"""``ros2 run causeway_ros recorder``: log a run's topics (DESIGN.md §4) to a rosbag2-compatible MCAP bag.

Every run is logged this way. The node subscribes to every topic of the ROS graph in raw
(serialised) form, so the CDR bytes DDS delivered go into the bag untouched, and hands them to
:class:`causeway_ros.bag.writer.BagWriter`:

- QoS: sensor-data QoS (best effort) for joint states, images, camera info and /clock; reliable
  for commands, status, instruction and objects. A reliable subscription cannot match a
  best-effort publisher, so when all publishers of such a topic turn out best effort the
  subscription is re-created best effort (what ``ros2 bag record`` does by adapting to the
  offered QoS). The offered QoS of the publishers is stored with each topic.
- Images (and their camera_info) are downsampled: every ``image_every_n``-th message is kept.
- Timestamps: log time = the node clock at reception (sim time under ``use_sim_time``), publish
  time = the publisher's source timestamp.
- SIGINT/SIGTERM finish the file (summary, footer, metadata.yaml); after SIGKILL every completed
  chunk (at most ``max_chunk_interval_s`` old) is recoverable with ``causeway bag repair``.
- Disk full: logged once, the subscriptions are dropped, the node keeps running (and nothing of
  the policy node depends on it).

Bag location: ``--bag-dir`` if given, else ``<run_dir>/bag`` with ``run_dir`` defaulting to
``runs/<YYYYmmdd-HHMMSS>-<run_name>/`` (``causeway_core.paths.runs_dir()``). Beside the bag the
recorder writes ``recorder.json`` (files, counts, how recording stopped).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from causeway_core.paths import runs_dir

from .bag.provenance import run_metadata
from .bag.writer import BagWriter, BagWriterConfig, DiskFullError, TopicInfo, qos_profile_to_dict

RELIABLE_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
SENSOR_QOS = QoSProfile(depth=20, history=HistoryPolicy.KEEP_LAST,
                        reliability=qos_profile_sensor_data.reliability,
                        durability=DurabilityPolicy.VOLATILE)


@dataclass(frozen=True)
class RecordedTopic:
    """A topic the recorder subscribes to: name, ROS type, QoS class and whether it is an image stream."""

    name: str
    type: str
    sensor: bool          # True: best-effort sensor QoS; False: reliable
    image: bool = False   # subject to image downsampling


DEFAULT_TOPICS: tuple[RecordedTopic, ...] = (
    RecordedTopic("/joint_states", "sensor_msgs/msg/JointState", sensor=True),
    RecordedTopic("/camera/front/image_raw", "sensor_msgs/msg/Image", sensor=True, image=True),
    RecordedTopic("/camera/front/camera_info", "sensor_msgs/msg/CameraInfo", sensor=True, image=True),
    RecordedTopic("/camera/wrist/image_raw", "sensor_msgs/msg/Image", sensor=True, image=True),
    RecordedTopic("/camera/wrist/camera_info", "sensor_msgs/msg/CameraInfo", sensor=True, image=True),
    RecordedTopic("/xarm6_traj_controller/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", sensor=False),
    RecordedTopic("/xarm_gripper_traj_controller/joint_trajectory", "trajectory_msgs/msg/JointTrajectory",
                  sensor=False),
    RecordedTopic("/causeway/instruction", "std_msgs/msg/String", sensor=False),
    RecordedTopic("/causeway/status", "causeway_msgs/msg/Status", sensor=False),
    RecordedTopic("/causeway/objects", "causeway_msgs/msg/ObjectPoses", sensor=False),
    RecordedTopic("/clock", "rosgraph_msgs/msg/Clock", sensor=True),
)


@dataclass(frozen=True)
class RecorderConfig:
    """What the recorder writes where. ``image_every_n`` >= 1 (1 = every frame)."""

    bag_dir: Path
    writer: BagWriterConfig = BagWriterConfig()
    image_every_n: int = 1
    topics: tuple[RecordedTopic, ...] = DEFAULT_TOPICS
    policy_checkpoint: str = ""
    run_parameters: str = "{}"   # JSON object: the run's parameters (bringup passes them)

    def __post_init__(self) -> None:
        if self.image_every_n < 1:
            raise ValueError(f"image_every_n must be >= 1, got {self.image_every_n}")
        try:
            params = json.loads(self.run_parameters)
        except json.JSONDecodeError as exc:
            raise ValueError(f"run_parameters is not JSON: {exc}") from exc
        if not isinstance(params, dict):
            raise ValueError(f"run_parameters must be a JSON object, got {type(params).__name__}")


def _import_type(type_name: str) -> type:
    package, _, name = type_name.split("/")
    module = __import__(f"{package}.msg", fromlist=[name])
    return getattr(module, name)


class Recorder(Node):
    """The ``recorder`` node (see module docstring)."""

    def __init__(self, config: RecorderConfig) -> None:
        super().__init__("causeway_recorder")
        self.config = config
        params = json.loads(config.run_parameters)
        params.setdefault("image_every_n", config.image_every_n)
        self.writer = BagWriter(
            config.bag_dir, config.writer,
            run_metadata(params, policy_checkpoint=config.policy_checkpoint or None),
        )
        self._received: dict[str, int] = {t.name: 0 for t in config.topics}
        self._topic_subs: dict[str, Any] = {}
        self._best_effort: set[str] = set()
        self.stop_reason: str = ""
        for topic in config.topics:
            self._subscribe(topic, best_effort=topic.sensor)
        self.create_timer(0.1, self._on_timer)
        self.create_timer(1.0, self._adapt_qos)
        self.get_logger().info(f"recording {len(config.topics)} topics to {config.bag_dir}")

    # --------------------------------------------------------------------------------- subscriptions
    def _subscribe(self, topic: RecordedTopic, best_effort: bool) -> None:
        if topic.name in self._topic_subs:
            self.destroy_subscription(self._topic_subs.pop(topic.name))
        qos = SENSOR_QOS if best_effort else RELIABLE_QOS
        if best_effort:
            self._best_effort.add(topic.name)
        self._topic_subs[topic.name] = self.create_subscription(
            _import_type(topic.type), topic.name,
            lambda data, info, t=topic: self._on_message(t, data, info), qos, raw=True,
        )

    def _adapt_qos(self) -> None:
        """Re-subscribe best effort where every publisher of a reliable-class topic is best effort."""
        if not self.writer.active:
            return
        for topic in self.config.topics:
            if topic.name in self._best_effort:
                continue
            pubs = self.get_publishers_info_by_topic(topic.name)
            if pubs and all(p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in pubs):
                self.get_logger().warn(f"{topic.name}: publishers are best effort; subscribing best effort")
                self._subscribe(topic, best_effort=True)

    def _declare(self, topic: RecordedTopic) -> None:
        pubs = self.get_publishers_info_by_topic(topic.name)
        type_hash = str(pubs[0].topic_type_hash) if pubs else ""
        self.writer.add_topic(TopicInfo(
            name=topic.name, type=topic.type,
            offered_qos_profiles=[qos_profile_to_dict(p.qos_profile) for p in pubs],
            type_description_hash=type_hash,
        ))

    def _on_message(self, topic: RecordedTopic, data: bytes, info: Any) -> None:
        index = self._received[topic.name]
        self._received[topic.name] = index + 1
        if index == 0:  # discovery can match topics seconds apart on a loaded machine: say when each starts
            self.get_logger().info(f"first message on {topic.name}")
        if topic.image and index % self.config.image_every_n:
            return
        if not self.writer.active:
            return
        log_time = self.get_clock().now().nanoseconds
        publish_time = int(info.get("source_timestamp", log_time)) if isinstance(info, dict) else log_time
        try:
            if not self.writer.has_topic(topic.name):
                self._declare(topic)
            self.writer.write(topic.name, data, log_time, publish_time)
        except OSError as exc:
            self._stop_recording(exc)

    def _on_timer(self) -> None:
        try:
            self.writer.flush_if_due()
        except OSError as exc:
            self._stop_recording(exc)

    def _stop_recording(self, exc: OSError) -> None:
        """Disk full / I/O error: log once, drop the subscriptions, keep the node alive."""
        if self.stop_reason:
            return
        kind = "disk full" if isinstance(exc, DiskFullError) else "I/O error"
        self.stop_reason = f"{kind}: {exc}"
        self.get_logger().error(
            f"recording stopped ({self.stop_reason}); {self.writer.message_count} messages are in "
            f"{self.config.bag_dir} (run `causeway bag repair` on it); the node stays up"
        )
        for sub in list(self._topic_subs.values()):
            self.destroy_subscription(sub)
        self._topic_subs.clear()
        self.write_summary()

    # --------------------------------------------------------------------------------- shutdown
    def finish(self) -> None:
        """Normal stop: finish the bag (footer, metadata.yaml) and write recorder.json."""
        try:
            self.writer.close()
        except OSError as exc:
            self._stop_recording(exc)
        self.write_summary()

    def write_summary(self) -> None:
        summary = {
            "bag_dir": str(self.config.bag_dir),
            "files": [p.name for p in self.writer.files],
            "message_count": self.writer.message_count,
            "topic_counts": self.writer.topic_counts,
            "received_counts": self._received,
            "image_every_n": self.config.image_every_n,
            "stopped_by": self.stop_reason or "normal stop",
        }
        path = self.config.bag_dir.parent / "recorder.json"
        try:
            path.write_text(json.dumps(summary, indent=2))
        except OSError as exc:
            self.get_logger().error(f"cannot write {path}: {exc}")


def default_bag_dir(run_name: str, run_dir: str = "") -> Path:
    """``<run_dir>/bag``; ``run_dir`` defaults to ``runs/<YYYYmmdd-HHMMSS>-<run_name>``."""
    base = Path(run_dir) if run_dir else runs_dir() / f"{time.strftime('%Y%m%d-%H%M%S')}-{run_name}"
    return base / "bag"


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="recorder", description=__doc__.splitlines()[0])
    parser.add_argument("--bag-dir", default="", help="bag directory (default <run-dir>/bag)")
    parser.add_argument("--run-dir", default="", help="run directory (default runs/<timestamp>-<run-name>)")
    parser.add_argument("--run-name", default="run")
    parser.add_argument("--image-every-n", type=int, default=1, help="keep every Nth image/camera_info")
    parser.add_argument("--chunk-size", type=int, default=BagWriterConfig.chunk_size_bytes,
                        help="uncompressed chunk size [bytes]")
    parser.add_argument("--max-chunk-interval", type=float, default=BagWriterConfig.max_chunk_interval_s,
                        help="close a chunk at the latest after this long [s]")
    parser.add_argument("--max-bag-size", type=int, default=0, help="split files past this size [bytes]; 0 = off")
    parser.add_argument("--fsync", action="store_true", help="fsync every chunk (power-loss safety)")
    parser.add_argument("--policy-checkpoint", default="", help="checkpoint whose SHA-256 goes into the bag")
    parser.add_argument("--run-parameters", default="{}", help="JSON object of the run's parameters")
    parser.add_argument("--topics", nargs="*", default=None,
                        help="record only these of the default topics")
    return parser.parse_args(argv)


def config_from_args(args: argparse.Namespace) -> RecorderConfig:
    topics = DEFAULT_TOPICS
    if args.topics is not None:
        known = {t.name: t for t in DEFAULT_TOPICS}
        unknown = [t for t in args.topics if t not in known]
        if unknown:
            raise SystemExit(f"recorder: unknown topics {unknown}; known: {sorted(known)}")
        topics = tuple(known[t] for t in args.topics)
    return RecorderConfig(
        bag_dir=Path(args.bag_dir) if args.bag_dir else default_bag_dir(args.run_name, args.run_dir),
        writer=BagWriterConfig(
            chunk_size_bytes=args.chunk_size, max_chunk_interval_s=args.max_chunk_interval,
            max_bag_size_bytes=args.max_bag_size, fsync_chunks=args.fsync,
        ),
        image_every_n=args.image_every_n,
        topics=topics,
        policy_checkpoint=args.policy_checkpoint,
        run_parameters=args.run_parameters,
    )


def main(argv: list[str] | None = None) -> int:
    full = sys.argv if argv is None else ["recorder", *argv]
    config = config_from_args(parse_args(rclpy.utilities.remove_ros_args(full)[1:]))
    rclpy.init(args=full, signal_handler_options=SignalHandlerOptions.NO)
    stop = {"signal": None}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["signal"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = Recorder(config)
    try:
        while rclpy.ok() and stop["signal"] is None:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.finish()
        node.get_logger().info(
            f"stopped ({signal.Signals(stop['signal']).name if stop['signal'] else 'shutdown'}): "
            f"{node.writer.message_count} messages in {[p.name for p in node.writer.files]}"
        )
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
