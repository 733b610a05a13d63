"""The Foxglove bridge node: a Foxglove WebSocket server (foxglove-sdk) that shows the running graph.

``rfpid launch --foxglove [PORT]`` starts it beside the graph (a process of its own, also with
``--composed``); ``ros2 run rfpid_bringup rfpid_foxglove_bridge --ros-args -p port:=8765`` bridges
any graph of the domain. It subscribes to every topic of the graph as it appears (re-checked every
``discovery_interval_s``, as the recorder does), raw, and hands each message to
:class:`rfpid_bringup.foxglove_bridge.FoxgloveBridge`: forwarded as it is, plus the 3-D scene and
the named scalar channels.

It never gates the lockstep: its readers keep the last ``qos_depth`` samples (keep-last, so a
writer never waits for them) and the SDK drops a slow client's oldest messages instead of
waiting for it. ``foxglove_bridge/status`` (std_msgs/String, latched) says where it listens:
JSON ``{"url": "ws://HOST:PORT", "host", "port", "clients", "dropped"}``, again whenever the
number of clients changes (checked every ``discovery_interval_s``).
"""

from __future__ import annotations

import json
import sys

from rclpy.node import Node
from std_msgs.msg import String

from rfpid_bringup.foxglove_bridge import AirframeShape, BridgeServer
from rfpid_common import quadrotor_params, sim_timing
from rfpid_common.parameter_spec import ParamSpec
from rfpid_common.ros_interface import leading_stamp_ns
from rfpid_common.ros_node_support import LATCHED, SpecParameters, run_node
from rfpid_recording.message_definitions import DefinitionNotFoundError, full_type_name, message_class
from rfpid_recording.recorder_node import EXCLUDED_TOPICS, hidden_topic, stamp_source, subscription_qos

NODE_NAME = "foxglove_bridge"
DEFAULT_PORT = 8765
NODE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("host", "127.0.0.1", "address the WebSocket server binds to (0.0.0.0: every interface, so "
              "another machine can connect)"),
    ParamSpec("port", DEFAULT_PORT, "TCP port of the WebSocket server (0: any free port; the status says which)",
              lo=0, hi=65535),
    ParamSpec("scene_rate_hz", 50.0, "airframe, reference point, tracking error and wind per second of sim time",
              lo=0.0, lo_open=True, hi=10000.0),
    ParamSpec("trail_rate_hz", 5.0, "trail re-sent per second of sim time", lo=0.0, lo_open=True, hi=1000.0),
    ParamSpec("message_backlog_size", 4096, "messages queued per client before its oldest are dropped",
              lo=16, hi=1_000_000),
    ParamSpec("qos_depth", 1000, "samples each subscription keeps (keep-last: the graph never waits for them)",
              lo=1, hi=100_000),
    ParamSpec("discovery_interval_s", 0.5, "look for new topics every this many wall seconds [s]", lo=0.05, hi=60.0),
)
SPECS = quadrotor_params.SPECS + sim_timing.SPECS + NODE_SPECS


class FoxgloveBridgeNode(Node):
    """The bridge node (see the module docstring)."""

    def __init__(self, args=None, **node_options):
        super().__init__(NODE_NAME, **node_options)
        self.params = SpecParameters(self, SPECS, read_only=[s.name for s in SPECS])
        v = self.params.values
        self.served = BridgeServer(v["host"], v["port"], shape=AirframeShape.from_params(v),
                                   scene_rate_hz=v["scene_rate_hz"], trail_rate_hz=v["trail_rate_hz"],
                                   message_backlog_size=v["message_backlog_size"])
        self.bridge = self.served.bridge
        self.subscribed: dict[str, object] = {}
        self.refused: set[str] = set()
        self.latest_clock_ns = 0
        self.pub_status = self.create_publisher(String, "~/status", LATCHED)
        self.own = {self.resolve_topic_name("~/status")}
        self._status_sent = None
        self.publish_status()
        self.get_logger().info(f"Foxglove WebSocket server at {self.served.url}")
        self.discover()
        self.create_timer(v["discovery_interval_s"], self.discover)

    def discover(self) -> None:
        """Subscribe to every topic that has appeared; publish the status if the clients changed."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscribed or topic in self.refused or topic in EXCLUDED_TOPICS or topic in self.own \
                    or hidden_topic(topic):
                continue
            self._subscribe(topic, types)
        self.publish_status()

    def _subscribe(self, topic: str, types: list[str]) -> None:
        infos = self.get_publishers_info_by_topic(topic)
        if not infos:
            return
        type_name = full_type_name(sorted(types)[0])
        try:
            cls = message_class(type_name)
            self.bridge.definition(type_name)
        except (ImportError, AttributeError, ValueError, DefinitionNotFoundError) as err:
            self.refused.add(topic)
            self.get_logger().warning(f"{topic}: not bridged: type {type_name} is not installed here ({err})")
            return
        self.bridge.advertise(topic, type_name)   # a client can subscribe before the first message
        qos = subscription_qos([i.qos_profile for i in infos], self.params.values["qos_depth"])
        from_header = stamp_source(type_name, cls)
        message = self.bridge.message

        def on_message(data: bytes) -> None:   # log time as the recorder takes it
            t_ns = leading_stamp_ns(data) if from_header in ("clock", "header") else None
            if from_header == "clock" and t_ns is not None:
                self.latest_clock_ns = t_ns
            message(topic, type_name, data, self.latest_clock_ns if t_ns is None else t_ns)
        self.subscribed[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)

    def publish_status(self) -> None:
        status = {"url": self.served.url, "host": self.served.host, "port": self.served.port,
                  "clients": self.served.clients, "dropped": self.bridge.dropped}
        if status != self._status_sent:
            self._status_sent = status
            self.pub_status.publish(String(data=json.dumps(status)))

    def close(self) -> None:
        self.served.stop()


def main(args: list[str] | None = None) -> int:
    return run_node(lambda a: FoxgloveBridgeNode(a), args)


if __name__ == "__main__":
    sys.exit(main())
