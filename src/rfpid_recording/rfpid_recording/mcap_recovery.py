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

A record that does not parse, or a chunk that does not decompress or fails its
CRC, is skipped and reading goes on at the next valid chunk, found by scanning
forward byte by byte for opcode 0x06 with a length that fits the file and
contents that decompress and match their CRC (the damaged record's own length
may be what was damaged, so it is not trusted; the damaged chunk's message
indexes are skipped with it), or at a data-end record that the summary and
footer after it confirm. Nothing else is trusted after damage: a record found
by scanning could be garbage that happens to parse. Every skipped region is
reported (offset, length, why); a record cut short by the end of the file,
with no valid chunk after it, ends the reading and what follows is dropped. A
file that already ends properly is copied up to its data-end record and gets
a fresh summary. The messages of an intact chunk whose channel was defined
only in a damaged chunk are kept when the file's summary (present when the
writer finished) defines that channel, else dropped and counted.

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
import mmap
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from mcap.data_stream import RecordBuilder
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
_CHUNK_HEAD = struct.Struct("<QQQII")  # start time, end time, uncompressed size, uncompressed CRC, compression length
_MAX_UNCOMPRESSED = 1 << 32           # a chunk claiming more is not one (mcap writers chunk by MBs)
_ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"


class NotMcapError(ValueError):
    """The file is not MCAP (wrong magic, or no complete header record)."""


@dataclass(frozen=True)
class DamagedRegion:
    """Bytes ``[offset, offset + length)`` of the broken file skipped as damaged, and why."""

    offset: int
    length: int
    reason: str


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` kept: message and complete-chunk counts, messages per topic, how
    many bytes of the broken file it could not use (``bytes_dropped``: the damaged regions it
    skipped, ``damaged``, plus a trailing record cut short, ``stop_reason``; 0 for a clean file),
    and messages of intact chunks dropped because no readable record defined their channel."""

    messages_saved: int
    chunks_saved: int
    topics: dict[str, int] = field(default_factory=dict)
    bytes_dropped: int = 0
    stop_reason: str = ""
    damaged: tuple[DamagedRegion, ...] = ()
    messages_without_channel: int = 0


def _frame(data, offset: int) -> bytes | None:
    """The whole record at ``offset`` (opcode, length, body), or None if the file ends first."""
    if offset + _RECORD_PREFIX.size > len(data):
        return None
    _, length = _RECORD_PREFIX.unpack_from(data, offset)
    if length > len(data) - offset - _RECORD_PREFIX.size:
        return None  # cut short: the body would run past the end of the file
    return data[offset:offset + _RECORD_PREFIX.size + length]


def _plausible_chunk(data, offset: int) -> bool:
    """Cheap checks on a candidate chunk record at ``offset`` before it is decompressed."""
    end = len(data)
    if offset + _RECORD_PREFIX.size + _CHUNK_HEAD.size > end:
        return False
    _, length = _RECORD_PREFIX.unpack_from(data, offset)
    body = offset + _RECORD_PREFIX.size
    if length > end - body or length < _CHUNK_HEAD.size + 8:
        return False
    start_time, end_time, size, _, name_length = _CHUNK_HEAD.unpack_from(data, body)
    if start_time > end_time or size > _MAX_UNCOMPRESSED or name_length > 16:
        return False
    at = body + _CHUNK_HEAD.size
    name = bytes(data[at:at + name_length])
    if name not in (b"", b"zstd", b"lz4") or at + name_length + 8 > body + length:
        return False
    (records_length,) = struct.unpack_from("<Q", data, at + name_length)
    if records_length != length - _CHUNK_HEAD.size - name_length - 8:
        return False
    records = at + name_length + 8
    return name != b"zstd" or bytes(data[records:records + 4]) == _ZSTD_MAGIC


def _read(record: bytes) -> tuple[McapRecord | None, list[McapRecord] | None]:
    """Parse one whole record; a chunk's records are returned too, after its CRC check.
    Raises on anything damaged."""
    parsed = _parse(record)
    if parsed is None:
        return None, None
    # Written back, a record must give its own bytes: a damaged length (the record would swallow
    # the ones after it) or opcode (a chunk read as another record) shows here.
    builder = RecordBuilder()
    parsed.write(builder)
    rebuilt = builder.end()
    no_crc = isinstance(parsed, Attachment) and record[-4:] == bytes(4)  # CRC 0: "not computed"
    if rebuilt != record and not (no_crc and rebuilt[:-4] == record[:-4]):
        raise ValueError(f"{type(parsed).__name__.lower()} record does not match its own fields")
    return parsed, breakup_chunk(parsed, validate_crc=True) if isinstance(parsed, Chunk) else None


def _valid_at(data, offset: int) -> bool:
    """A whole record at ``offset`` that parses (a chunk: decompresses and matches its CRC)."""
    record = _frame(data, offset)
    if record is None or record[0] == Opcode.HEADER or record[0] not in _KNOWN_OPCODES:
        return False  # (a private record, 0x80-0xFF, is no landmark either)
    if record[0] == Opcode.CHUNK and not _plausible_chunk(data, offset):
        return False
    try:
        _read(record)
    except Exception:
        return False
    return True


def _data_end_at(data, offset: int) -> bool:
    """A data-end record at ``offset`` that the rest of the file confirms: body of exactly 4
    bytes, then whole records up to a footer that ends the file, followed by the magic (small
    integers like ``0f 04 00 ...`` are common in message indexes; this shape is not)."""
    size = len(data)
    if offset + _RECORD_PREFIX.size + 4 > size or _RECORD_PREFIX.unpack_from(data, offset) != (Opcode.DATA_END, 4):
        return False
    at = offset + _RECORD_PREFIX.size + 4
    while True:
        record = _frame(data, at)
        if record is None or record[0] not in _KNOWN_OPCODES or record[0] in (Opcode.HEADER, Opcode.CHUNK):
            return False
        at += len(record)
        if record[0] == Opcode.FOOTER:
            return at + len(MAGIC) == size and bytes(data[at:]) == MAGIC


def _next_valid(data, start: int) -> int | None:
    """Offset of the first chunk (decompresses, matches its CRC) or confirmed data-end record at or
    after ``start``: the way back into the file after a damaged region. Only these two are
    trusted: any other record found by scanning could be garbage that happens to parse."""
    found = None
    stop = len(data)
    for opcode, valid in ((Opcode.CHUNK, lambda at: _plausible_chunk(data, at) and _valid_at(data, at)),
                          (Opcode.DATA_END, lambda at: _data_end_at(data, at))):  # data end before the next chunk
        at = data.find(bytes([opcode]), start, stop)
        while at != -1:
            if valid(at):
                found = stop = at
                break
            at = data.find(bytes([opcode]), at + 1, stop)
    return found


def _summary_definitions(data) -> tuple[dict[int, Schema], dict[int, Channel]]:
    """Schemas and channels of the file's summary section, when its footer is intact."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    footer_at = len(data) - len(MAGIC) - _RECORD_PREFIX.size - 20
    try:
        if footer_at < len(MAGIC) or bytes(data[-len(MAGIC):]) != MAGIC or data[footer_at] != Opcode.FOOTER:
            return schemas, channels
        footer = _parse(_frame(data, footer_at))
        offset = footer.summary_start
        while 0 < offset < footer_at:
            record = _frame(data, offset)
            if record is None:
                break
            parsed = _parse(record)
            if isinstance(parsed, Schema):
                schemas[parsed.id] = parsed
            elif isinstance(parsed, Channel):
                channels[parsed.id] = parsed
            offset += len(record)
    except Exception:  # a damaged summary helps with nothing
        pass
    return schemas, channels


def _parse(record: bytes) -> McapRecord | None:
    """Parse one complete record with the mcap library (``None`` for a private record, opcode
    0x80-0xFF, which readers skip; ValueError for an opcode MCAP does not define: damage)."""
    if record[0] >= 0x80:
        return None
    if record[0] not in _KNOWN_OPCODES:
        raise ValueError(f"opcode 0x{record[0]:02x} is not an MCAP record")
    reader = StreamReader(io.BytesIO(record), skip_magic=True, emit_chunks=True, record_size_limit=None)
    return next(iter(reader.records))


class _Copier:
    """Re-writes the records it is given into a new file, renumbering schemas and channels."""

    def __init__(self, stream: BinaryIO, header: Header, compression: str,
                 fallback: tuple[dict[int, Schema], dict[int, Channel]] = ({}, {})):
        self._writer = Writer(stream, compression=COMPRESSION_TYPES[compression])
        self._writer.start(profile=header.profile, library=header.library)
        self._schema_ids: dict[int, int] = {0: 0}
        self._channels: dict[int, tuple[int, str]] = {}  # old id -> (new id, topic)
        self._fallback_schemas, self._fallback_channels = fallback  # from the summary, for lost definitions
        self.topics: dict[str, int] = {}
        self.messages = 0
        self.chunks = 0
        self.without_channel = 0

    def add(self, record: McapRecord, from_chunk: bool = False) -> None:
        """Copy ``record``; a message of a CRC-checked chunk (``from_chunk``) whose channel was
        defined only in a damaged chunk takes its definition from the summary."""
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
            if known is None and from_chunk and record.channel_id in self._fallback_channels:
                channel = self._fallback_channels[record.channel_id]
                if channel.schema_id in self._fallback_schemas:
                    self.add(self._fallback_schemas[channel.schema_id])
                self.add(channel)
                known = self._channels.get(record.channel_id)
            if known is not None:
                writer.add_message(known[0], record.log_time, record.data, record.publish_time, record.sequence)
                self.topics[known[1]] += 1
                self.messages += 1
            else:
                self.without_channel += 1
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
    with open(fixed, "xb") as dst:
        try:
            return _recover_into(broken, dst, compression)
        except BaseException:
            dst.close()
            fixed.unlink(missing_ok=True)
            raise


class _Discard:
    """A binary stream that keeps nothing but its length (what :func:`intact` recovers into)."""

    def __init__(self):
        self._length = 0

    def write(self, data) -> int:
        self._length += len(data)
        return len(data)

    def tell(self) -> int:
        return self._length

    def flush(self) -> None:
        pass


def intact(broken: str | Path) -> RecoveryReport:
    """What :func:`recover` would save from ``broken``, without writing anything (e.g. on a full disk)."""
    return _recover_into(Path(broken), _Discard(), "none")


def _recover_into(broken: Path, dst, compression: str) -> RecoveryReport:
    with open(broken, "rb") as src:
        size = os.fstat(src.fileno()).st_size
        if src.read(len(MAGIC)) != MAGIC:
            raise NotMcapError(f"{broken}: not an MCAP file (it does not start with the MCAP magic)")
        with mmap.mmap(src.fileno(), 0, access=mmap.ACCESS_READ) as data:
            first = _frame(data, len(MAGIC))
            try:
                header = _parse(first) if first is not None and first[0] == Opcode.HEADER else None
            except Exception:
                header = None
            if not isinstance(header, Header):
                raise NotMcapError(f"{broken}: not an MCAP file (its header record is missing or cut short)")
            copier = _Copier(dst, header, compression, _summary_definitions(data))
            damaged, end, reason = _copy_records(data, len(MAGIC) + len(first), copier)
            copier.finish()
    if end < size and not reason:
        reason = f"record cut short at byte {end}"
    return RecoveryReport(
        messages_saved=copier.messages,
        chunks_saved=copier.chunks,
        topics=dict(copier.topics),
        bytes_dropped=size - end + sum(region.length for region in damaged),
        stop_reason=reason,
        damaged=tuple(damaged),
        messages_without_channel=copier.without_channel,
    )


def _copy_records(data, offset: int, copier: _Copier) -> tuple[list[DamagedRegion], int, str]:
    """Copy every usable record from ``offset`` on; returns the damaged regions skipped, where the
    usable data ends (the file's size after a data-end record), and why it ends there ("" if clean)."""
    size = len(data)
    damaged: list[DamagedRegion] = []
    while offset < size:
        record = _frame(data, offset)
        why = "its length runs past the end of the file"
        if record is not None:
            try:
                parsed, inner = _read(record)
                why = ""
            except Exception as err:
                why = f"{type(err).__name__}: {err}".splitlines()[0][:200]
            following = offset + len(record)
            if not why and parsed is None and following < size and not (
                    _valid_at(data, following) or _data_end_at(data, following)):
                # A private record (0x80-0xFF, which readers skip) that ends where no record starts
                # is most likely a damaged opcode whose length would swallow the chunks after it.
                why = "a private record that does not end where a record starts"
        if why:
            # Its length may be what was damaged: go on at the next chunk that is whole and checks
            # out (the damaged chunk's message indexes, which follow it, are skipped with it).
            resume = _next_valid(data, offset + 1)
            if resume is None:
                return damaged, offset, "" if record is None else f"damaged record at byte {offset}: {why}"
            damaged.append(DamagedRegion(offset, resume - offset, f"record at byte {offset}: {why}"))
            offset = resume
            continue
        if isinstance(parsed, (DataEnd, Footer)):
            return damaged, size, ""  # what follows is the summary, regenerated by the writer
        if isinstance(parsed, Message) and copier.chunks:
            # A chunking writer puts every message in a chunk; one out here (its data is "the rest of
            # the record", so any bytes parse as one) is most likely a chunk whose opcode was damaged.
            damaged.append(DamagedRegion(offset, len(record), f"record at byte {offset}: a message record outside "
                                                              f"the chunks of a chunked file"))
            offset += len(record)
            continue
        for item in [parsed] if inner is None else inner:
            copier.add(item, from_chunk=inner is not None)
        copier.chunks += inner is not None
        offset += len(record)
    return damaged, offset, ""
