"""Replay of recorded MCAP files onto a real graph, and the reading side (bag_reader).

Files are written by our writer and, independently, by ``rosbags`` (its
rosbag2 MCAP writer, metadata version 8: QoS policies as numbers). A listener
process subscribes over real DDS in its own localhost domain and prints what
it received; replay runs as ``python -m rfpid_bringup.cli_bags replay``, i.e.
the ``rfpid replay`` handler.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from bag_helpers import TIMEOUT_S, read_line
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path as PathMsg
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState  # noqa: E402

from rfpid_bringup import cli_bags
from rfpid_recording.bag_reader import (
    BagError,
    BagNotMcapError,
    TruncatedBagError,
    open_summary,
    read_messages,
)
from rfpid_recording.bag_replay import VOLATILE_DEPTH, publisher_qos, replay  # noqa: E402
from rfpid_recording.mcap_recovery import NotMcapError
from rfpid_recording.mcap_writer import TRANSIENT_LOCAL_QOS_YAML, OfferedQos, Rosbag2McapWriter, qos_profiles_yaml

PY = sys.executable
STEP_NS = 4_000_000
ROUTE_STAMP_NS = 501_000_000  # not on a 4 ms tick: its own /clock value when generated
METADATA = {"seed": "5", "controller": "fpid"}

# argv: JSON {topic: [type, count, latched]}. Prints "listening", then, once every topic
# has its count (or after 60 s), one JSON line {topic: [[stamp_ns, value], ...]}.
LISTENER = r"""
import importlib, json, sys, time
import rclpy
from rclpy.qos import QoSProfile, DurabilityPolicy, ReliabilityPolicy
spec = json.loads(sys.argv[1])
rclpy.init()
node = rclpy.create_node("listener")
got = {t: [] for t in spec}
def stamp(m):
    s = m.clock if hasattr(m, "clock") else m.header.stamp
    return s.sec * 10**9 + s.nanosec
def value(m):
    if hasattr(m, "pose") and hasattr(m.pose, "pose"):
        return m.pose.pose.position.x
    if hasattr(m, "velocity"):
        return list(m.velocity)
    if hasattr(m, "poses"):
        return len(m.poses)
    return None
for topic, (type_name, count, latched) in spec.items():
    pkg, ns, name = type_name.split("/")
    cls = getattr(importlib.import_module(pkg + "." + ns), name)
    qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
    node.create_subscription(cls, topic, lambda m, t=topic: got[t].append([stamp(m), value(m)]), qos)
print("listening", flush=True)
deadline = time.monotonic() + 60
while any(len(got[t]) < spec[t][1] for t in spec) and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps(got), flush=True)
"""


# --------------------------------------------------------------------------- files


def stamp(ns: int) -> Time:
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def route_msg(ns: int) -> PathMsg:
    route = PathMsg()
    route.header.stamp = stamp(ns)
    route.header.frame_id = "map"
    route.poses = [PoseStamped() for _ in range(3)]
    return route


def write_ours(path: Path, n: int) -> Path:
    """/odom and /joints every 4 ms, a latched /route; no /clock."""
    with Rosbag2McapWriter(path, metadata=METADATA, flush_interval_s=0.1) as writer:
        writer.add_topic("/route", "nav_msgs/msg/Path", TRANSIENT_LOCAL_QOS_YAML)
        writer.add_topic("/odom", "nav_msgs/msg/Odometry")
        writer.add_topic("/joints", "sensor_msgs/msg/JointState")
        for k in range(n):
            t = k * STEP_NS
            if t <= ROUTE_STAMP_NS < t + STEP_NS:
                writer.write("/route", serialize_message(route_msg(ROUTE_STAMP_NS)), ROUTE_STAMP_NS)
            odom = Odometry()
            odom.header.stamp = stamp(t)
            odom.pose.pose.position.x = float(k)
            writer.write("/odom", serialize_message(odom), t)
            writer.write("/joints", serialize_message(JointState(header=odom.header, velocity=[-float(k)])), t)
    return path


def rosbags_qos(durability: QosDurability) -> Qos:
    infinite = QosTime(sec=9223372036, nsec=854775807)
    return Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, durability, infinite, infinite,
               QosLiveliness.AUTOMATIC, infinite, False)


def write_with_rosbags(folder: Path, n: int) -> Path:
    """A rosbag2 MCAP file written by rosbags (metadata v8): /clock, /odom, a latched /route."""
    store = get_typestore(Stores.ROS2_JAZZY)
    Clock = store.types["rosgraph_msgs/msg/Clock"]
    T = store.types["builtin_interfaces/msg/Time"]
    writer = Writer(folder, version=8, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        volatile = [rosbags_qos(QosDurability.VOLATILE)]
        clock = writer.add_connection("/clock", "rosgraph_msgs/msg/Clock", typestore=store,
                                      offered_qos_profiles=volatile)
        odom_c = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store, offered_qos_profiles=volatile)
        route_c = writer.add_connection("/route", "nav_msgs/msg/Path", typestore=store,
                                        offered_qos_profiles=[rosbags_qos(QosDurability.TRANSIENT_LOCAL)])
        writer.write(route_c, 0, serialize_message(route_msg(0)))
        for k in range(n):
            t = k * STEP_NS
            writer.write(clock, t, store.serialize_cdr(Clock(clock=T(sec=t // 10**9, nanosec=t % 10**9)),
                                                       Clock.__msgtype__))
            odom = Odometry()
            odom.header.stamp = stamp(t)
            odom.pose.pose.position.x = float(k)
            writer.write(odom_c, t, serialize_message(odom))
    finally:
        writer.close()
    return folder / f"{folder.name}.mcap"



def start_listener(env: dict, spec: dict) -> subprocess.Popen:
    proc = subprocess.Popen([PY, "-c", LISTENER, json.dumps(spec)], env=env, text=True, stdout=subprocess.PIPE)
    assert read_line(proc) == "listening"
    return proc


def replay_cmd(path: Path, *args: str) -> list[str]:
    return [PY, "-m", "rfpid_bringup.cli_bags", "replay", str(path), "--quiet", *args]


# --------------------------------------------------------------------------- reader


def test_read_messages_in_log_time_order_equal_rosbags(tmp_path):
    path = write_ours(tmp_path / "ours.mcap", 200)
    ours = list(read_messages(path))
    with AnyReader([path]) as reader:
        theirs = [(c.topic, c.msgtype, t, bytes(raw)) for c, t, raw in reader.messages()]
    assert [m[:3] for m in ours] == [m[:3] for m in theirs]
    assert [m[3] for m in ours] == [m[3] for m in theirs]
    times = [m[2] for m in ours]
    assert times == sorted(times)
    assert [m[0] for m in read_messages(path, ["/route"])] == ["/route"]

    summary = open_summary(path)
    assert {t: (s.type_name, s.message_count) for t, s in summary.topics.items()} == {
        "/route": ("nav_msgs/msg/Path", 1), "/odom": ("nav_msgs/msg/Odometry", 200),
        "/joints": ("sensor_msgs/msg/JointState", 200)}
    assert summary.message_count == 401 and summary.profile == "ros2"
    assert (summary.start_ns, summary.end_ns) == (0, 199 * STEP_NS)
    assert summary.metadata["rfpid"] == METADATA


def test_reader_reads_a_rosbags_written_file(tmp_path):
    path = write_with_rosbags(tmp_path / "theirs", 50)
    summary = open_summary(path)
    assert {t: s.message_count for t, s in summary.topics.items()} == {"/clock": 50, "/odom": 50, "/route": 1}
    assert publisher_qos(summary.topics["/route"].offered_qos_profiles).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert publisher_qos(summary.topics["/odom"].offered_qos_profiles).durability == DurabilityPolicy.VOLATILE
    assert sum(1 for _ in read_messages(path)) == 101


def test_publisher_qos_from_recorded_offers():
    latched = publisher_qos(TRANSIENT_LOCAL_QOS_YAML)
    assert (latched.reliability, latched.durability, latched.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1)
    mixed = publisher_qos(qos_profiles_yaml([OfferedQos(), OfferedQos(reliability="best_effort")]))
    assert (mixed.reliability, mixed.durability, mixed.depth) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, VOLATILE_DEPTH)
    for text in ("", "not: [yaml", "[]", "- 3"):
        qos = publisher_qos(text)
        assert (qos.reliability, qos.durability) == (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)
    deep = publisher_qos(qos_profiles_yaml([OfferedQos(durability="transient_local", history="keep_last", depth=5)]))
    assert deep.depth == 5


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 a zip file", b"\x89MCAP0\r"])
def test_not_mcap_is_a_one_line_bag_error(tmp_path, content):
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    for call in (open_summary, read_messages):
        with pytest.raises(BagNotMcapError) as err:
            call(path)
        assert isinstance(err.value, NotMcapError) and isinstance(err.value, ValueError)
        assert str(err.value).startswith(f"{path}: not an MCAP file") and "\n" not in str(err.value)


@settings(max_examples=25, deadline=None)
@given(fraction=st.floats(0.02, 0.98))
def test_a_truncated_file_is_a_truncated_bag_error(tmp_path_factory, fraction):
    folder = tmp_path_factory.mktemp("cut")
    whole = write_ours(folder / "whole.mcap", 60).read_bytes()
    cut = folder / "cut.mcap"
    cut.write_bytes(whole[: max(8, int(len(whole) * fraction))])
    for call in (open_summary, read_messages):
        with pytest.raises(TruncatedBagError, match="truncated") as err:
            call(cut)
        assert "\n" not in str(err.value) and str(cut) in str(err.value)


def test_bad_replay_input_is_one_line_and_exit_2(tmp_path, capsys):
    good = write_ours(tmp_path / "good.mcap", 20)
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("hello")
    truncated = tmp_path / "cut.mcap"
    truncated.write_bytes(good.read_bytes()[:-100])
    cases = [
        ([str(good), "--rate", "0"], "--rate: must be a finite number > 0"),
        ([str(good), "--rate", "-2"], "--rate"),
        ([str(good), "--rate", "nan"], "--rate"),
        ([str(not_mcap)], "not an MCAP file"),
        ([str(truncated)], "truncated"),
        ([str(tmp_path / "missing.mcap")], "file not found"),
        ([str(good), "--topics", "/nope"], "has no topic /nope"),
    ]
    for argv, expected in cases:
        assert cli_bags.main(["replay", *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith("rfpid replay: error: ") and expected in err and err.count("\n") == 1, err
    assert cli_bags.main(["recover", str(not_mcap), str(tmp_path / "fixed.mcap")]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    assert cli_bags.main(["recover", str(tmp_path / "missing.mcap"), str(tmp_path / "fixed.mcap")]) == 2
    assert "file not found" in capsys.readouterr().err
    for rate in (0, 0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="^rate: "):
            replay(good, rate=rate)
    with pytest.raises(BagError, match="not an MCAP file"):
        replay(not_mcap, rate=1.0)


def test_help_describes_every_subcommand(capsys):
    for command in ("record", "replay", "recover"):
        with pytest.raises(SystemExit) as done:
            cli_bags.main([command, "--help"])
        assert done.value.code == 0
        assert len(capsys.readouterr().out) > 400


# --------------------------------------------------------------------------- graphs


@pytest.mark.graph
def test_replay_delivers_every_message_in_order_with_the_recorded_stamps(tmp_path, ros_env):
    n = 300
    path = write_ours(tmp_path / "run.mcap", n)
    ticks = [k * STEP_NS for k in range(n)]
    spec = {"/odom": ["nav_msgs/msg/Odometry", n, False], "/joints": ["sensor_msgs/msg/JointState", n, False],
            "/route": ["nav_msgs/msg/Path", 1, True], "/clock": ["rosgraph_msgs/msg/Clock", n + 1, False]}
    listener = start_listener(ros_env, spec)
    try:
        done = subprocess.run(replay_cmd(path, "--rate", "25", "--wait-for-subscribers", str(TIMEOUT_S)),
                              env=ros_env, capture_output=True, text=True, timeout=2 * TIMEOUT_S)
        got = json.loads(read_line(listener))
    finally:
        listener.kill()
        listener.wait()
    assert done.returncode == 0, done.stderr
    assert f"done: published {2 * n + 1} messages on 3 topics" in done.stderr
    assert "(clock: generated)" in done.stderr
    assert got["/odom"] == [[t, float(k)] for k, t in enumerate(ticks)]
    assert got["/joints"] == [[t, [-float(k)]] for k, t in enumerate(ticks)]
    assert got["/route"] == [[ROUTE_STAMP_NS, 3]]
    assert [s for s, _ in got["/clock"]] == sorted(ticks + [ROUTE_STAMP_NS])  # one per new log time


@pytest.mark.graph
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_replay_of_a_rosbags_file_filters_topics_loops_and_stops_on_a_signal(tmp_path, ros_env, sig):
    """Ctrl-C, a service manager's SIGTERM and a closed terminal's SIGHUP each end a looping
    replay after the message in flight, exit 0, with its one-line account."""
    m = 100
    path = write_with_rosbags(tmp_path / "theirs", m)
    ticks = [k * STEP_NS for k in range(m)]
    spec = {"/odom": ["nav_msgs/msg/Odometry", 2 * m, False], "/clock": ["rosgraph_msgs/msg/Clock", 2 * m, False]}
    listener = start_listener(ros_env, spec)
    replayer = subprocess.Popen(replay_cmd(path, "--topics", "/clock", "/odom", "--loop",
                                           "--wait-for-subscribers", str(TIMEOUT_S)),
                                env=ros_env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        got = json.loads(read_line(listener))
        replayer.send_signal(sig)
        _, err = replayer.communicate(timeout=TIMEOUT_S)
    finally:
        listener.kill()
        listener.wait()
        if replayer.poll() is None:
            replayer.kill()
            replayer.wait()
    assert replayer.returncode == 0, err
    assert "stopped: published" in err and "on 2 topics" in err and "(clock: recorded)" in err
    # the recorded /clock is re-published (no generated one), two passes in order
    assert [s for s, _ in got["/clock"][: 2 * m]] == ticks + ticks
    assert got["/odom"][: 2 * m] == [[t, float(k)] for k, t in enumerate(ticks)] * 2
