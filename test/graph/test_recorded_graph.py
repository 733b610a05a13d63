"""A launched run recorded to MCAP: independent readers, no loss, analysis equals the launcher."""

import json
import signal
import threading
import time

import pytest
from hand_metrics import hand_metrics
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros_graph import CONFIG_DIR
from rosbags.highlevel import AnyReader

from rfpid_bringup.launcher import launch_flight
from rfpid_experiments.run_analysis import analyze, load_flight

pytestmark = pytest.mark.graph

DURATION_S = 4.0
TICKS = int(DURATION_S * 250)


@pytest.fixture(scope="module", params=["processes", "composed"])
def recorded(tmp_path_factory, request):
    """A recorded flight with a node per process, and with the nodes composed in the launcher's
    process (the recorder stays a process of its own)."""
    folder = tmp_path_factory.mktemp(f"recorded_{request.param}")
    path = folder / "run.mcap"
    result = launch_flight(CONFIG_DIR, "figure8", "rfpid", seed=2, duration_s=DURATION_S, record=path,
                           progress=False, log_dir=folder / "logs", composed=request.param == "composed")
    assert result.vehicles[0].status == "ok"
    return result, path


@pytest.mark.slow
def test_rosbags_reads_every_message_and_nothing_was_lost(recorded):
    result, path = recorded
    counts, types = {}, {}
    with AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)   # every message deserialises
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            types[conn.topic] = conn.msgtype
    assert types["/odom"] == "nav_msgs/msg/Odometry"
    assert types["/reference"] == "trajectory_msgs/msg/MultiDOFJointTrajectory"
    assert types["/position_loop/rbf"] == "sensor_msgs/msg/JointState"
    # Lockstep publishes exactly one odometry, IMU and rotor-speed message per tick 0..TICKS (plus
    # one per re-sent tick, if a command was ever late) and one command per tick; the recorder
    # must have every one of them.
    resends = result.vehicles[0].plant_status["resends"]
    for topic in ("/odom", "/imu", "/rotor_speeds"):
        assert counts[topic] == TICKS + 1 + resends, topic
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
    flight = load_flight(path)
    analysed = analyze(flight)
    # Both sides run compute_metrics: pin them to the recorded samples with the independent oracle.
    for key, value in hand_metrics(flight.samples, flight.limits).items():
        assert printed[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    assert analysed["status"] == "ok"
    for key in ("reference_length_m", "flown_length_m", "length_ratio", "rmse_m", "max_error_m",
                "control_effort_rms_radps", "saturation_time_s"):
        assert analysed[key] == printed[key], key
    assert analysed["rmse_xyz_m"] == printed["rmse_xyz_m"]
    assert json.loads(json.dumps(analysed["attitude_error_range_rad"])) == printed["attitude_error_range_rad"]


@pytest.mark.slow
def test_a_recorder_frozen_mid_flight_still_records_every_message(tmp_path):
    """SIGSTOP the recorder for 4 s while the graph flies on (≈4000 ticks at lockstep speed): DDS
    delivers the backlog once it thaws and nothing is lost. With the former 100-deep publisher
    history this lost 2536 of the 6001 odometry messages; the same mechanism (first delivery
    failed, repair after the writer had dropped the sample) lost ticks of a CPU-starved
    launcher monitor in CI."""
    duration_s, freeze_s = 24.0, 4.0
    ticks = int(duration_s * 250)
    froze = {}

    def freeze_recorder_mid_flight(group, _env):
        recorder = group.nodes["recorder"]

        def freeze():
            if not recorder.wait_for_output("subscribed /rotor_speeds", 30.0):  # the plant publishes
                return
            time.sleep(0.3)
            froze["at"] = time.monotonic()
            recorder.signal_group(signal.SIGSTOP)
            time.sleep(freeze_s)
            recorder.signal_group(signal.SIGCONT)
            froze["for"] = time.monotonic() - froze["at"]
        threading.Thread(target=freeze, daemon=True).start()

    path = tmp_path / "frozen.mcap"
    result = launch_flight(CONFIG_DIR, "figure8", "pid", seed=0, duration_s=duration_s, record=path,
                           progress=False, log_dir=tmp_path / "logs", on_group=freeze_recorder_mid_flight)
    vehicle = result.vehicles[0]
    assert vehicle.status == "ok"
    assert froze["for"] >= freeze_s
    # The flight outlasted the moment of the freeze, so the recorder missed live ticks.
    assert vehicle.plant_status["flight_wall_s"] > 0.3
    resends = vehicle.plant_status["resends"]
    stamps = {}
    with AnyReader([path]) as reader:
        for conn, t_ns, _raw in reader.messages():
            stamps.setdefault(conn.topic, []).append(t_ns)
    for topic in ("/odom", "/imu", "/rotor_speeds"):
        assert len(stamps[topic]) == ticks + 1 + resends, topic
        assert sorted(set(stamps[topic])) == [k * 4_000_000 for k in range(ticks + 1)], topic
    assert set(range(0, ticks * 4_000_000, 4_000_000)) <= set(stamps["/rotor_command"])


@pytest.mark.graph
def test_a_full_disk_stops_the_recorded_flight_with_one_line_naming_what_is_kept(tmp_path):
    """The recorder's file stops growing mid-flight (a file-size limit set on its process: writes
    fail as on a full disk): the launch ends with one line (no node log dumped) naming the file,
    the messages and chunks intact and the recover command; recover saves exactly those."""
    import re
    import resource

    from rfpid_bringup.launcher import LaunchError
    from rfpid_recording.mcap_recovery import recover

    limit = 200 * 1024
    path = tmp_path / "full.mcap"

    def limit_the_recorders_file(group, _env):
        resource.prlimit(group.nodes["recorder"].pid, resource.RLIMIT_FSIZE, (limit, limit))

    with pytest.raises(LaunchError) as failed:
        launch_flight(CONFIG_DIR, "figure8", "pid", seed=0, duration_s=24.0, record=path, progress=False,
                      log_dir=tmp_path / "logs", on_group=limit_the_recorders_file)
    line = str(failed.value)
    assert "\n" not in line and not failed.value.detail, (line, failed.value.detail)
    said = re.fullmatch(rf"recording stopped: writing {re.escape(str(path))} failed \(File too large\); (\d+) "
                        rf"messages in (\d+) chunks are intact: `rfpid recover {re.escape(str(path))} FIXED.mcap` "
                        r"makes them a readable file", line)
    assert said, line
    report = recover(path, tmp_path / "fixed.mcap")
    assert (report.messages_saved, report.chunks_saved) == (int(said[1]), int(said[2])) and report.messages_saved > 0
