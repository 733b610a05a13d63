"""CDR bytes of the lockstep chain's fixed-layout messages, written and read without message objects.

The nodes publish the bytes of the encoders here (``Publisher.publish(bytes)``) and read ``raw=True``
subscriptions with the decoders, instead of building nested rclpy messages on every tick
(docs/architecture.md, "Topic contract", CDR fast paths). The messages on the wire stay the
standard types of the topic contract (``ros_interface.TOPICS``): an encoder's bytes hold, field for
field, what ``rclpy.serialization.serialize_message`` gives for the message ``ros_interface``'s
fill functions build, and any subscriber reads them as that type.

CDR rules used (XCDR version 1, as Fast DDS writes it for ROS 2):

* a 4-byte encapsulation header: the representation id, ``00 00`` = CDR big endian, ``00 01`` =
  CDR little endian (any other id is refused), then 2 option bytes (``00 00``);
* each primitive aligned to its own size (4 for int32/uint32, 8 for float64), counted from the
  byte after the header;
* a string is a uint32 length that counts the terminating NUL, the UTF-8 bytes, then the NUL;
* a sequence is a uint32 element count, then the elements (no alignment when it is empty);
  fixed arrays (covariances) are the elements alone;
* structs are their fields in order (``geometry_msgs/Quaternion`` is x, y, z, w on the wire).

Encoders write little endian, options ``00 00``, zero padding. Each holds one ``bytearray`` with the
constant parts (header, frame strings, counts, zero covariances) written at construction and
overwrites only the variable fields, at fixed offsets, with precompiled ``struct.Struct`` objects;
the same values always give the same bytes (a re-sent tick is byte-identical). Fast CDR leaves the
padding bytes unwritten and rclpy's ``serialize_message`` returns Fast DDS's size estimate, which
for a JointState is a few bytes longer than the message: compare rclpy's bytes with these by
their fields, not byte for byte.

Decoders read any valid CDR buffer of their type (any string and sequence lengths, either
endianness; bytes after the message are ignored) into plain tuples of floats, and raise
:class:`CdrLayoutError` when the buffer cannot hold the type. Stamps come back as
``t_ns = sec · 10⁹ + nanosec`` (sec int32, nanosec uint32, as ``ros_interface.stamp_ns``).
"""

from __future__ import annotations

from struct import Struct
from struct import error as StructError

from rfpid_common.ros_interface import yaw_quaternion_wxyz

_NS = 1_000_000_000
_HEADER_LE = b"\x00\x01\x00\x00"      # CDR_LE, options 0
_STAMP_LE = Struct("<iI")              # builtin_interfaces/Time: sec int32, nanosec uint32
_U32_LE = Struct("<I")
_CLOCK_LE = Struct("<4siI")


class CdrLayoutError(ValueError):
    """A buffer that cannot hold the message type it is read as (the text says why)."""


# ---------------------------------------------------------------- encoders
class _Layout:
    """The constant bytes of a little-endian message, built field by field, and the offsets left to fill."""

    def __init__(self) -> None:
        self.buf = bytearray(_HEADER_LE)

    def align(self, size: int) -> None:
        self.buf += bytes(-(len(self.buf) - 4) % size)

    def stamp(self) -> int:
        self.align(4)
        at = len(self.buf)
        self.buf += bytes(8)
        return at

    def uint32(self, value: int) -> None:
        self.align(4)
        self.buf += _U32_LE.pack(value)

    def string(self, text: str) -> None:
        data = text.encode("utf-8")
        if b"\x00" in data:
            raise ValueError(f"a CDR string cannot hold a NUL character: {text!r}")
        self.uint32(len(data) + 1)
        self.buf += data + b"\x00"

    def doubles(self, count: int) -> int:
        if count:
            self.align(8)
        at = len(self.buf)
        self.buf += bytes(8 * count)
        return at


class OdometryEncoder:
    """nav_msgs/Odometry: pose in ``frame_id``, twist in ``child_frame_id``, covariances zero."""

    _BODY = Struct("<7d288x6d")        # pose (point, quaternion xyzw), its covariance, twist

    def __init__(self, frame_id: str = "map", child_frame_id: str = "base_link") -> None:
        lay = _Layout()
        lay.stamp()
        lay.string(frame_id)
        lay.string(child_frame_id)
        self._at = lay.doubles(7 + 36 + 6 + 36)
        self._buf = lay.buf

    def encode(self, t_ns: int, position_m, quaternion_wxyz, velocity_body_mps, angular_velocity_radps) -> bytes:
        """Stamp ``t_ns`` [ns]; position [m], quaternion (w, x, y, z), body velocity [m/s], body rates [rad/s]."""
        buf = self._buf
        _STAMP_LE.pack_into(buf, 4, *divmod(t_ns, _NS))
        px, py, pz = position_m
        qw, qx, qy, qz = quaternion_wxyz
        vx, vy, vz = velocity_body_mps
        wx, wy, wz = angular_velocity_radps
        self._BODY.pack_into(buf, self._at, px, py, pz, qx, qy, qz, qw, vx, vy, vz, wx, wy, wz)
        return bytes(buf)


class ImuEncoder:
    """sensor_msgs/Imu in ``frame_id``, all covariances zero."""

    _BODY = Struct("<4d72x3d72x3d")    # orientation xyzw, its covariance, angular velocity, ..., acceleration

    def __init__(self, frame_id: str = "base_link") -> None:
        lay = _Layout()
        lay.stamp()
        lay.string(frame_id)
        self._at = lay.doubles(4 + 9 + 3 + 9 + 3 + 9)
        self._buf = lay.buf

    def encode(self, t_ns: int, quaternion_wxyz, angular_velocity_radps, linear_acceleration_mps2) -> bytes:
        """Stamp ``t_ns`` [ns]; orientation (w, x, y, z), body rates [rad/s], specific force [m/s²]."""
        buf = self._buf
        _STAMP_LE.pack_into(buf, 4, *divmod(t_ns, _NS))
        qw, qx, qy, qz = quaternion_wxyz
        wx, wy, wz = angular_velocity_radps
        ax, ay, az = linear_acceleration_mps2
        self._BODY.pack_into(buf, self._at, qx, qy, qz, qw, wx, wy, wz, ax, ay, az)
        return bytes(buf)


class JointStateEncoder:
    """sensor_msgs/JointState as ``ros_interface.fill_joint_state`` writes it: frame ``""``, ``name`` =
    ``names``, the values in ``field`` ("position" or "velocity"), the other two sequences empty."""

    def __init__(self, names, field: str) -> None:
        if field not in ("position", "velocity"):
            raise ValueError(f"field must be 'position' or 'velocity', not {field!r}")
        self.names = tuple(names)
        count = len(self.names)
        lay = _Layout()
        lay.stamp()
        lay.string("")
        lay.uint32(count)
        for name in self.names:
            lay.string(name)
        if field == "velocity":
            lay.uint32(0)              # position
        lay.uint32(count)
        self._at = lay.doubles(count)
        lay.uint32(0)                  # effort (and velocity, for position)
        if field == "position":
            lay.uint32(0)
        self._values = Struct(f"<{count}d")
        self._buf = lay.buf

    def encode(self, t_ns: int, values) -> bytes:
        """Stamp ``t_ns`` [ns]; one value per name (ValueError otherwise), in the names' units."""
        if len(values) != len(self.names):
            raise ValueError(f"{len(values)} values for {len(self.names)} names")
        buf = self._buf
        _STAMP_LE.pack_into(buf, 4, *divmod(t_ns, _NS))
        self._values.pack_into(buf, self._at, *values)
        return bytes(buf)


class Vector3StampedEncoder:
    """geometry_msgs/Vector3Stamped in ``frame_id``."""

    _BODY = Struct("<3d")

    def __init__(self, frame_id: str) -> None:
        lay = _Layout()
        lay.stamp()
        lay.string(frame_id)
        self._at = lay.doubles(3)
        self._buf = lay.buf

    def encode(self, t_ns: int, x: float, y: float, z: float) -> bytes:
        """Stamp ``t_ns`` [ns]; ``vector`` (x, y, z) in the topic's units."""
        buf = self._buf
        _STAMP_LE.pack_into(buf, 4, *divmod(t_ns, _NS))
        self._BODY.pack_into(buf, self._at, x, y, z)
        return bytes(buf)


class QuaternionStampedEncoder:
    """geometry_msgs/QuaternionStamped in ``frame_id``."""

    _BODY = Struct("<4d")

    def __init__(self, frame_id: str) -> None:
        lay = _Layout()
        lay.stamp()
        lay.string(frame_id)
        self._at = lay.doubles(4)
        self._buf = lay.buf

    def encode(self, t_ns: int, quaternion_wxyz) -> bytes:
        """Stamp ``t_ns`` [ns]; quaternion (w, x, y, z)."""
        buf = self._buf
        _STAMP_LE.pack_into(buf, 4, *divmod(t_ns, _NS))
        qw, qx, qy, qz = quaternion_wxyz
        self._BODY.pack_into(buf, self._at, qx, qy, qz, qw)
        return bytes(buf)


class ReferenceEncoder:
    """trajectory_msgs/MultiDOFJointTrajectory as ``ros_interface.fill_reference`` writes it: frame
    ``frame_id``, one joint ``joint_name``, one point (transform, twist, acceleration), time_from_start 0.

    Defaults ``map`` / ``base_link`` (one vehicle); a vehicle under a namespace passes its
    ``ros_interface.vehicle_frames`` (``uav2/odom``, ``uav2/base_link``)."""

    # From transforms[0]: translation xyz, rotation x = y = 0 (16x), z, w; velocities count 1, pad,
    # linear xyz, angular x = y = 0, z; accelerations count 1, pad, linear xyz (angular stays 0).
    _POINT = Struct("<3d16x2dI4x3d16xdI4x3d")

    def __init__(self, frame_id: str = "map", joint_name: str = "base_link") -> None:
        lay = _Layout()
        lay.stamp()
        lay.string(frame_id)
        lay.uint32(1)
        lay.string(joint_name)
        lay.uint32(1)                  # points
        lay.uint32(1)                  # transforms
        self._at = lay.doubles(7)      # 8-aligned whatever the strings' lengths: the rest is at fixed distances
        lay.uint32(1)
        velocity_at = lay.doubles(6)
        lay.uint32(1)
        acceleration_at = lay.doubles(6)
        lay.stamp()                    # time_from_start
        if (velocity_at - self._at, acceleration_at - self._at) != (64, 120):   # what _POINT assumes
            raise AssertionError(f"reference layout: velocities at +{velocity_at - self._at}, accelerations at "
                                 f"+{acceleration_at - self._at} (expected +64, +120)")
        self._buf = lay.buf

    def encode(self, t_ns: int, position_m, yaw_rad: float, velocity_mps, yaw_rate_radps: float,
               acceleration_mps2) -> bytes:
        """Stamp ``t_ns`` [ns]; in ``frame_id``: position [m], yaw [rad], velocity [m/s], yaw rate [rad/s],
        acceleration [m/s²]."""
        buf = self._buf
        _STAMP_LE.pack_into(buf, 4, *divmod(t_ns, _NS))
        px, py, pz = position_m
        qw, _, _, qz = yaw_quaternion_wxyz(yaw_rad)
        vx, vy, vz = velocity_mps
        ax, ay, az = acceleration_mps2
        self._POINT.pack_into(buf, self._at, px, py, pz, qz, qw, 1, vx, vy, vz, yaw_rate_radps, 1, ax, ay, az)
        return bytes(buf)


class ClockEncoder:
    """rosgraph_msgs/Clock."""

    def encode(self, t_ns: int) -> bytes:
        """Sim time ``t_ns`` [ns]."""
        sec, nanosec = divmod(t_ns, _NS)
        return _CLOCK_LE.pack(_HEADER_LE, sec, nanosec)


# ---------------------------------------------------------------- decoders
class _Order:
    """Precompiled Structs of one byte order."""

    def __init__(self, order: str) -> None:
        self.order = order
        self.head = Struct(order + "iII")                 # stamp, then the frame_id's length
        self.u32 = Struct(order + "I")
        self.odometry = Struct(order + "7d288x6d288x")    # pose, covariance, twist, covariance
        self.imu = Struct(order + "4d72x3d72x3d72x")      # orientation, angular velocity, acceleration, each + cov.
        self.vector3 = Struct(order + "3d")
        self.quaternion = Struct(order + "4d")
        self.transform = Struct(order + "7d")
        self.twist = Struct(order + "6d")
        self._doubles: dict[int, Struct] = {}

    def doubles(self, count: int) -> Struct:
        layout = self._doubles.get(count)
        if layout is None:
            layout = Struct(f"{self.order}{count}d")
            if count <= 64:
                self._doubles[count] = layout
        return layout


_LE = _Order("<")
_BE = _Order(">")


def _order(raw) -> _Order:
    if len(raw) < 4:
        raise CdrLayoutError(f"{len(raw)} bytes: shorter than the 4-byte encapsulation header")
    if raw[0] == 0:
        if raw[1] == 1:
            return _LE
        if raw[1] == 0:
            return _BE
    raise CdrLayoutError(f"representation id 0x{raw[0]:02x}{raw[1]:02x} is neither CDR_BE (0x0000) "
                         "nor CDR_LE (0x0001)")


def _too_short(type_name: str, exc: StructError) -> CdrLayoutError:
    return CdrLayoutError(f"{type_name}: the buffer ends inside the message ({exc})")


def _past_end(what: str, end: int, size: int) -> CdrLayoutError:
    return CdrLayoutError(f"{what} runs past the end ({end} > {size} bytes)")


def _double_sequence(order: _Order, raw, at: int, size: int, what: str):
    """(values, offset after) of a sequence<float64> whose count is at ``at`` (before alignment)."""
    at += -at & 3
    (count,) = order.u32.unpack_from(raw, at)
    at += 4
    if not count:
        return (), at
    at += (4 - at) & 7
    if count > (size - at) >> 3:
        raise CdrLayoutError(f"{what}: {count} float64 do not fit in the {max(size - at, 0)} bytes left")
    return order.doubles(count).unpack_from(raw, at), at + 8 * count


def _skip_strings(order: _Order, raw, at: int, size: int, what: str) -> int:
    """Offset after a sequence<string> whose count is at ``at`` (before alignment)."""
    at += -at & 3
    (count,) = order.u32.unpack_from(raw, at)
    at += 4
    if count > (size - at) >> 2:
        raise CdrLayoutError(f"{what}: {count} strings do not fit in the {max(size - at, 0)} bytes left")
    unpack = order.u32.unpack_from
    for _ in range(count):
        at += -at & 3
        at += 4 + unpack(raw, at)[0]
        if at > size:
            raise _past_end(what, at, size)
    return at


def _header(order: _Order, raw, size: int) -> tuple[int, int]:
    """(stamp [ns], offset after ``header.frame_id``) of a message that starts with a std_msgs/Header."""
    sec, nanosec, length = order.head.unpack_from(raw, 4)
    at = 16 + length
    if at > size:
        raise _past_end("header.frame_id", at, size)
    return sec * _NS + nanosec, at


def decode_odometry(raw) -> tuple:
    """nav_msgs/Odometry → (t_ns, position [m], quaternion (w, x, y, z), body velocity [m/s], body rates [rad/s])."""
    order = _order(raw)
    size = len(raw)
    try:
        t_ns, at = _header(order, raw, size)
        at += -at & 3
        at += 4 + order.u32.unpack_from(raw, at)[0]
        if at > size:
            raise _past_end("child_frame_id", at, size)
        v = order.odometry.unpack_from(raw, at + ((4 - at) & 7))
    except StructError as exc:
        raise _too_short("nav_msgs/Odometry", exc) from None
    return t_ns, v[0:3], (v[6], v[3], v[4], v[5]), v[7:10], v[10:13]


def _stamped_body(raw, body: str, what: str) -> tuple[int, tuple]:
    """(t_ns, the float64 fields of ``body``) of a message that is a header and a fixed body
    (``body``: the name of an :class:`_Order` Struct), ``what`` naming the type in errors."""
    order = _order(raw)
    size = len(raw)
    try:
        t_ns, at = _header(order, raw, size)
        return t_ns, getattr(order, body).unpack_from(raw, at + ((4 - at) & 7))
    except StructError as exc:
        raise _too_short(what, exc) from None


def decode_imu(raw) -> tuple:
    """sensor_msgs/Imu → (t_ns, orientation (w, x, y, z), angular velocity [rad/s], linear acceleration [m/s²])."""
    t_ns, v = _stamped_body(raw, "imu", "sensor_msgs/Imu")
    return t_ns, (v[3], v[0], v[1], v[2]), v[4:7], v[7:10]


def decode_joint_state(raw) -> tuple:
    """sensor_msgs/JointState → (t_ns, names, position, velocity, effort), each a tuple."""
    order = _order(raw)
    size = len(raw)
    try:
        t_ns, at = _header(order, raw, size)
        at += -at & 3
        (count,) = order.u32.unpack_from(raw, at)
        at += 4
        if count > (size - at) >> 2:
            raise CdrLayoutError(f"name: {count} strings do not fit in the {max(size - at, 0)} bytes left")
        names = []
        unpack = order.u32.unpack_from
        for _ in range(count):
            at += -at & 3
            (length,) = unpack(raw, at)
            at += 4
            end = at + length
            if end > size:
                raise _past_end("name", end, size)
            names.append(str(raw[at:end - 1], "utf-8", "replace"))     # without the NUL
            at = end
        position, at = _double_sequence(order, raw, at, size, "position")
        velocity, at = _double_sequence(order, raw, at, size, "velocity")
        effort, at = _double_sequence(order, raw, at, size, "effort")
    except StructError as exc:
        raise _too_short("sensor_msgs/JointState", exc) from None
    return t_ns, tuple(names), position, velocity, effort


def decode_vector3_stamped(raw) -> tuple:
    """geometry_msgs/Vector3Stamped → (t_ns, (x, y, z))."""
    return _stamped_body(raw, "vector3", "geometry_msgs/Vector3Stamped")


def decode_quaternion_stamped(raw) -> tuple:
    """geometry_msgs/QuaternionStamped → (t_ns, (w, x, y, z))."""
    t_ns, (x, y, z, w) = _stamped_body(raw, "quaternion", "geometry_msgs/QuaternionStamped")
    return t_ns, (w, x, y, z)


def _structs(order: _Order, raw, at: int, size: int, item: Struct, what: str):
    """(first element or None, offset after) of a sequence of float64 structs at ``at`` (before alignment)."""
    at += -at & 3
    (count,) = order.u32.unpack_from(raw, at)
    at += 4
    if not count:
        return None, at
    at += (4 - at) & 7
    if count > (size - at) // item.size:
        raise CdrLayoutError(f"{what}: {count} elements do not fit in the {max(size - at, 0)} bytes left")
    return item.unpack_from(raw, at), at + count * item.size


def decode_reference(raw) -> tuple:
    """trajectory_msgs/MultiDOFJointTrajectory → (t_ns, point); ``point`` is None without a first point
    holding a transform, a velocity and an acceleration, else (translation [m], rotation (w, x, y, z),
    linear velocity [m/s], angular velocity [rad/s], linear acceleration [m/s²]) of their first elements."""
    order = _order(raw)
    size = len(raw)
    try:
        t_ns, at = _header(order, raw, size)
        at = _skip_strings(order, raw, at, size, "joint_names")
        at += -at & 3
        (count,) = order.u32.unpack_from(raw, at)
        at += 4
        if count > (size - at) // 20:      # 3 counts and a Duration at least
            raise CdrLayoutError(f"points: {count} points do not fit in the {max(size - at, 0)} bytes left")
        first = None
        for _ in range(count):
            transform, at = _structs(order, raw, at, size, order.transform, "transforms")
            velocity, at = _structs(order, raw, at, size, order.twist, "velocities")
            acceleration, at = _structs(order, raw, at, size, order.twist, "accelerations")
            at += (-at & 3) + 8            # time_from_start
            if at > size:
                raise _past_end("time_from_start", at, size)
            if first is None:
                first = (transform, velocity, acceleration)
    except StructError as exc:
        raise _too_short("trajectory_msgs/MultiDOFJointTrajectory", exc) from None
    point = None
    if first is not None and None not in first:
        tf, vel, acc = first
        point = (tf[0:3], (tf[6], tf[3], tf[4], tf[5]), vel[0:3], vel[3:6], acc[0:3])
    return t_ns, point
