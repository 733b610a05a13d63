"""rosbag2-layout MCAP writer and ros2msg definitions, checked by independent readers.

Oracles: ``rosbags`` (AnyReader builds its types from the embedded definitions
only, and has the Jazzy type store), ``mcap_ros2`` (its own .msg parser and CDR
decoder), rclpy/rmw (type hashes and offered QoS reported by the middleware).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import pytest
import rclpy  # noqa: E402 - a runtime dependency: no skip
import yaml
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402

from rfpid_recording.mcap_writer import (
    RELIABLE_VOLATILE_QOS_YAML,
    TRANSIENT_LOCAL_QOS_YAML,
    OfferedQos,
    Rosbag2McapWriter,
    qos_profiles_yaml,
)
from rfpid_recording.message_definitions import (
    DELIMITER,
    DefinitionNotFoundError,
    definition_text,
    msg_file_text,
    type_hash,
)

TYPES = {
    "/odom": "nav_msgs/msg/Odometry",
    "/pose": "geometry_msgs/msg/PoseStamped",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/gains": "std_msgs/msg/Float64MultiArray",
}

# What rosbag2 Jazzy writes as offered_qos_profiles for one reliable/volatile
# publisher: YAML::Dump of the profile list, metadata version 9 (enum names).
ROSBAG2_RELIABLE_VOLATILE = """\
- history: unknown
  depth: 0
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""


def stamp(ns: int) -> Time:
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def make_messages(k: int) -> dict[str, object]:
    t_ns = k * 10_000_000
    odom = Odometry()
    odom.header.stamp = stamp(t_ns)
    odom.header.frame_id = "map"
    odom.child_frame_id = "base_link"
    odom.pose.pose.position.x = 0.5 * k
    odom.pose.pose.orientation.w = 1.0
    odom.pose.covariance[0] = 0.01 * k
    odom.twist.twist.angular.z = -0.25 * k
    pose = PoseStamped()
    pose.header.stamp = stamp(t_ns)
    pose.header.frame_id = "map"
    pose.pose.position.z = 2.0 + k
    clock = Clock(clock=stamp(t_ns))
    gains = Float64MultiArray(data=[float(k), 1.5, -2.0 * k])
    gains.layout.dim.append(MultiArrayDimension(label="kp_ki_kd", size=3, stride=3))
    return {"/odom": odom, "/pose": pose, "/clock": clock, "/gains": gains}


def write_run(path: Path, steps: int, **kwargs) -> Rosbag2McapWriter:
    metadata = {"seed": "42", "controller": "rfpid", "config": "kp0: [1.0, 2.0]\nname: 'x: y'"}
    with Rosbag2McapWriter(path, metadata=metadata, **kwargs) as writer:
        for topic, type_name in TYPES.items():
            qos = TRANSIENT_LOCAL_QOS_YAML if topic == "/clock" else None
            writer.add_topic(topic, type_name, qos)
        for k in range(steps):
            for topic, msg in make_messages(k).items():
                writer.write(topic, serialize_message(msg), k * 10_000_000)
    return writer


# ----------------------------------------------------------------- definitions


def test_definition_text_is_rosbag2_concatenation_in_depth_first_sorted_order():
    expected = msg_file_text("geometry_msgs/msg/PoseStamped")
    for dep in ["geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
                "std_msgs/Header", "builtin_interfaces/Time"]:
        expected += "\n" + "=" * 80 + "\n" + f"MSG: {dep}\n" + msg_file_text(dep)
    assert definition_text("geometry_msgs/msg/PoseStamped") == expected
    assert DELIMITER == "=" * 80 + "\n"
    # each dependency appears once even when reached twice (Odometry: Header, Point, Quaternion ...)
    odom = definition_text("nav_msgs/msg/Odometry")
    assert odom.count("MSG: std_msgs/Header\n") == 1
    assert odom.count("MSG: geometry_msgs/Vector3\n") == 1
    assert definition_text("nav_msgs/Odometry") == odom


@pytest.mark.parametrize("type_name", sorted(set(TYPES.values())))
def test_definition_text_parses_to_the_jazzy_type_store(type_name):
    store = get_typestore(Stores.ROS2_JAZZY)
    parsed = get_types_from_msg(definition_text(type_name), type_name)
    assert type_name in parsed
    for name, fielddefs in parsed.items():
        assert fielddefs == store.fielddefs[name], name


def test_unknown_type_raises_a_lookup_error_naming_it():
    with pytest.raises(DefinitionNotFoundError, match="NoSuchType"):
        definition_text("std_msgs/msg/NoSuchType")
    with pytest.raises(ValueError):
        definition_text("not a type")
    assert type_hash("std_msgs/msg/NoSuchType") == ""


def _qos_dict(profile) -> dict:
    def duration(d):
        sec, nsec = divmod(d.nanoseconds, 10**9)
        return {"sec": sec, "nsec": nsec}

    return {
        "history": profile.history.name.lower(),
        "depth": profile.depth,
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": duration(profile.deadline),
        "lifespan": duration(profile.lifespan),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": profile.avoid_ros_namespace_conventions,
    }


@pytest.mark.graph
def test_type_hash_and_default_qos_match_what_the_middleware_reports(monkeypatch):
    from rclpy.qos import DurabilityPolicy, QoSProfile

    monkeypatch.setenv("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("mcap_writer_test", context=context)
        classes = {"/odom": Odometry, "/pose": PoseStamped, "/clock": Clock, "/gains": Float64MultiArray}
        for topic, cls in classes.items():
            durability = DurabilityPolicy.TRANSIENT_LOCAL if topic == "/clock" else DurabilityPolicy.VOLATILE
            node.create_publisher(cls, topic, QoSProfile(depth=10, durability=durability))
        for topic, type_name in TYPES.items():
            (info,) = node.get_publishers_info_by_topic(topic)
            assert str(info.topic_type_hash) == type_hash(type_name)
            assert type_hash(type_name).startswith("RIHS01_")
            expected = TRANSIENT_LOCAL_QOS_YAML if topic == "/clock" else RELIABLE_VOLATILE_QOS_YAML
            assert [_qos_dict(info.qos_profile)] == yaml.safe_load(expected)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_qos_yaml_is_the_rosbag2_text():
    assert RELIABLE_VOLATILE_QOS_YAML == ROSBAG2_RELIABLE_VOLATILE
    assert TRANSIENT_LOCAL_QOS_YAML == ROSBAG2_RELIABLE_VOLATILE.replace("volatile", "transient_local")
    two = qos_profiles_yaml([OfferedQos(), OfferedQos(reliability="best_effort")])
    assert [p["reliability"] for p in yaml.safe_load(two)] == ["reliable", "best_effort"]
    assert qos_profiles_yaml([]) == "[]"


# ----------------------------------------------------------------- files


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_rosbags_and_mcap_ros2_read_every_message(tmp_path, compression):
    path = tmp_path / "run.mcap"
    steps = 12
    writer = write_run(path, steps, compression=compression, flush_interval_s=0.05)
    assert writer.message_counts == {topic: steps for topic in TYPES}
    assert writer.messages_flushed == writer.message_count == 4 * steps

    with AnyReader([path]) as reader:
        assert {c.topic: (c.msgtype, c.msgcount) for c in reader.connections} == {
            topic: (type_name, steps) for topic, type_name in TYPES.items()
        }
        seen = {topic: [] for topic in TYPES}
        for connection, timestamp, raw in reader.messages():
            seen[connection.topic].append((timestamp, reader.deserialize(raw, connection.msgtype)))
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
    assert qos["/clock"].durability.name == "TRANSIENT_LOCAL"
    assert qos["/odom"].reliability.name == "RELIABLE"
    for k in range(steps):
        t_ns = k * 10_000_000
        assert all(seen[topic][k][0] == t_ns for topic in TYPES)
        odom = seen["/odom"][k][1]
        assert odom.header.frame_id == "map" and odom.child_frame_id == "base_link"
        assert odom.pose.pose.position.x == 0.5 * k and odom.twist.twist.angular.z == -0.25 * k
        assert odom.pose.covariance[0] == pytest.approx(0.01 * k)
        assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == divmod(t_ns, 10**9)
        assert seen["/pose"][k][1].pose.position.z == 2.0 + k
        assert seen["/clock"][k][1].clock.nanosec == t_ns % 10**9
        gains = seen["/gains"][k][1]
        assert list(gains.data) == [float(k), 1.5, -2.0 * k]
        assert gains.layout.dim[0].label == "kp_ki_kd"

    decoded = {topic: 0 for topic in TYPES}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, message, msg in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and schema.name == TYPES[channel.topic]
            assert schema.data.decode() == definition_text(schema.name)
            assert channel.message_encoding == "cdr"
            assert message.publish_time == message.log_time
            decoded[channel.topic] += 1
            if channel.topic == "/gains":
                assert msg.data[1] == 1.5
            if channel.topic == "/odom":
                assert msg.child_frame_id == "base_link"
        summary = reader.get_summary()
    assert decoded == {topic: steps for topic in TYPES}
    for channel in summary.channels.values():
        assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert channel.metadata["topic_type_hash"] == type_hash(TYPES[channel.topic])
        expected_qos = TRANSIENT_LOCAL_QOS_YAML if channel.topic == "/clock" else RELIABLE_VOLATILE_QOS_YAML
        assert channel.metadata["offered_qos_profiles"] == expected_qos
    assert {c.compression for c in summary.chunk_indexes} == {"" if compression == "none" else compression}
    assert len(summary.chunk_indexes) > 1  # flushed by log time


def test_metadata_records_round_trip(tmp_path):
    path = tmp_path / "run.mcap"
    write_run(path, 3)
    with open(path, "rb") as f:
        records = list(make_reader(f).iter_metadata())
    ours = [r for r in records if r.name == "rfpid"]
    assert [r.metadata for r in ours] == [
        {"seed": "42", "controller": "rfpid", "config": "kp0: [1.0, 2.0]\nname: 'x: y'"}
    ]
    bag = [yaml.safe_load(r.metadata["serialized_metadata"]) for r in records if r.name == "rosbag2"]
    assert len(bag) == 2  # at open and at close, like rosbag2's SequentialWriter
    assert all(set(r.metadata) == {"serialized_metadata"} for r in records if r.name == "rosbag2")
    first, last = bag
    assert first["message_count"] == 0 and first["topics_with_message_count"] == []
    assert last["version"] == 9 and last["ros_distro"] == "jazzy" and last["storage_identifier"] == "mcap"
    assert last["message_count"] == 12
    assert last["starting_time"] == {"nanoseconds_since_epoch": 0}
    assert last["duration"] == {"nanoseconds": 20_000_000}
    assert last["custom_data"] == ours[0].metadata
    assert last["relative_file_paths"] == ["run.mcap"] and last["files"][0]["message_count"] == 12
    topics = {t["topic_metadata"]["name"]: t for t in last["topics_with_message_count"]}
    assert set(topics) == set(TYPES)
    odom = topics["/odom"]
    assert odom["message_count"] == 3
    assert odom["topic_metadata"]["type"] == "nav_msgs/msg/Odometry"
    assert odom["topic_metadata"]["serialization_format"] == "cdr"
    assert odom["topic_metadata"]["type_description_hash"] == type_hash("nav_msgs/msg/Odometry")
    assert odom["topic_metadata"]["offered_qos_profiles"] == yaml.safe_load(RELIABLE_VOLATILE_QOS_YAML)


def test_flush_closes_chunks_on_log_time_and_size(tmp_path):
    by_time = tmp_path / "time.mcap"
    with Rosbag2McapWriter(by_time, chunk_size=2**30, flush_interval_s=0.1, flush_wall_interval_s=3600.0) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        flushed = []
        for k in range(50):  # 10 ms of log time apart
            w.write("/clock", serialize_message(Clock(clock=stamp(k * 10_000_000))), k * 10_000_000)
            flushed.append(w.messages_flushed)
        assert w.flush_if_due() is False
    assert sorted(set(flushed)) == [0, 11, 22, 33, 44]
    with open(by_time, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    spans = [(c.message_start_time // 10**6, c.message_end_time // 10**6) for c in chunks]
    assert spans == [(0, 100), (110, 210), (220, 320), (330, 430), (440, 490)]  # ms, ≤ 0.1 s each

    by_size = tmp_path / "size.mcap"
    with Rosbag2McapWriter(by_size, chunk_size=2000, flush_interval_s=1e6) as w:
        w.add_topic("/odom", "nav_msgs/msg/Odometry")
        for k in range(40):
            w.write("/odom", serialize_message(make_messages(k)["/odom"]), k)
    with open(by_size, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    record_size = 9 + 22 + len(serialize_message(make_messages(0)["/odom"]))  # opcode, length, fields, data
    # a chunk closes as soon as it exceeds chunk_size (the first also holds the schema and channel)
    assert len(chunks) >= 10 and all(c.uncompressed_size <= 2000 + record_size for c in chunks[1:])


def test_wall_time_flush(tmp_path):
    with Rosbag2McapWriter(tmp_path / "a.mcap", flush_interval_s=1e6, flush_wall_interval_s=1e-6) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        w.write("/clock", serialize_message(Clock()), 0)
        time.sleep(0.002)
        assert w.messages_flushed == 1 or w.flush_if_due() is True
        assert w.messages_flushed == 1
    with Rosbag2McapWriter(tmp_path / "b.mcap", flush_interval_s=1e6, flush_wall_interval_s=3600.0) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        w.write("/clock", serialize_message(Clock()), 0)
        assert w.flush_if_due() is False and w.messages_flushed == 0


def test_misuse_is_refused(tmp_path):
    path = tmp_path / "run.mcap"
    writer = Rosbag2McapWriter(path)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    assert writer.add_topic("/clock", "rosgraph_msgs/Clock") == writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    with pytest.raises(ValueError, match="/clock"):
        writer.add_topic("/clock", "std_msgs/msg/Float64MultiArray")
    with pytest.raises(ValueError, match="absolute"):
        writer.add_topic("clock2", "rosgraph_msgs/msg/Clock")
    with pytest.raises(ValueError, match="not YAML|list"):
        writer.add_topic("/c3", "rosgraph_msgs/msg/Clock", "history: [")
    with pytest.raises(KeyError, match="/odom"):
        writer.write("/odom", b"", 0)
    writer.close()
    writer.close()  # twice is fine
    assert writer.closed
    with pytest.raises(ValueError, match="closed"):
        writer.write("/clock", serialize_message(Clock()), 0)
    with pytest.raises(FileExistsError):
        Rosbag2McapWriter(path)
    for bad in ({"compression": "gzip"}, {"chunk_size": 0}, {"flush_interval_s": 0.0},
                {"flush_wall_interval_s": -1.0}, {"metadata_name": "rosbag2"}):
        with pytest.raises(ValueError):
            Rosbag2McapWriter(tmp_path / "bad.mcap", **bad)
    with pytest.raises(TypeError, match="seed"):
        Rosbag2McapWriter(tmp_path / "bad.mcap", metadata={"seed": 3})
    with AnyReader([path]) as reader:  # the closed file is complete
        assert [c.topic for c in reader.connections] == ["/clock"]


def test_context_manager_finishes_the_file_on_error(tmp_path):
    path = tmp_path / "run.mcap"
    with pytest.raises(RuntimeError):
        with Rosbag2McapWriter(path) as writer:
            writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
            writer.write("/clock", serialize_message(Clock()), 5)
            raise RuntimeError("node crashed")
    with AnyReader([path]) as reader:
        assert reader.message_count == 1


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(min_value=0, max_value=2**63 - 1), min_size=1, max_size=20))
def test_any_valid_log_times_round_trip(times):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "t.mcap"
        with Rosbag2McapWriter(path, flush_interval_s=1.0) as writer:
            writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
            for t in times:
                writer.write("/clock", serialize_message(Clock(clock=stamp(t % 2**31 * 10**9))), t)
        with AnyReader([path]) as reader:
            assert sorted(t for _, t, _ in reader.messages()) == sorted(times)


@given(st.one_of(st.integers(max_value=-1), st.integers(min_value=2**63), st.floats(), st.booleans()))
def test_invalid_log_times_are_refused(bad_time):
    with tempfile.TemporaryDirectory() as tmp:
        with Rosbag2McapWriter(Path(tmp) / "t.mcap") as writer:
            writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
            with pytest.raises(ValueError, match="log_time_ns"):
                writer.write("/clock", b"\x00\x01\x00\x00", bad_time)
            assert writer.message_count == 0


_TEXT = st.text(st.characters(blacklist_categories=("Cs",)), max_size=30)


@settings(max_examples=30, deadline=None)
@given(st.dictionaries(_TEXT, _TEXT, max_size=6))
def test_any_metadata_strings_round_trip_in_both_records(metadata):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "t.mcap"
        Rosbag2McapWriter(path, metadata=metadata).close()
        with open(path, "rb") as f:
            records = list(make_reader(f).iter_metadata())
    assert [r.metadata for r in records if r.name == "rfpid"] == [metadata]
    for record in records:
        if record.name == "rosbag2":
            assert (yaml.safe_load(record.metadata["serialized_metadata"])["custom_data"] or {}) == metadata
