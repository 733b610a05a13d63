"""Recovery of MCAP files whose writer was killed, checked with rosbags as the independent reader."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from bag_helpers import read_all
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader, AnyReaderError

from rfpid_recording.mcap_recovery import NotMcapError, recover
from rfpid_recording.mcap_writer import TRANSIENT_LOCAL_QOS_YAML, Rosbag2McapWriter

import rclpy  # noqa: E402,F401 - a runtime dependency: no skip
from builtin_interfaces.msg import Time  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

SRC = Path(__file__).resolve().parents[1] / "src" / "rfpid_recording"
STEP_NS = 10_000_000
METADATA = {"seed": "7", "code_version": "test"}

# Child: a recorder that writes /clock and /gains every 10 ms of sim time, as fast as it
# can, flushing every 0.1 s of log time (never by wall time), and reports each flush.
CHILD = r"""
import sys, time
from rclpy.serialization import serialize_message
from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray
from rfpid_recording.mcap_writer import Rosbag2McapWriter, TRANSIENT_LOCAL_QOS_YAML

writer = Rosbag2McapWriter(sys.argv[1], metadata={"seed": "7", "code_version": "test"},
                           chunk_size=2**30, flush_interval_s=0.1, flush_wall_interval_s=3600.0)
writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", TRANSIENT_LOCAL_QOS_YAML)
writer.add_topic("/gains", "std_msgs/msg/Float64MultiArray")
flushed = 0
for k in range(10**6):
    t = k * 10_000_000
    writer.write("/clock", serialize_message(Clock(clock=Time(sec=t // 10**9, nanosec=t % 10**9))), t)
    writer.write("/gains", serialize_message(Float64MultiArray(data=[float(k), -float(k)])), t)
    if writer.messages_flushed != flushed:
        flushed = writer.messages_flushed
        print(f"flushed {flushed}", flush=True)
    time.sleep(0.0005)
"""



DATA_END_OPCODE = 0x0F


def whole_records(data: bytes) -> list[tuple[int, int]]:
    """``(opcode, end offset)`` of each whole record after the leading magic, framed as the MCAP
    spec frames them (opcode u8, body length u64 little-endian, body), up to the first record
    the data cuts short."""
    out, offset = [], 8
    while offset + 9 <= len(data):
        end = offset + 9 + int.from_bytes(data[offset + 1:offset + 9], "little")
        if end > len(data):
            break
        out.append((data[offset], end))
        offset = end
    return out


def expected_bytes_dropped(data: bytes) -> int:
    """What recovery must drop: nothing once the data-end record is whole (the summary after it is
    regenerated), else everything after the last whole record."""
    records = whole_records(data)
    if any(op == DATA_END_OPCODE for op, _ in records):
        return 0
    return len(data) - records[-1][1]


def read_raw(path: Path) -> list[tuple[str, int, bytes]]:
    with AnyReader([path]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def test_recovers_every_flushed_message_after_sigkill(tmp_path):
    broken, fixed = tmp_path / "killed.mcap", tmp_path / "fixed.mcap"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]))
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(broken)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    flushes: list[int] = []
    try:
        while len(flushes) < 3:
            line = child.stdout.readline()
            assert line, f"child died: {child.stderr.read()}"
            flushes.append(int(line.split()[1]))
        child.send_signal(signal.SIGKILL)
        rest, _ = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == -signal.SIGKILL
    flushes += [int(line.split()[1]) for line in rest.splitlines()]
    # log-time flushes: the first after 21 messages, then every 20 (2 topics x 10 steps)
    assert flushes == [21 + 20 * i for i in range(len(flushes))]

    with pytest.raises(AnyReaderError):
        with AnyReader([broken]):
            pass

    report = recover(broken, fixed)
    # the child may have been killed between a flush and its report of it
    assert report.messages_saved in (flushes[-1], flushes[-1] + 20)
    assert report.chunks_saved == (report.messages_saved - 1) // 20
    # Whatever follows the last whole record (a chunk cut mid-write) is dropped, and said so.
    assert report.bytes_dropped == expected_bytes_dropped(broken.read_bytes())
    assert (report.stop_reason == "") == (report.bytes_dropped == 0)
    steps = (report.messages_saved + 1) // 2
    assert report.topics == {"/clock": steps, "/gains": report.messages_saved - steps}

    messages = read_all(fixed)
    assert [t for t, _ in messages["/clock"]] == [k * STEP_NS for k in range(steps)]
    assert [(m.clock.sec, m.clock.nanosec) for _, m in messages["/clock"]] == [
        divmod(k * STEP_NS, 10**9) for k in range(steps)
    ]
    assert [list(m.data) for _, m in messages["/gains"]] == [[float(k), -float(k)] for k in range(steps - 1)]
    with open(fixed, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        names = [r.name for r in reader.iter_metadata()]
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
    assert names == ["rosbag2", "rfpid"]
    assert channels["/clock"].metadata["offered_qos_profiles"] == TRANSIENT_LOCAL_QOS_YAML
    assert channels["/clock"].metadata["topic_type_hash"].startswith("RIHS01_")


def write_reference(path: Path, steps: int = 60) -> None:
    """A complete file flushed every 10 steps (one topic, one message per 10 ms)."""
    with Rosbag2McapWriter(path, metadata=METADATA, chunk_size=2**30, flush_interval_s=0.095,
                           flush_wall_interval_s=3600.0) as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", TRANSIENT_LOCAL_QOS_YAML)
        for k in range(steps):
            t = k * STEP_NS
            writer.write("/clock", serialize_message(Clock(clock=Time(sec=t // 10**9, nanosec=t % 10**9))), t)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "ref.mcap"
    write_reference(path)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    ends = [(c.chunk_start_offset + c.chunk_length, c.message_end_time) for c in summary.chunk_indexes]
    return path.read_bytes(), ends, summary.statistics.message_count


def test_clean_file_recovers_unchanged(tmp_path, reference):
    data, ends, total = reference
    (tmp_path / "in.mcap").write_bytes(data)
    report = recover(tmp_path / "in.mcap", tmp_path / "out.mcap")
    assert (report.messages_saved, report.chunks_saved, report.bytes_dropped) == (total, len(ends), 0)
    assert read_raw(tmp_path / "out.mcap") == read_raw(tmp_path / "in.mcap")
    with open(tmp_path / "in.mcap", "rb") as a, open(tmp_path / "out.mcap", "rb") as b:
        ra, rb = make_reader(a), make_reader(b)
        assert [(m.name, m.metadata) for m in ra.iter_metadata()] == [(m.name, m.metadata) for m in rb.iter_metadata()]
        ca, cb = ra.get_summary(), rb.get_summary()
    assert [(c.topic, c.metadata) for c in ca.channels.values()] == [(c.topic, c.metadata) for c in cb.channels.values()]
    assert [(s.name, s.encoding, s.data) for s in ca.schemas.values()] == [
        (s.name, s.encoding, s.data) for s in cb.schemas.values()
    ]


@settings(max_examples=30, deadline=None)
@given(cut_fraction=st.floats(min_value=0.0, max_value=1.0))
def test_truncated_file_keeps_exactly_the_complete_chunks(reference, cut_fraction):
    data, ends, total = reference
    header_end = 8 + 9 + int.from_bytes(data[9:17], "little")
    cut = header_end + round(cut_fraction * (len(data) - header_end))
    complete = [end_time for end, end_time in ends if end <= cut]
    expected = 0 if not complete else complete[-1] // STEP_NS + 1  # messages are 10 ms apart
    with tempfile.TemporaryDirectory() as tmp:
        broken, fixed = Path(tmp) / "cut.mcap", Path(tmp) / "fixed.mcap"
        broken.write_bytes(data[:cut])
        report = recover(broken, fixed)
        assert report.messages_saved == expected
        assert report.chunks_saved == len(complete)
        with AnyReader([fixed]) as reader:
            assert reader.message_count == expected
            assert [t for _, t, _ in reader.messages()] == [k * STEP_NS for k in range(expected)]
    assert report.bytes_dropped == expected_bytes_dropped(data[:cut])
    assert report.bytes_dropped <= len(data) - header_end


def test_bytes_dropped_is_what_follows_the_last_complete_record(tmp_path, reference):
    """A cut inside chunk 2 keeps chunk 1 and its message indexes, which end where chunk 2 starts
    (offsets from the reference file's own chunk index): the rest of the cut file is dropped."""
    data, ends, _ = reference
    with open(tmp_path / "index.mcap", "wb") as f:
        f.write(data)
    with open(tmp_path / "index.mcap", "rb") as f:
        chunk_starts = [c.chunk_start_offset for c in make_reader(f).get_summary().chunk_indexes]
    assert [end for op, end in whole_records(data) if op == 0x06] == [end for end, _ in ends]  # the framing above
    cut = chunk_starts[1] + 100
    assert cut < ends[1][0]
    (tmp_path / "cut.mcap").write_bytes(data[:cut])
    report = recover(tmp_path / "cut.mcap", tmp_path / "out.mcap")
    assert report.chunks_saved == 1
    assert report.bytes_dropped == cut - chunk_starts[1] == 100
    assert report.stop_reason == f"record cut short at byte {chunk_starts[1]}"


def test_damaged_chunk_stops_recovery_before_it(tmp_path, reference):
    data, ends, _ = reference
    damaged = bytearray(data)
    damaged[ends[1][0] - 5] ^= 0xFF  # inside the compressed data, the last field of the chunk record
    (tmp_path / "bad.mcap").write_bytes(bytes(damaged))
    report = recover(tmp_path / "bad.mcap", tmp_path / "out.mcap")
    assert report.messages_saved == ends[0][1] // STEP_NS + 1
    assert report.chunks_saved == 1
    assert "damaged" in report.stop_reason
    assert read_all(tmp_path / "out.mcap")["/clock"][-1][0] == ends[0][1]


@pytest.mark.parametrize(
    "content",
    [b"", b"hello, this is a CSV file\n1,2,3\n", b"\x89MCAP0\r\n", b"\x89MCAP0\r\n\x01\x40\x00\x00\x00\x00\x00\x00\x00ros"],
    ids=["empty", "text", "magic-only", "truncated-header"],
)
def test_not_mcap_raises_a_clear_value_error(tmp_path, content):
    path = tmp_path / "input.mcap"
    path.write_bytes(content)
    with pytest.raises(NotMcapError, match=r"input\.mcap.*not an MCAP file") as info:
        recover(path, tmp_path / "out.mcap")
    assert isinstance(info.value, ValueError)
    assert not (tmp_path / "out.mcap").exists()


def test_refuses_to_overwrite(tmp_path, reference):
    data, _, _ = reference
    (tmp_path / "in.mcap").write_bytes(data)
    (tmp_path / "out.mcap").write_bytes(b"keep me")
    with pytest.raises(FileExistsError):
        recover(tmp_path / "in.mcap", tmp_path / "out.mcap")
    assert (tmp_path / "out.mcap").read_bytes() == b"keep me"
    with pytest.raises(ValueError, match="itself"):
        recover(tmp_path / "in.mcap", tmp_path / "in.mcap")
