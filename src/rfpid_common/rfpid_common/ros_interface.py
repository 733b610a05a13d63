"""The graph's topics: names, types, frames, units, QoS, and message ↔ array conversions.

One module owns the contract between the nodes, the recorder and the
analysis, so that a topic is named and converted in one place. It imports
message classes (common_interfaces only) but not ``rclpy``; every conversion
reads fields by attribute, so it also works on messages decoded from MCAP by
``mcap_ros2`` or ``rosbags``. The nodes of the lockstep chain write and read
these messages as CDR bytes instead (:mod:`rfpid_common.cdr_codec`, tested
against the message-object conversions here, which tests and tools use).

Timing: every stamp is the sim time of the lockstep tick it belongs to, an
integer number of nanoseconds, ``k · tick_ns``. Tick indices are recovered
exactly with :func:`tick_of_ns` (:func:`cdr_tick` from a message's bytes).

Frames (REP-105, several robots): a node takes its frame ids from its namespace
(:func:`vehicle_frames`): ``map`` / ``base_link`` for one vehicle at the root, ``uavN/odom`` /
``uavN/base_link`` under ``/uavN``. Every pose of a vehicle is in its odom frame; where that
frame sits in ``map`` (its place on the start grid) the plant publishes on ``odom_origin``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:   # imported where it is built: the recorder and the bridge never load the kernels' numba
    from rfpid_common.state_estimate import StateEstimate

ROTOR_NAMES = ("rotor_1", "rotor_2", "rotor_3", "rotor_4")
AXES = ("x", "y", "z")

#: How far from ``map``'s origin a vehicle's odom frame may sit, per axis [m] (the plant's
#: ``odom_origin_m`` bound, as ``initial_position_m``'s; the launcher's start grid stays within it).
ODOM_ORIGIN_BOUND_M = 1.0e4


@dataclass(frozen=True)
class VehicleFrames:
    """The frame ids of one vehicle's messages: ``odom`` (world, ENU) and ``base`` (body, FLU)."""

    odom: str
    base: str


def vehicle_frames(namespace: str) -> VehicleFrames:
    """The frames of the vehicle whose nodes run in ``namespace`` (REP-105 with several robots).

    ``""`` or ``"/"`` (one vehicle): ``map`` and ``base_link``, as the paper's single vehicle
    flies; ``"/uav2"``: ``uav2/odom`` and ``uav2/base_link`` (frame ids carry no leading slash;
    a nested ``/a/b`` gives ``a/b/odom``)."""
    prefix = namespace.strip("/")
    if not prefix:
        return VehicleFrames("map", "base_link")
    return VehicleFrames(f"{prefix}/odom", f"{prefix}/base_link")


@dataclass(frozen=True)
class Topic:
    name: str          # relative: resolved in the vehicle's namespace (except /clock)
    type: str          # ROS 2 type, pkg/msg/Type
    publisher: str     # node that publishes it
    frame: str
    units: str
    rate: str
    qos: str           # "reliable" (volatile, keep-last STREAM_HISTORY_DEPTH) or "latched" (transient local, depth 1)
    description: str


# The frame column: one vehicle at the root, and vehicle N of several (vehicle_frames).
_ODOM_TO_BASE = "map → base_link (N vehicles: uavN/odom → uavN/base_link)"
_ODOM = "map (N vehicles: uavN/odom)"
_BASE = "base_link (N vehicles: uavN/base_link)"

TOPICS: tuple[Topic, ...] = (
    Topic("/clock", "rosgraph_msgs/msg/Clock", "plant", "-", "s", "every clock_every_ticks ticks (50 Hz sim)",
          "reliable", "sim time; the plant owns it (the lockstep itself runs on message stamps)"),
    Topic("odom", "nav_msgs/msg/Odometry", "plant", _ODOM_TO_BASE, "m, m/s, rad/s", "every tick", "reliable",
          "what the controllers measure: pose in the odom frame (ENU), twist in the body frame (FLU), "
          "after the scenario's sensor model (noise, latency); covariances unset"),
    Topic("ground_truth/odom", "nav_msgs/msg/Odometry", "plant", _ODOM_TO_BASE, "m, m/s, rad/s",
          "every tick, when the scenario's odometry has noise or latency", "reliable",
          "the true state, as `odom` would be without the sensor model (analysis scores this)"),
    Topic("wind", "geometry_msgs/msg/Vector3Stamped", "plant", _ODOM, "m/s", "every tick, when the scenario has wind",
          "reliable", "wind velocity at the vehicle (steady + Dryden turbulence + gusts) in `vector`"),
    Topic("imu", "sensor_msgs/msg/Imu", "plant", _BASE, "rad/s, m/s^2", "every tick", "reliable",
          "orientation and body rates as `odom` carries them (sensor model included), true specific force"),
    Topic("rotor_speeds", "sensor_msgs/msg/JointState", "plant", "-", "rad/s", "every tick", "reliable",
          "measured rotor speeds in `velocity`, names rotor_1..rotor_4 (eq. 3 numbering)"),
    Topic("plant/status", "std_msgs/msg/String", "plant", "-", "-", "on change, 1 Hz in real time", "latched",
          "JSON: state (running/ok/failed), reason, tick, t_s, real-time factor, loop-period stats, refused "
          "commands (`rejected` {topic: {kind: count}}, `bad_commands`, `wrong_tick_commands`, "
          "`conflicting_commands`), lockstep re-sends"),
    Topic("odom_origin", "geometry_msgs/msg/PoseStamped", "plant", "map → uavN/odom", "m", "once", "latched",
          "where this vehicle's odom frame sits in map (its place on the start grid, `odom_origin_m`; identity "
          "orientation, stamp 0); every other pose of the vehicle is in its odom frame"),
    Topic("reference", "trajectory_msgs/msg/MultiDOFJointTrajectory", "trajectory", _ODOM, "m, m/s, m/s^2, rad",
          "every tick (streamed ahead)", "reliable",
          "one point: transforms[0] position + yaw, velocities[0], accelerations[0] of the route at the stamp; "
          "`joint_names` = [the body frame]"),
    Topic("route", "nav_msgs/msg/Path", "trajectory", _ODOM, "m", "once", "latched",
          "the whole reference route, sampled"),
    Topic("obstacles", "visualization_msgs/msg/MarkerArray", "trajectory", _ODOM, "m", "once (urban case)", "latched",
          "box obstacles of the urban case"),
    Topic("attitude_setpoint", "geometry_msgs/msg/QuaternionStamped", "position_loop", _ODOM, "-",
          "every position tick (50 Hz)", "reliable", "desired attitude, odom frame ← body frame (eq. 12)"),
    Topic("thrust_setpoint", "geometry_msgs/msg/Vector3Stamped", "position_loop", _BASE, "N",
          "every position tick", "reliable", "collective thrust command along body z in vector.z (eq. 14)"),
    Topic("position_loop/gains", "sensor_msgs/msg/JointState", "position_loop", "-", "1/s, 1/s^2, -",
          "every position tick", "reliable",
          "position-PID gains in use, names x.kp, x.ki, x.kd, y.kp, ... in `position`"),
    Topic("position_loop/fuzzy", "sensor_msgs/msg/JointState", "position_loop", "-", "-", "every position tick",
          "reliable", "fuzzy outputs x.kp0, x.ki0, x.kd0, ... and rule activations x.rule_01..21 in `position`"),
    Topic("position_loop/rbf", "sensor_msgs/msg/JointState", "position_loop", "-", "-", "every position tick",
          "reliable", "RBF compensation x.kp1, x.ki1, x.kd1, x.rbf_jacobian, x.identification_error, x.resets"),
    Topic("position_loop/telemetry", "sensor_msgs/msg/JointState", "position_loop", "-", "the law's",
          "every position tick (a law that names telemetry)", "reliable",
          "the position law's named values in `position` (a controller plug-in's `telemetry`, e.g. a_cmd.x)"),
    Topic("attitude_loop/telemetry", "sensor_msgs/msg/JointState", "attitude_loop", "-", "the law's",
          "every tick (a law that names telemetry)", "reliable",
          "the attitude law's named values in `position` (a controller plug-in's `telemetry`)"),
    Topic("rotor_command", "sensor_msgs/msg/JointState", "attitude_loop", "-", "rad/s", "every tick", "reliable",
          "rotor speed commands in `velocity`, names rotor_1..rotor_4"),
    Topic("trajectory/status", "std_msgs/msg/String", "trajectory", "-", "-", "on change (at most 2 Hz), at the end",
          "latched", "JSON: `rejected` inputs {topic: {kind: count}}"),
    Topic("position_loop/status", "std_msgs/msg/String", "position_loop", "-", "-",
          "on change (at most 2 Hz), at the end", "latched",
          "JSON: `rejected` inputs {topic: {kind: count}}, `inbox_high_water` per input"),
    Topic("attitude_loop/status", "std_msgs/msg/String", "attitude_loop", "-", "-",
          "on change (at most 2 Hz), at the end", "latched",
          "JSON: `rejected` inputs {topic: {kind: count}}, `inbox_high_water` per input"),
)

TOPIC_BY_NAME = {t.name: t for t in TOPICS}
_QOS_WORDS = {"reliable": "reliable, volatile", "latched": "reliable, transient local (latched)"}


def topics_markdown_table(topics: tuple[Topic, ...] = TOPICS) -> str:
    """docs/reference.md's topic table, rendered from the contract (a test keeps the document equal to it)."""
    lines = ["| topic | type | publisher | frame | units | rate | QoS | content |", "|---|---|---|---|---|---|---|---|"]
    lines += [f"| `{t.name}` | `{t.type}` | {t.publisher} | {t.frame} | {t.units} | {t.rate} | {_QOS_WORDS[t.qos]} | "
              f"{t.description} |" for t in topics]
    return "\n".join(lines)


# ---------------------------------------------------------------- time
def tick_ns(attitude_rate_hz: float) -> int:
    """Length of one lockstep tick in integer nanoseconds."""
    return int(round(1e9 / attitude_rate_hz))


def stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp, t_ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(int(t_ns), 1_000_000_000)


_CDR_STAMP = {0: struct.Struct(">iI"), 1: struct.Struct("<iI")}  # CDR_BE, CDR_LE encapsulation ids


def leading_stamp_ns(cdr: bytes) -> int | None:
    """The ``builtin_interfaces/Time`` that starts a CDR message (a header stamp, a Clock), in ns,
    without deserialising it; ``None`` if unreadable.

    ``cdr`` is a whole serialised message: 2 bytes representation id (``00 00``
    CDR big endian, ``00 01`` CDR little endian; other encodings give ``None``),
    2 bytes options, then the payload, whose first field's ``sec`` (int32) and
    ``nanosec`` (uint32) sit at offsets 4 and 8. Negative ``sec`` or
    ``nanosec`` ≥ 1e9 (not a valid time) also gives ``None``.
    """
    if len(cdr) < 12 or cdr[0] != 0:
        return None
    layout = _CDR_STAMP.get(cdr[1])
    if layout is None:
        return None
    sec, nanosec = layout.unpack_from(cdr, 4)
    if sec < 0 or nanosec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nanosec


def cdr_tick(cdr: bytes, tick_length_ns: int) -> int:
    """Tick index of a raw stamped message; -1 if its stamp is unreadable or not on a tick."""
    t_ns = leading_stamp_ns(cdr)
    return -1 if t_ns is None else tick_of_ns(t_ns, tick_length_ns)


def tick_of_ns(t_ns: int, tick_length_ns: int) -> int:
    """Tick index of a stamp in ns that is k · tick_ns; -1 if it is not on a tick."""
    k, rem = divmod(int(t_ns), tick_length_ns)
    return k if rem == 0 else -1


# ---------------------------------------------------------------- odometry
def fill_odometry(msg, t_ns: int, est: StateEstimate) -> None:
    """Write ``est`` into a nav_msgs/Odometry (map → base_link)."""
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = "map"
    msg.child_frame_id = "base_link"
    p, q, v, w = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear, msg.twist.twist.angular
    p.x, p.y, p.z = est.position_m
    q.w, q.x, q.y, q.z = est.quaternion_wxyz
    v.x, v.y, v.z = est.velocity_body_mps
    w.x, w.y, w.z = est.angular_velocity_radps


def odometry_estimate(msg, t_s: float) -> StateEstimate:
    """The StateEstimate an Odometry message carries (``t_s`` from its tick)."""
    from rfpid_common.state_estimate import StateEstimate

    p, q, v, w = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear, msg.twist.twist.angular
    return StateEstimate(t_s, (p.x, p.y, p.z), (q.w, q.x, q.y, q.z), (v.x, v.y, v.z), (w.x, w.y, w.z))


# ---------------------------------------------------------------- reference
@dataclass(frozen=True)
class ReferencePoint:
    """A reference as the position loop reads it (duck-types rfpid_trajectory's ReferenceSample)."""

    position_m: tuple[float, float, float]
    velocity_mps: tuple[float, float, float]
    acceleration_mps2: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_radps: float


def yaw_quaternion_wxyz(yaw_rad: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation by ``yaw_rad`` [rad] about z: a reference's
    ``transforms[0].rotation`` (``fill_reference`` and ``cdr_codec.ReferenceEncoder`` both use it)."""
    half = 0.5 * float(yaw_rad)
    return float(np.cos(half)), 0.0, 0.0, float(np.sin(half))


def fill_reference(msg, t_ns: int, sample, point_type, transform_type, twist_type) -> None:
    """Write a ReferenceSample into a MultiDOFJointTrajectory with one point."""
    set_stamp(msg.header.stamp, t_ns)
    msg.header.frame_id = "map"
    msg.joint_names = ["base_link"]
    pt = point_type()
    tf, vel, acc = transform_type(), twist_type(), twist_type()
    tf.translation.x, tf.translation.y, tf.translation.z = (float(c) for c in sample.position_m)
    qw, _, _, qz = yaw_quaternion_wxyz(sample.yaw_rad)
    tf.rotation.w, tf.rotation.z = qw, qz
    vel.linear.x, vel.linear.y, vel.linear.z = (float(c) for c in sample.velocity_mps)
    vel.angular.z = float(sample.yaw_rate_radps)
    acc.linear.x, acc.linear.y, acc.linear.z = (float(c) for c in sample.acceleration_mps2)
    pt.transforms, pt.velocities, pt.accelerations = [tf], [vel], [acc]
    msg.points = [pt]


def reference_point(msg) -> ReferencePoint:
    pt = msg.points[0]
    tf, vel, acc = pt.transforms[0], pt.velocities[0], pt.accelerations[0]
    t, r = tf.translation, tf.rotation
    return reference_point_of(((t.x, t.y, t.z), (r.w, r.x, r.y, r.z), (vel.linear.x, vel.linear.y, vel.linear.z),
                               (vel.angular.x, vel.angular.y, vel.angular.z),
                               (acc.linear.x, acc.linear.y, acc.linear.z)))


def reference_point_of(point) -> ReferencePoint:
    """The ReferencePoint of ``(translation, rotation_wxyz, linear_velocity, angular_velocity,
    linear_acceleration)`` (:func:`rfpid_common.cdr_codec.decode_reference`'s point); the yaw is
    that of the yaw-only rotation :func:`yaw_quaternion_wxyz` writes."""
    translation, rotation, velocity, angular, acceleration = point
    yaw = 2.0 * float(np.arctan2(rotation[3], rotation[0]))
    return ReferencePoint(tuple(translation), tuple(velocity), tuple(acceleration), yaw, angular[2])


# ---------------------------------------------------------------- named arrays (JointState)
def fill_joint_state(msg, t_ns: int, names, *, position=None, velocity=None) -> None:
    set_stamp(msg.header.stamp, t_ns)
    msg.name = list(names)
    msg.position = [float(x) for x in position] if position is not None else []
    msg.velocity = [float(x) for x in velocity] if velocity is not None else []
    msg.effort = []


def joint_values(msg, field: str = "position") -> dict[str, float]:
    """``{name: value}`` of a JointState's ``field``."""
    return dict(zip(msg.name, getattr(msg, field)))
