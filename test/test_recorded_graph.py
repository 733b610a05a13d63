"""A launched run recorded to MCAP: independent readers, no loss, analysis equals the launcher."""

import json

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from rfpid_bringup.launcher import launch_flight
from rfpid_bringup.run_analysis import analyze, load_flight
from ros_graph import CONFIG_DIR

DURATION_S = 4.0
TICKS = int(DURATION_S * 250)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("recorded")
    path = folder / "run.mcap"
    result = launch_flight(CONFIG_DIR, "figure8", "rfpid", seed=2, duration_s=DURATION_S, record=path,
                           progress=False, log_dir=folder / "logs")
    assert result.vehicles[0].status == "ok"
    return result, path


def test_rosbags_reads_every_message_and_nothing_was_lost(recorded):
    _, path = recorded
    counts, types = {}, {}
    with AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)   # every message deserialises
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            types[conn.topic] = conn.msgtype
    assert types["/odom"] == "nav_msgs/msg/Odometry"
    assert types["/reference"] == "trajectory_msgs/msg/MultiDOFJointTrajectory"
    assert types["/position_loop/rbf"] == "sensor_msgs/msg/JointState"
    # Lockstep publishes exactly one odometry, IMU and rotor-speed message per tick 0..TICKS and one
    # command per tick; the recorder must have every one of them.
    for topic in ("/odom", "/imu", "/rotor_speeds"):
        assert counts[topic] == TICKS + 1, topic
    assert counts["/rotor_command"] >= TICKS
    assert counts["/attitude_setpoint"] >= TICKS // 5 and counts["/thrust_setpoint"] == counts["/attitude_setpoint"]
    assert counts["/position_loop/gains"] == counts["/attitude_setpoint"]
    assert counts["/route"] == 1 and counts["/clock"] >= TICKS // 5


def test_mcap_ros2_decoder_reads_every_message(recorded):
    _, path = recorded
    n = 0
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            assert channel.message_encoding == "cdr"
            assert "offered_qos_profiles" in channel.metadata and "topic_type_hash" in channel.metadata
            n += 1
        md = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    assert n > 4 * TICKS
    assert md["rfpid"]["case"] == "figure8" and md["rfpid"]["seed"] == "2" and "config_yaml" in md["rfpid"]
    assert "rosbag2" in md


def test_analyze_of_the_recording_equals_what_the_launcher_printed(recorded):
    result, path = recorded
    printed = result.summaries()[0]
    analysed = analyze(load_flight(path))
    assert analysed["status"] == "ok"
    for key in ("reference_length_m", "flown_length_m", "length_ratio", "rmse_m", "max_error_m",
                "control_effort_rms_radps", "saturation_time_s"):
        assert analysed[key] == printed[key], key
    assert analysed["rmse_xyz_m"] == printed["rmse_xyz_m"]
    assert json.loads(json.dumps(analysed["attitude_error_range_rad"])) == printed["attitude_error_range_rad"]
