"""What makes an input message of the lockstep chain meaningful, not only finite (no rclpy).

Every node checks each message it receives with the function of its type
before it stores it (``rfpid_common.ros_node_support.TickInbox``): a message
that fails is dropped and counted under the kind of problem the function
returns, so it can neither be used nor block the valid message of the same
tick (docs/architecture.md, "Timing"). The ``*_problem(msg)`` functions read
fields by attribute, like :mod:`rfpid_common.ros_interface`, so they also work
on messages decoded from MCAP; each is the ``*_values_problem`` of the numbers
that :mod:`rfpid_common.cdr_codec` decodes from the same message's bytes.

The bounds are far outside any flight the plant lets continue (its flight
volume is at most 1e6 m, and :mod:`rfpid_sim.flight_envelope` ends a flight
whose speed or body rate exceeds the same bounds), so the graph's own
messages always pass; a message beyond them can only come from outside.
"""

from __future__ import annotations

import math

from rfpid_common.ros_interface import ROTOR_NAMES

#: |‖q‖ − 1| above this is not a unit quaternion (our nodes publish ‖q‖ = 1 to ~1e-15).
QUATERNION_NORM_TOLERANCE = 1.0e-3
MAX_POSITION_M = 1.0e7          # beyond any flight volume (ParamSpec bound 1e6 m)
MAX_SPEED_MPS = 1.0e3           # the envelope ends a flight faster than this
MAX_BODY_RATE_RADPS = 1.0e4     # the envelope ends a flight spinning faster than this
MAX_ACCELERATION_MPS2 = 1.0e4
MAX_YAW_RATE_RADPS = 1.0e4
MAX_THRUST_N = 1.0e5
MAX_ROTOR_SPEED_RADPS = 1.0e5

NON_FINITE = "non-finite value"
NOT_UNIT = "not a unit quaternion"
OUT_OF_BOUNDS = "value beyond its physical bound"
EMPTY = "empty or malformed message"


def all_finite(*sequences) -> bool:
    """Is every number of every one of ``sequences`` finite (no NaN, no infinity)?"""
    return all(math.isfinite(c) for values in sequences for c in values)


def _vector_problem(values, bound: float) -> str | None:
    for c in values:
        if not math.isfinite(c):
            return NON_FINITE
    if any(abs(c) > bound for c in values):
        return OUT_OF_BOUNDS
    return None


def _quaternion_problem(w: float, x: float, y: float, z: float) -> str | None:
    if not all(math.isfinite(c) for c in (w, x, y, z)):
        return NON_FINITE
    if abs(math.sqrt(w * w + x * x + y * y + z * z) - 1.0) > QUATERNION_NORM_TOLERANCE:
        return NOT_UNIT
    return None


def odometry_values_problem(position, quaternion_wxyz, velocity, angular_velocity) -> str | None:
    """None for meaningful odometry values (:func:`rfpid_common.cdr_codec.decode_odometry`'s), else the kind of
    problem."""
    return (_vector_problem(position, MAX_POSITION_M)
            or _quaternion_problem(*quaternion_wxyz)
            or _vector_problem(velocity, MAX_SPEED_MPS)
            or _vector_problem(angular_velocity, MAX_BODY_RATE_RADPS))


def odometry_problem(msg) -> str | None:
    """None for a meaningful nav_msgs/Odometry, else the kind of problem."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    return odometry_values_problem((p.x, p.y, p.z), (q.w, q.x, q.y, q.z), (v.x, v.y, v.z), (w.x, w.y, w.z))


def reference_point_problem(point) -> str | None:
    """None for a meaningful reference point ``(translation, rotation_wxyz, linear_velocity,
    angular_velocity, linear_acceleration)`` (:func:`rfpid_common.cdr_codec.decode_reference`'s;
    ``None``: the trajectory has no point), else the kind of problem."""
    if point is None:
        return EMPTY
    translation, rotation, velocity, angular, acceleration = point
    return (_vector_problem(translation, MAX_POSITION_M)
            or _quaternion_problem(*rotation)
            or _vector_problem(velocity, MAX_SPEED_MPS)
            or _vector_problem((angular[2],), MAX_YAW_RATE_RADPS)
            or _vector_problem(acceleration, MAX_ACCELERATION_MPS2))


def reference_problem(msg) -> str | None:
    """None for a meaningful one-point trajectory_msgs/MultiDOFJointTrajectory (ros_interface's
    ``fill_reference``: a transform with a yaw-only unit quaternion, a twist, an acceleration)."""
    if not msg.points:
        return EMPTY
    pt = msg.points[0]
    if not (pt.transforms and pt.velocities and pt.accelerations):
        return EMPTY
    tf, vel, acc = pt.transforms[0], pt.velocities[0], pt.accelerations[0]
    t, r = tf.translation, tf.rotation
    return reference_point_problem(((t.x, t.y, t.z), (r.w, r.x, r.y, r.z), (vel.linear.x, vel.linear.y, vel.linear.z),
                                    (vel.angular.x, vel.angular.y, vel.angular.z),
                                    (acc.linear.x, acc.linear.y, acc.linear.z)))


def attitude_setpoint_problem(msg) -> str | None:
    """None for a geometry_msgs/QuaternionStamped holding a unit quaternion."""
    q = msg.quaternion
    return attitude_values_problem((q.w, q.x, q.y, q.z))


def attitude_values_problem(quaternion_wxyz) -> str | None:
    """:func:`attitude_setpoint_problem` of a decoded quaternion (w, x, y, z)."""
    return _quaternion_problem(*quaternion_wxyz)


def thrust_values_problem(vector) -> str | None:
    """None for a body-z collective thrust (x, y, z) [N] of eq. (14): z in [0, MAX_THRUST_N], x = y = 0."""
    problem = _vector_problem(vector, MAX_THRUST_N)
    if problem is None and (vector[2] < 0.0 or vector[0] != 0.0 or vector[1] != 0.0):
        return OUT_OF_BOUNDS
    return problem


def thrust_setpoint_problem(msg) -> str | None:
    """None for a geometry_msgs/Vector3Stamped whose ``vector.z`` is a thrust in [0, MAX_THRUST_N]
    (the body-z collective thrust of eq. 14; x and y must be 0)."""
    t = msg.vector
    return thrust_values_problem((t.x, t.y, t.z))


MAX_SPECIFIC_FORCE_MPS2 = 1.0e4


def imu_values_problem(quaternion_wxyz, angular_velocity, linear_acceleration) -> str | None:
    """None for an IMU reading: a unit quaternion, finite body rates and specific force inside their bounds."""
    return (_quaternion_problem(*quaternion_wxyz) or _vector_problem(angular_velocity, MAX_BODY_RATE_RADPS)
            or _vector_problem(linear_acceleration, MAX_SPECIFIC_FORCE_MPS2))


def rotor_command_values_problem(names, speeds) -> str | None:
    """None for the four rotors' speeds (names rotor_1..rotor_4 or none) in [0, MAX_ROTOR_SPEED_RADPS] rad/s."""
    if len(speeds) != 4 or (len(names) and tuple(names) != ROTOR_NAMES):
        return EMPTY
    problem = _vector_problem(speeds, MAX_ROTOR_SPEED_RADPS)
    if problem is None and min(speeds) < 0.0:
        return OUT_OF_BOUNDS
    return problem


def rotor_command_problem(msg) -> str | None:
    """None for a sensor_msgs/JointState with the four rotors' speeds (names rotor_1..rotor_4 or
    none) in [0, MAX_ROTOR_SPEED_RADPS] rad/s."""
    return rotor_command_values_problem(msg.name, msg.velocity)
