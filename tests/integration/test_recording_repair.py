"""After SIGKILL every completed chunk is recovered by ``causeway bag repair`` (count
asserted against an independent scan of the truncated file), and a full disk stops recording
cleanly without taking the recorder process down.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

# Publishes /causeway/status at 50 Hz (chunk_index = sequence number) until killed; logs
# "<seq> <CLOCK_MONOTONIC time>" per message, flushed, so the test knows what was sent when.
STATUS_STREAM = r'''
import sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from causeway_msgs.msg import Status
log = open(sys.argv[1], "w", buffering=1)
rclpy.init()
node = rclpy.create_node("status_stream")
pub = node.create_publisher(Status, "/causeway/status", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
while pub.get_subscription_count() == 0:
    time.sleep(0.05)
time.sleep(0.3)
seq = 0
while True:
    pub.publish(Status(mode="causeway", phase="APPROACH", chunk_index=seq, message="x" * 40))
    log.write(f"{seq} {time.monotonic()}\n")
    seq += 1
    time.sleep(0.02)
'''

# Publishes incompressible 64x64 rgb8 images at 50 Hz for a fixed time.
IMAGE_STREAM = r'''
import os, sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
rclpy.init()
node = rclpy.create_node("image_stream")
pub = node.create_publisher(Image, "/camera/front/image_raw", QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
while pub.get_subscription_count() == 0:
    time.sleep(0.05)
end = time.monotonic() + float(sys.argv[1])
n = 0
while time.monotonic() < end:
    pub.publish(Image(height=64, width=64, encoding="rgb8", step=192, data=os.urandom(64 * 64 * 3)))
    n += 1
    time.sleep(0.02)
print(n)
'''


def messages_in_complete_chunks(path: Path) -> tuple[int, int]:
    """Independent scan (not the repair code): walk the MCAP record stream of a truncated file,
    and for every Chunk record that is complete, decompress it and count its Message records.
    Returns (messages, chunks)."""
    import zstandard

    data = path.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n"
    pos, messages, chunks = 8, 0, 0
    while pos + 9 <= len(data):
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        body, end = pos + 9, pos + 9 + length
        if end > len(data):
            break  # the record being written at the kill
        if opcode == 0x06:  # Chunk: start, end, uncompressed size, crc, compression, records
            _start, _end, size, _crc = struct.unpack_from("<QQQI", data, body)
            (clen,) = struct.unpack_from("<I", data, body + 28)
            compression = data[body + 32: body + 32 + clen].decode()
            (rlen,) = struct.unpack_from("<Q", data, body + 32 + clen)
            records = data[body + 40 + clen: body + 40 + clen + rlen]
            raw = zstandard.ZstdDecompressor().decompress(records, max_output_size=size) if compression == "zstd" else records
            inner = 0
            while inner < len(raw):
                (ilen,) = struct.unpack_from("<Q", raw, inner + 1)
                messages += raw[inner] == 0x05
                inner += 9 + ilen
            chunks += 1
        pos = end
    return messages, chunks


def _cli(env, *args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "causeway_ros.bag_cli", *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.ros
def test_sigkill_then_repair_recovers_every_complete_chunk(ros_env, tmp_path):
    from rosbags.highlevel import AnyReader

    from causeway_ros.bag.repair import is_complete

    bag_dir = tmp_path / "run" / "bag"
    chunk_interval = 0.3
    recorder = subprocess.Popen(
        [sys.executable, "-m", "causeway_ros.recorder", "--bag-dir", str(bag_dir), "--chunk-size", "2048",
         "--max-chunk-interval", str(chunk_interval), "--topics", "/causeway/status"],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    sent_log = tmp_path / "sent.txt"
    publisher = subprocess.Popen([sys.executable, "-c", STATUS_STREAM, str(sent_log)], env=ros_env,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if sent_log.exists() and len(sent_log.read_text().splitlines()) >= 150:  # ~3 s of messages
                break
            assert publisher.poll() is None, publisher.communicate()[0]
            time.sleep(0.1)
        else:
            pytest.fail("publisher did not get going")
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=10)
        killed_at = time.monotonic()
        time.sleep(0.3)
    finally:
        publisher.kill()
        publisher.wait(timeout=10)
        if recorder.poll() is None:
            recorder.kill()
    sent = [(int(s), float(t)) for s, t in (line.split() for line in sent_log.read_text().splitlines() if " " in line)]

    (mcap_file,) = sorted(bag_dir.glob("*.mcap"))
    assert not is_complete(mcap_file), "the file was finished: the kill did not land mid-run"
    assert not (bag_dir / "metadata.yaml").exists()
    expected, chunks = messages_in_complete_chunks(mcap_file)
    assert chunks >= 3 and expected > 0

    res = _cli(ros_env, "bag", "repair", str(bag_dir), "--json")
    assert res.returncode == 0, res.stdout + res.stderr
    report = json.loads(res.stdout)
    assert report["recovered_messages"] == expected
    assert report["files"][0]["recovered_chunks"] == chunks

    with AnyReader([bag_dir]) as reader:  # the repaired bag opens (metadata.yaml rebuilt)
        seqs = [reader.deserialize(raw, c.msgtype).chunk_index for c, _t, raw in reader.messages()]
    assert len(seqs) == expected
    assert seqs == list(range(len(seqs)))  # a gap-free prefix of what was published
    # Bounded loss: everything sent more than one chunk interval (+ slack for a loaded
    # machine) before the kill was in a completed chunk.
    old_enough = [s for s, t in sent if t < killed_at - chunk_interval - 1.0]
    assert old_enough and max(old_enough) < len(seqs)


def _mount_tmpfs(path: Path, size: str) -> bool:
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    path.mkdir(parents=True, exist_ok=True)
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


@pytest.mark.ros
def test_disk_full_stops_recording_and_keeps_the_node(ros_env, tmp_path):
    from rosbags.highlevel import AnyReader

    small = tmp_path / "small_disk"
    if not _mount_tmpfs(small, "1m"):
        pytest.skip("cannot mount a 1 MiB tmpfs here (needs root and mount)")
    try:
        bag_dir = small / "bag"
        recorder = subprocess.Popen(
            [sys.executable, "-m", "causeway_ros.recorder", "--bag-dir", str(bag_dir), "--chunk-size", "65536",
             "--topics", "/camera/front/image_raw"],
            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )
        try:
            pub = subprocess.run([sys.executable, "-c", IMAGE_STREAM, "4.0"], env=ros_env,
                                 capture_output=True, text=True, timeout=60)
            assert pub.returncode == 0, pub.stdout + pub.stderr
            assert int(pub.stdout.split()[-1]) * 64 * 64 * 3 > 1.5 * 2**20  # more than the disk holds
            time.sleep(0.5)
            assert recorder.poll() is None, "the recorder died on a full disk"
        finally:
            recorder.send_signal(signal.SIGINT)
            out = recorder.communicate(timeout=20)[0]
        assert recorder.returncode == 0, out
        assert out.count("recording stopped (disk full") == 1, out
        (mcap_file,) = sorted(bag_dir.glob("*.mcap"))
        rescued = tmp_path / "rescued"
        rescued.mkdir()
        shutil.copy(mcap_file, rescued / mcap_file.name)
    finally:
        subprocess.run(["umount", str(small)], check=False)
    res = _cli(ros_env, "bag", "repair", str(rescued), "--json")
    assert res.returncode == 0, res.stdout + res.stderr
    recovered = json.loads(res.stdout)["recovered_messages"]
    assert recovered > 10
    with AnyReader([rescued]) as reader:
        assert sum(1 for _ in reader.messages()) == recovered
