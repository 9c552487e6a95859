"""Read a bag written by :mod:`.writer` (or ``ros2 bag record``): its files in split order, topic
types and recorded QoS, and the messages in log-time order (raw CDR bytes; decoding is the caller's).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import make_reader

from .repair import bag_files, is_complete


@dataclass(frozen=True)
class RecordedMessage:
    topic: str
    type: str            # pkg/msg/Type
    log_time_ns: int
    publish_time_ns: int
    data: bytes          # CDR as recorded


@dataclass
class BagTopic:
    name: str
    type: str
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    message_count: int = 0


def resolve_files(bag: str | Path) -> list[Path]:
    """The finished ``.mcap`` files of a bag directory (split order), or ``[bag]`` for one file."""
    bag = Path(bag)
    if bag.is_file():
        files = [bag]
    elif bag.is_dir():
        files = bag_files(bag)
        if not files:
            raise FileNotFoundError(f"{bag} holds no .mcap files")
    else:
        raise FileNotFoundError(f"no bag at {bag}")
    broken = [f.name for f in files if not is_complete(f)]
    if broken:
        raise ValueError(f"{bag}: {broken} not finished (recorder killed?); run `causeway bag repair {bag}` first")
    return files


def bag_topics(files: Sequence[Path]) -> dict[str, BagTopic]:
    topics: dict[str, BagTopic] = {}
    for path in files:
        with open(path, "rb") as fh:
            summary = make_reader(fh).get_summary()
        assert summary is not None
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            topic = topics.get(ch.topic)
            if topic is None:
                qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "") or "[]") or []
                topic = topics[ch.topic] = BagTopic(ch.topic, schema.name if schema else "", qos)
            if summary.statistics is not None:
                topic.message_count += summary.statistics.channel_message_counts.get(cid, 0)
    return topics


def iter_messages(files: Sequence[Path], topics: Sequence[str] | None = None) -> Iterator[RecordedMessage]:
    """Messages of all files in log-time order (files are consecutive in time)."""
    wanted = set(topics) if topics else None
    for path in files:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            for schema, channel, message in reader.iter_messages(topics=list(wanted) if wanted else None,
                                                                 log_time_order=True):
                yield RecordedMessage(channel.topic, schema.name if schema else "", message.log_time,
                                      message.publish_time, bytes(message.data))


def read_run_metadata(files: Sequence[Path]) -> dict[str, dict[str, str]]:
    """The MCAP metadata records (``causeway_run``, ``rosbag2``) of the first file."""
    with open(files[0], "rb") as fh:
        return {m.name: dict(m.metadata) for m in make_reader(fh).iter_metadata()}
