"""The Foxglove bridge as a viewer sees it: a real WebSocket client (test/foxglove_client.py, which
decodes with google.protobuf, rosbags and json, not with the SDK) on a launched graph and on
``rfpid replay --foxglove``; the recording of the same flight, read with rosbags, is the oracle.

- live, two vehicles: the advertised channels, decoded poses equal to the recorded odometry of the
  same ticks, two separate frames ``uav1/base_link`` and ``uav2/base_link`` whose odom frames sit
  on the start grid, the named gain channels equal to ``position_loop/gains``, forwarded topics
  byte for byte;
- replay: the same, for every tick of the recording;
- a client that stops reading: the flight equals its headless twin and the recording holds every tick.
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from foxglove_client import FoxgloveClient, decode_json, decode_protobuf, decode_ros2msg
from ros_graph import CONFIG_DIR
from rosbags.highlevel import AnyReader

from rfpid_bringup.launcher import launch_flight
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop

pytestmark = pytest.mark.graph

SPACING_M = 6.0
TICK_NS = 4_000_000


def recorded(path) -> dict[str, list[tuple[int, bytes, object]]]:
    """Every message of a recording by topic: (log time, raw CDR, rosbags message)."""
    out: dict = {}
    with AnyReader([path]) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                (timestamp, bytes(raw), reader.deserialize(raw, connection.msgtype)))
    return out


class Viewer:
    """A client in a thread of its own that subscribes to every channel as it is advertised and
    reads until told to stop (then until the server has been quiet for a second)."""

    def __init__(self, url: str):
        self.client = FoxgloveClient(url, max_queue=None)
        self.stop = threading.Event()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        subscribed: set[str] = set()
        try:
            while self.client.closed is None:
                new = [t for t in self.client.channels if t not in subscribed]
                if new:
                    self.client.subscribe(new)
                    subscribed |= set(new)
                got = self.client.collect(timeout_s=1.0 if self.stop.is_set() else 0.05)
                if self.stop.is_set() and not got:
                    return
        except BaseException as err:  # noqa: BLE001 - handed to the test
            self.error = err

    def finish(self, timeout_s: float = 60.0) -> FoxgloveClient:
        self.stop.set()
        self.thread.join(timeout_s)
        assert not self.thread.is_alive(), "the viewer did not finish"
        assert self.error is None, repr(self.error)
        return self.client


def decoded_transforms(client: FoxgloveClient, namespace: str) -> dict[str, dict[int, object]]:
    """{child frame: {stamp ns: FrameTransform}} of a vehicle's transforms channel."""
    topic = f"{namespace}/foxglove/transforms"
    out: dict[str, dict[int, object]] = {}
    for message in client.messages[topic]:
        for tf in decode_protobuf(client.channels[topic], message.payload).transforms:
            stamp = tf.timestamp.seconds * 1_000_000_000 + tf.timestamp.nanos
            assert stamp == message.log_time_ns
            out.setdefault(tf.child_frame_id, {})[stamp] = tf
    return out


def check_poses(client: FoxgloveClient, bag: dict, namespace: str, odom: str, base: str, origin, *,
                every_tick: bool) -> int:
    """Each decoded pose equals the recorded odometry of its tick; the odom frame sits at
    ``origin`` in map. Returns how many ticks were compared."""
    transforms = decoded_transforms(client, namespace)
    odometry = {t: msg for t, _, msg in bag[f"{namespace}/odom"]}
    poses = transforms[base]
    assert poses, f"no pose of {base}"
    for stamp, tf in poses.items():
        assert tf.parent_frame_id == odom
        p, q = odometry[stamp].pose.pose.position, odometry[stamp].pose.pose.orientation
        assert (tf.translation.x, tf.translation.y, tf.translation.z) == (p.x, p.y, p.z)
        assert (tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w) == (q.x, q.y, q.z, q.w)
    if odom != "map":   # placed on the start grid (from the vehicle's odom_origin on)
        assert transforms[odom]
        for tf in transforms[odom].values():
            assert tf.parent_frame_id == "map"
            assert (tf.translation.x, tf.translation.y, tf.translation.z) == tuple(origin)
            assert (tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w) == (0.0, 0.0, 0.0, 1.0)
    if every_tick:
        assert set(poses) == set(odometry)
    else:   # live: the viewer subscribed once the plant's channels were offered, and a client that
        # falls more than the SDK's backlog behind loses its oldest messages: most ticks, the last one
        assert len(poses) >= 0.5 * len(odometry) and max(poses) == max(odometry)
    return len(poses)


def check_gains(client: FoxgloveClient, bag: dict, namespace: str) -> int:
    """The named gain channels equal ``position_loop/gains`` of the same stamps, name by name."""
    recorded_gains = {t: dict(zip(msg.name, msg.position)) for t, _, msg in bag[f"{namespace}/position_loop/gains"]}
    messages = client.messages[f"{namespace}/foxglove/gains"]
    assert messages
    for message in messages:
        named = decode_json(message.payload)
        expected = recorded_gains[message.log_time_ns]
        assert {f"{axis}.{k}": v for axis, gains in named.items() for k, v in gains.items()} == expected
    rbf = client.messages[f"{namespace}/foxglove/rbf"]
    recorded_rbf = {t: dict(zip(msg.name, msg.position)) for t, _, msg in bag[f"{namespace}/position_loop/rbf"]}
    assert rbf and all(decode_json(m.payload)["x"]["rbf_jacobian"] == recorded_rbf[m.log_time_ns]["x.rbf_jacobian"]
                       for m in rbf)
    return len(messages)


def check_forwarded(client: FoxgloveClient, bag: dict, topic: str) -> None:
    """A forwarded topic: ros2msg schema, CDR bytes equal to the recorded ones of the same stamp."""
    channel = client.channels[topic]
    assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg")
    raw = {t: data for t, data, _ in bag[topic]}
    assert client.messages[topic]
    for message in client.messages[topic]:
        assert message.payload == raw[message.log_time_ns]
    last = client.messages[topic][-1]
    stamp = decode_ros2msg(channel, last.payload).header.stamp      # decodes with the advertised schema
    assert stamp.sec * 1_000_000_000 + stamp.nanosec == last.log_time_ns


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """Two RFPID vehicles launched with --foxglove 0 and recorded, watched by a viewer that
    connects as soon as the launcher announces the address (before the plants start)."""
    tmp = tmp_path_factory.mktemp("foxglove_live")
    record = tmp / "run.mcap"
    viewers: list[Viewer] = []
    lines: list[str] = []

    def announce(line: str) -> None:
        lines.append(line)
        found = re.search(r"foxglove: (ws://\S+)", line)
        if found:
            viewers.append(Viewer(found.group(1)))

    result = launch_flight(CONFIG_DIR, "figure8", "rfpid", seed=2, duration_s=2.0, vehicles=2, progress=False,
                           log_dir=tmp / "logs", record=record, foxglove=0, announce=announce,
                           start_spacing_m=SPACING_M)
    assert len(viewers) == 1, lines
    client = viewers[0].finish()
    client.close()
    return result, client, recorded(record), record, lines


@pytest.mark.slow
def test_launch_announces_the_domain_and_the_foxglove_address_before_the_flight(live):
    result, _, _, _, lines = live
    assert lines[0].startswith(f"graph: ROS_DOMAIN_ID={result.domain_id} (localhost only), logs in ")
    assert re.fullmatch(r"foxglove: ws://127\.0\.0\.1:\d+ .*", lines[1])
    assert result.foxglove_url == re.search(r"ws://\S+", lines[1]).group(0)
    assert [v.status for v in result.vehicles] == ["ok", "ok"]


def test_live_client_sees_every_topic_and_each_vehicles_scene_channels(live):
    _, client, bag, _, _ = live
    for topic in bag:   # every recorded topic is offered as it is
        if not topic.startswith(("/recorder/", "/foxglove_bridge/")):   # the observers' own
            assert topic in client.channels, topic
    for ns in ("/uav1", "/uav2"):
        for name, schema in (("transforms", "foxglove.FrameTransforms"), ("airframe", "foxglove.SceneUpdate"),
                             ("trail", "foxglove.SceneUpdate"), ("reference_point", "foxglove.SceneUpdate"),
                             ("route", "foxglove.SceneUpdate"), ("gains", "rfpid.gains"), ("fuzzy", "rfpid.fuzzy"),
                             ("rbf", "rfpid.rbf"), ("tracking_error", "rfpid.tracking_error")):
            channel = client.channels[f"{ns}/foxglove/{name}"]
            assert channel["schemaName"] == schema
            assert client.messages[f"{ns}/foxglove/{name}"], name
        assert f"{ns}/foxglove/obstacles" not in client.channels   # the figure-8 has none


def test_live_poses_equal_the_odometry_of_the_same_ticks_in_two_separate_frames(live):
    _, client, bag, _, _ = live
    n1 = check_poses(client, bag, "/uav1", "uav1/odom", "uav1/base_link", (0.0, 0.0, 0.0), every_tick=False)
    n2 = check_poses(client, bag, "/uav2", "uav2/odom", "uav2/base_link", (SPACING_M, 0.0, 0.0), every_tick=False)
    assert n1 > 100 and n2 > 100


def test_live_named_gains_equal_position_loop_gains(live):
    _, client, bag, _, _ = live
    assert check_gains(client, bag, "/uav1") > 10 and check_gains(client, bag, "/uav2") > 10


def test_live_forwarded_topics_are_the_graphs_bytes(live):
    _, client, bag, _, _ = live
    for topic in ("/uav1/odom", "/uav2/reference", "/uav1/position_loop/gains"):
        check_forwarded(client, bag, topic)


def test_live_tracking_error_is_reference_minus_pose_of_the_same_tick(live):
    _, client, bag, _, _ = live
    reference = {t: msg.points[0].transforms[0].translation for t, _, msg in bag["/uav2/reference"]}
    odometry = {t: msg.pose.pose.position for t, _, msg in bag["/uav2/odom"]}
    errors = client.messages["/uav2/foxglove/tracking_error"]
    assert errors
    for message in errors:
        e, t = decode_json(message.payload), message.log_time_ns
        assert t % (5 * TICK_NS) == 0                          # on the scene grid (50 Hz)
        expected = [getattr(reference[t], a) - getattr(odometry[t], a) for a in "xyz"]
        assert [e["x"], e["y"], e["z"]] == expected
        assert e["norm"] == pytest.approx(float(np.linalg.norm(expected)), rel=1e-15)


def test_replay_serves_every_tick_of_the_recording(live, tmp_path):
    _, _, bag, record, _ = live
    proc = subprocess.Popen([sys.executable, "-m", "rfpid_bringup.cli", "replay", str(record), "--foxglove", "0",
                             "--rate", "1", "--quiet"], stderr=subprocess.PIPE, text=True)
    try:
        line = ""
        deadline = time.monotonic() + 60
        while "ws://" not in line and time.monotonic() < deadline:
            line = proc.stderr.readline()
            assert line or proc.poll() is None, "replay ended before serving"
        url = re.search(r"ws://[\d.]+:\d+", line).group(0)
        client = FoxgloveClient(url, max_queue=None)
        assert client.server_info["name"] == "rfpid"
        # Replay advertises every channel before it plays, and plays once a client subscribes.
        client.wait_for_channels(["/uav1/odom", "/uav2/foxglove/transforms", "/uav1/foxglove/gains"])
        client.subscribe(list(client.channels))
        client.collect(timeout_s=120.0)   # until the server closes the connection
        assert client.closed is not None
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    check_poses(client, bag, "/uav1", "uav1/odom", "uav1/base_link", (0.0, 0.0, 0.0), every_tick=True)
    check_poses(client, bag, "/uav2", "uav2/odom", "uav2/base_link", (SPACING_M, 0.0, 0.0), every_tick=True)
    assert len(client.messages["/uav1/foxglove/gains"]) == len(bag["/uav1/position_loop/gains"])
    check_gains(client, bag, "/uav1")
    check_forwarded(client, bag, "/uav2/odom")
    assert len(client.messages["/uav2/foxglove/route"]) >= 1
    assert client.times and client.times == sorted(client.times)    # the Time capability: sim time


@pytest.mark.slow
def test_a_client_that_stops_reading_loses_nothing_of_the_flight_or_the_recording(tmp_path):
    record = tmp_path / "run.mcap"
    stalled: list[FoxgloveClient] = []
    threads: list[threading.Thread] = []

    def subscribe_then_stall(client: FoxgloveClient) -> None:
        # Once the plant's channels are offered, subscribe to everything, then never read again:
        # websockets stops reading the socket once one frame is queued, the kernel buffer is 4 KB.
        client.wait_for_channels(["/odom", "/foxglove/transforms", "/imu"], timeout_s=60.0)
        client.subscribe(list(client.channels))

    def announce(line: str) -> None:
        found = re.search(r"foxglove: (ws://\S+)", line)
        if found:
            client = FoxgloveClient(found.group(1), max_queue=1, recv_buffer_bytes=4096)
            stalled.append(client)
            threads.append(threading.Thread(target=subscribe_then_stall, args=(client,), daemon=True))
            threads[-1].start()

    duration = 12.0   # long enough to overflow the kernel's socket buffers and the SDK's backlog
    result = launch_flight(CONFIG_DIR, "figure8", "pid", seed=1, duration_s=duration, progress=False,
                           log_dir=tmp_path / "logs", record=record, foxglove=0, announce=announce)
    assert stalled
    threads[0].join(5.0)
    vehicle = result.vehicles[0]
    twin = ClosedLoop(load_run_setup(CONFIG_DIR, "figure8", "pid", 1, duration)).run()
    assert vehicle.status == twin.status == "ok"
    assert np.array_equal(vehicle.samples.position_m, twin.samples.position_m)
    assert np.array_equal(vehicle.samples.rotor_command_radps, twin.samples.rotor_command_radps)
    bag = recorded(record)
    n_ticks = int(round(duration * 250)) + 1
    for topic in ("/odom", "/reference", "/rotor_command", "/rotor_speeds", "/imu"):
        stamps = sorted({t for t, _, _ in bag[topic]})
        assert stamps[:n_ticks] == [k * TICK_NS for k in range(n_ticks)], topic
    # It really stalled: the server dropped what did not fit its backlog (or closed the connection),
    # so what the client can still read is less than the flight.
    client = stalled[0]
    try:
        client.collect(timeout_s=2.0)
    finally:
        client.close()
    print("stalled client:", {t: len(m) for t, m in client.messages.items() if len(m) > 5}, client.closed)
    assert "/odom" in client.channels and len(client.messages["/odom"]) < n_ticks
