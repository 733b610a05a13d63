"""The Foxglove bridge: a flight's messages as the channels of a Foxglove SDK WebSocket server.

What a Foxglove app connected to the server sees (docs/architecture.md, "Watching a flight in
Foxglove"; the channel table of docs/reference.md is :func:`channels_markdown_table`):

- **every topic of the graph as it is**: its ROS 2 name, schema ``ros2msg`` (the full message
  definition), encoding ``cdr``, the very bytes the graph published or the recording holds;
- **a 3-D scene per vehicle**, under ``<ns>/foxglove/``: the frame transforms ``map → <ns>/odom``
  (the vehicle's place on the start grid, from its ``odom_origin``, once that has arrived) and
  ``<ns>/odom → <ns>/base_link`` (the vehicle's pose, every tick; with one vehicle ``map →
  base_link``), the
  airframe (body, two crossed arms, four rotors coloured by speed), the flown trail, the reference
  point, the route and the urban obstacles;
- **named scalars as JSON** (tracking error per axis, the position-PID gains, the fuzzy outputs, the
  RBF compensation and Jacobian, the wind), so that a Plot panel picks ``/foxglove/gains.x.kp`` by
  name instead of ``position[0]`` of a JointState.

The pose is the true state: ``ground_truth/odom`` when the vehicle publishes it (a scenario with a
sensor model), else ``odom``. Every scene message is stamped with the sim time of the tick it shows.

It never gates the flight: :meth:`FoxgloveBridge.message` only decodes and hands bytes to the SDK,
whose ``log`` queues them for each client (a client that stops reading loses its oldest messages,
at most ``message_backlog_size`` are kept for it); a message it cannot decode is counted in
``dropped`` and skipped. No rclpy here: the bridge node (:mod:`rfpid_bringup.foxglove_bridge_node`)
feeds it from DDS, ``rfpid replay --foxglove`` from a recording.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Callable

import foxglove
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from rfpid_common import quadrotor_params
from rfpid_common.cdr_codec import (
    CdrLayoutError,
    decode_joint_state,
    decode_odometry,
    decode_reference,
    decode_vector3_stamped,
)
from rfpid_common.message_checks import all_finite
from rfpid_common.ros_interface import ROTOR_NAMES, TOPIC_BY_NAME, vehicle_frames

_NS = 1_000_000_000
#: The leaf names of the graph topics the scene reads, longest first (``ground_truth/odom``
#: before ``odom``), to split a topic into vehicle namespace and leaf.
_LEAVES = sorted((name for name in TOPIC_BY_NAME if not name.startswith("/")), key=len, reverse=True)


@dataclass(frozen=True)
class BridgeChannel:
    """A channel the bridge adds, per vehicle, under ``<ns>/foxglove/``."""

    name: str
    schema: str
    frame: str
    units: str
    rate: str
    content: str


CHANNELS: tuple[BridgeChannel, ...] = (
    BridgeChannel("transforms", "foxglove.FrameTransforms", "map → uavN/odom → uavN/base_link", "m", "every tick",
                  "the start-grid place of the vehicle's odom frame and the vehicle's pose (one vehicle: map → "
                  "base_link)"),
    BridgeChannel("airframe", "foxglove.SceneUpdate", "uavN/base_link", "m", "scene rate",
                  "body, two crossed arms of the airframe's arm length, four rotors coloured by speed (blue: "
                  "stopped, green: half, red: the rotor-speed bound)"),
    BridgeChannel("trail", "foxglove.SceneUpdate", "uavN/odom", "m", "trail rate", "the flown path so far"),
    BridgeChannel("reference_point", "foxglove.SceneUpdate", "uavN/odom", "m", "scene rate",
                  "the reference position of the tick"),
    BridgeChannel("route", "foxglove.SceneUpdate", "uavN/odom", "m", "once (again to every new client)",
                  "the whole reference route"),
    BridgeChannel("obstacles", "foxglove.SceneUpdate", "uavN/odom", "m", "once (urban case; again to every new "
                  "client)", "the urban case's box obstacles"),
    BridgeChannel("tracking_error", "JSON", "uavN/odom", "m", "scene rate",
                  "`x`, `y`, `z`, `norm`: reference − position of the same tick (the paper's e)"),
    BridgeChannel("gains", "JSON", "-", "1/s, 1/s^2, -", "every position tick",
                  "`x.kp`, `x.ki`, `x.kd`, `y.kp`, …: the position-PID gains in use (`position_loop/gains`)"),
    BridgeChannel("fuzzy", "JSON", "-", "-", "every position tick (FPID, RFPID)",
                  "`x.kp0`, `x.ki0`, `x.kd0`, …, `x.rule_01`…: fuzzy outputs and rule activations "
                  "(`position_loop/fuzzy`)"),
    BridgeChannel("rbf", "JSON", "-", "-", "every position tick (RFPID)",
                  "`x.kp1`, `x.ki1`, `x.kd1`, `x.rbf_jacobian`, `x.identification_error`, `x.resets` "
                  "(`position_loop/rbf`)"),
    BridgeChannel("telemetry", "JSON", "-", "the law's", "every position tick (a position law that names telemetry)",
                  "the position law's named values, e.g. `a_cmd.x` (`position_loop/telemetry`: a controller "
                  "plug-in's `telemetry`)"),
    BridgeChannel("attitude_telemetry", "JSON", "-", "the law's", "every tick (an attitude law that names telemetry)",
                  "the attitude law's named values (`attitude_loop/telemetry`)"),
    BridgeChannel("wind", "JSON", "uavN/odom", "m/s", "scene rate, when the scenario has wind",
                  "`x`, `y`, `z`, `speed`: the wind at the vehicle"),
)
_CHANNEL_BY_NAME = {c.name: c for c in CHANNELS}
#: The channels each graph topic (by leaf name) feeds; they are advertised with it.
FEEDS = {"odom": ("transforms", "airframe", "trail"), "ground_truth/odom": ("transforms", "airframe", "trail"),
         "reference": ("reference_point", "tracking_error"), "route": ("route",), "obstacles": ("obstacles",),
         "position_loop/gains": ("gains",), "position_loop/fuzzy": ("fuzzy",), "position_loop/rbf": ("rbf",),
         "position_loop/telemetry": ("telemetry",), "attitude_loop/telemetry": ("attitude_telemetry",),
         "wind": ("wind",)}
#: Scene channels offered only once their topic brings something to show: every route's trajectory
#: node latches an ``obstacles`` array, empty without obstacles.
OPENED_ON_CONTENT = frozenset({"obstacles"})
#: Rotor positions in base_link (FLU) per unit arm length, eq. (3) numbering (rfpid_common.rotor_mixing).
_ROTOR_XY = ((1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0))
_TRAIL_POINTS_MAX = 5000


def channel_topic(namespace: str, name: str) -> str:
    """``/foxglove/gains`` (one vehicle), ``/uav2/foxglove/gains``."""
    return f"{namespace.rstrip('/')}/foxglove/{name}"


def channels_markdown_table() -> str:
    """docs/reference.md's table of the channels the bridge adds (a test keeps the document equal to it)."""
    lines = ["| channel | schema | frame | units | rate | content |", "|---|---|---|---|---|---|"]
    lines += [f"| `<ns>/foxglove/{c.name}` | `{c.schema}` | {c.frame} | {c.units} | {c.rate} | {c.content} |"
              for c in CHANNELS]
    return "\n".join(lines)


def split_topic(topic: str) -> tuple[str, str] | None:
    """(vehicle namespace, leaf) of a graph topic: ``/uav2/ground_truth/odom`` → (``/uav2``,
    ``ground_truth/odom``), ``/odom`` → (``""``, ``odom``); None for other topics."""
    for leaf in _LEAVES:
        if topic.endswith("/" + leaf):
            namespace = topic[:-len(leaf) - 1]
            if not namespace or namespace.startswith("/"):
                return namespace, leaf
    return None


@dataclass(frozen=True)
class AirframeShape:
    """What the airframe drawing needs: arm length r [m] (eq. 3) and the rotor-speed bound [rad/s]."""

    arm_length_m: float = quadrotor_params.DEFAULTS["arm_length_m"]
    rotor_speed_max_radps: float = quadrotor_params.DEFAULTS["rotor_speed_max_radps"]

    @classmethod
    def from_params(cls, values) -> "AirframeShape":
        return cls(float(values["arm_length_m"]), float(values["rotor_speed_max_radps"]))

    @classmethod
    def from_recording(cls, metadata: dict) -> "AirframeShape":
        """The shape of a run launched by ``rfpid launch``, from its ``rfpid`` metadata record (the
        ``uav.yaml`` it flew, inside ``config_yaml``); the defaults for any other recording."""
        import yaml

        text = metadata.get("config_yaml", "")
        sections, name = {}, None
        for line in text.splitlines(keepends=True):
            if line.startswith("# ") and line.rstrip().endswith(".yaml"):
                name = line[2:].strip()
                sections[name] = ""
            elif name is not None:
                sections[name] += line
        try:
            values = (yaml.safe_load(sections.get("uav.yaml", "")) or {}).get("/**", {}).get("ros__parameters", {})
            return cls(float(values.get("arm_length_m", cls.arm_length_m)),
                       float(values.get("rotor_speed_max_radps", cls.rotor_speed_max_radps)))
        except (yaml.YAMLError, AttributeError, TypeError, ValueError):
            return cls()


def named_values(names, values) -> dict:
    """``{"x": {"kp": …}, …}`` of JointState names ``x.kp`` …; a name without a dot stays flat. A
    non-finite value becomes ``null`` (JSON has no NaN)."""
    out: dict = {}
    for name, value in zip(names, values):
        value = float(value) if math.isfinite(value) else None
        head, dot, leaf = name.partition(".")
        if dot:
            out.setdefault(head, {})[leaf] = value
        else:
            out[name] = value
    return out


def rotor_rgba(speed_radps: float, speed_max_radps: float) -> tuple[float, float, float, float]:
    """Blue (stopped) → green (half the bound) → red (the bound), linear in speed; (r, g, b, a)."""
    f = min(max(speed_radps / speed_max_radps, 0.0), 1.0) if math.isfinite(speed_radps) else 1.0
    if f < 0.5:
        u = f / 0.5
        return 0.1, 0.3 + 0.6 * u, 1.0 - 0.8 * u, 0.85
    u = (f - 0.5) / 0.5
    return 0.1 + 0.9 * u, 0.9 - 0.75 * u, 0.2 - 0.1 * u, 0.85


def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(*divmod(int(t_ns), _NS))


def _vector(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _point(v) -> Point3:
    return Point3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _object(properties, extra: bool = False) -> dict:
    schema = {"type": "object", "properties": {name: {"type": ["number", "null"]} for name in properties}}
    if extra:
        schema["additionalProperties"] = {"type": ["number", "null"]}
    return schema


def _per_axis(names, extra: bool = False) -> dict:
    return {"type": "object", "properties": {axis: _object(names, extra) for axis in ("x", "y", "z")}}


#: The JSON schemas of the named scalar channels (so a Plot panel offers their fields by name).
JSON_SCHEMAS = {
    "tracking_error": _object(("x", "y", "z", "norm")),
    "wind": _object(("x", "y", "z", "speed")),
    "gains": _per_axis(("kp", "ki", "kd")),
    "fuzzy": _per_axis(("kp0", "ki0", "kd0"), extra=True),     # and rule_01 … rule_NN
    "rbf": _per_axis(("kp1", "ki1", "kd1", "rbf_jacobian", "identification_error", "resets")),
    # A plug-in's telemetry: the names it declares (`a.x` nests as {"a": {"x": …}}), not known here.
    "telemetry": {"type": "object", "additionalProperties": {"type": ["number", "null", "object"]}},
    "attitude_telemetry": {"type": "object", "additionalProperties": {"type": ["number", "null", "object"]}},
}


def _json_channel(topic: str, name: str, context) -> foxglove.Channel:
    schema = foxglove.Schema(name=f"rfpid.{name}", encoding="jsonschema",
                             data=json.dumps(JSON_SCHEMAS[name]).encode())
    return foxglove.Channel(topic, schema=schema, message_encoding="json", context=context)


@dataclass
class _Vehicle:
    """One vehicle's scene state."""

    namespace: str
    has_truth: bool = False
    origin_m: tuple | None = None   # its odom frame in map (``odom_origin``); None until that arrives
    rotor_speeds: tuple = (0.0, 0.0, 0.0, 0.0)
    last_bucket: dict = field(default_factory=dict)   # stream → t_ns // its period, of the last drawn
    trail: list = field(default_factory=list)
    trail_every: int = 1          # keep every n-th scene pose once the trail is long (decimated)
    trail_seen: int = 0
    poses: dict = field(default_factory=dict)        # t_ns → position, waiting for the reference
    references: dict = field(default_factory=dict)   # t_ns → position, waiting for the pose
    frames: object = None                            # vehicle_frames(namespace), set once

    def __post_init__(self) -> None:
        self.frames = vehicle_frames(self.namespace)


class FoxgloveBridge:
    """Forwards messages and draws the scene on the channels of ``context`` (a ``foxglove.Context``
    whose WebSocket server the caller started).

    ``scene_rate_hz`` [1/s of sim time]: how often the airframe, reference point, tracking error and
    wind are drawn; ``trail_rate_hz``: how often the trail is re-sent. ``definition(type_name)``
    gives a type's ``ros2msg`` definition text (the forwarded channels' schema);
    ``broadcast_time(t_ns)`` is told the sim time of each scene (the server's Time capability).
    """

    def __init__(self, context, definition: Callable[[str], str], *, shape: AirframeShape = AirframeShape(),
                 scene_rate_hz: float = 50.0, trail_rate_hz: float = 5.0,
                 broadcast_time: Callable[[int], None] | None = None):
        self.context = context
        self.definition = definition
        self.shape = shape
        self.scene_period_ns = int(round(_NS / scene_rate_hz))
        self.trail_period_ns = int(round(_NS / trail_rate_hz))
        self.broadcast_time = broadcast_time
        self.vehicles: dict[str, _Vehicle] = {}
        self.forwarded: dict[str, foxglove.Channel] = {}
        self.scene: dict[str, object] = {}              # channel topic → SDK channel
        self.latched: dict[int, tuple] = {}             # channel id → (channel, message, log time)
        self.dropped = 0                                # messages that could not be decoded
        self._decoders: dict[str, Callable] = {}
        self._split: dict[str, tuple[str, str] | None] = {}   # topic → split_topic(topic), once per topic

    # ------------------------------------------------------------ input
    def message(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int) -> None:
        """One message of the graph (or a recording): forward it, then update the scene."""
        channel = self.forwarded.get(topic) or self.advertise(topic, type_name)
        channel.log(cdr, log_time=log_time_ns)
        split = self._split.get(topic, False)
        if split is False:
            split = self._split[topic] = split_topic(topic)
        if split is None:
            return
        namespace, leaf = split
        if TOPIC_BY_NAME[leaf].qos == "latched":
            self.latched[channel.id()] = (channel, cdr, log_time_ns)
        handler = _HANDLERS.get(leaf)
        if handler is None:
            return
        vehicle = self.vehicles.get(namespace)
        if vehicle is None:
            vehicle = self.vehicles[namespace] = _Vehicle(namespace)
        try:
            handler(self, vehicle, cdr, type_name, log_time_ns)
        except (CdrLayoutError, ValueError, IndexError, KeyError, TypeError):
            self.dropped += 1

    def advertise(self, topic: str, type_name: str) -> foxglove.Channel:
        """Offer ``topic`` to the clients (before its first message: a client can subscribe to it
        at once), and the scene channels it feeds (:data:`FEEDS`); its forwarded channel."""
        channel = self.forwarded.get(topic)
        if channel is None:
            channel = self.forwarded[topic] = foxglove.Channel(
                topic, schema=foxglove.Schema(name=type_name, encoding="ros2msg",
                                              data=self.definition(type_name).encode()),
                message_encoding="cdr", context=self.context)
            split = split_topic(topic)
            if split is not None:
                for name in FEEDS.get(split[1], ()):
                    if name not in OPENED_ON_CONTENT:
                        self._channel(split[0], name)
        return channel

    def resend_latched(self, channel_id: int) -> None:
        """Log the latest message of a latched channel again (a client has just subscribed to it)."""
        held = self.latched.get(channel_id)
        if held is not None:
            channel, message, log_time = held
            channel.log(message, log_time=log_time)

    # ------------------------------------------------------------ channels
    def _channel(self, namespace: str, name: str):
        topic = channel_topic(namespace, name)
        channel = self.scene.get(topic)
        if channel is None:
            make = {"foxglove.FrameTransforms": FrameTransformsChannel,
                    "foxglove.SceneUpdate": SceneUpdateChannel}.get(_CHANNEL_BY_NAME[name].schema)
            channel = self.scene[topic] = (make(topic, context=self.context) if make is not None
                                           else _json_channel(topic, name, self.context))
        return channel

    def _log(self, namespace: str, name: str, message, t_ns: int, latched: bool = False) -> None:
        channel = self._channel(namespace, name)
        channel.log(message, log_time=t_ns)
        if latched:
            self.latched[channel.id()] = (channel, message, t_ns)

    def _decode(self, type_name: str, cdr: bytes):
        """A message decoded from its definition (mcap_ros2's dynamic decoder), for the latched
        topics whose layout cdr_codec does not know (nav_msgs/Path, visualization_msgs/MarkerArray)."""
        decoder = self._decoders.get(type_name)
        if decoder is None:
            from mcap.records import Schema
            from mcap_ros2.decoder import DecoderFactory

            schema = Schema(id=1, name=type_name, encoding="ros2msg", data=self.definition(type_name).encode())
            decoder = self._decoders[type_name] = DecoderFactory().decoder_for("cdr", schema)
        return decoder(cdr)

    # ------------------------------------------------------------ scene
    def _due(self, vehicle: _Vehicle, stream: str, t_ns: int, period_ns: int) -> bool:
        """Is ``t_ns`` the first stamp of ``stream`` in a new period (of sim time)?"""
        bucket = t_ns // period_ns
        if vehicle.last_bucket.get(stream) == bucket:
            return False
        vehicle.last_bucket[stream] = bucket
        return True

    def _on_state(self, vehicle: _Vehicle, t_ns: int, position, quaternion_wxyz) -> None:
        if not all_finite(position, quaternion_wxyz):
            self.dropped += 1
            return
        frames = vehicle.frames
        pose = FrameTransform(timestamp=_stamp(t_ns), parent_frame_id=frames.odom, child_frame_id=frames.base,
                              translation=_vector(position),
                              rotation=Quaternion(x=float(quaternion_wxyz[1]), y=float(quaternion_wxyz[2]),
                                                  z=float(quaternion_wxyz[3]), w=float(quaternion_wxyz[0])))
        transforms = [pose]
        if frames.odom != "map" and vehicle.origin_m is not None:   # placed in map once odom_origin is in
            transforms.insert(0, FrameTransform(timestamp=_stamp(t_ns), parent_frame_id="map",
                                                child_frame_id=frames.odom, translation=_vector(vehicle.origin_m),
                                                rotation=Quaternion(w=1.0)))
        self._log(vehicle.namespace, "transforms", FrameTransforms(transforms=transforms), t_ns)
        if self._due(vehicle, "scene", t_ns, self.scene_period_ns):
            self._draw_airframe(vehicle, t_ns)
            self._grow_trail(vehicle, t_ns, position)
            if self.broadcast_time is not None:
                self.broadcast_time(t_ns)
            vehicle.poses[t_ns] = tuple(position)
            self._pair(vehicle, t_ns)

    def _draw_airframe(self, vehicle: _Vehicle, t_ns: int) -> None:
        r = self.shape.arm_length_m
        c = r * math.sqrt(0.5)
        grey = Color(r=0.25, g=0.25, b=0.28, a=1.0)
        body = CubePrimitive(pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
                             size=Vector3(x=0.4 * r, y=0.4 * r, z=0.15 * r), color=grey)
        arms = [CubePrimitive(pose=Pose(position=Vector3(),
                                        orientation=Quaternion(z=math.sin(a / 2), w=math.cos(a / 2))),
                              size=Vector3(x=2.0 * r, y=0.08 * r, z=0.06 * r), color=grey)
                for a in (math.pi / 4, -math.pi / 4)]
        rotors = [CylinderPrimitive(pose=Pose(position=Vector3(x=sx * c, y=sy * c, z=0.1 * r),
                                              orientation=Quaternion(w=1.0)),
                                    size=Vector3(x=0.9 * r, y=0.9 * r, z=0.03 * r),
                                    color=Color(**dict(zip("rgba",
                                                           rotor_rgba(speed, self.shape.rotor_speed_max_radps)))))
                  for (sx, sy), speed in zip(_ROTOR_XY, vehicle.rotor_speeds)]
        entity = SceneEntity(timestamp=_stamp(t_ns), frame_id=vehicle.frames.base, id="airframe", frame_locked=True,
                             cubes=[body, *arms], cylinders=rotors)
        self._log(vehicle.namespace, "airframe", SceneUpdate(entities=[entity]), t_ns)

    def _grow_trail(self, vehicle: _Vehicle, t_ns: int, position) -> None:
        vehicle.trail_seen += 1
        if vehicle.trail_seen % vehicle.trail_every == 0:
            vehicle.trail.append(_point(position))
            if len(vehicle.trail) >= _TRAIL_POINTS_MAX:   # long flights: keep every other point
                vehicle.trail = vehicle.trail[::2]
                vehicle.trail_every *= 2
        if self._due(vehicle, "trail", t_ns, self.trail_period_ns):
            line = LinePrimitive(pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)), thickness=2.0,
                                 scale_invariant=True, points=[*vehicle.trail, _point(position)],
                                 color=Color(r=1.0, g=0.55, b=0.0, a=1.0))
            entity = SceneEntity(timestamp=_stamp(t_ns), frame_id=vehicle.frames.odom, id="trail", lines=[line])
            self._log(vehicle.namespace, "trail", SceneUpdate(entities=[entity]), t_ns)

    def _pair(self, vehicle: _Vehicle, t_ns: int) -> None:
        """The reference point and the tracking error of a scene tick, once its pose and its
        reference are both in (the reference is streamed ahead, but may come second)."""
        if t_ns in vehicle.poses and t_ns in vehicle.references:
            p, ref = vehicle.poses.pop(t_ns), vehicle.references.pop(t_ns)
            sphere = SpherePrimitive(pose=Pose(position=_vector(ref), orientation=Quaternion(w=1.0)),
                                     size=Vector3(x=0.12, y=0.12, z=0.12), color=Color(r=0.1, g=0.8, b=0.2, a=0.9))
            entity = SceneEntity(timestamp=_stamp(t_ns), frame_id=vehicle.frames.odom, id="reference_point",
                                 spheres=[sphere])
            self._log(vehicle.namespace, "reference_point", SceneUpdate(entities=[entity]), t_ns)
            e = [ref[i] - p[i] for i in range(3)]
            self._log(vehicle.namespace, "tracking_error",
                      {"x": e[0], "y": e[1], "z": e[2], "norm": math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)}, t_ns)
        for store in (vehicle.poses, vehicle.references):   # the unpaired of long ago
            while len(store) > 256:
                store.pop(next(iter(store)))

    # ------------------------------------------------------------ handlers (one per leaf)
    def _odom(self, vehicle: _Vehicle, cdr: bytes, type_name: str, log_time_ns: int, truth: bool = False) -> None:
        if truth:
            vehicle.has_truth = True
        elif vehicle.has_truth:
            return
        t_ns, position, quaternion, _, _ = decode_odometry(cdr)
        self._on_state(vehicle, t_ns, position, quaternion)

    def _truth(self, vehicle: _Vehicle, cdr: bytes, type_name: str, log_time_ns: int) -> None:
        self._odom(vehicle, cdr, type_name, log_time_ns, truth=True)

    def _reference(self, vehicle: _Vehicle, cdr: bytes, type_name: str, log_time_ns: int) -> None:
        t_ns, point = decode_reference(cdr)
        if point is None or not all_finite(point[0]):
            self.dropped += 1
            return
        vehicle.references[t_ns] = tuple(point[0])
        self._pair(vehicle, t_ns)

    def _rotor_speeds(self, vehicle: _Vehicle, cdr: bytes, type_name: str, log_time_ns: int) -> None:
        _, names, _, velocity, _ = decode_joint_state(cdr)
        speeds = dict(zip(names, velocity))
        vehicle.rotor_speeds = tuple(float(speeds.get(name, math.nan)) for name in ROTOR_NAMES)

    def _wind(self, vehicle: _Vehicle, cdr: bytes, type_name: str, log_time_ns: int) -> None:
        t_ns, (x, y, z) = decode_vector3_stamped(cdr)
        if self._due(vehicle, "wind", t_ns, self.scene_period_ns):
            speed = math.sqrt(x * x + y * y + z * z)
            self._log(vehicle.namespace, "wind", named_values(("x", "y", "z", "speed"), (x, y, z, speed)), t_ns)

    def _odom_origin(self, vehicle: _Vehicle, cdr: bytes, type_name: str, log_time_ns: int) -> None:
        p = self._decode(type_name, cdr).pose.position
        if all_finite((p.x, p.y, p.z)):
            vehicle.origin_m = (float(p.x), float(p.y), float(p.z))

    def _route(self, vehicle: _Vehicle, cdr: bytes, type_name: str, log_time_ns: int) -> None:
        path = self._decode(type_name, cdr)
        points = [_point((s.pose.position.x, s.pose.position.y, s.pose.position.z)) for s in path.poses]
        line = LinePrimitive(pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)), thickness=1.5,
                             scale_invariant=True, points=points, color=Color(r=0.2, g=0.6, b=1.0, a=0.8))
        entity = SceneEntity(timestamp=_stamp(log_time_ns), frame_id=vehicle.frames.odom, id="route", lines=[line])
        self._log(vehicle.namespace, "route", SceneUpdate(entities=[entity]), log_time_ns, latched=True)

    def _obstacles(self, vehicle: _Vehicle, cdr: bytes, type_name: str, log_time_ns: int) -> None:
        markers = self._decode(type_name, cdr).markers
        if not markers:   # a route without obstacles (the trajectory node still latches its empty array): no channel
            return
        cubes = [CubePrimitive(pose=Pose(position=_vector((m.pose.position.x, m.pose.position.y, m.pose.position.z)),
                                         orientation=Quaternion(x=m.pose.orientation.x, y=m.pose.orientation.y,
                                                                z=m.pose.orientation.z, w=m.pose.orientation.w)),
                               size=_vector((m.scale.x, m.scale.y, m.scale.z)),
                               color=Color(r=0.55, g=0.55, b=0.6, a=0.6)) for m in markers]
        entity = SceneEntity(timestamp=_stamp(log_time_ns), frame_id=vehicle.frames.odom, id="obstacles", cubes=cubes)
        self._log(vehicle.namespace, "obstacles", SceneUpdate(entities=[entity]), log_time_ns, latched=True)


def _named_handler(name: str):
    """The handler of a JointState of named values (``x.kp`` …): JSON on ``<ns>/foxglove/<name>``."""
    def handler(bridge: FoxgloveBridge, vehicle: _Vehicle, cdr: bytes, type_name: str, log_time_ns: int) -> None:
        t_ns, names, position, _, _ = decode_joint_state(cdr)
        bridge._log(vehicle.namespace, name, named_values(names, position), t_ns)
    return handler


_HANDLERS = {
    "odom": FoxgloveBridge._odom, "ground_truth/odom": FoxgloveBridge._truth, "reference": FoxgloveBridge._reference,
    "rotor_speeds": FoxgloveBridge._rotor_speeds, "wind": FoxgloveBridge._wind,
    "odom_origin": FoxgloveBridge._odom_origin, "route": FoxgloveBridge._route,
    "obstacles": FoxgloveBridge._obstacles,
    **{f"position_loop/{name}": _named_handler(name) for name in ("gains", "fuzzy", "rbf", "telemetry")},
    "attitude_loop/telemetry": _named_handler("attitude_telemetry"),
}


class BridgeServer:
    """A Foxglove SDK WebSocket server on ``host``:``port`` (0: any free port) with a
    :class:`FoxgloveBridge` on its own context (several may run in one process).

    The server advertises the Time capability (each scene's sim time). A client that subscribes to
    a latched channel (route, obstacles, and the graph's latched topics) gets its latest message
    again. ``subscribed`` is set once any client has subscribed to any channel. A port that cannot
    be bound raises :class:`~rfpid_common.config_files.ConfigFileError` (one line).
    """

    def __init__(self, host: str, port: int, *, shape: AirframeShape = AirframeShape(), scene_rate_hz: float = 50.0,
                 trail_rate_hz: float = 5.0, message_backlog_size: int = 4096,
                 definition: Callable[[str], str] | None = None):
        import threading

        from foxglove.websocket import Capability

        from rfpid_common.config_files import ConfigFileError

        if definition is None:
            from rfpid_recording.message_definitions import definition_text as definition
        self.host = host
        self.context = foxglove.Context()
        self.subscribed = threading.Event()
        self._clients: dict[int, set[int]] = {}   # client id → the channels it subscribes to
        # The bridge tells the server each scene's time; the server's listener re-sends the bridge's
        # latched messages: the bridge is made first, and reaches the server once it exists.
        self.bridge = FoxgloveBridge(self.context, definition, shape=shape, scene_rate_hz=scene_rate_hz,
                                     trail_rate_hz=trail_rate_hz,
                                     broadcast_time=lambda t_ns: self.server.broadcast_time(t_ns))
        served = self

        class Listener:
            def on_subscribe(self, client, channel) -> None:
                served._clients.setdefault(client.id, set()).add(channel.id)
                served.subscribed.set()
                served.bridge.resend_latched(channel.id)

            def on_unsubscribe(self, client, channel) -> None:   # also for each channel of a client that left
                channels = served._clients.get(client.id, set())
                channels.discard(channel.id)
                if not channels:
                    served._clients.pop(client.id, None)

        try:
            self.server = foxglove.start_server(name="rfpid", host=host, port=port, capabilities=[Capability.Time],
                                                server_listener=Listener(), context=self.context,
                                                message_backlog_size=message_backlog_size)
        except Exception as err:  # noqa: BLE001 - the SDK raises its own error types for a port in use
            raise ConfigFileError(f"foxglove: cannot listen on {host}:{port} ({str(err).splitlines()[0]})") from None
        self.port = self.server.port

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    @property
    def clients(self) -> int:
        """Connected clients that subscribe to at least one channel."""
        return len(self._clients)

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the server, waiting at most ``timeout_s``: the SDK's ``stop`` waits for every
        connection to end, forever for a client that has stopped reading (the process's exit
        then closes its socket)."""
        import threading

        stopper = threading.Thread(target=self.server.stop, daemon=True, name="foxglove-stop")
        stopper.start()
        stopper.join(timeout_s)
