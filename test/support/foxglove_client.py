"""A Foxglove WebSocket client for tests, independent of the ``foxglove-sdk`` package it checks.

It speaks the Foxglove WebSocket protocol (github.com/foxglove/ws-protocol, ``docs/spec.md``) with
``websockets.sync.client`` and decodes payloads with other libraries than the SDK and the project
(``json``, ``google.protobuf``, ``rosbags``), so a test compares what a viewer would see with what
was logged.

Protocol facts used (checked against foxglove-sdk 0.30.3's server):

* subprotocol ``foxglove.sdk.v1``: the SDK's server answers HTTP 400 to a handshake that does not
  offer it (``foxglove.websocket.v1``, the ws-protocol reference name, is refused);
* the server sends text (JSON) messages with an ``op`` field: ``serverInfo`` first, then
  ``advertise`` (``channels``: id, topic, encoding, schemaName, schema, schemaEncoding),
  ``unadvertise`` (``channelIds``), ``status`` (level 0 info / 1 warning / 2 error, message);
* the client sends ``{"op": "subscribe", "subscriptions": [{"id": sub, "channelId": ch}]}`` and
  ``{"op": "unsubscribe", "subscriptionIds": [...]}``; subscription ids are chosen by the client;
* binary server frames, little endian: opcode 1 = message data (uint32 subscription id, uint64 log
  time [ns], payload), opcode 2 = time (uint64 server time [ns]);
* a channel's ``schema`` is a string: base64 of the bytes for the binary schema encodings
  (``protobuf``: a serialized ``FileDescriptorSet``; ``flatbuffer``), the text itself otherwise
  (``jsonschema``, ``ros2msg``).

Flow control (a stalled client): ``websockets`` reads the socket in a background thread into a
frame buffer of ``max_queue`` frames (high-water mark; low-water ``max_queue // 4``). Above the
high-water mark that thread stops calling ``recv`` on the socket until the buffer is drained below
the low-water mark (``websockets/sync/messages.py``, ``Assembler.maybe_pause``). So a client made
with ``max_queue=1`` that is never read from stops reading after its first 64 KiB socket read; the
kernel buffers then fill and the server's writes to it stall. Linux autotunes a loopback receive
buffer up to ``net.ipv4.tcp_rmem``'s maximum (tens of MB), which can hold a whole test's traffic;
``recv_buffer_bytes`` fixes ``SO_RCVBUF`` before connecting so the stall is reached after a few KB.
Keepalive pings are off (``ping_interval=None``): a client that never reads would never see the
pong and would close itself after ``ping_timeout``.

What the SDK's server does with such a client (foxglove-sdk 0.30.3, seen in
test/support/test_foxglove_client.py): ``Channel.log`` never blocks; each client has a data queue of
``message_backlog_size`` messages (default 1024) and, when it is full, the oldest message is
dropped, so on reading again the client gets what its socket buffers held, a gap, then the newest
``message_backlog_size`` messages; it stays connected. Control messages (advertise, unadvertise,
status...) have a second queue of the same size; when that one fills the server sends a status of
level 2 ("Disconnected because the message backlog on the server is full...") and closes the
connection. ``WebSocketServer.stop()`` waits for every client connection to end, and for a stalled
one it does not: close such clients (:meth:`FoxgloveClient.close` reads their backlog first)
before stopping the server.
"""

from __future__ import annotations

import base64
import json
import socket
import struct
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from urllib.parse import urlsplit

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"

OP_MESSAGE_DATA = 1
OP_TIME = 2
_MESSAGE_DATA = struct.Struct("<BIQ")   # opcode, subscription id, log time [ns]
_TIME = struct.Struct("<BQ")            # opcode, server time [ns]


@dataclass(frozen=True)
class Message:
    """One message-data frame: the channel's topic, its log time [ns] and the raw payload."""

    topic: str
    log_time_ns: int
    payload: bytes


class FoxgloveClient:
    """A connection to a Foxglove WebSocket server; use as a context manager.

    The constructor connects and reads ``serverInfo``. What the server sends later is read only in
    :meth:`wait_for_channels` and :meth:`collect`: a client on which they are never called after
    :meth:`subscribe` (with a small ``max_queue``) is a stalled client.

    Attributes:
        server_info: the ``serverInfo`` message (dict).
        channels: advertised channels by topic (the ``advertise`` dicts; removed on ``unadvertise``).
        messages: every message-data frame received so far, by topic, in arrival order.
        times: every server time [ns] received (opcode 2), in arrival order.
        statuses: every ``status`` message received (dicts).
        closed: None while open; after the server closed the connection, a one-line reason.
    """

    def __init__(self, url: str, *, max_queue: int | None = 16, recv_buffer_bytes: int | None = None,
                 open_timeout_s: float = 5.0, close_timeout_s: float = 2.0) -> None:
        """``url`` ws://host:port; ``max_queue`` frames buffered before websockets stops reading the
        socket (None: no flow control); ``recv_buffer_bytes`` the socket's SO_RCVBUF [bytes] (None:
        the kernel's autotuning); timeouts [s] of the opening and closing handshakes."""
        sock = None
        if recv_buffer_bytes is not None:
            parts = urlsplit(url)
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, recv_buffer_bytes)
            sock.settimeout(open_timeout_s)
            sock.connect((parts.hostname, parts.port))
            sock.settimeout(None)
        self._ws = connect(url, sock=sock, subprotocols=[SUBPROTOCOL], max_queue=max_queue,
                           open_timeout=open_timeout_s, close_timeout=close_timeout_s,
                           ping_interval=None, max_size=None, legacy=True)
        if self._ws.subprotocol != SUBPROTOCOL:
            self._ws.close()
            raise ConnectionError(f"server at {url} did not accept subprotocol {SUBPROTOCOL!r}")
        self.server_info: dict | None = None
        self.channels: dict[str, dict] = {}
        self._topic_by_channel_id: dict[int, str] = {}
        self._topic_by_sub_id: dict[int, str] = {}
        self._sub_id_by_topic: dict[str, int] = {}
        self._next_sub_id = 1
        self.messages: dict[str, list[Message]] = defaultdict(list)
        self.times: list[int] = []
        self.statuses: list[dict] = []
        self.others: list = []
        self.closed: str | None = None
        self._close_timeout_s = close_timeout_s
        deadline = time.monotonic() + open_timeout_s
        while self.server_info is None:
            self._receive_one(deadline)

    # ------------------------------------------------------------ connection
    def __enter__(self) -> FoxgloveClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection: the closing handshake (given up after ``close_timeout_s`` [s]),
        while the frames still arriving are read and dropped. Not while another thread reads.

        A stalled client's reader is paused behind unread frames, so without the reading it would
        not see the server's answer to its close frame and would wait the whole ``close_timeout_s``.
        """
        closer = threading.Thread(target=self._ws.close, daemon=True)
        closer.start()
        while closer.is_alive():
            try:
                self._ws.recv(timeout=0.05)
            except TimeoutError:
                pass
            except ConnectionClosed:
                break
        closer.join()

    @property
    def subprotocol(self) -> str | None:
        """The subprotocol the server accepted."""
        return self._ws.subprotocol

    @property
    def local_port(self) -> int:
        """This client's TCP port (tells it apart in the server's log lines)."""
        return self._ws.socket.getsockname()[1]

    # ------------------------------------------------------------ receiving
    def _receive_one(self, deadline: float) -> Message | None:
        """Read one server message before ``deadline`` (monotonic [s]) and file it; the Message
        when it was message data. TimeoutError past the deadline, ConnectionError once closed."""
        if self.closed is not None:
            raise ConnectionError(f"connection closed: {self.closed}")
        try:
            data = self._ws.recv(timeout=max(0.0, deadline - time.monotonic()))
        except TimeoutError:
            raise
        except ConnectionClosed as exc:
            self.closed = f"code {exc.rcvd.code if exc.rcvd else None}, reason {exc.rcvd.reason if exc.rcvd else ''!r}"
            raise ConnectionError(f"connection closed: {self.closed}") from None
        if isinstance(data, str):
            self._handle_json(json.loads(data))
            return None
        return self._handle_binary(data)

    def _handle_json(self, msg: dict) -> None:
        op = msg.get("op")
        if op == "serverInfo":
            self.server_info = msg
        elif op == "advertise":
            for channel in msg["channels"]:
                self.channels[channel["topic"]] = channel
                self._topic_by_channel_id[channel["id"]] = channel["topic"]
        elif op == "unadvertise":
            for channel_id in msg["channelIds"]:
                topic = self._topic_by_channel_id.pop(channel_id, None)
                if topic is not None:
                    self.channels.pop(topic, None)
        elif op == "status":
            self.statuses.append(msg)
        else:
            self.others.append(msg)

    def _handle_binary(self, data: bytes) -> Message | None:
        if not data:
            raise ValueError("empty binary frame from the server")
        opcode = data[0]
        if opcode == OP_MESSAGE_DATA:
            _, sub_id, log_time_ns = _MESSAGE_DATA.unpack_from(data)
            topic = self._topic_by_sub_id.get(sub_id)
            if topic is None:
                raise ValueError(f"message data for unknown subscription id {sub_id}")
            message = Message(topic, log_time_ns, bytes(data[_MESSAGE_DATA.size:]))
            self.messages[topic].append(message)
            return message
        if opcode == OP_TIME:
            self.times.append(_TIME.unpack_from(data)[1])
            return None
        self.others.append(bytes(data))
        return None

    def wait_for_channels(self, topics: Iterable[str], timeout_s: float = 5.0) -> dict[str, dict]:
        """Read until every topic in ``topics`` is advertised; their channel dicts by topic."""
        wanted = list(topics)
        deadline = time.monotonic() + timeout_s
        while not all(t in self.channels for t in wanted):
            try:
                self._receive_one(deadline)
            except TimeoutError:
                missing = [t for t in wanted if t not in self.channels]
                raise TimeoutError(f"topics not advertised within {timeout_s} s: {missing}; "
                                   f"advertised: {sorted(self.channels)}") from None
        return {t: self.channels[t] for t in wanted}

    def subscribe(self, topics: Iterable[str]) -> dict[str, int]:
        """Subscribe to advertised topics; the subscription ids by topic (KeyError names a topic
        that is not advertised)."""
        subscriptions = []
        ids = {}
        for topic in topics:
            if topic not in self.channels:
                raise KeyError(f"topic {topic!r} is not advertised; advertised: {sorted(self.channels)}")
            sub_id = self._next_sub_id
            self._next_sub_id += 1
            self._topic_by_sub_id[sub_id] = topic
            self._sub_id_by_topic[topic] = sub_id
            ids[topic] = sub_id
            subscriptions.append({"id": sub_id, "channelId": self.channels[topic]["id"]})
        self._ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
        return ids

    def unsubscribe(self, topics: Iterable[str]) -> None:
        """Unsubscribe from topics subscribed with :meth:`subscribe`."""
        ids = [self._sub_id_by_topic.pop(topic) for topic in topics]
        self._ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": ids}))

    def collect(self, until: Callable[[Message], bool] | None = None,
                timeout_s: float = 5.0) -> list[Message]:
        """Read messages; the message-data frames read by this call, in arrival order (all of them
        also go to :attr:`messages`, server times to :attr:`times`).

        ``until(message)`` is called on each message-data frame; reading stops when it is true, and
        TimeoutError (with the counts received) if that does not happen within ``timeout_s`` [s].
        Without ``until``, reading goes on for ``timeout_s`` and returns what came. If the server
        closes the connection, ConnectionError (``until`` given) or a normal return (no ``until``);
        :attr:`closed` then says why.
        """
        got: list[Message] = []
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                message = self._receive_one(deadline)
            except TimeoutError:
                if until is None:
                    return got
                counts = {topic: len(msgs) for topic, msgs in self.messages.items()}
                raise TimeoutError(f"condition not met within {timeout_s} s; received this call: "
                                   f"{len(got)}, in all by topic: {counts}") from None
            except ConnectionError:
                if until is None:
                    return got
                raise
            if message is not None:
                got.append(message)
                if until is not None and until(message):
                    return got

    def wait_until(self, predicate: Callable[[], bool], timeout_s: float = 5.0) -> None:
        """Read until ``predicate()`` (on this client's state: messages, times, channels…) is true;
        TimeoutError past ``timeout_s`` [s], ConnectionError if the server closes first."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            try:
                self._receive_one(deadline)
            except ConnectionError:
                if predicate():
                    return
                raise
            except TimeoutError:
                counts = {topic: len(msgs) for topic, msgs in self.messages.items()}
                raise TimeoutError(f"condition not met within {timeout_s} s; messages by topic: "
                                   f"{counts}, times: {len(self.times)}") from None


# ---------------------------------------------------------------- decoders
def decode_json(payload: bytes) -> dict:
    """A ``json`` channel's payload (UTF-8 JSON text)."""
    return json.loads(payload.decode("utf-8"))


_PROTOBUF_CLASSES: dict[tuple[str, str], type] = {}


def protobuf_class(channel: dict) -> type:
    """The message class of a ``protobuf`` channel, built with google.protobuf from its advertised
    schema (base64 of a FileDescriptorSet) in a fresh descriptor pool."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    if channel.get("schemaEncoding") != "protobuf":
        raise ValueError(f"channel {channel['topic']!r} has schemaEncoding "
                         f"{channel.get('schemaEncoding')!r}, not 'protobuf'")
    key = (channel["schemaName"], channel["schema"])
    if key not in _PROTOBUF_CLASSES:
        fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
        pool = descriptor_pool.DescriptorPool()
        pending = {f.name: f for f in fds.file}
        added: set[str] = set()
        while pending:   # a file goes in after the files it imports
            ready = [name for name, f in pending.items() if all(d in added for d in f.dependency)]
            if not ready:
                raise ValueError(f"schema of {channel['topic']!r}: unresolved imports in {sorted(pending)}")
            for name in ready:
                pool.Add(pending.pop(name))
                added.add(name)
        descriptor = pool.FindMessageTypeByName(channel["schemaName"])
        _PROTOBUF_CLASSES[key] = message_factory.GetMessageClass(descriptor)
    return _PROTOBUF_CLASSES[key]


def decode_protobuf(channel: dict, payload: bytes, *, as_dict: bool = False):
    """A ``protobuf`` channel's payload: the message object, or with ``as_dict`` the dict of
    ``MessageToDict`` (proto field names kept, zero scalars included; int64 fields come as
    strings there, unset message fields are left out)."""
    from google.protobuf import json_format

    message = protobuf_class(channel).FromString(payload)
    if as_dict:
        return json_format.MessageToDict(message, preserving_proto_field_name=True,
                                         always_print_fields_with_no_presence=True)
    return message


_ROS2_STORES: dict[tuple[str, str], object] = {}


def decode_ros2msg(channel: dict, payload: bytes):
    """A ``cdr`` channel's payload whose schema is ``ros2msg`` text (the root .msg, then each
    dependency after a line of 80 ``=`` and ``MSG: pkg/Type``), decoded by rosbags with a type
    store that knows only the types parsed from that text; a rosbags message dataclass."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if channel.get("schemaEncoding") != "ros2msg" or channel.get("encoding") != "cdr":
        raise ValueError(f"channel {channel['topic']!r} is {channel.get('encoding')!r} with schemaEncoding "
                         f"{channel.get('schemaEncoding')!r}, not 'cdr' with 'ros2msg'")
    key = (channel["schemaName"], channel["schema"])
    if key not in _ROS2_STORES:
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
        _ROS2_STORES[key] = store
    return _ROS2_STORES[key].deserialize_cdr(payload, channel["schemaName"])
