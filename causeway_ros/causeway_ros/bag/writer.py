"""rosbag2-compatible MCAP bag writer: a directory with ``metadata.yaml`` and one or more ``.mcap`` files.

What "rosbag2-compatible" means here (what ``ros2 bag play``/``ros2 bag info``, Foxglove and the
``rosbags`` reader expect from the rosbag2 MCAP storage plugin, Jazzy):

- MCAP profile ``ros2``; schemas ``ros2msg`` (concatenated ``.msg`` text, :mod:`.schema`); message
  encoding ``cdr`` (the bytes DDS delivered, untouched); zstd-compressed chunks with message indexes,
  chunk indexes and statistics in the summary.
- Channel metadata ``offered_qos_profiles`` (YAML list of the publishers' QoS, metadata version 9
  field names) and ``topic_type_hash`` (RIHS01).
- An MCAP metadata record ``rosbag2`` with ``serialized_metadata`` at the end of each file, and
  ``metadata.yaml`` (version 9) listing every file with its time range and message count.

Durability: messages are buffered in an open chunk that is written to the file when it
reaches ``chunk_size_bytes`` (uncompressed) or when it is ``max_chunk_interval_s`` old, whichever
comes first; each write goes straight to the file descriptor (no user-space buffer), so after a
SIGKILL every completed chunk is in the file and :mod:`.repair` recovers it. ``fsync_chunks`` also
forces each chunk to the disk (power loss). Size-based split: once a file reaches
``max_bag_size_bytes`` it is finished at the next chunk boundary and a new file is started, each
with its own schemas, channels and metadata records, so each is readable on its own.
A full disk (ENOSPC) raises :class:`DiskFullError` once; the writer is then closed for good.
"""

from __future__ import annotations

import errno
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType, Writer

from .schema import normalise_type, ros2msg_schema

METADATA_VERSION = 9
ROS_DISTRO = os.environ.get("ROS_DISTRO", "jazzy")
RUN_METADATA_NAME = "causeway_run"  # MCAP metadata record holding the run's provenance


@dataclass(frozen=True)
class BagWriterConfig:
    """How a bag is chunked, compressed and split. Sizes in bytes, times in seconds."""

    chunk_size_bytes: int = 256 * 1024   # close a chunk when its uncompressed size reaches this
    max_chunk_interval_s: float = 1.0    # ... or when its first message is this old (bounds SIGKILL loss)
    max_bag_size_bytes: int = 0          # split into a new file past this size; 0 = one file
    fsync_chunks: bool = False           # fsync after each chunk (power-loss safety, slower)
    compression: str = "zstd"            # "zstd" or "none"

    def __post_init__(self) -> None:
        if self.chunk_size_bytes <= 0:
            raise ValueError(f"chunk_size_bytes must be > 0, got {self.chunk_size_bytes}")
        if self.max_chunk_interval_s <= 0:
            raise ValueError(f"max_chunk_interval_s must be > 0, got {self.max_chunk_interval_s}")
        if self.max_bag_size_bytes < 0:
            raise ValueError(f"max_bag_size_bytes must be >= 0, got {self.max_bag_size_bytes}")
        if self.compression not in ("zstd", "none"):
            raise ValueError(f"compression must be 'zstd' or 'none', got {self.compression!r}")


def qos_profile_to_dict(qos: Any) -> dict[str, Any]:
    """An rclpy ``QoSProfile`` as a rosbag2 metadata-v9 ``offered_qos_profiles`` entry."""

    def duration(d: Any) -> dict[str, int]:
        ns = int(d.nanoseconds)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    return {
        "history": qos.history.name.lower(),
        "depth": int(qos.depth),
        "reliability": qos.reliability.name.lower(),
        "durability": qos.durability.name.lower(),
        "deadline": duration(qos.deadline),
        "lifespan": duration(qos.lifespan),
        "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": duration(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


@dataclass
class TopicInfo:
    """One recorded topic: its name, ROS type (``pkg/msg/Type``) and the publishers' QoS."""

    name: str
    type: str
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ""

    def __post_init__(self) -> None:
        if not self.name.startswith("/"):
            raise ValueError(f"topic name must be absolute, got {self.name!r}")
        package, name = normalise_type(self.type)
        self.type = f"{package}/msg/{name}"


class DiskFullError(OSError):
    """The bag's file system is full (ENOSPC); the writer has stopped."""


class BagWriteError(OSError):
    """Any other I/O failure of the bag writer; the writer has stopped."""


class FileSink:
    """Append-only file written with ``os.write`` (no user-space buffer: a SIGKILL loses nothing written)."""

    def __init__(self, path: Path, fsync: bool = False) -> None:
        self.path = Path(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._offset = 0
        self._fsync = fsync

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            self._offset += n
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self._offset

    def sync(self) -> None:
        if self._fsync:
            os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


SinkFactory = Callable[[Path, bool], FileSink]


@dataclass
class _FileState:
    path: Path
    sink: FileSink
    mcap: Writer
    channel_ids: dict[str, int] = field(default_factory=dict)
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int = 0

    def note(self, log_time_ns: int) -> None:
        self.message_count += 1
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = max(self.end_ns, log_time_ns)


class BagWriter:
    """Write one bag directory (see module docstring). Not thread-safe: call from one thread.

    ``run_metadata`` maps record names to string-to-string dicts (MCAP metadata records), written
    at the start of every file (the run's parameters, policy checkpoint hash, task library, git
    revision: :func:`causeway_ros.bag.provenance.run_metadata`).
    """

    def __init__(
        self,
        bag_dir: str | Path,
        config: BagWriterConfig = BagWriterConfig(),
        run_metadata: Mapping[str, Mapping[str, str]] | None = None,
        sink_factory: SinkFactory = FileSink,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists() and any(self.bag_dir.iterdir()):
            raise FileExistsError(f"bag directory {self.bag_dir} exists and is not empty")
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.config = config
        self.run_metadata = {k: {str(a): str(b) for a, b in v.items()} for k, v in (run_metadata or {}).items()}
        self._sink_factory = sink_factory
        self._clock = clock
        self._topics: dict[str, TopicInfo] = {}
        self._topic_counts: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._closed_files: list[_FileState] = []
        self._file: _FileState | None = None
        self._chunk_opened_at: float | None = None
        self.stopped_by: OSError | None = None  # set when an I/O error stopped the writer
        self.chunks_written = 0
        self._open_next_file()

    # ----------------------------------------------------------------------------- public API
    @property
    def files(self) -> list[Path]:
        return [f.path for f in self._closed_files] + ([self._file.path] if self._file else [])

    @property
    def message_count(self) -> int:
        return sum(self._topic_counts.values())

    @property
    def topic_counts(self) -> dict[str, int]:
        return dict(self._topic_counts)

    @property
    def active(self) -> bool:
        return self._file is not None and self.stopped_by is None

    def add_topic(self, info: TopicInfo) -> None:
        """Declare a topic before its first message (its schema is looked up now: fails early)."""
        if info.name in self._topics:
            if self._topics[info.name].type != info.type:
                raise ValueError(f"topic {info.name} re-declared as {info.type}, was {self._topics[info.name].type}")
            return
        ros2msg_schema(info.type)
        self._topics[info.name] = info
        self._topic_counts.setdefault(info.name, 0)
        self._sequence.setdefault(info.name, 0)

    def has_topic(self, name: str) -> bool:
        return name in self._topics

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one CDR-serialised message. Raises DiskFullError / BagWriteError (once) on I/O failure."""
        if topic not in self._topics:
            raise KeyError(f"topic {topic} was not declared with add_topic")
        if not self.active:
            raise BagWriteError(f"bag writer for {self.bag_dir} is stopped ({self.stopped_by})")
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise ValueError(f"log_time_ns must be >= 0, got {log_time_ns}")
        self._guarded(self._write, topic, data, log_time_ns,
                      log_time_ns if publish_time_ns is None else int(publish_time_ns))

    def flush_if_due(self) -> bool:
        """Close the open chunk if it is older than ``max_chunk_interval_s``; True if one was written."""
        if not self.active or self._chunk_opened_at is None:
            return False
        if self._clock() - self._chunk_opened_at < self.config.max_chunk_interval_s:
            return False
        return bool(self._guarded(self._close_chunk))

    def close(self) -> None:
        """Finish the current file (summary, footer) and write ``metadata.yaml``. Idempotent."""
        if self._file is not None and self.stopped_by is None:
            self._guarded(self._finish_file)
        if self.stopped_by is None:
            self._guarded(self.write_metadata_yaml)
        elif self._file is not None:
            self._abandon_file()

    # ----------------------------------------------------------------------------- internals
    def _guarded(self, func: Callable[..., Any], *args: Any) -> Any:
        try:
            return func(*args)
        except OSError as exc:
            self._abandon_file()
            if exc.errno == errno.ENOSPC:
                self.stopped_by = DiskFullError(errno.ENOSPC, f"disk full while writing {self.bag_dir}")
            else:
                self.stopped_by = BagWriteError(exc.errno or 0, f"I/O error writing {self.bag_dir}: {exc}")
            raise self.stopped_by from exc

    def _abandon_file(self) -> None:
        """Stop using the current file without a footer (what is on disk is left for `bag repair`)."""
        if self._file is not None:
            try:
                self._file.sink.close()
            except OSError:
                pass
            self._closed_files.append(self._file)
            self._file = None

    def _open_next_file(self) -> None:
        index = len(self._closed_files)
        path = self.bag_dir / f"{self.bag_dir.name}_{index}.mcap"
        sink = self._sink_factory(path, self.config.fsync_chunks)
        compression = CompressionType.ZSTD if self.config.compression == "zstd" else CompressionType.NONE
        writer = Writer(sink, chunk_size=self.config.chunk_size_bytes, compression=compression)
        if not hasattr(writer, "_Writer__finalize_chunk"):
            raise RuntimeError("mcap.writer.Writer has no chunk-finalise hook; pin mcap==1.6.0")
        writer.start(profile="ros2", library="causeway_ros.bag.writer")
        for name, record in self.run_metadata.items():
            writer.add_metadata(name, record)
        self._file = _FileState(path=path, sink=sink, mcap=writer)
        self._chunk_opened_at = None

    def _channel_id(self, topic: str) -> int:
        state = self._file
        assert state is not None
        if topic not in state.channel_ids:
            info = self._topics[topic]
            schema_id = state.mcap.register_schema(
                name=info.type, encoding="ros2msg", data=ros2msg_schema(info.type).encode()
            )
            state.channel_ids[topic] = state.mcap.register_channel(
                topic=topic,
                message_encoding="cdr",
                schema_id=schema_id,
                metadata={
                    "offered_qos_profiles": yaml.safe_dump(info.offered_qos_profiles, sort_keys=False),
                    "topic_type_hash": info.type_description_hash,
                },
            )
        return state.channel_ids[topic]

    def _write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        state = self._file
        assert state is not None
        channel_id = self._channel_id(topic)
        before = state.sink.tell()
        if self._chunk_opened_at is None:
            self._chunk_opened_at = self._clock()
        state.mcap.add_message(channel_id, log_time_ns, bytes(data), publish_time_ns,
                               sequence=self._sequence[topic])
        self._sequence[topic] += 1
        self._topic_counts[topic] += 1
        state.note(log_time_ns)
        if state.sink.tell() != before:  # the writer closed a full chunk (it includes this message)
            self._after_chunk()

    def _close_chunk(self) -> bool:
        state = self._file
        assert state is not None
        before = state.sink.tell()
        state.mcap._Writer__finalize_chunk()  # noqa: SLF001 - mcap has no public "close chunk now"
        if state.sink.tell() == before:
            self._chunk_opened_at = None
            return False
        self._after_chunk()
        return True

    def _after_chunk(self) -> None:
        state = self._file
        assert state is not None
        self.chunks_written += 1
        self._chunk_opened_at = None
        state.sink.sync()
        limit = self.config.max_bag_size_bytes
        if limit and state.sink.tell() >= limit:
            self._finish_file()
            self.write_metadata_yaml()
            self._open_next_file()

    def _finish_file(self) -> None:
        state = self._file
        assert state is not None
        self._close_chunk_silently(state)
        state.mcap.add_metadata("rosbag2", {
            "serialized_metadata": yaml.safe_dump(self._bag_information(include_open=True), sort_keys=False),
            "ROS_DISTRO": ROS_DISTRO,
        })
        state.mcap.finish()
        state.sink.sync()
        state.sink.close()
        self._closed_files.append(state)
        self._file = None

    def _close_chunk_silently(self, state: _FileState) -> None:
        before = state.sink.tell()
        state.mcap._Writer__finalize_chunk()  # noqa: SLF001
        if state.sink.tell() != before:
            self.chunks_written += 1
        self._chunk_opened_at = None

    def _bag_information(self, include_open: bool = True) -> dict[str, Any]:
        files = list(self._closed_files) + ([self._file] if (include_open and self._file) else [])
        return bag_information(
            topics=[self._topics[t] for t in self._topics],
            topic_counts=self._topic_counts,
            files=[(f.path.name, f.start_ns or 0, f.end_ns, f.message_count) for f in files],
        )

    def write_metadata_yaml(self) -> Path:
        """Write ``metadata.yaml`` for the files so far (atomic replace)."""
        return write_metadata_yaml(self.bag_dir, self._bag_information())


def bag_information(
    topics: Sequence[TopicInfo],
    topic_counts: Mapping[str, int],
    files: Sequence[tuple[str, int, int, int]],
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping (metadata version 9). ``files``: (name, start, end, count)."""
    with_messages = [f for f in files if f[3] > 0]
    start = min((f[1] for f in with_messages), default=0)
    end = max((f[2] for f in with_messages), default=0)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": max(0, end - start)},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": int(sum(f[3] for f in files)),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": t.offered_qos_profiles,
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": int(topic_counts.get(t.name, 0)),
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f[0] for f in files],
        "files": [
            {
                "path": name,
                "starting_time": {"nanoseconds_since_epoch": int(s if n else 0)},
                "duration": {"nanoseconds": int(max(0, e - s) if n else 0)},
                "message_count": int(n),
            }
            for name, s, e, n in files
        ],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }


def write_metadata_yaml(bag_dir: Path, information: Mapping[str, Any]) -> Path:
    path = Path(bag_dir) / "metadata.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": dict(information)}, sort_keys=False))
    os.replace(tmp, path)
    return path
