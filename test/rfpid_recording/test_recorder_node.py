"""The recorder node: real rclpy processes over real DDS, files checked by independent readers.

Every graph runs in its own localhost domain (``isolated_ros_env``). A talker
process publishes a latched nav_msgs/Path before the recorder starts, waits
for the recorder's ``~/ready``, publishes bursts of Odometry (stamped k·4 ms),
Clock, JointState and a headerless Float64MultiArray as fast as it can, and
waits on ``~/recorded`` until everything is in. Oracles: ``rosbags``
AnyReader (types from the embedded definitions) and the ``mcap_ros2`` decoder.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from bag_helpers import TIMEOUT_S, read_all, read_line
from builtin_interfaces.msg import Time  # noqa: E402
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from rfpid_bringup import cli_bags
from rfpid_bringup.process_supervisor import ros_args
from rfpid_common.parameter_spec import ConfigError
from rfpid_common.ros_interface import leading_stamp_ns  # noqa: E402
from rfpid_recording.bag_reader import TruncatedBagError, open_summary, read_messages
from rfpid_recording.mcap_recovery import recover
from rfpid_recording.recorder_node import RecorderConfig, metadata_from_json, stamp_source  # noqa: E402

PY = sys.executable
STEP_NS = 4_000_000
ROUTE_STAMP_NS = 500_000_000
TOPICS = ["/odom", "/clock", "/route", "/joints", "/gains"]

# argv: N, recorder node (fully qualified). Publishes the latched route, prints "latched",
# waits for <recorder>/ready and for every burst publisher to be matched, publishes N of
# each burst topic as fast as it can, then waits until <recorder>/recorded counts them all.
TALKER = r"""
import json, sys, time
import rclpy
from rclpy.qos import QoSProfile, DurabilityPolicy, ReliabilityPolicy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray, String, UInt64

n, recorder = int(sys.argv[1]), sys.argv[2]
def stamp(ns):
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)
rclpy.init()
node = rclpy.create_node("talker")
latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
route = Path()
route.header.stamp = stamp(500_000_000)
route.header.frame_id = "map"
for i in range(5):
    pose = PoseStamped()
    pose.pose.position.x = float(i)
    route.poses.append(pose)
route_pub = node.create_publisher(Path, "/route", latched)
route_pub.publish(route)
from rfpid_common.ros_node_support import RELIABLE  # as the graph's nodes publish
pubs = {name: node.create_publisher(cls, name, RELIABLE) for name, cls in
        [("/odom", Odometry), ("/clock", Clock), ("/joints", JointState), ("/gains", Float64MultiArray)]}
print("latched", flush=True)
state = {"ready": False, "recorded": -1, "per_topic": {}}
node.create_subscription(Bool, recorder + "/ready", lambda m: state.update(ready=m.data), latched)
node.create_subscription(UInt64, recorder + "/recorded", lambda m: state.update(recorded=m.data), latched)
node.create_subscription(String, recorder + "/recorded_per_topic",
                         lambda m: state.update(per_topic=json.loads(m.data)), latched)
deadline = time.monotonic() + 60
while (not state["ready"] or any(p.get_subscription_count() == 0 for p in pubs.values())) \
        and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
print("ready" if state["ready"] else "not ready", flush=True)
for k in range(n):
    s = stamp(k * 4_000_000)
    pubs["/clock"].publish(Clock(clock=s))
    odom = Odometry()
    odom.header.stamp = s
    odom.header.frame_id = "map"
    odom.pose.pose.position.x = float(k)
    pubs["/odom"].publish(odom)
    joints = JointState()
    joints.header.stamp = s
    joints.name = ["rotor_1", "rotor_2"]
    joints.velocity = [float(k), -float(k)]
    pubs["/joints"].publish(joints)
    pubs["/gains"].publish(Float64MultiArray(data=[float(k)]))
expected = 4 * n + 1
deadline = time.monotonic() + 60
while (state["recorded"] < expected or sum(state["per_topic"].values()) < expected) and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps({"published": expected, "recorded": state["recorded"], "per_topic": state["per_topic"]}),
      flush=True)
sys.stdin.readline()  # stay alive (publishers matched) until the test closes stdin
"""


# --------------------------------------------------------------------------- helpers



def start_talker(env: dict, n: int, recorder: str = "/recorder") -> subprocess.Popen:
    proc = subprocess.Popen([PY, "-c", TALKER, str(n), recorder], env=env, text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    assert read_line(proc) == "latched"
    return proc


def finish_talker(proc: subprocess.Popen) -> dict:
    assert read_line(proc) == "ready"
    result = json.loads(read_line(proc))
    return result


def stop_talker(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.stdin.close()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def start_recorder(env: dict, output: Path, **params) -> subprocess.Popen:
    params = {"output": str(output), "use_sim_time": True, **params}
    return subprocess.Popen([PY, "-m", "rfpid_recording.recorder_node", *ros_args(params=params)],
                            env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def end(proc: subprocess.Popen, signum: int) -> tuple[int, str]:
    proc.send_signal(signum)
    out, _ = proc.communicate(timeout=TIMEOUT_S)
    return proc.returncode, out



def stamp_of(msg) -> int:
    stamp = msg.clock if hasattr(msg, "clock") else msg.header.stamp
    return stamp.sec * 10**9 + stamp.nanosec


def check_burst(messages: dict, n: int) -> None:
    """n messages per burst topic, stamps k·4 ms in order, log time = stamp, the latched route."""
    expected = [k * STEP_NS for k in range(n)]
    for topic in ("/odom", "/clock", "/joints"):
        assert [t for t, _ in messages[topic]] == expected, topic
        assert [stamp_of(m) for _, m in messages[topic]] == expected, topic
    assert [m.pose.pose.position.x for _, m in messages["/odom"]] == [float(k) for k in range(n)]
    assert [list(m.velocity) for _, m in messages["/joints"]] == [[float(k), -float(k)] for k in range(n)]
    # headerless: logged at the latest /clock value received (some clock stamp, or 0 before any)
    assert sorted(m.data[0] for _, m in messages["/gains"]) == [float(k) for k in range(n)]
    assert {t for t, _ in messages["/gains"]} <= set(expected)
    ((t_route, route),) = messages["/route"]
    assert t_route == stamp_of(route) == ROUTE_STAMP_NS
    assert [p.pose.position.x for p in route.poses] == [0.0, 1.0, 2.0, 3.0, 4.0]


# --------------------------------------------------------------------------- no DDS


def test_leading_stamp_is_decoded_from_the_cdr_bytes():
    odom = Odometry()
    odom.header.stamp = Time(sec=12, nanosec=345)
    assert leading_stamp_ns(serialize_message(odom)) == 12 * 10**9 + 345
    assert leading_stamp_ns(serialize_message(Clock(clock=Time(sec=3, nanosec=999_999_999)))) == 3_999_999_999
    big_endian = b"\x00\x00\x00\x00" + (7).to_bytes(4, "big") + (8).to_bytes(4, "big")
    assert leading_stamp_ns(big_endian) == 7 * 10**9 + 8
    assert leading_stamp_ns(b"\x00\x01\x00\x00\x01") is None  # too short
    assert leading_stamp_ns(b"\x00\x07\x00\x00" + bytes(8)) is None  # XCDR2: not read
    negative = b"\x00\x01\x00\x00" + (-1).to_bytes(4, "little", signed=True) + bytes(4)
    assert leading_stamp_ns(negative) is None


@settings(max_examples=60, deadline=None)
@given(sec=st.integers(0, 2**31 - 1), nanosec=st.integers(0, 10**9 - 1), frame=st.text(max_size=20))
def test_leading_stamp_matches_rclpy_serialisation(sec, nanosec, frame):
    for msg in (JointState(), Imu(), PathMsg()):
        msg.header.stamp = Time(sec=sec, nanosec=nanosec)
        msg.header.frame_id = frame
        assert leading_stamp_ns(serialize_message(msg)) == sec * 10**9 + nanosec


def test_stamp_source_by_type():
    assert stamp_source("rosgraph_msgs/msg/Clock", Clock) == "clock"
    assert stamp_source("nav_msgs/msg/Odometry", Odometry) == "header"
    assert stamp_source("sensor_msgs/msg/JointState", JointState) == "header"
    assert stamp_source("visualization_msgs/msg/MarkerArray", MarkerArray) == "latest_clock"
    assert stamp_source("std_msgs/msg/Float64MultiArray", Float64MultiArray) == "latest_clock"


def test_config_refuses_bad_values_naming_the_key(tmp_path):
    ok = RecorderConfig.from_params({"output": str(tmp_path / "a.mcap"), "topics": None})
    assert ok.topics == () and ok.metadata == {} and ok.compression == "zstd"
    (tmp_path / "exists.mcap").write_bytes(b"")
    cases = {
        "output": {},
        "flush_interval_s": {"output": str(tmp_path / "b.mcap"), "flush_interval_s": 0.0},
        "compression": {"output": str(tmp_path / "b.mcap"), "compression": "gzip"},
        "metadata_json": {"output": str(tmp_path / "b.mcap"), "metadata_json": "[1, 2]"},
        "topics": {"output": str(tmp_path / "b.mcap"), "topics": ["/a", ""]},
    }
    for key, params in cases.items():
        with pytest.raises(ConfigError) as err:
            RecorderConfig.from_params(params)
        assert err.value.key == key and "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="already exists"):
        RecorderConfig.from_params({"output": str(tmp_path / "exists.mcap")})
    with pytest.raises(ConfigError, match="not valid JSON"):
        metadata_from_json("{seed: 3}")
    assert metadata_from_json('{"seed": 3, "name": "x", "gains": [1.0, 2]}') == {
        "seed": "3", "name": "x", "gains": "[1.0, 2]"}


def test_record_cli_refuses_bad_input_with_one_line(tmp_path, capsys):
    (tmp_path / "exists.mcap").write_bytes(b"")
    cases = [
        (["-o", str(tmp_path / "exists.mcap")], "--output"),
        (["-o", str(tmp_path / "x.mcap"), "--metadata-json", "{"], "--metadata-json"),
        (["-o", str(tmp_path / "x.mcap"), "--flush-interval", "-1"], "--flush-interval"),
        (["-o", str(tmp_path / "no_such_dir" / "x.mcap")], "does not exist"),
    ]
    for argv, expected in cases:
        assert cli_bags.main(["record", *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith("rfpid record: error: ") and expected in err and err.count("\n") == 1, err
    assert not (tmp_path / "x.mcap").exists()


# --------------------------------------------------------------------------- graphs


@pytest.mark.graph
def test_records_every_message_of_a_full_speed_burst(tmp_path, ros_env):
    n = 400
    output = tmp_path / "run.mcap"
    metadata = {"seed": "7", "controller": "rfpid", "config": "kp0: [1.0, 2.0]"}
    talker = start_talker(ros_env, n)
    try:
        recorder = start_recorder(ros_env, output, topics=TOPICS, metadata_json=json.dumps(metadata),
                                  flush_interval_s=0.5)
        result = finish_talker(talker)
        assert result["recorded"] == result["published"] == 4 * n + 1  # zero loss, seen live
        # The per-topic counts a supervisor compares with what it sent.
        assert result["per_topic"] == {"/route": 1, "/odom": n, "/clock": n, "/joints": n, "/gains": n}
        code, log = end(recorder, signal.SIGINT)
    finally:
        stop_talker(talker)
    assert code == 0, log
    assert f"wrote {4 * n + 1} messages on 5 topics" in log

    messages = read_all(output)
    assert sorted(messages) == sorted(TOPICS)
    check_burst(messages, n)

    # mcap_ros2 decodes every message from its own parse of the embedded definitions
    decoded = 0
    with open(output, "rb") as f:
        for schema, channel, message, ros_msg in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if channel.topic == "/odom":
                assert ros_msg.header.stamp.sec * 10**9 + ros_msg.header.stamp.nanosec == message.log_time
            decoded += 1
    assert decoded == 4 * n + 1

    summary = open_summary(output)
    assert summary.metadata["rfpid"] == metadata
    bag = yaml.safe_load(summary.metadata["rosbag2"]["serialized_metadata"])
    assert bag["custom_data"] == metadata and bag["message_count"] == 4 * n + 1
    durability = {t: yaml.safe_load(s.offered_qos_profiles)[0]["durability"] for t, s in summary.topics.items()}
    assert durability == {"/odom": "volatile", "/clock": "volatile", "/route": "transient_local",
                          "/joints": "volatile", "/gains": "volatile"}
    assert all(s.type_hash.startswith("RIHS01_") for s in summary.topics.values())


@pytest.mark.graph
def test_cli_record_discovers_topics_and_finishes_on_sigterm(tmp_path, ros_env):
    n = 150
    output = tmp_path / "all.mcap"
    talker = start_talker(ros_env, n)
    try:
        recorder = subprocess.Popen([PY, "-m", "rfpid_bringup.cli_bags", "record", "-o", str(output),
                                     "--metadata-json", '{"seed": 11}'],
                                    env=ros_env, text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        result = finish_talker(talker)
        assert result["recorded"] == result["published"]
        code, log = end(recorder, signal.SIGTERM)
    finally:
        stop_talker(talker)
    assert code == 0, log
    messages = read_all(output)
    # every topic of the graph, without /rosout, /parameter_events and the recorder's own topics
    assert sorted(messages) == sorted(TOPICS), log
    check_burst(messages, n)
    assert open_summary(output).metadata["rfpid"] == {"seed": "11"}


@pytest.mark.graph
def test_sigkill_then_recover_keeps_every_flushed_message(tmp_path, ros_env, capsys):
    n = 200
    output = tmp_path / "killed.mcap"
    talker = start_talker(ros_env, n)
    try:
        recorder = start_recorder(ros_env, output, topics=TOPICS, flush_interval_s=0.2)
        result = finish_talker(talker)
        assert result["recorded"] == 4 * n + 1
        # the steady-clock flush timer hands the last chunk to the OS within ~1.5 flush intervals:
        # wait until a recovery of a snapshot sees every message
        deadline = time.monotonic() + TIMEOUT_S
        while True:
            snapshot, fixed = tmp_path / "snap.mcap", tmp_path / "snap_fixed.mcap"
            snapshot.write_bytes(output.read_bytes())
            fixed.unlink(missing_ok=True)
            if recover(snapshot, fixed).messages_saved == 4 * n + 1 or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        recorder.kill()
        recorder.communicate(timeout=TIMEOUT_S)
    finally:
        stop_talker(talker)
    assert recorder.returncode == -signal.SIGKILL
    with pytest.raises(TruncatedBagError, match="rfpid recover"):
        read_messages(output)

    fixed = tmp_path / "fixed.mcap"
    assert cli_bags.main(["recover", str(output), str(fixed)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"saved {4 * n + 1} messages in ")
    messages = read_all(fixed)
    check_burst(messages, n)
    assert cli_bags.main(["recover", str(output), str(fixed)]) == 2  # refuses to overwrite
    assert "already exists" in capsys.readouterr().err


@pytest.mark.graph
def test_a_full_disk_ends_the_recording_in_one_line_keeping_what_was_flushed(tmp_path, ros_env):
    """A write that fails (here the file-size limit RLIMIT_FSIZE, which a test can set without root:
    the write fails with EFBIG as it fails with ENOSPC on a full disk) ends the recording: exit 3,
    one line naming the file, the messages and chunks intact and the recover command, no
    traceback; `rfpid recover` then saves exactly those messages and chunks."""
    import re
    import resource

    limit = 64 * 1024
    output = tmp_path / "full.mcap"
    talker = start_talker(ros_env, 4000)
    try:
        params = {"output": str(output), "use_sim_time": True, "topics": TOPICS, "flush_interval_s": 0.05}
        recorder = subprocess.Popen(
            [PY, "-m", "rfpid_recording.recorder_node", *ros_args(params=params)], env=ros_env, text=True,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit)))
        out, _ = recorder.communicate(timeout=TIMEOUT_S)
    finally:
        stop_talker(talker)
    assert recorder.returncode == 3, out
    assert "Traceback" not in out, out
    errors = [line for line in out.splitlines() if line.startswith("recorder: error: ")]
    assert len(errors) == 1, out
    said = re.fullmatch(rf"recorder: error: recording stopped: writing {re.escape(str(output))} failed "
                        r"\(File too large\); (\d+) messages in (\d+) chunks are intact: "
                        rf"`rfpid recover {re.escape(str(output))} FIXED.mcap` makes them a readable file", errors[0])
    assert said, errors[0]
    messages, chunks = int(said[1]), int(said[2])
    assert messages > 0 and chunks > 0
    assert output.stat().st_size <= limit
    report = recover(output, tmp_path / "fixed.mcap")
    assert (report.messages_saved, report.chunks_saved) == (messages, chunks)


@pytest.mark.graph
def test_recorder_refuses_a_bad_parameter_with_one_line(tmp_path, ros_env):
    proc = start_recorder(ros_env, tmp_path / "x.mcap", flush_interval_s=1)  # an integer for a double
    out, _ = proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == 2
    assert out.strip().startswith("recorder: error: flush_interval_s") and out.strip().count("\n") == 0, out
    assert not (tmp_path / "x.mcap").exists()
