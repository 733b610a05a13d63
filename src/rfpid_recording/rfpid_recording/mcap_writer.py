"""An MCAP file laid out as rosbag2 (Jazzy, ``rosbag2_storage_mcap``) writes it (no rclpy).

Layout matched, with the rosbag2 source that fixes it:

* Header profile ``ros2`` (``McapWriterOptions("ros2")`` in ``mcap_storage.cpp``).
* One schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data
  the full definition text (:func:`message_definitions.definition_text`).
* One channel per topic: message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (``serialize_rclcpp_qos_vector``: yaml-cpp
  ``YAML::Dump`` of the list of offered QoS profiles, metadata version 9
  spelling, see :func:`qos_profiles_yaml`) and ``topic_type_hash`` (``RIHS01_…``,
  ``''`` if unknown).
* Messages: log time = publish time = the sim time passed by the caller, in ns.
* A metadata record named ``rosbag2`` with one key ``serialized_metadata``: the
  ``YAML::Dump`` of ``BagMetadata`` (version 9, ``ros_distro: jazzy``, the
  caller's key/values as ``custom_data``). Like ``SequentialWriter`` it is
  written once when the file is opened and again, with the final counts, on
  close; rosbag2 reads the last one, and takes counts and times from the
  MCAP statistics anyway.
* Our own metadata record (default name ``rfpid``) with the caller's string
  key/values (run config, seed, code version), written when the file opens so
  that it survives a killed writer.

Departures from rosbag2, each on purpose: chunks are compressed (zstd by
default; rosbag2's default is none) and carry CRCs (rosbag2 turns them off),
because :mod:`mcap_recovery` uses them to tell a complete chunk from a
damaged one; and besides closing a chunk once it exceeds ``chunk_size`` (the
library's rule), the chunk in progress is flushed to the OS as soon as the
oldest message in it is ``flush_interval_s`` older in log time than the newest,
or ``flush_wall_interval_s`` old in wall time (checked on each write and by
:meth:`Rosbag2McapWriter.flush_if_due`), so a writer killed with SIGKILL loses
at most that much. Flushing uses the public ``mcap.writer.Writer.flush()``
(mcap 1.6), which finishes the chunk in progress and flushes the stream; it
does not fsync. The header's library string is mcap-python's, not libmcap's.
Strings that a YAML reader would take for a number or a boolean are
double-quoted (yaml-cpp leaves them plain; both read back as the same string).

Not thread-safe: call :meth:`Rosbag2McapWriter.write` and ``close`` from one
thread (e.g. the executor's); a signal handler should ask that thread to close.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import yaml
from mcap.writer import CompressionType, Writer

from rfpid_recording.message_definitions import definition_text, full_type_name, type_hash

ROS_DISTRO = "jazzy"
BAG_METADATA_VERSION = 9  # rosbag2_storage BagMetadata version of Jazzy
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
ROSBAG2_METADATA_NAME = "rosbag2"
MAX_TIME_NS = 2**63 - 1  # std::chrono::nanoseconds::max(), rosbag2's "no message yet" start time
# Chunk compressions by the name users give (recorder parameter, CLI flags, recover).
COMPRESSION_TYPES = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
COMPRESSIONS = tuple(COMPRESSION_TYPES)

# RMW_DURATION_INFINITE as rosbag2 writes it ({sec, nsec}); also what Fast DDS reports.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}


# --------------------------------------------------------------------- YAML, yaml-cpp style

_PLAIN = re.compile(r"[A-Za-z_/][A-Za-z0-9_./-]*")
_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "y", "n"}


def _printable(code: int) -> bool:
    """May appear unescaped inside a YAML double-quoted scalar (no line breaks, no BOM)."""
    return (
        0x20 <= code <= 0x7E
        or (0xA0 <= code <= 0xD7FF and code not in (0x2028, 0x2029))
        or (0xE000 <= code <= 0xFFFD and code != 0xFEFF)
        or 0x10000 <= code <= 0x10FFFF
    )


def _quoted(text: str) -> str:
    out = []
    for ch in text:
        code = ord(ch)
        if ch in '\\"':
            out.append("\\" + ch)
        elif _printable(code):
            out.append(ch)
        elif code <= 0xFF:
            out.append(f"\\x{code:02x}")
        elif code <= 0xFFFF:
            out.append(f"\\u{code:04x}")
        else:
            out.append(f"\\U{code:08x}")
    return '"' + "".join(out) + '"'


def _scalar(value: Any) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, dict) and not value:
        return "{}"
    if isinstance(value, list) and not value:
        return "[]"
    if isinstance(value, str):
        if _PLAIN.fullmatch(value) and value.lower() not in _YAML_WORDS:
            return value
        return _quoted(value)
    raise TypeError(f"cannot write {type(value).__name__} to YAML")


def _is_block(value: Any) -> bool:
    return isinstance(value, (dict, list)) and bool(value)


def _block_lines(value: dict | list, indent: int) -> list[str]:
    pad = " " * indent
    lines: list[str] = []
    if isinstance(value, dict):
        for key, item in value.items():
            if _is_block(item):
                lines.append(f"{pad}{_scalar(key)}:")
                lines.extend(_block_lines(item, indent + 2))
            else:
                lines.append(f"{pad}{_scalar(key)}: {_scalar(item)}")
    else:
        for item in value:
            if _is_block(item):
                sub = _block_lines(item, indent + 2)
                sub[0] = f"{pad}- {sub[0][indent + 2:]}"
                lines.extend(sub)
            else:
                lines.append(f"{pad}- {_scalar(item)}")
    return lines


def dump_yaml(value: Any) -> str:
    """``YAML::Dump`` look-alike for dicts, lists, str, int, bool, None: block style,
    two-space indent, sequences indented under their key, no trailing newline."""
    if _is_block(value):
        return "\n".join(_block_lines(value, 0))
    return _scalar(value)


# --------------------------------------------------------------------- QoS

@dataclass(frozen=True)
class OfferedQos:
    """One offered QoS profile in rosbag2's metadata-version-9 words.

    Defaults are what a Jazzy graph reports for an rclpy publisher with
    ``QoSProfile(depth=10)`` (history and depth are not discovered: ``unknown``/0;
    deadline, lifespan and lease infinite; liveliness automatic).
    """

    reliability: str = "reliable"  # reliable | best_effort | system_default | best_available
    durability: str = "volatile"  # volatile | transient_local | system_default | best_available
    history: str = "unknown"  # keep_last | keep_all | system_default | unknown
    depth: int = 0
    liveliness: str = "automatic"

    def as_dict(self) -> dict[str, Any]:
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dict(INFINITE_DURATION),
            "lifespan": dict(INFINITE_DURATION),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": dict(INFINITE_DURATION),
            "avoid_ros_namespace_conventions": False,
        }


def qos_profiles_yaml(profiles: list[OfferedQos]) -> str:
    """The ``offered_qos_profiles`` channel metadata string for these profiles."""
    return dump_yaml([p.as_dict() for p in profiles])


RELIABLE_VOLATILE_QOS_YAML = qos_profiles_yaml([OfferedQos()])
TRANSIENT_LOCAL_QOS_YAML = qos_profiles_yaml([OfferedQos(durability="transient_local")])


# --------------------------------------------------------------------- bag metadata

def bag_metadata_yaml(
    *,
    file_name: str,
    topics: list[dict[str, Any]],
    message_count: int,
    starting_time_ns: int,
    duration_ns: int,
    custom_data: Mapping[str, str],
    ros_distro: str = ROS_DISTRO,
) -> str:
    """``serialized_metadata`` of the ``rosbag2`` metadata record (``YAML::Dump(BagMetadata)``).

    ``topics`` items: ``name``, ``type``, ``offered_qos_profiles`` (list of
    dicts), ``type_description_hash``, ``message_count``.
    """
    document = {
        "version": BAG_METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration_ns},
        "starting_time": {"nanoseconds_since_epoch": starting_time_ns},
        "message_count": message_count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t["name"],
                    "type": t["type"],
                    "serialization_format": MESSAGE_ENCODING,
                    "offered_qos_profiles": t["offered_qos_profiles"],
                    "type_description_hash": t["type_description_hash"],
                },
                "message_count": t["message_count"],
            }
            for t in topics
        ],
        "compression_format": "",  # rosbag2_compression file/message mode, not chunk compression
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": starting_time_ns},
                "duration": {"nanoseconds": duration_ns},
                "message_count": message_count,
            }
        ],
        "custom_data": dict(custom_data) or None,  # yaml-cpp writes an empty map as ~
        "ros_distro": ros_distro,
    }
    return dump_yaml(document)


# --------------------------------------------------------------------- writer

@dataclass
class _Topic:
    channel_id: int
    type_name: str
    qos_profiles: list
    type_hash: str
    message_count: int = 0


class Rosbag2McapWriter:
    """Write raw CDR messages into a rosbag2-compatible MCAP file.

    ``path`` must not exist. ``metadata``: string key/values stored in our own
    metadata record ``metadata_name`` and as rosbag2 ``custom_data``.
    ``compression``: ``'zstd'``, ``'lz4'`` or ``'none'``. A chunk is closed when
    its uncompressed size exceeds ``chunk_size`` bytes, and the chunk in progress
    is flushed to the OS once its oldest message is ``flush_interval_s`` older in
    log time than the newest, or ``flush_wall_interval_s`` (default:
    ``flush_interval_s``) old in wall time. ``ros_distro`` goes into the
    ``rosbag2`` record (rosbag2 takes it from ``$ROS_DISTRO``).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        metadata: Mapping[str, str] | None = None,
        compression: str = "zstd",
        chunk_size: int = 1024 * 1024,
        flush_interval_s: float = 1.0,
        flush_wall_interval_s: float | None = None,
        metadata_name: str = "rfpid",
        ros_distro: str = ROS_DISTRO,
    ):
        if compression not in COMPRESSION_TYPES:
            raise ValueError(f"compression: expected one of {sorted(COMPRESSION_TYPES)}, got {compression!r}")
        if not isinstance(chunk_size, int) or isinstance(chunk_size, bool) or chunk_size < 1:
            raise ValueError(f"chunk_size: expected a positive int of bytes, got {chunk_size!r}")
        wall_s = flush_interval_s if flush_wall_interval_s is None else flush_wall_interval_s
        for name, value in (("flush_interval_s", flush_interval_s), ("flush_wall_interval_s", wall_s)):
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0:
                raise ValueError(f"{name}: expected a positive number of seconds, got {value!r}")
        self._custom = dict(metadata or {})
        for key, value in self._custom.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise TypeError(f"metadata: keys and values must be str, got {key!r}: {value!r}")
            try:
                (key + value).encode("utf-8")
            except UnicodeEncodeError:
                raise ValueError(f"metadata: {key!r} is not encodable as UTF-8") from None
        if metadata_name == ROSBAG2_METADATA_NAME:
            raise ValueError(f"metadata_name: {ROSBAG2_METADATA_NAME!r} is reserved for rosbag2")

        self.path = Path(path)
        self._ros_distro = ros_distro
        self._flush_interval_ns = int(flush_interval_s * 1e9)
        self._flush_wall_interval_s = float(wall_s)
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._message_count = 0
        self._messages_flushed = 0
        self._start_ns: int | None = None
        self._end_ns = 0
        # log time and wall time of the oldest message not flushed yet
        self._pending_log_ns = 0
        self._pending_wall = 0.0
        self._closed = False

        self._stream = open(self.path, "xb")
        try:
            self._writer = Writer(self._stream, chunk_size=chunk_size, compression=COMPRESSION_TYPES[compression])
            self._writer.start(profile=PROFILE)
            self._writer.add_metadata(ROSBAG2_METADATA_NAME, {"serialized_metadata": self._bag_metadata()})
            if metadata is not None:
                self._writer.add_metadata(metadata_name, dict(self._custom))
            self._stream.flush()
        except BaseException:
            self._stream.close()
            raise

    # ------------------------------------------------------------------ API

    def add_topic(self, topic: str, type_name: str, qos_profiles_yaml: str | None = None) -> int:
        """Register ``topic`` of ``type_name`` (``pkg/msg/Type``); returns its channel id.

        ``qos_profiles_yaml`` defaults to :data:`RELIABLE_VOLATILE_QOS_YAML`.
        Adding a known topic again with the same type returns the same id.
        """
        self._check_open()
        type_name = full_type_name(type_name)
        if topic in self._topics:
            known = self._topics[topic]
            if known.type_name != type_name:
                raise ValueError(f"topic {topic!r} already recorded as {known.type_name}, not {type_name}")
            return known.channel_id
        if not topic.startswith("/"):
            raise ValueError(f"topic name must be absolute (start with '/'): {topic!r}")
        qos_yaml = RELIABLE_VOLATILE_QOS_YAML if qos_profiles_yaml is None else qos_profiles_yaml
        try:
            qos_profiles = yaml.safe_load(qos_yaml) or []
        except yaml.YAMLError as err:
            raise ValueError(f"qos_profiles_yaml of {topic!r} is not YAML: {err}") from None
        if not isinstance(qos_profiles, list) or not all(isinstance(q, dict) for q in qos_profiles):
            raise ValueError(f"qos_profiles_yaml of {topic!r} must be a YAML list of profiles")
        hash_string = type_hash(type_name)
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name=type_name, encoding=SCHEMA_ENCODING, data=definition_text(type_name).encode()
            )
            self._schemas[type_name] = schema_id
        channel_id = self._writer.register_channel(
            topic=topic,
            message_encoding=MESSAGE_ENCODING,
            schema_id=schema_id,
            metadata={"offered_qos_profiles": qos_yaml, "topic_type_hash": hash_string},
        )
        self._topics[topic] = _Topic(channel_id, type_name, qos_profiles, hash_string)
        return channel_id

    def write(self, topic: str, cdr: bytes, log_time_ns: int) -> None:
        """Append one serialised message; log time = publish time = ``log_time_ns`` (sim time)."""
        self._check_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise KeyError(f"topic {topic!r} was not added; call add_topic first")
        if not isinstance(log_time_ns, int) or isinstance(log_time_ns, bool):
            raise ValueError(f"log_time_ns must be an int of nanoseconds, got {log_time_ns!r}")
        if not 0 <= log_time_ns <= MAX_TIME_NS:
            raise ValueError(f"log_time_ns must be in [0, 2**63 - 1], got {log_time_ns}")
        if self._messages_flushed == self._message_count:
            self._pending_log_ns = log_time_ns
            self._pending_wall = time.monotonic()
        self._writer.add_message(
            channel_id=entry.channel_id,
            log_time=log_time_ns,
            data=bytes(cdr),
            publish_time=log_time_ns,
            sequence=0,
        )
        entry.message_count += 1
        self._message_count += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
        self._end_ns = max(self._end_ns, log_time_ns)
        if abs(log_time_ns - self._pending_log_ns) >= self._flush_interval_ns:
            self.flush()
        else:
            self.flush_if_due()

    def flush_if_due(self) -> bool:
        """Flush if the oldest unflushed message is ``flush_wall_interval_s`` old in wall time.

        :meth:`write` calls it; a recorder also calls it from a wall-clock timer
        so that the last messages of a quiet graph do not stay in memory.
        """
        self._check_open()
        if self._messages_flushed == self._message_count:
            return False
        if time.monotonic() - self._pending_wall < self._flush_wall_interval_s:
            return False
        self.flush()
        return True

    def flush(self) -> None:
        """Close the current chunk and hand everything written so far to the OS (no fsync)."""
        self._check_open()
        self._writer.flush()
        self._messages_flushed = self._message_count

    def close(self) -> None:
        """Write the final rosbag2 metadata, the summary and the footer. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.flush()
            self._writer.add_metadata(ROSBAG2_METADATA_NAME, {"serialized_metadata": self._bag_metadata()})
            self._writer.finish()
            self._messages_flushed = self._message_count
        finally:
            self._stream.close()

    def __enter__(self) -> Rosbag2McapWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def message_count(self) -> int:
        return self._message_count

    @property
    def messages_flushed(self) -> int:
        """Messages handed to the OS in complete chunks (they survive a SIGKILL of this process)."""
        return self._messages_flushed

    def abandon(self) -> None:
        """Close the file without its summary and footer, after a write failed (a full disk): what
        the last successful flush handed to the OS stays, for ``rfpid recover``. Never raises."""
        self._closed = True
        try:
            self._stream.close()
        except OSError:
            pass

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return {topic: t.message_count for topic, t in self._topics.items()}

    # ------------------------------------------------------------------ internals

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"{self.path}: writer is closed")

    def _bag_metadata(self) -> str:
        topics = [
            {
                "name": name,
                "type": t.type_name,
                "offered_qos_profiles": t.qos_profiles,
                "type_description_hash": t.type_hash,
                "message_count": t.message_count,
            }
            for name, t in self._topics.items()
        ]
        start = MAX_TIME_NS if self._start_ns is None else self._start_ns
        duration = 0 if self._start_ns is None else self._end_ns - self._start_ns
        return bag_metadata_yaml(
            file_name=self.path.name,
            topics=topics,
            message_count=self._message_count,
            starting_time_ns=start,
            duration_ns=duration,
            custom_data=self._custom,
            ros_distro=self._ros_distro,
        )
