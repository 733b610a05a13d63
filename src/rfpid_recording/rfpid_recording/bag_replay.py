"""Replay a recorded run onto the graph, like ``ros2 bag play`` (node ``bag_replay``).

:func:`replay` reads an MCAP file (ours or any rosbag2 MCAP file) with
:mod:`rfpid_recording.bag_reader`, creates one publisher per recorded topic with
the recorded type and the QoS recorded in ``offered_qos_profiles``, and
publishes the recorded CDR bytes unchanged, in log-time order.

Pacing: message *i* goes out at wall time ``start + (t_i - t_0) / rate``
(``t`` = log time, ``start`` = when the first message is published), so
``rate=2.0`` plays twice as fast; ``rate`` must be finite and > 0. When the
process falls behind, messages go out as fast as possible until it catches up
(no message is dropped).

QoS of each publisher, from the recorded offers (rosbag2's rule): reliable
unless an offer was best effort, transient local only if every offer was
(so a latched route recorded late is latched again on replay). History
keep-last, depth :data:`VOLATILE_DEPTH` for volatile topics (deep, so a
subscriber that is briefly slower than the replay loses nothing), and for
transient-local ones the recorded depth, or 1 when the recording does not
know it (rosbag2 records depth 0: "unknown"), i.e. a late subscriber gets the
last latched message. Profiles of rosbag2 metadata versions < 9 (numbers for
policies) are read too.

/clock: when ``/clock`` is among the replayed topics, the recorded messages
are re-published as they are. Otherwise, with ``publish_clock``, a
``rosgraph_msgs/Clock`` carrying the log time is published just before each
message whose log time differs from the last one published (reliable,
volatile, as deep as the graph's /clock), so nodes with ``use_sim_time``
follow the recording. With ``loop`` the recording starts again after its last
message (sim time then jumps back, as with ``ros2 bag play --loop``).

DDS only delivers to subscribers it has discovered: ``wait_for_subscribers_s``
waits (at most that long) until every publisher, the generated /clock
included, is matched by at least one subscription before the first message, and ``delay_s`` waits a fixed time
(rosbag2's ``--delay``). At the end, :func:`replay` waits up to
:data:`ACK_TIMEOUT_S` until every subscriber acknowledged the reliable
messages (rosbag2's ``--wait-for-all-acked``) before its publishers go away.

A topic whose type is not installed here is skipped with a warning (as
rosbag2 does); one recorded with a different definition (type hash) is
replayed with a warning.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable

import rclpy
import yaml
from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from rfpid_common.ros_node_support import RELIABLE, STREAM_HISTORY_DEPTH, wait_for_acks
from rfpid_recording.bag_reader import BagError, open_summary, read_messages
from rfpid_recording.message_definitions import full_type_name, message_class, type_hash
from rfpid_recording.recorder_node import CLOCK_TOPIC

NODE_NAME = "bag_replay"
VOLATILE_DEPTH = STREAM_HISTORY_DEPTH  # as deep as the graph's own streams
CLOCK_QOS = RELIABLE  # as the graph's /clock
ACK_TIMEOUT_S = 5.0
_SLEEP_SLICE_S = 0.1  # longest sleep between two checks of ``stop``
_NS = 1_000_000_000

# rosbag2 metadata < 9 writes policies as rmw enum numbers.
_RELIABILITY = {1: "reliable", 2: "best_effort", 0: "system_default"}
_DURABILITY = {1: "transient_local", 2: "volatile", 0: "system_default"}


@dataclass
class ReplayReport:
    """What :func:`replay` did. ``clock``: ``'recorded'``, ``'generated'`` or ``'none'``."""

    messages_published: int = 0
    topics: dict[str, int] = field(default_factory=dict)
    passes: int = 0  # complete passes through the recording
    interrupted: bool = False
    skipped_topics: dict[str, str] = field(default_factory=dict)  # topic -> why
    clock: str = "none"
    wall_s: float = 0.0


def _policy(value, names: dict[int, str]) -> str:
    if isinstance(value, bool):
        return ""
    if isinstance(value, int):
        return names.get(value, "")
    return str(value).lower() if value is not None else ""


def publisher_qos(offered_qos_profiles: str) -> QoSProfile:
    """The publisher QoS for a topic recorded with these offered profiles (module docstring)."""
    try:
        profiles = yaml.safe_load(offered_qos_profiles) if offered_qos_profiles else []
    except yaml.YAMLError:
        profiles = []
    if not isinstance(profiles, list):
        profiles = []
    profiles = [p for p in profiles if isinstance(p, dict)]
    reliable = all(_policy(p.get("reliability"), _RELIABILITY) != "best_effort" for p in profiles)
    latched = bool(profiles) and all(
        _policy(p.get("durability"), _DURABILITY) == "transient_local" for p in profiles
    )
    if latched:
        depths = [p.get("depth") for p in profiles
                  if isinstance(p.get("depth"), int) and not isinstance(p.get("depth"), bool)]
        depth = max([d for d in depths if d > 0], default=1)
    else:
        depth = VOLATILE_DEPTH
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def check_rate(rate: float) -> float:
    """``rate`` as a float, or ValueError naming ``rate`` unless it is finite and > 0."""
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate <= 0:
        raise ValueError(f"rate: must be a finite number > 0 (got {rate!r})")
    return float(rate)


def select_topics(summary, topics: Iterable[str] | None) -> list[str]:
    """The topics of ``summary`` (a BagSummary) to replay: all, or ``topics`` (absolute names,
    duplicates dropped); a BagError names the ones the file does not have."""
    if topics is None:
        return list(summary.topics)
    selected = list(dict.fromkeys(topics))
    missing = [t for t in selected if t not in summary.topics]
    if missing:
        raise BagError(f"{summary.path}: has no topic {', '.join(missing)} "
                       f"(it has {', '.join(summary.topics) or 'none'})")
    return selected


def _sleep_until(target: float, stop: Callable[[], bool] | None) -> bool:
    """Sleep until monotonic ``target``; False if ``stop()`` turned true meanwhile."""
    while True:
        if stop is not None and stop():
            return False
        left = target - time.monotonic()
        if left <= 0:
            return True
        time.sleep(min(left, _SLEEP_SLICE_S))


def replay(
    path: str | os.PathLike,
    rate: float = 1.0,
    topics: Iterable[str] | None = None,
    loop: bool = False,
    publish_clock: bool = True,
    *,
    delay_s: float = 0.0,
    wait_for_subscribers_s: float = 0.0,
    stop: Callable[[], bool] | None = None,
    progress: Callable[[str, int], None] | None = None,
    on_message: Callable[[str, str, bytes, int], None] | None = None,
    node_name: str = NODE_NAME,
    context=None,
) -> ReplayReport:
    """Publish the recording ``path`` onto the graph (see the module docstring).

    Needs an initialised rclpy ``context`` (default: the global one). ``topics``
    selects topics (absolute names; one the file does not have is a
    BagError). ``stop`` is polled between messages (and at least every 0.1 s
    while waiting); when it returns True replay ends with ``interrupted``.
    ``progress(topic, log_time_ns)`` is called after each published message, and before it
    ``on_message(topic, type_name, data, log_time_ns)`` (``rfpid replay --foxglove`` hands each
    message to its bridge there).
    Raises ValueError for a bad ``rate`` and BagError for an unreadable file.
    """
    rate = check_rate(rate)
    for name, value in (("delay_s", delay_s), ("wait_for_subscribers_s", wait_for_subscribers_s)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{name}: must be a finite number >= 0 (got {value!r})")
    summary = open_summary(path)
    selected = select_topics(summary, topics)

    report = ReplayReport()
    node = rclpy.create_node(node_name, context=context)
    log = node.get_logger()
    started = time.monotonic()
    try:
        publishers = {}
        for topic in selected:
            info = summary.topics[topic]
            try:
                cls = message_class(info.type_name)
            except (ImportError, AttributeError, ValueError) as err:
                report.skipped_topics[topic] = f"type {info.type_name or '?'} is not installed ({err})"
                log.warning(f"{topic}: skipped: {report.skipped_topics[topic]}")
                continue
            installed_hash = type_hash(full_type_name(info.type_name))
            if info.type_hash and installed_hash and info.type_hash != installed_hash:
                log.warning(f"{topic}: recorded {info.type_name} differs from the installed definition (type hash)")
            publishers[topic] = node.create_publisher(cls, topic, publisher_qos(info.offered_qos_profiles))
        clock_pub = None
        if CLOCK_TOPIC in publishers:
            report.clock = "recorded"
        elif publish_clock:
            clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS)
            report.clock = "generated"

        if delay_s > 0 and not _sleep_until(time.monotonic() + delay_s, stop):
            report.interrupted = True
        if wait_for_subscribers_s > 0 and not report.interrupted:
            deadline = time.monotonic() + wait_for_subscribers_s
            waiting = list(publishers.values()) + ([clock_pub] if clock_pub is not None else [])
            while any(p.get_subscription_count() == 0 for p in waiting) and time.monotonic() < deadline:
                if not _sleep_until(time.monotonic() + 0.02, stop):
                    report.interrupted = True
                    break

        wanted = list(publishers)
        while not report.interrupted and wanted:
            if not _play_once(path, wanted, rate, publishers, clock_pub, stop, progress, report, on_message):
                break
            report.passes += 1
            if not loop or report.messages_published == 0:
                break

        wait_for_acks(list(publishers.values()) + ([clock_pub] if clock_pub is not None else []), ACK_TIMEOUT_S)
    finally:
        report.wall_s = time.monotonic() - started
        node.destroy_node()
    return report


def _play_once(path, topics, rate, publishers, clock_pub, stop, progress, report: ReplayReport,
               on_message=None) -> bool:
    """One pass through the recording; False if ``stop`` interrupted it."""
    start_wall = None
    first_ns = 0
    last_clock_ns = None
    for topic, type_name, log_ns, data in read_messages(path, topics):
        if start_wall is None:
            start_wall, first_ns = time.monotonic(), log_ns
        elif not _sleep_until(start_wall + (log_ns - first_ns) / rate / _NS, stop):
            report.interrupted = True
            return False
        if stop is not None and stop():
            report.interrupted = True
            return False
        if clock_pub is not None and log_ns != last_clock_ns:
            sec, nanosec = divmod(log_ns, _NS)
            clock_pub.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))
            last_clock_ns = log_ns
        publishers[topic].publish(bytes(data))
        if on_message is not None:
            on_message(topic, type_name, bytes(data), log_ns)
        report.messages_published += 1
        report.topics[topic] = report.topics.get(topic, 0) + 1
        if progress is not None:
            progress(topic, log_ns)
    return True


