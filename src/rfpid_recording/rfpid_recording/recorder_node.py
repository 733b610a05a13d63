"""The ``recorder`` node: every message of a run into one MCAP file, like ``ros2 bag record``.

Run it as ``python -m rfpid_recording.recorder_node --ros-args -p output:=run.mcap
-p use_sim_time:=true [-p 'topics:=["/clock", "/uav/odom"]'] [-p 'metadata_json:="{\"seed\": 3}"']``
(rcl reads each ``-p`` value as YAML, so the JSON text must be a double-quoted
YAML string; :func:`rfpid_bringup.process_supervisor.ros_args` writes it so),
or in-process with ``rfpid record``. Parameters (:data:`RECORDER_SPECS`, plus ``topics``):

``output`` (string, required)
    The MCAP file to write; it must not exist.
``topics`` (string array, default empty)
    Topics to record (relative names resolve in the recorder's namespace).
    Empty: every topic of the graph, found by re-checking discovery every
    ``discovery_interval_s``, except ``/rosout``, ``/parameter_events``, hidden
    topics (a name part starting with ``_``) and the recorder's own topics.
``metadata_json`` (string, default ``{}``)
    A JSON object stored in the file's ``rfpid`` metadata record (and as
    rosbag2 ``custom_data``); string values are kept, others are stored as
    their JSON text.
``compression`` (``zstd`` | ``lz4`` | ``none``), ``flush_interval_s`` (default 1.0)
    Chunk compression, and the longest a message stays in memory before its
    chunk reaches the OS (log time, and wall time by a steady-clock timer), so a
    recorder killed with SIGKILL loses at most that much (``rfpid recover``).
``discovery_interval_s`` (default 0.5), ``qos_depth`` (default 10000, as deep as the
    publishers' history: :data:`rfpid_common.ros_node_support.STREAM_HISTORY_DEPTH`), ``stats_interval_s`` (default 0.5)
    How often the graph is re-checked for topics not subscribed yet; history
    depth of every subscription; period of ``~/recorded``.

How it subscribes. A topic is subscribed once a publisher of it is
discovered (its type and offered QoS are known only then), with ``raw=True``,
and the received CDR bytes go into the file unchanged. QoS is adapted to the
offers as rosbag2 does: reliable if every publisher offers reliable, else best
effort; transient local if every publisher offers transient local (so a
recorder started late still receives latched messages such as the route), else
volatile; keep-last ``qos_depth``. The offered profiles go into the channel's
``offered_qos_profiles`` so that replay can offer the same.

Log time is sim time, taken from the message itself where it carries one:

* ``rosgraph_msgs/msg/Clock``: its own ``clock`` value (and it becomes the
  latest clock value);
* a type whose first field is ``std_msgs/Header``: ``header.stamp``;
* any other type: the latest ``/clock`` value this node received (it
  subscribes to ``/clock`` for that even when ``/clock`` is not recorded);
  before the first one, the node clock (sim time 0 with ``use_sim_time:=true``,
  wall time otherwise).

The stamp is decoded from the bytes (:func:`rfpid_common.ros_interface.leading_stamp_ns`): after the
4-byte CDR encapsulation header, a ``builtin_interfaces/Time`` that starts a
message is an int32 ``sec`` and a uint32 ``nanosec`` at offsets 4 and 8 (they
are 4-byte aligned from the start of the payload, so no padding), in the byte
order named by the header. For a type without header, "latest /clock" is exact
only as far as the executor serves /clock before the messages published after
it; of our graph's topics only the latched ``obstacles`` (MarkerArray) has no header.

Supervision. ``~/ready`` (std_msgs/Bool, reliable, transient local): ``True``
once every requested topic is subscribed, so a launcher can start the flight
only then (a requested topic that never gets a publisher keeps it ``False``).
With ``topics`` empty it turns ``True`` after the first discovery pass; a topic
that appears later is subscribed within ``discovery_interval_s``, and its
volatile messages published before that are not recorded (as with
``ros2 bag record -a``); a supervisor should then wait until its publishers
are matched (``get_subscription_count()``) before publishing.
``~/recorded`` (std_msgs/UInt64, reliable, transient local): the number of
messages written so far, published every ``stats_interval_s`` of wall time
(changed or not: a heartbeat, so a supervisor can tell a recorder whose count
has settled from one that is stopped or starved of CPU) and on close, so that
a supervisor can wait until everything it published is in.
``~/recorded_per_topic`` (std_msgs/String, reliable, transient local): the same
count per topic, a JSON object ``{topic: messages written}``, published with
``~/recorded``: a supervisor that knows what its graph published (a launcher's
monitor holds every per-tick message) waits until each topic holds that much.

Stopping. SIGINT, SIGTERM and SIGHUP stop spinning (own handlers: the rclpy context
stays valid), then messages already delivered are drained for up to
:data:`DRAIN_S`, then the file is closed (summary, footer, final rosbag2
metadata) and the process exits 0. A second signal skips the drain.

A write that fails (a full disk, a quota, a file-size limit) ends the
recording at once: the file is closed without its summary (what the last
successful flush handed to the OS stays), the node logs one line naming the
file, the messages and chunks intact and the ``rfpid recover`` command, and
exits :data:`EXIT_WRITE_FAILED`; a launcher stops the flight with that line.

Executor: ``rclpy.experimental.EventsExecutor`` driven by ``spin_once`` with
a timeout (its calls without a timeout busy-loop in the Jazzy wheel). Measured
with ``bench/bench_recorder.py`` on the 2-core machine: about 14 000 Odometry
messages/s recorded without loss, against under 5 000/s with the
SingleThreadedExecutor (which lost messages already at 5 000/s). Above that
rate the deep history only absorbs bursts: a publisher that stays faster than
the recorder loses messages on its keep-last queues, as with rosbag2.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Bool, String, UInt64

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params
from rfpid_common.ros_interface import leading_stamp_ns
from rfpid_common.ros_node_support import LATCHED, STREAM_HISTORY_DEPTH, StopFlag, SubscriptionSweep
from rfpid_recording.mcap_recovery import intact
from rfpid_recording.mcap_writer import COMPRESSIONS, OfferedQos, Rosbag2McapWriter, qos_profiles_yaml
from rfpid_recording.message_definitions import DefinitionNotFoundError, definition_text, full_type_name, message_class

NODE_NAME = "recorder"
CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
EXCLUDED_TOPICS = frozenset({"/rosout", "/parameter_events"})
SPIN_TIMEOUT_S = 0.1
DRAIN_S = 2.0  # longest drain after a stop signal
DRAIN_QUIET_S = 0.2  # the drain ends after this long without a message

RECORDER_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("output", "", "path of the MCAP file to write (must not exist)"),
    ParamSpec("metadata_json", "{}", "JSON object of key/values stored in the file's rfpid metadata record"),
    ParamSpec("compression", "zstd", "chunk compression", choices=COMPRESSIONS),
    ParamSpec("flush_interval_s", 1.0, "longest time (log and wall) a message waits before its chunk reaches the OS",
              lo=0.0, lo_open=True, hi=3600.0),
    ParamSpec("discovery_interval_s", 0.5, "period of the re-check of the graph for new topics (wall time)",
              lo=0.0, lo_open=True, hi=3600.0),
    ParamSpec("qos_depth", STREAM_HISTORY_DEPTH, "history depth of every subscription (received, not yet written)",
              lo=1, hi=1_000_000),
    ParamSpec("stats_interval_s", 0.5, "period of the ~/recorded message count (wall time)",
              lo=0.0, lo_open=True, hi=3600.0),
)
TOPICS_DESCRIPTION = "topics to record; empty: every topic of the graph (re-checked every discovery_interval_s)"



# --------------------------------------------------------------------- config


#: Exit status of a recorder whose file could not be written (a full disk): its last line, which
#: starts with ERROR_PREFIX, says what is kept.
EXIT_WRITE_FAILED = 3
ERROR_PREFIX = "recorder: error: "


def metadata_from_json(text: str) -> dict[str, str]:
    """The ``rfpid`` metadata of a ``metadata_json`` text: strings kept, other values as JSON text."""
    try:
        document = json.loads(text) if text.strip() else {}
    except json.JSONDecodeError as err:
        raise ConfigError("metadata_json", f"not valid JSON ({err.msg} at column {err.colno})") from None
    if not isinstance(document, dict):
        raise ConfigError("metadata_json", f"must be a JSON object, got {type(document).__name__}")
    return {str(k): v if isinstance(v, str) else json.dumps(v) for k, v in document.items()}


@dataclass(frozen=True)
class RecorderConfig:
    """The recorder's parameters, checked (see the module docstring)."""

    output: Path
    topics: tuple[str, ...]
    metadata: dict[str, str]
    compression: str
    flush_interval_s: float
    discovery_interval_s: float
    qos_depth: int
    stats_interval_s: float

    @classmethod
    def from_params(cls, mapping: Mapping[str, Any]) -> RecorderConfig:
        values = dict(mapping)
        topics = values.pop("topics", None)
        p = parse_params(RECORDER_SPECS, values)
        if topics is None:
            topics = ()
        if not isinstance(topics, (list, tuple)) or not all(isinstance(t, str) and t for t in topics):
            raise ConfigError("topics", f"must be a list of topic names (got {topics!r})")
        if not p["output"]:
            raise ConfigError("output", "required: the path of the MCAP file to write")
        output = Path(p["output"])
        if output.exists():
            raise ConfigError("output", f"{output} already exists; refusing to overwrite it")
        if not output.parent.is_dir():
            raise ConfigError("output", f"folder {output.parent} does not exist")
        return cls(
            output=output,
            topics=tuple(dict.fromkeys(topics)),
            metadata=metadata_from_json(p["metadata_json"]),
            compression=p["compression"],
            flush_interval_s=p["flush_interval_s"],
            discovery_interval_s=p["discovery_interval_s"],
            qos_depth=p["qos_depth"],
            stats_interval_s=p["stats_interval_s"],
        )


# --------------------------------------------------------------------- time and types


def stamp_source(type_name: str, cls) -> str:
    """``'clock'`` for rosgraph_msgs/Clock, ``'header'`` if the first field is a std_msgs/Header,
    else ``'latest_clock'``: where :class:`Recorder` takes the log time of this type from."""
    if full_type_name(type_name) == CLOCK_TYPE:
        return "clock"
    fields = list(cls.get_fields_and_field_types().values())
    return "header" if fields and fields[0] == "std_msgs/Header" else "latest_clock"


def _policy_name(policy) -> str:
    return policy.name.lower()


def offered_qos(profile: QoSProfile) -> OfferedQos:
    """A discovered publisher's QoS in rosbag2's words (deadline, lifespan, lease stay infinite)."""
    return OfferedQos(
        reliability=_policy_name(profile.reliability),
        durability=_policy_name(profile.durability),
        history=_policy_name(profile.history),
        depth=int(profile.depth),
        liveliness=_policy_name(profile.liveliness),
    )


def subscription_qos(offers: list[QoSProfile], depth: int) -> QoSProfile:
    """rosbag2's adaptation: reliable / transient local only when every offer is."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offers)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def hidden_topic(topic: str) -> bool:
    """A topic with a part starting with ``_`` (ROS hides those from tools)."""
    return any(part.startswith("_") for part in topic.split("/"))


# --------------------------------------------------------------------- node


class Recorder(Node):
    """The recorder node. Parameters come from the command line or ``parameter_overrides``;
    a refused one raises :class:`~rfpid_common.parameter_spec.ConfigError` (before the file is created)."""

    def __init__(self, **node_kwargs):
        super().__init__(NODE_NAME, **node_kwargs)
        values = {}
        declared = [(s.name, s.default, s.description + (f" ({s.range_text()})" if s.range_text() else ""))
                    for s in RECORDER_SPECS]
        for name, default, text in declared + [("topics", Parameter.Type.STRING_ARRAY, TOPICS_DESCRIPTION)]:
            try:  # ranges and choices are checked by RecorderConfig.from_params, with one-line errors
                values[name] = self.declare_parameter(
                    name, default, ParameterDescriptor(description=text, read_only=True)
                ).value  # None: topics not set
            except ParameterException as err:  # e.g. an integer given for a double
                raise ConfigError(name, str(err).splitlines()[0]) from None
        self.config = config = RecorderConfig.from_params(values)

        self._own_topics = {self.resolve_topic_name(t) for t in ("~/ready", "~/recorded", "~/recorded_per_topic")}
        self._requested = [self.resolve_topic_name(t) for t in config.topics]
        self._subscriptions_by_topic: dict[str, Any] = {}
        self._refused: set[str] = set()
        self._latest_clock_ns: int | None = None
        self._ready = False
        self._closed = False
        self.write_failure: str | None = None   # one line, once a write of the file failed

        self.writer = Rosbag2McapWriter(
            config.output,
            metadata=config.metadata,
            compression=config.compression,
            flush_interval_s=config.flush_interval_s,
        )
        self._ready_pub = self.create_publisher(Bool, "~/ready", LATCHED)
        self._recorded_pub = self.create_publisher(UInt64, "~/recorded", LATCHED)
        self._per_topic_pub = self.create_publisher(String, "~/recorded_per_topic", LATCHED)
        self._ready_pub.publish(Bool(data=False))
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # never sim time: /clock may stop
        self._timers = [
            self.create_timer(config.flush_interval_s / 2, self._flush_if_due, clock=steady),
            self.create_timer(config.discovery_interval_s, self.discover, clock=steady),
            self.create_timer(config.stats_interval_s, self._publish_count, clock=steady),
        ]
        self.get_logger().info(
            f"recording {'every topic' if not self._requested else ', '.join(self._requested)} to {config.output}"
        )
        self.discover()

    # ------------------------------------------------------------------ public

    @property
    def message_count(self) -> int:
        return self.writer.message_count

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher; publish ``~/ready`` when complete."""
        if self._closed:
            return
        types = dict(self.get_topic_names_and_types())
        if self._requested:
            wanted = list(self._requested)
        else:
            wanted = [t for t in types
                      if t not in EXCLUDED_TOPICS and t not in self._own_topics and not hidden_topic(t)]
        record_clock = CLOCK_TOPIC in wanted
        if not record_clock:
            wanted.append(CLOCK_TOPIC)  # subscribed for the log time only
        for topic in wanted:
            if topic in self._subscriptions_by_topic or topic in self._refused or topic not in types:
                continue
            self._subscribe(topic, record=topic != CLOCK_TOPIC or record_clock)
        if not self._ready and all(
            t in self._subscriptions_by_topic or t in self._refused for t in self._requested
        ):
            self._ready = True
            self._ready_pub.publish(Bool(data=True))
            self.get_logger().info("ready: every requested topic is subscribed")

    def close(self) -> None:
        """Stop recording and finish the file. Safe to call twice."""
        if self._closed:
            return
        self._stop_listening()
        try:
            self.writer.close()
        except OSError as err:   # the summary and footer did not fit
            self._write_failed(err)
            return
        self._publish_count()
        counts = self.writer.message_counts
        self.get_logger().info(
            f"wrote {self.writer.message_count} messages on {len(counts)} topics to {self.config.output}"
        )

    # ------------------------------------------------------------------ internals

    def _subscribe(self, topic: str, record: bool) -> None:
        infos = self.get_publishers_info_by_topic(topic)
        if not infos:
            return  # only subscribers so far: type and offered QoS unknown
        type_names = sorted({full_type_name(i.topic_type) for i in infos})
        type_name = type_names[0]
        if len(type_names) > 1:
            self.get_logger().warning(f"{topic}: published with several types {type_names}; recording {type_name}")
            infos = [i for i in infos if full_type_name(i.topic_type) == type_name]
        try:
            cls = message_class(type_name)
            definition_text(type_name)
        except (ImportError, AttributeError, DefinitionNotFoundError) as err:
            self._refused.add(topic)
            self.get_logger().error(f"{topic}: not recorded: type {type_name} is not installed here ({err})")
            return
        offers = [i.qos_profile for i in infos]
        if record:
            self.writer.add_topic(topic, type_name, qos_profiles_yaml([offered_qos(q) for q in offers]))
        qos = subscription_qos(offers, self.config.qos_depth)
        callback = self._callback(topic, stamp_source(type_name, cls), record)
        self._subscriptions_by_topic[topic] = self.create_subscription(cls, topic, callback, qos, raw=True)
        self.get_logger().info(
            f"subscribed {topic} [{type_name}] {qos.reliability.name.lower()}/{qos.durability.name.lower()}"
            + ("" if record else " (for the clock only)")
        )

    def _write_failed(self, err: OSError) -> None:
        """Stop recording after a failed write: keep what the OS holds, say so in one line."""
        if self.write_failure is not None:
            return
        self.writer.abandon()
        out = self.config.output
        try:   # what `rfpid recover` will save, read back from the file (nothing written)
            kept = intact(out)
            kept_text = (f"{kept.messages_saved} messages in {kept.chunks_saved} chunks are intact: "
                         f"`rfpid recover {out} FIXED.mcap` makes them a readable file")
        except (OSError, ValueError):   # not even the MCAP header reached the disk
            kept_text = "nothing readable was kept"
        self.write_failure = f"recording stopped: writing {out} failed ({err.strerror or err}); {kept_text}"
        self._stop_listening()
        self.get_logger().error(self.write_failure)

    def _stop_listening(self) -> None:
        """No more messages, flushes or counts: timers cancelled, subscriptions destroyed."""
        self._closed = True
        for timer in self._timers:
            timer.cancel()
        for sub in self._subscriptions_by_topic.values():
            self.destroy_subscription(sub)
        self._subscriptions_by_topic.clear()

    def _callback(self, topic: str, source: str, record: bool) -> Callable[[bytes], None]:
        now = self.get_clock().now

        def write(topic: str, data: bytes, log_time_ns: int) -> None:
            if self.write_failure is not None:
                return
            try:
                self.writer.write(topic, data, log_time_ns)
            except OSError as err:
                self._write_failed(err)

        if source == "clock":
            def on_clock(data: bytes) -> None:
                t = leading_stamp_ns(data)
                if t is not None:
                    self._latest_clock_ns = t
                if record:
                    write(topic, data, self._fallback_ns(now) if t is None else t)
            return on_clock
        if source == "header":
            def on_stamped(data: bytes) -> None:
                t = leading_stamp_ns(data)
                write(topic, data, self._fallback_ns(now) if t is None else t)
            return on_stamped

        def on_message(data: bytes) -> None:
            write(topic, data, self._fallback_ns(now))
        return on_message

    def _fallback_ns(self, now) -> int:
        if self._latest_clock_ns is not None:
            return self._latest_clock_ns
        return max(0, now().nanoseconds)

    def _flush_if_due(self) -> None:
        if not self._closed:
            try:
                self.writer.flush_if_due()
            except OSError as err:
                self._write_failed(err)

    def _publish_count(self) -> None:
        self._per_topic_pub.publish(String(data=json.dumps(self.writer.message_counts, sort_keys=True)))
        self._recorded_pub.publish(UInt64(data=self.writer.message_count))


# --------------------------------------------------------------------- running


def spin_until_stopped(recorder: Recorder, stop: StopFlag) -> None:
    """Spin until ``stop.stop``, then drain delivered messages (≤ DRAIN_S, skipped on ``stop.hurry``)."""
    from rclpy.experimental import EventsExecutor  # see the module docstring

    executor = EventsExecutor(context=recorder.context)
    executor.add_node(recorder)
    sweep = SubscriptionSweep()   # what the executor's events missed (rfpid_common.ros_node_support)
    try:
        while not stop.stop and recorder.write_failure is None and rclpy.ok(context=recorder.context):
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            sweep([recorder])
        if recorder.write_failure is not None:
            return
        deadline = time.monotonic() + DRAIN_S
        quiet_since = time.monotonic()
        count = recorder.message_count
        while not stop.hurry and time.monotonic() < deadline and rclpy.ok(context=recorder.context):
            executor.spin_once(timeout_sec=DRAIN_QUIET_S / 4)
            sweep([recorder])
            if recorder.message_count != count:
                count, quiet_since = recorder.message_count, time.monotonic()
            elif time.monotonic() - quiet_since >= DRAIN_QUIET_S:
                break
    finally:
        executor.remove_node(recorder)
        executor.shutdown()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``recorder`` executable (``argv`` defaults to ``sys.argv``)."""
    stop = StopFlag().install()  # before init: a signal during start-up still ends cleanly
    args = sys.argv if argv is None else argv
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    recorder = None
    try:
        try:
            recorder = Recorder()
        except (ConfigError, OSError) as err:
            print(f"{ERROR_PREFIX}{err}", file=sys.stderr)
            return 2
        spin_until_stopped(recorder, stop)
        recorder.close()
        if recorder.write_failure is not None:
            print(f"{ERROR_PREFIX}{recorder.write_failure}", file=sys.stderr)
            return EXIT_WRITE_FAILED
        return 0
    finally:
        if recorder is not None:
            recorder.close()
            recorder.destroy_node()
        rclpy.try_shutdown()
        stop.restore()


if __name__ == "__main__":
    sys.exit(main())
