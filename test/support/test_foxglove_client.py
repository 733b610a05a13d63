"""The test Foxglove WebSocket client (test/foxglove_client.py) against real foxglove-sdk servers.

Each test starts its own SDK server on 127.0.0.1, port 0 (the bound port read from
``server.port``), with its own ``foxglove.Context`` so no channel of another test is advertised,
and stops it at the end. Clients are closed before the server: ``WebSocketServer.stop()`` waits
for every client connection to finish, and a stalled client's never does. Expected values are
the numbers logged; the payloads are decoded by the client's own decoders (json, google.protobuf
from the advertised FileDescriptorSet, rosbags from the advertised ros2msg text).

A test waits for the server to have registered a subscription (``ServerListener.on_subscribe``,
called after the client's subscription is added to the context) before logging: a message logged
on a channel nobody subscribes to is dropped.
"""

from __future__ import annotations

import json
import threading

import foxglove
import pytest
from foxglove.channels import FrameTransformsChannel
from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3
from foxglove.websocket import Capability, ServerListener
from foxglove_client import (
    SUBPROTOCOL,
    FoxgloveClient,
    decode_json,
    decode_protobuf,
    decode_ros2msg,
)
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

pytestmark = pytest.mark.process

HOST = "127.0.0.1"


class SubscriptionLog(ServerListener):
    """Counts the server's on_subscribe calls by topic; ``resend`` maps a topic to a callable run
    inside on_subscribe (to re-log a latched message)."""

    def __init__(self) -> None:
        self.count: dict[str, int] = {}
        self.client_ids: list[int] = []
        self.resend: dict[str, object] = {}
        self._cond = threading.Condition()

    def on_subscribe(self, client, channel) -> None:
        action = self.resend.get(channel.topic)
        if action is not None:
            action()
        with self._cond:
            self.count[channel.topic] = self.count.get(channel.topic, 0) + 1
            self.client_ids.append(client.id)
            self._cond.notify_all()

    def wait(self, topic: str, n: int = 1, timeout_s: float = 5.0) -> None:
        with self._cond:
            if not self._cond.wait_for(lambda: self.count.get(topic, 0) >= n, timeout_s):
                raise TimeoutError(f"{topic!r}: {self.count.get(topic, 0)} subscriptions, wanted {n}")


class Server:
    """An SDK server of its own context; ``url`` to connect to; ``stop()`` idempotent."""

    def __init__(self, **kwargs) -> None:
        self.context = foxglove.Context()
        self.listener = SubscriptionLog()
        self.server = foxglove.start_server(host=HOST, port=0, context=self.context,
                                            server_listener=self.listener, **kwargs)
        self.port = self.server.port
        assert self.port > 0
        self.url = f"ws://{HOST}:{self.port}"

    def stop(self) -> None:
        self.server.stop()


@pytest.fixture
def server():
    srv = Server()
    yield srv
    srv.stop()


def subscribed(srv: Server, client: FoxgloveClient, topics, n: int = 1) -> None:
    """Subscribe ``client`` to ``topics`` and wait until the server counts ``n`` subscriptions each."""
    client.wait_for_channels(topics)
    client.subscribe(topics)
    for topic in topics:
        srv.listener.wait(topic, n)


# ---------------------------------------------------------------- protocol
def test_the_server_speaks_the_sdk_subprotocol_only(server):
    with pytest.raises(InvalidStatus) as refused:
        connect(server.url, subprotocols=["foxglove.websocket.v1"], open_timeout=5).close()
    assert refused.value.response.status_code == 400
    with FoxgloveClient(server.url) as client:
        assert client.subprotocol == SUBPROTOCOL == "foxglove.sdk.v1"
        assert client.server_info["op"] == "serverInfo"


# ---------------------------------------------------------------- decoders
def test_json_channel_messages_come_back_with_their_log_times():
    srv = Server(capabilities=[Capability.Time])
    try:
        schema = {"type": "object", "properties": {"n": {"type": "integer"}, "label": {"type": "string"},
                                                   "xs": {"type": "array", "items": {"type": "number"}}}}
        channel = foxglove.Channel("/status", schema=schema, context=srv.context)
        logged = [({"n": 1, "label": "takeoff", "xs": [0.1, -2.5e-7]}, 0),
                  ({"n": 2, "label": "ü route", "xs": []}, 1_700_000_000_123_456_789),
                  ({"n": 3, "label": "", "xs": [1e300]}, 2**64 - 1)]
        with FoxgloveClient(srv.url) as client:
            assert "time" in client.server_info["capabilities"]
            (advertised,) = client.wait_for_channels(["/status"]).values()
            assert (advertised["encoding"], advertised["schemaEncoding"]) == ("json", "jsonschema")
            assert json.loads(advertised["schema"]) == schema
            subscribed(srv, client, ["/status"])
            for msg, t_ns in logged:
                channel.log(msg, log_time=t_ns)
            srv.server.broadcast_time(42_000_000_123)
            client.wait_until(lambda: len(client.messages["/status"]) == len(logged) and client.times)
            got = client.messages["/status"]
            assert [(decode_json(m.payload), m.log_time_ns) for m in got] == logged
            assert client.times == [42_000_000_123]
    finally:
        srv.stop()


def test_protobuf_frame_transforms_decode_to_the_logged_doubles(server):
    channel = FrameTransformsChannel("/tf", context=server.context)
    translation = (0.1, -1.0 / 3.0, 2.5e-7)
    rotation = (0.0, 0.0, 0.3826834323650898, 0.9238795325112867)   # x, y, z, w: 45° about z
    stamp = (1_700_000_000, 123_456_789)
    with FoxgloveClient(server.url) as client:
        (advertised,) = client.wait_for_channels(["/tf"]).values()
        assert (advertised["encoding"], advertised["schemaEncoding"]) == ("protobuf", "protobuf")
        assert advertised["schemaName"] == "foxglove.FrameTransforms"
        subscribed(server, client, ["/tf"])
        channel.log(FrameTransforms(transforms=[FrameTransform(
            timestamp=Timestamp(*stamp), parent_frame_id="map", child_frame_id="uav1/base_link",
            translation=Vector3(x=translation[0], y=translation[1], z=translation[2]),
            rotation=Quaternion(x=rotation[0], y=rotation[1], z=rotation[2], w=rotation[3]))]),
            log_time=5_000_000_000)
        (message,) = client.collect(until=lambda m: True)
    assert message.log_time_ns == 5_000_000_000
    decoded = decode_protobuf(advertised, message.payload)
    (tf,) = decoded.transforms
    assert (tf.parent_frame_id, tf.child_frame_id) == ("map", "uav1/base_link")
    assert (tf.timestamp.seconds, tf.timestamp.nanos) == stamp
    assert (tf.translation.x, tf.translation.y, tf.translation.z) == translation
    assert (tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w) == rotation
    as_dict = decode_protobuf(advertised, message.payload, as_dict=True)
    assert as_dict["transforms"][0]["child_frame_id"] == "uav1/base_link"
    assert as_dict["transforms"][0]["translation"]["y"] == translation[1]


def test_ros2msg_cdr_odometry_decodes_with_rosbags_to_the_encoded_numbers(server):
    from rfpid_common.cdr_codec import OdometryEncoder
    from rfpid_recording.message_definitions import definition_text

    text = definition_text("nav_msgs/msg/Odometry")
    channel = foxglove.Channel("/odom", schema=foxglove.Schema(
        name="nav_msgs/msg/Odometry", encoding="ros2msg", data=text.encode()),
        message_encoding="cdr", context=server.context)
    t_ns = 12_345_678_901
    p, q_wxyz, v, w = (1.5, -0.25, 3.0e-3), (0.9238795325112867, 0.0, 0.0, 0.3826834323650898), \
        (0.5, -1.0 / 3.0, 0.0), (0.01, 0.02, -0.7)
    payload = OdometryEncoder(frame_id="map", child_frame_id="uav1/base_link").encode(t_ns, p, q_wxyz, v, w)
    with FoxgloveClient(server.url) as client:
        (advertised,) = client.wait_for_channels(["/odom"]).values()
        assert (advertised["encoding"], advertised["schemaEncoding"]) == ("cdr", "ros2msg")
        assert advertised["schema"] == text   # text schemas travel as text, not base64
        subscribed(server, client, ["/odom"])
        channel.log(payload, log_time=t_ns)
        (message,) = client.collect(until=lambda m: True)
    assert message.payload == payload and message.log_time_ns == t_ns
    odom = decode_ros2msg(advertised, message.payload)
    assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == (12, 345_678_901)
    assert (odom.header.frame_id, odom.child_frame_id) == ("map", "uav1/base_link")
    pos, ori = odom.pose.pose.position, odom.pose.pose.orientation
    assert (pos.x, pos.y, pos.z) == p
    assert (ori.w, ori.x, ori.y, ori.z) == q_wxyz
    lin, ang = odom.twist.twist.linear, odom.twist.twist.angular
    assert (lin.x, lin.y, lin.z) == v and (ang.x, ang.y, ang.z) == w
    assert not odom.pose.covariance.any() and not odom.twist.covariance.any()


# ---------------------------------------------------------------- slow clients
N_BULK = 20_000
BACKLOG = 1024       # the SDK's default message_backlog_size (messages per client and queue)
BATCH = 500          # < BACKLOG
PAD = b"x" * 1000


def bulk(i: int) -> bytes:
    return b'{"i": %d, "pad": "%s"}' % (i, PAD)


def test_a_stalled_client_neither_blocks_logging_nor_starves_a_healthy_one(server):
    channel = foxglove.Channel("/bulk", message_encoding="json", context=server.context)
    with FoxgloveClient(server.url, max_queue=1, recv_buffer_bytes=4096) as stalled, \
            FoxgloveClient(server.url) as healthy:
        subscribed(server, stalled, ["/bulk"], n=1)
        subscribed(server, healthy, ["/bulk"], n=2)
        # ~20 MB logged while `stalled` reads nothing; `healthy` keeps up batch by batch, so its
        # backlog never holds more than BATCH messages.
        logged = 0
        for start in range(0, N_BULK, BATCH):
            for i in range(start, start + BATCH):
                channel.log(bulk(i), log_time=i + 1)
                logged += 1
            healthy.collect(until=lambda m, last=start + BATCH: m.log_time_ns == last)
        assert logged == N_BULK            # log() never waited for the stalled client
        assert [m.log_time_ns for m in healthy.messages["/bulk"]] == list(range(1, N_BULK + 1))
        assert decode_json(healthy.messages["/bulk"][-1].payload)["i"] == N_BULK - 1

        # The stalled client was not disconnected: once it reads, the newest messages are there
        # (the SDK drops the oldest from a full backlog), in order, with the older ones missing.
        assert stalled.messages["/bulk"] == [] and stalled.closed is None
        stalled.collect(until=lambda m: m.log_time_ns == N_BULK)
        seen = [decode_json(m.payload)["i"] for m in stalled.messages["/bulk"]]
        assert seen == sorted(set(seen))
        assert len(seen) < N_BULK
        assert seen[-BACKLOG:] == list(range(N_BULK - BACKLOG, N_BULK))
        assert stalled.closed is None and stalled.statuses == []
        channel.log(bulk(N_BULK), log_time=N_BULK + 1)
        for client in (stalled, healthy):
            (after,) = client.collect(until=lambda m: True)
            assert after.log_time_ns == N_BULK + 1


def test_a_stalled_client_is_disconnected_when_its_control_backlog_fills():
    """Advertisements go through the control queue; when a stalled client's socket buffers (a few
    MB) and its 16-message control queue are full, the SDK disconnects it after a level-2 status,
    where data messages would only be dropped. 200 advertisements of ~100 kB each cannot all fit."""
    srv = Server(message_backlog_size=16)
    try:
        big_schema = {"type": "object", "description": "x" * 100_000}
        with FoxgloveClient(srv.url, max_queue=1, recv_buffer_bytes=4096) as stalled:
            channels = [foxglove.Channel(f"/late/{k}", schema=big_schema, context=srv.context)
                        for k in range(200)]
            stalled.wait_until(lambda: stalled.closed is not None)
            assert stalled.statuses[-1]["level"] == 2
            assert "backlog on the server is full" in stalled.statuses[-1]["message"]
            assert len(stalled.channels) < len(channels)
    finally:
        srv.stop()


# ---------------------------------------------------------------- SDK facts the bridge relies on
def test_servers_of_separate_contexts_are_independent():
    a, b = Server(), Server()
    try:
        only_a = foxglove.Channel("/only_a", message_encoding="json", context=a.context)
        foxglove.Channel("/only_b", message_encoding="json", context=b.context)
        same_a = foxglove.Channel("/same", message_encoding="json", context=a.context)
        same_b = foxglove.Channel("/same", message_encoding="json", context=b.context)
        with FoxgloveClient(a.url) as ca, FoxgloveClient(b.url) as cb:
            ca.wait_for_channels(["/only_a", "/same"])
            cb.wait_for_channels(["/only_b", "/same"])
            subscribed(a, ca, ["/same", "/only_a"])
            subscribed(b, cb, ["/same"])
            same_a.log({"from": "a"}, log_time=1)
            same_b.log({"from": "b"}, log_time=2)
            only_a.log({"from": "a only"}, log_time=3)
            ca.collect(until=lambda m: m.log_time_ns == 3)
            cb.collect(until=lambda m: m.log_time_ns == 2)
            assert "/only_a" not in cb.channels and "/only_b" not in ca.channels
            assert [decode_json(m.payload) for m in ca.messages["/same"]] == [{"from": "a"}]
            assert [decode_json(m.payload) for m in cb.messages["/same"]] == [{"from": "b"}]
    finally:
        a.stop()
        b.stop()


def test_on_subscribe_can_relog_a_latched_message_to_a_new_subscriber(server):
    """Logging inside on_subscribe reaches the new subscriber (the SDK adds the subscription to the
    context before calling back). The Python ``Client`` has no sink id (only ``id``), so the re-log
    goes to every subscriber: the earlier one gets a duplicate."""
    channel = foxglove.Channel("/static", message_encoding="json", context=server.context)
    server.listener.resend["/static"] = lambda: channel.log(b'{"latched": true}', log_time=7)
    channel.log(b'{"latched": true}', log_time=7)      # no subscriber yet: dropped
    with FoxgloveClient(server.url) as first, FoxgloveClient(server.url) as second:
        subscribed(server, first, ["/static"], n=1)
        (got,) = first.collect(until=lambda m: True)
        assert (decode_json(got.payload), got.log_time_ns) == ({"latched": True}, 7)
        subscribed(server, second, ["/static"], n=2)
        (got,) = second.collect(until=lambda m: True)
        assert (decode_json(got.payload), got.log_time_ns) == ({"latched": True}, 7)
        first.collect(until=lambda m: True)             # the duplicate
        assert len(first.messages["/static"]) == 2
    # If this fails, the SDK now gives the client's sink id: re-log with ``sink_id=`` to that one only.
    assert not hasattr(foxglove.websocket.Client, "sink_id")
