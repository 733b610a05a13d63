"""Recovery of MCAP files whose writer was killed, checked with rosbags as the independent reader."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import rclpy  # noqa: E402,F401 - a runtime dependency: no skip
from bag_helpers import read_all
from builtin_interfaces.msg import Time  # noqa: E402
from hypothesis import example, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from rclpy.serialization import serialize_message  # noqa: E402
from repo_paths import SRC
from rosbags.highlevel import AnyReader, AnyReaderError
from rosgraph_msgs.msg import Clock  # noqa: E402

from rfpid_recording.mcap_recovery import NotMcapError, intact, recover
from rfpid_recording.mcap_writer import TRANSIENT_LOCAL_QOS_YAML, Rosbag2McapWriter

RECORDING_SRC = SRC / "rfpid_recording"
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


@pytest.mark.process
def test_recovers_every_flushed_message_after_sigkill(tmp_path):
    broken, fixed = tmp_path / "killed.mcap", tmp_path / "fixed.mcap"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(RECORDING_SRC), os.environ.get("PYTHONPATH", "")]))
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
    assert [(c.topic, c.metadata) for c in ca.channels.values()] == [
        (c.topic, c.metadata) for c in cb.channels.values()
    ]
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
        # intact() (a recorder's full disk) says the same without writing a file
        scanned = intact(broken)
        assert (scanned.messages_saved, scanned.chunks_saved, scanned.bytes_dropped, scanned.topics) == (
            expected, len(complete), report.bytes_dropped, report.topics)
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


def _chunks(path: Path) -> list[tuple[int, int, list[int]]]:
    """(start offset, end offset, message log times) of every chunk, from the file's own index."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    return [(c.chunk_start_offset, c.chunk_start_offset + c.chunk_length,
             [t for t in times if c.message_start_time <= t <= c.message_end_time]) for c in summary.chunk_indexes]


def _damage(data: bytes, start: int, end: int, kind: str) -> bytes:
    """``data`` with the chunk record at [start, end) damaged: a byte of its compressed records
    flipped (the length still frames it), its length field (the framing after it is lost), its
    opcode, or its whole header zeroed."""
    out = bytearray(data)
    if kind == "body":
        out[end - 5] ^= 0xFF
    elif kind == "length":
        out[start + 1:start + 9] = (0x7FFF_FFFF_FFFF_0000 + 12345).to_bytes(8, "little")
    elif kind == "short-length":
        out[start + 1:start + 9] = (end - start - 9 - 50).to_bytes(8, "little")  # ends inside the chunk
    elif kind == "opcode":
        out[start] = 0x42
    elif kind == "header":
        out[start:start + 60] = bytes(60)
    return bytes(out)


@pytest.fixture(scope="module")
def ten_chunks(tmp_path_factory):
    """A finished file of 10 chunks (100 messages, one topic), its bytes and its chunk table."""
    path = tmp_path_factory.mktemp("ten") / "ten.mcap"
    write_reference(path, steps=100)
    chunks = _chunks(path)
    assert len(chunks) == 10
    return path.read_bytes(), chunks


@pytest.mark.parametrize("kind", ["body", "length", "short-length", "opcode", "header"])
def test_a_damaged_chunk_is_skipped_and_every_intact_chunk_after_it_kept(tmp_path, ten_chunks, kind):
    """`rfpid recover` stopped at the first bad chunk, losing the intact chunks after it."""
    data, chunks = ten_chunks
    start, end, lost = chunks[4]
    (tmp_path / "bad.mcap").write_bytes(_damage(data, start, end, kind))
    report = recover(tmp_path / "bad.mcap", tmp_path / "out.mcap")
    kept = [t for i, (_, _, times) in enumerate(chunks) if i != 4 for t in times]
    assert report.chunks_saved == 9 and report.messages_saved == len(kept) == 100 - len(lost)
    assert [r.offset for r in report.damaged] == [start]
    assert report.damaged[0].length >= end - start and report.bytes_dropped == sum(r.length for r in report.damaged)
    assert report.stop_reason == ""
    # the independent reader sees every message of the nine intact chunks, bytes unchanged
    with AnyReader([tmp_path / "out.mcap"]) as reader:
        got = [(t, bytes(raw)) for _, t, raw in reader.messages()]
    assert [t for t, _ in got] == kept
    (tmp_path / "good.mcap").write_bytes(data)
    expected = {t: raw for _, t, raw in read_raw(tmp_path / "good.mcap")}
    assert all(raw == expected[t] for t, raw in got)


def test_two_damaged_chunks_and_a_cut_end(tmp_path, ten_chunks):
    data, chunks = ten_chunks
    damaged = _damage(_damage(data, *chunks[2][:2], "length"), *chunks[6][:2], "body")
    cut = chunks[8][0] + 40                      # killed while writing chunk 8
    (tmp_path / "bad.mcap").write_bytes(damaged[:cut])
    report = recover(tmp_path / "bad.mcap", tmp_path / "out.mcap")
    kept = [t for i in (0, 1, 3, 4, 5, 7) for t in chunks[i][2]]
    assert report.chunks_saved == 6 and report.messages_saved == len(kept)
    assert [r.offset for r in report.damaged] == [chunks[2][0], chunks[6][0]]
    assert report.stop_reason == f"record cut short at byte {chunks[8][0]}"
    assert report.bytes_dropped == sum(r.length for r in report.damaged) + 40
    with AnyReader([tmp_path / "out.mcap"]) as reader:
        assert [t for _, t, _ in reader.messages()] == kept


def test_channel_defined_in_a_damaged_first_chunk_comes_from_the_summary(tmp_path, ten_chunks):
    """The writer defines a topic in the chunk of its first message: with that chunk damaged, a
    finished file's summary still names it; a killed writer's file has none, so its messages are
    dropped and counted."""
    data, chunks = ten_chunks
    damaged = _damage(data, *chunks[0][:2], "body")
    (tmp_path / "finished.mcap").write_bytes(damaged)
    report = recover(tmp_path / "finished.mcap", tmp_path / "out.mcap")
    kept = [t for _, _, times in chunks[1:] for t in times]
    assert report.messages_saved == len(kept) and report.messages_without_channel == 0
    assert read_all(tmp_path / "out.mcap")["/clock"][0][0] == kept[0]
    (tmp_path / "killed.mcap").write_bytes(damaged[:chunks[-1][1]])  # no summary, no footer
    report = recover(tmp_path / "killed.mcap", tmp_path / "out2.mcap")
    assert report.messages_saved == 0 and report.messages_without_channel == len(kept)


def test_recover_command_names_each_skipped_region(tmp_path, ten_chunks, capsys):
    from rfpid_bringup import cli_bags

    data, chunks = ten_chunks
    start, end, _ = chunks[4]
    (tmp_path / "bad.mcap").write_bytes(_damage(data, start, end, "length")[:chunks[9][0] + 7])
    assert cli_bags.main(["recover", str(tmp_path / "bad.mcap"), str(tmp_path / "out.mcap")]) == 0
    lines = capsys.readouterr().out.splitlines()
    kept = sum(len(times) for i, (_, _, times) in enumerate(chunks) if i not in (4, 9))
    assert lines[0] == f"saved {kept} messages in 8 chunks from {tmp_path / 'bad.mcap'} into {tmp_path / 'out.mcap'}"
    assert any(line.startswith(f"skipped {chunks[5][0] - start} damaged bytes at byte {start} "
                               f"(record at byte {start}: ")
               for line in lines), lines
    assert lines[-1] == f"dropped the last 7 bytes (record cut short at byte {chunks[9][0]})"


@settings(max_examples=40, deadline=None, derandomize=True)
@given(chunk=st.integers(0, 9), at=st.floats(0.0, 1.0), run=st.integers(1, 64), seed=st.integers(0, 2**32 - 1))
@example(chunk=0, at=0.0, run=3, seed=55)  # found in CI: the chunk's opcode became private (0x85) and its
# length (0x140b) swallowed the next five chunks; a private record must end where a record starts
def test_random_damage_loses_only_the_chunks_it_touches(ten_chunks, chunk, at, run, seed):
    import random

    data, chunks = ten_chunks
    start, end, _ = chunks[chunk]
    first = start + int(at * (end - start - 1))
    last = min(first + run, len(data) - 1)
    noise = random.Random(seed).randbytes(last - first)
    damaged = data[:first] + bytes(a ^ (b | 1) for a, b in zip(data[first:last], noise)) + data[last:]
    touched = {i for i, (s, e, _) in enumerate(chunks) if s < last and first < e}
    with tempfile.TemporaryDirectory() as tmp:
        broken, fixed = Path(tmp) / "bad.mcap", Path(tmp) / "fixed.mcap"
        broken.write_bytes(damaged)
        report = recover(broken, fixed)
        with AnyReader([fixed]) as reader:
            times = {t for _, t, _ in reader.messages()}
    intact = {t for i, (_, _, ts) in enumerate(chunks) if i not in touched for t in ts}
    assert intact <= times                                  # every untouched chunk is there
    assert times <= {t for _, _, ts in chunks for t in ts}  # and nothing made up
    assert report.chunks_saved >= 10 - len(touched)


@pytest.mark.parametrize(
    "content",
    [b"", b"hello, this is a CSV file\n1,2,3\n", b"\x89MCAP0\r\n",
     b"\x89MCAP0\r\n\x01\x40\x00\x00\x00\x00\x00\x00\x00ros"],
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
