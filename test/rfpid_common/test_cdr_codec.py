"""rfpid_common.cdr_codec against rclpy (Fast CDR), rosbags and hand-written big-endian buffers.

Expected values come from elsewhere than the module: rclpy's ``serialize_message`` /
``deserialize_message`` of messages built with ``ros_interface``'s fill functions (or by hand),
rosbags' reader with the types registered from the recorder's schema text, and buffers written
here byte by byte.
"""

from __future__ import annotations

import array
import dataclasses
import math
import struct

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import QuaternionStamped, Transform, Twist, Vector3Stamped
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from rfpid_common.cdr_codec import (
    CdrLayoutError,
    ClockEncoder,
    ImuEncoder,
    JointStateEncoder,
    OdometryEncoder,
    QuaternionStampedEncoder,
    ReferenceEncoder,
    Vector3StampedEncoder,
    decode_imu,
    decode_joint_state,
    decode_odometry,
    decode_quaternion_stamped,
    decode_reference,
    decode_vector3_stamped,
)
from rfpid_common.ros_interface import (
    ROTOR_NAMES,
    ReferencePoint,
    fill_joint_state,
    fill_odometry,
    fill_reference,
    leading_stamp_ns,
)
from rfpid_common.state_estimate import StateEstimate
from rfpid_recording.message_definitions import definition_text

SETTINGS = settings(max_examples=100, derandomize=True, deadline=None, database=None)
FEW = settings(max_examples=40, derandomize=True, deadline=None, database=None)

FLOAT = st.floats(width=64)                          # inf, NaN, -0.0 and subnormals included
T_NS = st.integers(0, 2**31 * 10**9 - 1)
SEC = st.integers(-2**31, 2**31 - 1)
NANOSEC = st.integers(0, 2**32 - 1)
TEXT = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12)
LE_HEADER = b"\x00\x01\x00\x00"


def floats(n):
    return st.tuples(*[FLOAT] * n)


def bits(value):
    """A value with every float replaced by its 8 bytes (NaN payloads and -0.0 compare exactly);
    containers keep their kind, so a list where a tuple belongs does not compare equal."""
    if isinstance(value, float):
        return ("float", struct.pack("<d", value))
    if isinstance(value, tuple):
        return tuple(bits(v) for v in value)
    if isinstance(value, list):
        return ("list", [bits(v) for v in value])
    return value


def tree(msg):
    """An rclpy or rosbags message as nested tuples of field values, floats as their bytes."""
    if hasattr(msg, "get_fields_and_field_types"):
        return tuple((name, tree(getattr(msg, name))) for name in msg.get_fields_and_field_types())
    if dataclasses.is_dataclass(msg):
        return tuple((f.name, tree(getattr(msg, f.name))) for f in dataclasses.fields(msg)
                     if not f.name.startswith("__"))
    if isinstance(msg, (list, tuple, array.array, np.ndarray)):
        return tuple(tree(v) for v in msg)
    if isinstance(msg, float):
        return struct.pack("<d", msg)
    return msg


def set_time(stamp, sec, nanosec):
    stamp.sec, stamp.nanosec = sec, nanosec


# ================================================================ 1. encoders vs rclpy
def assert_same_cdr(ours: bytes, msg) -> None:
    """``ours`` is rclpy's serialisation of ``msg``, but for padding.

    Fast CDR does not write its alignment padding (the bytes hold whatever the fresh buffer held:
    seen here as "d684", "ath\\n" ...), and serialize_message returns Fast DDS's size estimate,
    a few bytes longer than a JointState. So byte equality with rclpy cannot hold; instead: every
    byte where the two differ is 0 in ours and lies where Fast CDR reads nothing (both buffers
    deserialise to the same fields, bit for bit), and ours ends where the message ends.
    """
    theirs = serialize_message(msg)
    assert type(ours) is bytes
    assert ours[:4] == LE_HEADER
    assert tree(deserialize_message(ours, type(msg))) == tree(msg)
    assert tree(deserialize_message(theirs, type(msg))) == tree(msg)
    with pytest.raises(RuntimeError, match="deserialize"):     # nothing after the message
        deserialize_message(ours[:-1], type(msg))
    assert len(theirs) >= len(ours)
    assert all(ours[i] == 0 for i in range(len(ours)) if ours[i] != theirs[i])


def odometry_msg(t_ns, p, q, v, w, frame="map", child="base_link"):
    msg = Odometry()
    fill_odometry(msg, t_ns, StateEstimate(0.0, p, q, v, w))
    msg.header.frame_id, msg.child_frame_id = frame, child
    return msg


@SETTINGS
@given(T_NS, floats(3), floats(4), floats(3), floats(3), TEXT, TEXT)
def test_odometry_encoder_is_fill_odometry_serialised(t_ns, p, q, v, w, frame, child):
    assert_same_cdr(OdometryEncoder().encode(t_ns, p, q, v, w), odometry_msg(t_ns, p, q, v, w))
    assert_same_cdr(OdometryEncoder(frame, child).encode(t_ns, p, q, v, w),
                    odometry_msg(t_ns, p, q, v, w, frame, child))


@SETTINGS
@given(T_NS, floats(4), floats(3), floats(3), TEXT)
def test_imu_encoder_is_the_message_serialised(t_ns, q, w, a, frame):
    msg = Imu()
    set_time(msg.header.stamp, *divmod(t_ns, 10**9))
    msg.header.frame_id = frame
    o, g, acc = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    o.w, o.x, o.y, o.z = q
    g.x, g.y, g.z = w
    acc.x, acc.y, acc.z = a
    assert_same_cdr(ImuEncoder(frame).encode(t_ns, q, w, a), msg)
    msg.header.frame_id = "base_link"
    assert_same_cdr(ImuEncoder().encode(t_ns, q, w, a), msg)


@st.composite
def named_values(draw):
    names = draw(st.lists(TEXT, max_size=6))
    return names, draw(st.sampled_from(["position", "velocity"])), draw(st.lists(FLOAT, min_size=len(names),
                                                                                     max_size=len(names)))


@SETTINGS
@given(T_NS, named_values())
def test_joint_state_encoder_is_fill_joint_state_serialised(t_ns, named):
    names, field, values = named
    msg = JointState()
    fill_joint_state(msg, t_ns, names, **{field: values})
    assert_same_cdr(JointStateEncoder(names, field).encode(t_ns, values), msg)


@SETTINGS
@given(T_NS, floats(3), floats(4), TEXT)
def test_stamped_vector_and_quaternion_encoders_are_the_messages_serialised(t_ns, v, q, frame):
    vec = Vector3Stamped()
    set_time(vec.header.stamp, *divmod(t_ns, 10**9))
    vec.header.frame_id = frame
    vec.vector.x, vec.vector.y, vec.vector.z = v
    assert_same_cdr(Vector3StampedEncoder(frame).encode(t_ns, *v), vec)
    quat = QuaternionStamped()
    set_time(quat.header.stamp, *divmod(t_ns, 10**9))
    quat.header.frame_id = frame
    quat.quaternion.w, quat.quaternion.x, quat.quaternion.y, quat.quaternion.z = q
    assert_same_cdr(QuaternionStampedEncoder(frame).encode(t_ns, q), quat)


def reference_msg(t_ns, p, yaw, v, yaw_rate, a, frame=None, joint=None):
    msg = MultiDOFJointTrajectory()
    with np.errstate(invalid="ignore"):            # cos(inf) is NaN, as it is for the encoder
        fill_reference(msg, t_ns, ReferencePoint(p, v, a, yaw, yaw_rate), MultiDOFJointTrajectoryPoint,
                       Transform, Twist)
    if frame is not None:
        msg.header.frame_id, msg.joint_names = frame, [joint]
    return msg


@SETTINGS
@given(T_NS, floats(3), FLOAT | st.floats(-10.0, 10.0), floats(3), FLOAT, floats(3))
def test_reference_encoder_is_fill_reference_serialised(t_ns, p, yaw, v, yaw_rate, a):
    with np.errstate(invalid="ignore"):
        ours = ReferenceEncoder().encode(t_ns, p, yaw, v, yaw_rate, a)
    assert_same_cdr(ours, reference_msg(t_ns, p, yaw, v, yaw_rate, a))


@SETTINGS
@given(T_NS, floats(3), st.floats(-10.0, 10.0), floats(3), FLOAT, floats(3), TEXT, TEXT)
def test_reference_encoder_with_any_frame_and_joint_is_the_message_serialised(t_ns, p, yaw, v, yaw_rate, a,
                                                                              frame, joint):
    """The point's fields sit at fixed offsets from its (8-aligned) start whatever the strings'
    lengths (every length mod 8 is drawn), and rclpy reads them back where they belong."""
    ours = ReferenceEncoder(frame, joint).encode(t_ns, p, yaw, v, yaw_rate, a)
    assert_same_cdr(ours, reference_msg(t_ns, p, yaw, v, yaw_rate, a, frame, joint))


@pytest.mark.parametrize("frame, joint", [("uav12/odom", "uav12/base_link"), ("uav2/odom", "uav2/base_link"),
                                          ("map", "base_link"), ("", "")])
def test_reference_encoder_of_a_vehicle_frame_reads_back_by_rclpy_and_decoder(frame, joint):
    p, v, a, yaw, yaw_rate = (1.5, -2.25, 3.0), (0.5, 0.25, -1.0), (-0.125, 2.0, 9.0), 0.75, -0.3
    raw = ReferenceEncoder(frame, joint).encode(7 * 4_000_000, p, yaw, v, yaw_rate, a)
    assert_same_cdr(raw, reference_msg(7 * 4_000_000, p, yaw, v, yaw_rate, a, frame, joint))
    msg = deserialize_message(raw, MultiDOFJointTrajectory)
    assert (msg.header.frame_id, list(msg.joint_names)) == (frame, [joint])
    t_ns, point = decode_reference(raw)
    half = yaw / 2.0
    assert t_ns == 28_000_000
    translation, rotation, velocity, angular, acceleration = point
    assert (translation, velocity, angular, acceleration) == (p, v, (0.0, 0.0, yaw_rate), a)
    assert rotation == pytest.approx((math.cos(half), 0.0, 0.0, math.sin(half)), abs=1e-15)


@SETTINGS
@given(T_NS)
def test_clock_encoder_is_the_message_serialised(t_ns):
    msg = Clock()
    set_time(msg.clock, *divmod(t_ns, 10**9))
    assert_same_cdr(ClockEncoder().encode(t_ns), msg)


def all_encodings(t_ns, x):
    """Every encoder's bytes of the values ``x`` (13 floats)."""
    return [OdometryEncoder().encode(t_ns, x[0:3], x[3:7], x[7:10], x[10:13]),
            ImuEncoder().encode(t_ns, x[0:4], x[4:7], x[7:10]),
            JointStateEncoder(ROTOR_NAMES, "velocity").encode(t_ns, x[0:4]),
            JointStateEncoder(["a", "bc"], "position").encode(t_ns, x[0:2]),
            Vector3StampedEncoder("base_link").encode(t_ns, *x[0:3]),
            QuaternionStampedEncoder("map").encode(t_ns, x[0:4]),
            ReferenceEncoder().encode(t_ns, x[0:3], x[3], x[4:7], x[7], x[8:11]),
            ClockEncoder().encode(t_ns)]


@FEW
@given(T_NS, st.tuples(*[st.floats(-1e3, 1e3)] * 13), T_NS, floats(13))
def test_same_values_give_the_same_bytes_whatever_was_encoded_between(t_ns, x, other_t_ns, other_x):
    """A re-sent tick is byte-identical: the reused buffer keeps nothing of the message before."""
    first = all_encodings(t_ns, x)
    encoders = [OdometryEncoder(), JointStateEncoder(ROTOR_NAMES, "velocity"), ReferenceEncoder()]
    once = [encoders[0].encode(t_ns, x[0:3], x[3:7], x[7:10], x[10:13]), encoders[1].encode(t_ns, x[0:4]),
            encoders[2].encode(t_ns, x[0:3], x[3], x[4:7], x[7], x[8:11])]
    with np.errstate(invalid="ignore"):
        encoders[0].encode(other_t_ns, other_x[0:3], other_x[3:7], other_x[7:10], other_x[10:13])
        encoders[1].encode(other_t_ns, other_x[0:4])
        encoders[2].encode(other_t_ns, other_x[0:3], other_x[3], other_x[4:7], other_x[7], other_x[8:11])
    again = [encoders[0].encode(t_ns, x[0:3], x[3:7], x[7:10], x[10:13]), encoders[1].encode(t_ns, x[0:4]),
             encoders[2].encode(t_ns, x[0:3], x[3], x[4:7], x[7], x[8:11])]
    assert once == again == [first[0], first[2], first[6]]
    assert [leading_stamp_ns(b) for b in first] == [t_ns] * len(first)   # what the nodes' cdr_tick reads


def test_joint_state_encoder_refuses_a_wrong_count_or_field():
    with pytest.raises(ValueError):
        JointStateEncoder(ROTOR_NAMES, "velocity").encode(0, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        JointStateEncoder(ROTOR_NAMES, "velocity").encode(0, [1.0] * 5)
    with pytest.raises(ValueError):
        JointStateEncoder(ROTOR_NAMES, "effort")


# ================================================================ 2. decoders vs rclpy
def header(draw, msg):
    set_time(msg.header.stamp, draw(SEC), draw(NANOSEC))
    msg.header.frame_id = draw(TEXT)
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def vector(draw, v):
    v.x, v.y, v.z = draw(floats(3))
    return v.x, v.y, v.z


def quaternion(draw, q):
    q.x, q.y, q.z, q.w = draw(floats(4))
    return q.w, q.x, q.y, q.z


@st.composite
def odometry_messages(draw):
    msg = Odometry()
    t = header(draw, msg)
    msg.child_frame_id = draw(TEXT)
    p, q = vector(draw, msg.pose.pose.position), quaternion(draw, msg.pose.pose.orientation)
    v, w = vector(draw, msg.twist.twist.linear), vector(draw, msg.twist.twist.angular)
    msg.pose.covariance = list(draw(floats(36)))
    msg.twist.covariance = list(draw(floats(36)))
    return msg, (t, p, q, v, w)


@st.composite
def joint_state_messages(draw):
    msg = JointState()
    t = header(draw, msg)
    msg.name = draw(st.lists(TEXT, max_size=6))
    msg.position, msg.velocity, msg.effort = (draw(st.lists(FLOAT, max_size=6)) for _ in range(3))
    return msg, (t, tuple(msg.name), tuple(msg.position), tuple(msg.velocity), tuple(msg.effort))


@st.composite
def stamped_messages(draw):
    vec, quat = Vector3Stamped(), QuaternionStamped()
    tv, tq = header(draw, vec), header(draw, quat)
    return vec, (tv, vector(draw, vec.vector)), quat, (tq, quaternion(draw, quat.quaternion))


@st.composite
def trajectory_messages(draw):
    msg = MultiDOFJointTrajectory()
    t = header(draw, msg)
    msg.joint_names = draw(st.lists(TEXT, max_size=3))
    points, first = [], None
    for i in range(draw(st.integers(0, 3))):
        pt = MultiDOFJointTrajectoryPoint()
        parts = []
        for kind, cls in (("transforms", Transform), ("velocities", Twist), ("accelerations", Twist)):
            items = [cls() for _ in range(draw(st.integers(0, 2)))]
            for item in items:
                if cls is Transform:
                    parts_of = (vector(draw, item.translation), quaternion(draw, item.rotation))
                else:
                    parts_of = (vector(draw, item.linear), vector(draw, item.angular))
                if item is items[0]:
                    parts.append(parts_of)
            if not items:
                parts.append(None)
            setattr(pt, kind, items)
        pt.time_from_start = Duration(sec=draw(SEC), nanosec=draw(NANOSEC))
        points.append(pt)
        if i == 0 and None not in parts:
            first = (parts[0][0], parts[0][1], parts[1][0], parts[1][1], parts[2][0])
    msg.points = points
    return msg, (t, first)


@SETTINGS
@given(odometry_messages())
def test_decode_odometry_reads_what_rclpy_wrote(case):
    msg, expected = case
    raw = serialize_message(msg)
    assert bits(decode_odometry(raw)) == bits(expected)
    assert bits(decode_odometry(memoryview(raw))) == bits(expected)


@st.composite
def imu_messages(draw):
    msg = Imu()
    t = header(draw, msg)
    q = quaternion(draw, msg.orientation)
    w, a = vector(draw, msg.angular_velocity), vector(draw, msg.linear_acceleration)
    for cov in ("orientation_covariance", "angular_velocity_covariance", "linear_acceleration_covariance"):
        setattr(msg, cov, list(draw(floats(9))))
    return msg, (t, q, w, a)


@SETTINGS
@given(imu_messages())
def test_decode_imu_reads_what_rclpy_wrote(case):
    msg, expected = case
    raw = serialize_message(msg)
    assert bits(decode_imu(raw)) == bits(expected)
    assert bits(decode_imu(memoryview(raw))) == bits(expected)


@SETTINGS
@given(joint_state_messages())
def test_decode_joint_state_reads_what_rclpy_wrote(case):
    msg, expected = case
    assert bits(decode_joint_state(serialize_message(msg))) == bits(expected)


@SETTINGS
@given(stamped_messages())
def test_decode_stamped_vector_and_quaternion_read_what_rclpy_wrote(case):
    vec, expected_vec, quat, expected_quat = case
    assert bits(decode_vector3_stamped(serialize_message(vec))) == bits(expected_vec)
    assert bits(decode_quaternion_stamped(serialize_message(quat))) == bits(expected_quat)


@SETTINGS
@given(trajectory_messages())
def test_decode_reference_reads_what_rclpy_wrote(case):
    msg, expected = case
    assert bits(decode_reference(serialize_message(msg))) == bits(expected)


# The random trajectories above rarely hit these (100 derandomised examples held none).
@pytest.mark.parametrize("counts", [(t, v, a) for t in (0, 1, 2) for v in (0, 1) for a in (0, 1) if 0 in (t, v, a)])
def test_a_first_point_without_transform_velocity_or_acceleration_gives_no_point(counts):
    first, full = MultiDOFJointTrajectoryPoint(), MultiDOFJointTrajectoryPoint()
    first.transforms, first.velocities, first.accelerations = [Transform()] * counts[0], [Twist()] * counts[1], \
        [Twist()] * counts[2]
    full.transforms, full.velocities, full.accelerations = [Transform()], [Twist()], [Twist()]
    msg = MultiDOFJointTrajectory(points=[first, full])
    msg.header.stamp.sec = 3
    assert decode_reference(serialize_message(msg)) == (3 * 10**9, None)


# ================================================================ 3. big endian, written by hand
def pad(n):
    return b"\xee" * n                               # padding holds junk, as Fast CDR leaves it


BE_ODOM_POSE = (1.5, -2.0, 3.25, 0.1, 0.2, 0.3, 0.9)          # x y z, then quaternion x y z w
BE_ODOM_TWIST = (-0.5, 0.75, 1e-300, math.inf, -0.0, 7.0)
BE_ODOMETRY = b"".join([
    b"\x00\x00\x00\x00",                                       # CDR_BE, options
    struct.pack(">iI", -5, 4_000_000_001),                     # 0: stamp (odd, but valid CDR)
    struct.pack(">I", 5), b"odom\x00", pad(3),                 # 8: frame_id, 17: pad to 20
    struct.pack(">I", 15), b"base_footprint\x00", pad(1),      # 20: child_frame_id, 39: pad to 40
    struct.pack(">7d", *BE_ODOM_POSE),                         # 40: pose
    struct.pack(">36d", *range(36)),                           # 96: covariance
    struct.pack(">6d", *BE_ODOM_TWIST),                        # 384: twist
    struct.pack(">36d", *range(36, 72)),                       # 432: covariance, ends at 720
])
BE_JOINT_STATE = b"".join([
    b"\x00\x00\x00\x00",
    struct.pack(">iI", 12, 345),                               # 0: stamp
    struct.pack(">I", 1), b"\x00", pad(3),                     # 8: frame_id "", 13: pad to 16
    struct.pack(">I", 3),                                      # 16: 3 names
    struct.pack(">I", 2), b"a\x00", pad(2),                    # 20
    struct.pack(">I", 4), b"bcd\x00",                          # 28
    struct.pack(">I", 3), "é".encode() + b"\x00", pad(1),      # 36, 43: pad to 44
    struct.pack(">I", 2), struct.pack(">2d", 1.0, -2.5),       # 44: position, doubles at 48
    struct.pack(">I", 1), pad(4), struct.pack(">d", math.nan),  # 64: velocity, pad, double at 72
    struct.pack(">I", 0),                                      # 80: effort, ends at 84
])
BE_TRANSFORM = (1.0, 2.0, 3.0, 0.0, 0.0, 0.6, 0.8)            # translation, rotation x y z w
BE_TWISTS = ((0.1, 0.2, 0.3, 0.4, 0.5, 0.6), (9.0, 9.0, 9.0, 9.0, 9.0, 9.0))
BE_ACCELERATION = (-1.0, -2.0, -3.0, 0.0, 0.0, 0.0)
BE_REFERENCE = b"".join([
    b"\x00\x00\x00\x00",
    struct.pack(">iI", 7, 8),                                  # 0: stamp
    struct.pack(">I", 2), b"m\x00", pad(2),                    # 8: frame_id, 14: pad to 16
    struct.pack(">I", 1), struct.pack(">I", 3), b"ab\x00", pad(1),   # 16: joint_names, 27: pad to 28
    struct.pack(">I", 2),                                      # 28: 2 points
    struct.pack(">I", 1), pad(4), struct.pack(">7d", *BE_TRANSFORM),  # 32: transforms, 40: the transform
    struct.pack(">I", 2), pad(4), struct.pack(">12d", *BE_TWISTS[0], *BE_TWISTS[1]),  # 96: velocities at 104
    struct.pack(">I", 1), pad(4), struct.pack(">6d", *BE_ACCELERATION),  # 200: accelerations at 208
    struct.pack(">iI", 1, 2),                                  # 256: time_from_start
    struct.pack(">III", 0, 0, 0), struct.pack(">iI", 0, 0),    # 264: second point, empty; ends at 284
])


def test_big_endian_odometry_is_read_field_by_field():
    assert len(BE_ODOMETRY) == 4 + 720
    x, y, z, qx, qy, qz, qw = BE_ODOM_POSE
    expected = (-5 * 10**9 + 4_000_000_001, (x, y, z), (qw, qx, qy, qz), BE_ODOM_TWIST[:3], BE_ODOM_TWIST[3:])
    assert bits(decode_odometry(BE_ODOMETRY)) == bits(expected)


def test_big_endian_joint_state_is_read_field_by_field():
    assert len(BE_JOINT_STATE) == 4 + 84
    assert bits(decode_joint_state(BE_JOINT_STATE)) == bits(
        (12 * 10**9 + 345, ("a", "bcd", "é"), (1.0, -2.5), (math.nan,), ()))


def test_big_endian_reference_is_read_field_by_field():
    assert len(BE_REFERENCE) == 4 + 284
    tf = BE_TRANSFORM
    expected = (7 * 10**9 + 8, (tf[0:3], (tf[6], tf[3], tf[4], tf[5]), BE_TWISTS[0][:3], BE_TWISTS[0][3:],
                                BE_ACCELERATION[:3]))
    assert bits(decode_reference(BE_REFERENCE)) == bits(expected)


def test_big_endian_stamped_vector_and_quaternion_are_read():
    vec = b"\x00\x00\x00\x00" + struct.pack(">iII", 1, 2, 1) + b"\x00" + pad(3) + struct.pack(">3d", 1.0, 2.0, 3.0)
    assert decode_vector3_stamped(vec) == (10**9 + 2, (1.0, 2.0, 3.0))
    quat = b"\x00\x00\x00\x00" + struct.pack(">iII", 3, 4, 2) + b"m\x00" + pad(2) + struct.pack(">4d", .1, .2, .3, .4)
    assert decode_quaternion_stamped(quat) == (3 * 10**9 + 4, (.4, .1, .2, .3))


# ================================================================ 4. malformed buffers
DECODERS = {"odometry": decode_odometry, "joint_state": decode_joint_state, "vector3": decode_vector3_stamped,
            "quaternion": decode_quaternion_stamped, "reference": decode_reference, "imu": decode_imu}
X = (1.0, 2.0, 3.0, 0.5, 0.5, 0.5, 0.5, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)
ODOM_LE = OdometryEncoder().encode(10**9, X[0:3], X[3:7], X[7:10], X[10:13])
ROTORS_LE = JointStateEncoder(ROTOR_NAMES, "velocity").encode(4_000_000, X[0:4])
REFERENCE_LE = ReferenceEncoder().encode(8_000_000, X[0:3], 0.3, X[4:7], 0.1, X[8:11])
WHOLE_MESSAGES = [
    ("odometry", ODOM_LE), ("odometry", BE_ODOMETRY),
    ("joint_state", ROTORS_LE), ("joint_state", JointStateEncoder(["x.kp", "é"], "position").encode(0, X[0:2])),
    ("joint_state", JointStateEncoder([], "position").encode(0, [])), ("joint_state", BE_JOINT_STATE),
    ("vector3", Vector3StampedEncoder("base_link").encode(5, 1.0, 2.0, 3.0)),
    ("quaternion", QuaternionStampedEncoder("map").encode(5, X[3:7])),
    ("reference", REFERENCE_LE), ("reference", BE_REFERENCE),
    ("imu", ImuEncoder("uav1/base_link").encode(4_000_000, X[3:7], X[0:3], X[7:10])),
]


@pytest.mark.parametrize("kind, raw", WHOLE_MESSAGES, ids=[f"{k}-{i}" for i, (k, _) in enumerate(WHOLE_MESSAGES)])
def test_every_truncation_raises_a_layout_error(kind, raw):
    decode = DECODERS[kind]
    decode(raw)
    decode(raw + b"\x00\x00\x00")                     # bytes after the message are not part of it
    for length in range(len(raw)):
        with pytest.raises(CdrLayoutError):
            decode(raw[:length])


def patched(raw: bytes, offset: int, was: int, value: int) -> bytes:
    """``raw`` with the little-endian uint32 at buffer ``offset`` (``was``) replaced by ``value``."""
    assert struct.unpack_from("<I", raw, offset)[0] == was
    return raw[:offset] + struct.pack("<I", value) + raw[offset + 4:]


# (decoder, buffer, offset of a uint32 length or count, its value, the field the reason names),
# offsets counted by hand from the layout
LENGTHS = [
    ("odometry", ODOM_LE, 12, 4, "header.frame_id"),          # "map"
    ("odometry", ODOM_LE, 20, 10, "child_frame_id"),          # "base_link"
    ("joint_state", ROTORS_LE, 12, 1, "header.frame_id"),     # ""
    ("joint_state", ROTORS_LE, 20, 4, "name"),                # name count
    ("joint_state", ROTORS_LE, 24, 8, "name"),                # "rotor_1"
    ("joint_state", ROTORS_LE, 72, 0, "position"),            # position count
    ("joint_state", ROTORS_LE, 76, 4, "velocity"),            # velocity count
    ("joint_state", ROTORS_LE, 116, 0, "effort"),             # effort count
    ("reference", REFERENCE_LE, 12, 4, "header.frame_id"),    # "map"
    ("reference", REFERENCE_LE, 20, 1, "joint_names"),        # joint_names count
    ("reference", REFERENCE_LE, 24, 10, "joint_names"),       # "base_link"
    ("reference", REFERENCE_LE, 40, 1, "points"),             # points count
    ("reference", REFERENCE_LE, 44, 1, "transforms"),         # transforms count
    ("reference", REFERENCE_LE, 108, 1, "velocities"),        # velocities count
    ("reference", REFERENCE_LE, 164, 1, "accelerations"),     # accelerations count
]


@pytest.mark.parametrize("kind, raw, offset, was, field", LENGTHS, ids=[f"{k}@{o}" for k, _, o, _, _ in LENGTHS])
@pytest.mark.parametrize("value", [2**32 - 1, 2**31, 10**6])
def test_a_huge_length_or_count_raises_a_layout_error_naming_the_field(kind, raw, offset, was, field, value):
    with pytest.raises(CdrLayoutError, match=f"^{field}[: ]"):
        DECODERS[kind](patched(raw, offset, was, value))


@pytest.mark.parametrize("kind, raw", WHOLE_MESSAGES[:1] + WHOLE_MESSAGES[2:3] + WHOLE_MESSAGES[6:9])
@pytest.mark.parametrize("representation", [b"\x00\x02", b"\x00\x03", b"\x00\x07", b"\x01\x00", b"\x01\x01",
                                            b"\xff\xff"])
def test_an_unknown_representation_id_raises_a_layout_error(kind, raw, representation):
    with pytest.raises(CdrLayoutError, match="representation"):
        DECODERS[kind](representation + raw[2:])


def test_the_layout_error_is_a_value_error():
    assert issubclass(CdrLayoutError, ValueError)


# ================================================================ 5. rosbags reads the encoders' bytes
TYPES = ["nav_msgs/msg/Odometry", "sensor_msgs/msg/Imu", "sensor_msgs/msg/JointState",
         "geometry_msgs/msg/Vector3Stamped", "geometry_msgs/msg/QuaternionStamped",
         "trajectory_msgs/msg/MultiDOFJointTrajectory", "rosgraph_msgs/msg/Clock"]


@pytest.fixture(scope="module")
def typestore():
    """rosbags' reader, knowing only the types registered from the recorder's schema text."""
    store = get_typestore(Stores.EMPTY)
    for type_name in TYPES:
        store.register(get_types_from_msg(definition_text(type_name), type_name))
    return store


@FEW
@given(T_NS, floats(13), named_values(), TEXT)
def test_rosbags_reads_the_encoders_bytes_as_the_fill_functions_messages(typestore, t_ns, x, named, frame):
    p, q, v, w = x[0:3], x[3:7], x[7:10], x[10:13]
    sec, nanosec = divmod(t_ns, 10**9)
    cases = [(OdometryEncoder().encode(t_ns, p, q, v, w), odometry_msg(t_ns, p, q, v, w))]

    imu = Imu()
    set_time(imu.header.stamp, sec, nanosec)
    imu.header.frame_id = frame
    imu.orientation.w, imu.orientation.x, imu.orientation.y, imu.orientation.z = q
    imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = v
    imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = w
    cases.append((ImuEncoder(frame).encode(t_ns, q, v, w), imu))

    names, field, values = named
    joints = JointState()
    fill_joint_state(joints, t_ns, names, **{field: values})
    cases.append((JointStateEncoder(names, field).encode(t_ns, values), joints))

    vec = Vector3Stamped()
    set_time(vec.header.stamp, sec, nanosec)
    vec.header.frame_id = frame
    vec.vector.x, vec.vector.y, vec.vector.z = p
    cases.append((Vector3StampedEncoder(frame).encode(t_ns, *p), vec))

    quat = QuaternionStamped()
    set_time(quat.header.stamp, sec, nanosec)
    quat.header.frame_id = frame
    quat.quaternion.w, quat.quaternion.x, quat.quaternion.y, quat.quaternion.z = q
    cases.append((QuaternionStampedEncoder(frame).encode(t_ns, q), quat))

    with np.errstate(invalid="ignore"):
        cases.append((ReferenceEncoder().encode(t_ns, p, x[3], v, x[4], w), reference_msg(t_ns, p, x[3], v, x[4], w)))

    clock = Clock()
    set_time(clock.clock, sec, nanosec)
    cases.append((ClockEncoder().encode(t_ns), clock))

    for raw, msg in cases:
        type_name = msg.__class__.__module__.split(".")[0] + "/msg/" + type(msg).__name__
        assert tree(typestore.deserialize_cdr(raw, type_name)) == tree(msg), type_name
