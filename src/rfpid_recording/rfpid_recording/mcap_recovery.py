"""Recover an MCAP file whose writer died before writing its summary and footer (no rclpy).

A writer killed with SIGKILL (or by a power cut) leaves the header, the
metadata records and every chunk it flushed, possibly followed by half a
chunk, and no data-end record, summary or footer; readers that start from the
footer (rosbags, ``ros2 bag``) refuse such a file. :func:`recover` reads it
front to back, record by record, and writes a new, complete file with:

* the same header profile and library string;
* every schema, channel, metadata record and attachment it met;
* every message of every complete chunk (a chunk is complete when the whole
  record is present, it decompresses, and its CRC, when it has one, matches),
  and messages written outside chunks, in file order, with their log time,
  publish time and sequence.

Reading stops at the first record that is cut short or does not parse; the
rest of the file is dropped and its size reported. A file that already ends
properly is copied up to its data-end record and gets a fresh summary.

Records are framed here (opcode, length, body) so that a cut is seen exactly,
then parsed by the ``mcap`` library's own :class:`mcap.stream_reader.StreamReader`
and :func:`mcap.stream_reader.breakup_chunk`; the new file is written with
:class:`mcap.writer.Writer` (new chunks, zstd by default).
Channel and schema ids may be renumbered; topics, types and metadata are kept.
mcap-python writes a schema and channel into the first chunk that follows
their registration, so a topic that had no message in a complete chunk is
absent from the recovered file.
"""

from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Iterator

from mcap.opcode import Opcode
from mcap.records import (
                          Attachment,
                          Channel,
                          Chunk,
                          DataEnd,
                          Footer,
                          Header,
                          McapRecord,
                          Message,
                          Metadata,
                          Schema,
                          )
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import Writer

from rfpid_recording.mcap_writer import COMPRESSION_TYPES

MAGIC = b"\x89MCAP0\r\n"
_RECORD_PREFIX = struct.Struct("<BQ")  # opcode, body length
_KNOWN_OPCODES = frozenset(int(op) for op in Opcode)


class NotMcapError(ValueError):
    """The file is not MCAP (wrong magic, or no complete header record)."""


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` kept: message and complete-chunk counts, messages per topic,
    and how many trailing bytes of the broken file it had to drop (0 for a clean end)."""

    messages_saved: int
    chunks_saved: int
    topics: dict[str, int] = field(default_factory=dict)
    bytes_dropped: int = 0
    stop_reason: str = ""


def _framed_records(stream: BinaryIO, size: int) -> Iterator[tuple[int, bytes]]:
    """Yield ``(offset, whole record bytes)`` until the data runs out or a record is cut."""
    offset = stream.tell()
    while offset + _RECORD_PREFIX.size <= size:
        prefix = stream.read(_RECORD_PREFIX.size)
        _, length = _RECORD_PREFIX.unpack(prefix)
        if length > size - offset - _RECORD_PREFIX.size:
            return  # cut short: the body would run past the end of the file
        body = stream.read(length)
        yield offset, prefix + body
        offset += _RECORD_PREFIX.size + length


def _parse(record: bytes) -> McapRecord | None:
    """Parse one complete record with the mcap library (``None`` for an opcode it does not know)."""
    if record[0] not in _KNOWN_OPCODES:
        return None  # the spec says readers skip unknown records
    reader = StreamReader(io.BytesIO(record), skip_magic=True, emit_chunks=True, record_size_limit=None)
    return next(iter(reader.records))


class _Copier:
    """Re-writes the records it is given into a new file, renumbering schemas and channels."""

    def __init__(self, stream: BinaryIO, header: Header, compression: str):
        self._writer = Writer(stream, compression=COMPRESSION_TYPES[compression])
        self._writer.start(profile=header.profile, library=header.library)
        self._schema_ids: dict[int, int] = {0: 0}
        self._channels: dict[int, tuple[int, str]] = {}  # old id -> (new id, topic)
        self.topics: dict[str, int] = {}
        self.messages = 0
        self.chunks = 0

    def add(self, record: McapRecord) -> None:
        writer = self._writer
        if isinstance(record, Schema):
            if record.id not in self._schema_ids:
                self._schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
        elif isinstance(record, Channel):
            if record.id not in self._channels and record.schema_id in self._schema_ids:
                new_id = writer.register_channel(
                    record.topic, record.message_encoding, self._schema_ids[record.schema_id], record.metadata
                )
                self._channels[record.id] = (new_id, record.topic)
                self.topics.setdefault(record.topic, 0)
        elif isinstance(record, Message):
            known = self._channels.get(record.channel_id)
            if known is not None:
                writer.add_message(known[0], record.log_time, record.data, record.publish_time, record.sequence)
                self.topics[known[1]] += 1
                self.messages += 1
        elif isinstance(record, Metadata):
            writer.add_metadata(record.name, record.metadata)
        elif isinstance(record, Attachment):
            writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)

    def finish(self) -> None:
        self._writer.finish()


def recover(broken: str | Path, fixed: str | Path, *, compression: str = "zstd") -> RecoveryReport:
    """Write to ``fixed`` (must not exist) a valid MCAP file with everything recoverable from
    ``broken``, chunks compressed with ``compression`` (``zstd``, ``lz4`` or ``none``).

    Raises :class:`NotMcapError` (a ``ValueError``) if ``broken`` is not MCAP.
    """
    if compression not in COMPRESSION_TYPES:
        raise ValueError(f"compression: expected one of {sorted(COMPRESSION_TYPES)}, got {compression!r}")
    broken, fixed = Path(broken), Path(fixed)
    if fixed.exists() and broken.resolve() == fixed.resolve():
        raise ValueError(f"{fixed}: recovering a file onto itself is refused")
    with open(broken, "rb") as src:
        size = os.fstat(src.fileno()).st_size
        if src.read(len(MAGIC)) != MAGIC:
            raise NotMcapError(f"{broken}: not an MCAP file (it does not start with the MCAP magic)")
        records = _framed_records(src, size)
        first = next(records, None)
        try:
            header = _parse(first[1]) if first is not None and first[1][0] == Opcode.HEADER else None
        except Exception:
            header = None
        if not isinstance(header, Header):
            raise NotMcapError(f"{broken}: not an MCAP file (its header record is missing or cut short)")
        end = len(MAGIC) + len(first[1])  # end of the last record kept
        reason = ""
        with open(fixed, "xb") as dst:
            try:
                copier = _Copier(dst, header, compression)
                for offset, raw in records:
                    try:
                        record = _parse(raw)
                        inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else None
                    except Exception as err:  # damaged record: keep everything before it
                        reason = f"damaged record at byte {offset}: {type(err).__name__}: {err}"
                        break
                    if isinstance(record, (DataEnd, Footer)):
                        end = size  # what follows is the summary, regenerated by the writer
                        break
                    for item in [record] if inner is None else inner:
                        copier.add(item)
                    copier.chunks += inner is not None
                    end = offset + len(raw)
                copier.finish()
            except BaseException:
                dst.close()
                fixed.unlink(missing_ok=True)
                raise
    if end < size and not reason:
        reason = f"record cut short at byte {end}"
    return RecoveryReport(
        messages_saved=copier.messages,
        chunks_saved=copier.chunks,
        topics=dict(copier.topics),
        bytes_dropped=size - end,
        stop_reason=reason,
    )
