"""Reading a recorded run: messages in log-time order and the file's summary (no rclpy).

Works on our files (:mod:`rfpid_recording.mcap_writer`) and on any rosbag2 MCAP
file (profile ``ros2``, schemas ``ros2msg``, messages ``cdr``): it relies on the
MCAP summary section (chunk indexes, statistics, metadata index) that both
write. Messages come out as raw CDR, exactly the bytes that were recorded.

Every problem with the file is a :class:`BagError` (a ``ValueError``) whose
message is one line naming the file and what is wrong: missing, not MCAP
(:class:`BagNotMcapError`, also an :class:`~rfpid_recording.mcap_recovery.NotMcapError`),
cut short (:class:`TruncatedBagError`, e.g. a recorder killed with SIGKILL:
``rfpid recover`` rebuilds it) or damaged inside. The checks on header and
footer are made when :func:`read_messages` or :func:`open_summary` is called,
not on the first message; a chunk that is damaged inside is found when it is read.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

from mcap.reader import make_reader

from rfpid_recording.mcap_recovery import MAGIC, NotMcapError

_FOOTER_RECORD_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary start, summary offset start, crc


class BagError(ValueError):
    """A recorded file cannot be read; ``str(err)`` is one line naming the file."""


class BagNotMcapError(BagError, NotMcapError):
    """The file is not MCAP."""


class TruncatedBagError(BagError):
    """The file ends before its footer (its writer died): recover it with ``rfpid recover``."""


@dataclass(frozen=True)
class TopicSummary:
    """One recorded topic: type ``pkg/msg/Type``, message count, rosbag2 channel metadata."""

    name: str
    type_name: str
    message_count: int
    offered_qos_profiles: str = ""  # YAML list, as in the channel metadata ('' if absent)
    type_hash: str = ""  # RIHS01_... ('' if absent)


@dataclass(frozen=True)
class BagSummary:
    """What a file holds. ``metadata`` maps each metadata record name to its key/values
    (the last record of a name wins, as rosbag2 reads its ``rosbag2`` record)."""

    path: Path
    profile: str
    topics: dict[str, TopicSummary]
    message_count: int
    start_ns: int  # log time of the first message (0 when there is none)
    end_ns: int  # log time of the last message
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns


def check_mcap_file(path: Path) -> None:
    """Raise a BagError unless ``path`` starts and ends with the MCAP magic."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
            f.seek(max(0, size - len(MAGIC)))
            tail = f.read(len(MAGIC))
    except FileNotFoundError:
        raise BagError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise BagError(f"{path}: is a directory, not an MCAP file") from None
    except OSError as err:
        raise BagError(f"{path}: cannot read ({err.strerror})") from None
    if head != MAGIC:
        raise BagNotMcapError(f"{path}: not an MCAP file (it does not start with the MCAP magic)")
    if size < 2 * len(MAGIC) + _FOOTER_RECORD_SIZE or tail != MAGIC:
        raise TruncatedBagError(
            f"{path}: truncated MCAP file (no footer: its writer did not finish); "
            f"rebuild it with 'rfpid recover {path} FIXED.mcap'"
        )


def _damaged(path: Path, err: Exception) -> BagError:
    text = str(err).splitlines()[0] if str(err) else ""
    return BagError(f"{path}: damaged MCAP file ({type(err).__name__}{': ' + text if text else ''})")


def _schema_name(schema) -> str:
    return schema.name if schema is not None else ""


def read_messages(
    path: str | os.PathLike, topics: Iterable[str] | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
    """``(topic, type_name, log_time_ns, cdr_bytes)`` of every message, in log-time order
    (file order among equal log times), optionally only of ``topics``.

    The file is checked before this returns (BagError); a damaged chunk met
    while iterating raises BagError too.
    """
    path = Path(path)
    check_mcap_file(path)
    wanted = None if topics is None else list(topics)
    stream = open(path, "rb")
    try:
        reader = make_reader(stream)
        reader.get_summary()  # parse the footer and summary now, so errors surface here
    except Exception as err:
        stream.close()
        raise _damaged(path, err) from None
    return _iterate(path, stream, reader, wanted)


def _iterate(path, stream, reader, topics) -> Iterator[tuple[str, str, int, bytes]]:
    with stream:
        messages = reader.iter_messages(topics=topics, log_time_order=True)
        while True:
            try:
                schema, channel, message = next(messages)
            except StopIteration:
                return
            except Exception as err:
                raise _damaged(path, err) from None
            yield channel.topic, _schema_name(schema), message.log_time, message.data


def open_summary(path: str | os.PathLike) -> BagSummary:
    """Topics, types, counts, time range and metadata of ``path`` (BagError if unreadable)."""
    path = Path(path)
    check_mcap_file(path)
    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            header = reader.get_header()
            summary = reader.get_summary()
            metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
            counts_by_channel: dict[int, int] = {}
            start = end = 0
            if summary is not None and summary.statistics is not None:
                counts_by_channel = dict(summary.statistics.channel_message_counts)
                if summary.statistics.message_count:
                    start, end = summary.statistics.message_start_time, summary.statistics.message_end_time
                channels, schemas = summary.channels, summary.schemas
            else:  # no statistics (allowed by the spec): count by reading everything
                channels, schemas = {}, {}
                times = []
                for schema, channel, message in reader.iter_messages(log_time_order=False):
                    channels[channel.id] = channel
                    if schema is not None:
                        schemas[schema.id] = schema
                    counts_by_channel[channel.id] = counts_by_channel.get(channel.id, 0) + 1
                    times.append(message.log_time)
                if times:
                    start, end = min(times), max(times)
    except BagError:
        raise
    except Exception as err:
        raise _damaged(path, err) from None
    topics: dict[str, TopicSummary] = {}
    for channel_id, channel in sorted(channels.items()):
        count = counts_by_channel.get(channel_id, 0)
        known = topics.get(channel.topic)
        if known is not None:  # a topic written through two channels: add up
            topics[channel.topic] = TopicSummary(
                known.name, known.type_name, known.message_count + count, known.offered_qos_profiles, known.type_hash
            )
            continue
        topics[channel.topic] = TopicSummary(
            name=channel.topic,
            type_name=_schema_name(schemas.get(channel.schema_id)),
            message_count=count,
            offered_qos_profiles=channel.metadata.get("offered_qos_profiles", ""),
            type_hash=channel.metadata.get("topic_type_hash", ""),
        )
    return BagSummary(
        path=path,
        profile=header.profile,
        topics=topics,
        message_count=sum(t.message_count for t in topics.values()),
        start_ns=start,
        end_ns=end,
        metadata=metadata,
    )


__all__ = [
    "BagError",
    "BagNotMcapError",
    "BagSummary",
    "TopicSummary",
    "TruncatedBagError",
    "open_summary",
    "read_messages",
]
