"""``causeway bag repair``: rebuild a readable MCAP file from a truncated one (kill -9, power loss, full disk).

An MCAP file written by :mod:`.writer` is a header, metadata records and self-contained zstd
chunks (each carrying its schemas/channels the first time they are used, its messages and a CRC
of its uncompressed data), and, only on a clean finish, a summary and a footer. A truncated file
has no summary; this module reads it front to back as a record stream, keeps every record that is
complete and whose chunk CRC matches, stops at the first truncated or corrupt record, and writes
a new, finished MCAP with the same schemas, channels, messages (same log/publish times and
sequence numbers) and metadata records. The original is kept beside it as ``<name>.mcap.truncated``.

For a bag directory, every ``.mcap`` that does not open as a finished file is repaired and
``metadata.yaml`` is rebuilt from the files' summaries (it is missing after a SIGKILL).
"""

from __future__ import annotations

import os
import re
import struct
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from .writer import TopicInfo, bag_information, write_metadata_yaml

TRUNCATED_SUFFIX = ".truncated"


@dataclass
class RepairReport:
    """What ``repair_file`` recovered from one file."""

    source: Path
    output: Path
    recovered_messages: int = 0
    recovered_chunks: int = 0
    topic_counts: dict[str, int] = field(default_factory=dict)
    bytes_read: int = 0          # bytes of the source that were usable
    bytes_dropped: int = 0       # trailing bytes that were not (the incomplete chunk, a torn record)
    stop_reason: str = ""        # why reading stopped ('' = a complete file: footer reached)
    already_complete: bool = False

    def line(self) -> str:
        if self.already_complete:
            return f"{self.source.name}: complete, {self.recovered_messages} messages (left as is)"
        return (f"{self.source.name}: recovered {self.recovered_messages} messages in "
                f"{self.recovered_chunks} complete chunks; dropped {self.bytes_dropped} trailing bytes "
                f"({self.stop_reason or 'no loss'}) -> {self.output.name}")


def is_complete(path: Path) -> bool:
    """True when ``path`` opens as a finished MCAP (footer, summary and statistics readable)."""
    try:
        with open(path, "rb") as fh:
            summary = make_reader(fh).get_summary()
        return summary is not None and summary.statistics is not None
    except (McapError, OSError, ValueError, EOFError, AssertionError, Exception):  # noqa: BLE001
        return False


class _PositionReader:
    """File wrapper remembering how far a consumer got (for bytes_read / bytes_dropped)."""

    def __init__(self, fh) -> None:
        self._fh = fh

    def read(self, n: int = -1) -> bytes:
        return self._fh.read(n)

    def tell(self) -> int:
        return self._fh.tell()


def repair_file(source: str | Path, output: str | Path | None = None) -> RepairReport:
    """Recover every complete record of ``source`` into ``output`` (default: alongside, ``<stem>.repaired.mcap``)."""
    source = Path(source)
    if not source.is_file():
        raise FileNotFoundError(f"no such MCAP file: {source}")
    output = Path(output) if output else source.with_name(source.stem + ".repaired.mcap")
    if output.resolve() == source.resolve():
        raise ValueError("output must differ from source (repair_bag handles in-place repair)")
    size = source.stat().st_size
    report = RepairReport(source=source, output=output)
    with open(source, "rb") as fh:
        if fh.read(8) != b"\x89MCAP0\r\n":
            raise ValueError(f"{source} is not an MCAP file (bad magic)")
        fh.seek(0)
        profile, library = "ros2", "causeway_ros.bag.repair"
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        out_schema: dict[int, int] = {}
        out_channel: dict[int, int] = {}
        counts: Counter[str] = Counter()
        last_good = 0
        tmp = output.with_name(output.name + ".tmp")
        with open(tmp, "wb") as out:
            writer = Writer(out, compression=CompressionType.ZSTD)
            started = False
            reader = StreamReader(fh, skip_magic=False, emit_chunks=True, validate_crcs=True)
            try:
                for record in reader.records:
                    if isinstance(record, Header):
                        profile, library = record.profile, record.library
                        writer.start(profile=profile, library=library or "causeway_ros.bag.repair")
                        started = True
                    elif isinstance(record, Chunk):
                        inner = breakup_chunk(record, validate_crc=True)  # decompress + CRC check
                        for sub in inner:
                            _copy(sub, writer, schemas, channels, out_schema, out_channel, counts)
                        report.recovered_chunks += 1
                    elif isinstance(record, (Footer, DataEnd)):
                        if isinstance(record, Footer):
                            report.stop_reason = ""
                            last_good = size
                            break
                    else:
                        _copy(record, writer, schemas, channels, out_schema, out_channel, counts)
                    last_good = fh.tell()
                else:
                    report.stop_reason = "end of file without footer"
            except (EndOfFile, struct.error) as exc:
                report.stop_reason = f"incomplete record after byte {last_good} ({type(exc).__name__})"
            except Exception as exc:  # noqa: BLE001 - any decode failure ends the readable part
                report.stop_reason = f"corrupt record after byte {last_good}: {type(exc).__name__}: {exc}"

            if not started:
                tmp.unlink(missing_ok=True)
                raise ValueError(f"{source}: no complete MCAP header; nothing to recover")
            writer.finish()
        os.replace(tmp, output)
    report.recovered_messages = sum(counts.values())
    report.topic_counts = dict(counts)
    report.bytes_read = last_good
    report.bytes_dropped = max(0, size - last_good)
    return report


def _copy(record, writer: Writer, schemas, channels, out_schema, out_channel, counts) -> None:
    if isinstance(record, Schema):
        if record.id not in schemas:
            schemas[record.id] = record
            out_schema[record.id] = writer.register_schema(record.name, record.encoding, record.data)
    elif isinstance(record, Channel):
        if record.id not in channels:
            channels[record.id] = record
            out_channel[record.id] = writer.register_channel(
                record.topic, record.message_encoding, out_schema.get(record.schema_id, 0), dict(record.metadata)
            )
    elif isinstance(record, Message):
        if record.channel_id not in out_channel:
            return  # a message whose channel record was lost cannot be decoded
        writer.add_message(out_channel[record.channel_id], record.log_time, record.data,
                           record.publish_time, record.sequence)
        counts[channels[record.channel_id].topic] += 1
    elif isinstance(record, Metadata):
        if record.name != "rosbag2":  # rebuilt by the bag-level repair, stale if copied
            writer.add_metadata(record.name, dict(record.metadata))
    # attachments, indexes and statistics of the broken file are not copied (indexes are rebuilt)


_INDEX = re.compile(r"_(\d+)\.mcap$")


def bag_files(bag_dir: Path) -> list[Path]:
    """The ``.mcap`` files of a bag directory in split order (``<name>_<i>.mcap``)."""
    files = [p for p in bag_dir.glob("*.mcap") if not p.name.endswith(".repaired.mcap")]

    def key(p: Path) -> tuple[int, str]:
        m = _INDEX.search(p.name)
        return (int(m.group(1)) if m else 0, p.name)

    return sorted(files, key=key)


def rebuild_metadata_yaml(bag_dir: Path) -> Path:
    """Write ``metadata.yaml`` from the summaries of the (finished) files of ``bag_dir``."""
    topics: dict[str, TopicInfo] = {}
    topic_counts: Counter[str] = Counter()
    files: list[tuple[str, int, int, int]] = []
    for path in bag_files(bag_dir):
        with open(path, "rb") as fh:
            summary = make_reader(fh).get_summary()
        if summary is None or summary.statistics is None:
            raise ValueError(f"{path} has no summary; repair it first")
        stats = summary.statistics
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "") or "[]") or []
            if ch.topic not in topics:
                topics[ch.topic] = TopicInfo(ch.topic, schema.name if schema else "unknown/msg/Unknown", qos,
                                             ch.metadata.get("topic_type_hash", ""))
            topic_counts[ch.topic] += stats.channel_message_counts.get(cid, 0)
        files.append((path.name, stats.message_start_time, stats.message_end_time, stats.message_count))
    return write_metadata_yaml(bag_dir, bag_information(list(topics.values()), topic_counts, files))


def repair_bag(path: str | Path) -> list[RepairReport]:
    """Repair a bag directory (every unfinished file, in place) or a single file (to ``*.repaired.mcap``)."""
    path = Path(path)
    if path.is_file():
        return [repair_file(path)]
    if not path.is_dir():
        raise FileNotFoundError(f"no bag at {path}")
    files = bag_files(path)
    if not files:
        raise FileNotFoundError(f"{path} has no .mcap files")
    reports: list[RepairReport] = []
    for file in files:
        if is_complete(file):
            with open(file, "rb") as fh:
                stats = make_reader(fh).get_summary().statistics
            reports.append(RepairReport(source=file, output=file, recovered_messages=stats.message_count,
                                        already_complete=True))
            continue
        kept = file.with_name(file.name + TRUNCATED_SUFFIX)
        report = repair_file(file, file.with_name(file.stem + ".repaired.mcap"))
        os.replace(file, kept)
        os.replace(report.output, file)
        report.source, report.output = kept, file
        reports.append(report)
    rebuild_metadata_yaml(path)
    return reports
