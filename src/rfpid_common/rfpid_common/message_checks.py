"""What makes an input message of the lockstep chain meaningful, not only finite (no rclpy).

Every node checks each message it receives with the function of its type
before it stores it (``rfpid_common.ros_node_support.TickInbox``): a message
that fails is dropped and counted under the kind of problem the function
returns, so it can neither be used nor block the valid message of the same
tick (docs/architecture.md, "Timing"). The functions read fields by
attribute, like :mod:`rfpid_common.ros_interface`, so they also work on
messages decoded from MCAP.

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


def odometry_problem(msg) -> str | None:
    """None for a meaningful nav_msgs/Odometry, else the kind of problem."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    return (_vector_problem((p.x, p.y, p.z), MAX_POSITION_M)
            or _quaternion_problem(q.w, q.x, q.y, q.z)
            or _vector_problem((v.x, v.y, v.z), MAX_SPEED_MPS)
            or _vector_problem((w.x, w.y, w.z), MAX_BODY_RATE_RADPS))


def reference_problem(msg) -> str | None:
    """None for a meaningful one-point trajectory_msgs/MultiDOFJointTrajectory (ros_interface's
    ``fill_reference``: a transform with a yaw-only unit quaternion, a twist, an acceleration)."""
    if not msg.points:
        return EMPTY
    pt = msg.points[0]
    if not (pt.transforms and pt.velocities and pt.accelerations):
        return EMPTY
    tf, vel, acc = pt.transforms[0], pt.velocities[0], pt.accelerations[0]
    r = tf.rotation
    return (_vector_problem((tf.translation.x, tf.translation.y, tf.translation.z), MAX_POSITION_M)
            or _quaternion_problem(r.w, r.x, r.y, r.z)
            or _vector_problem((vel.linear.x, vel.linear.y, vel.linear.z), MAX_SPEED_MPS)
            or _vector_problem((vel.angular.z,), MAX_YAW_RATE_RADPS)
            or _vector_problem((acc.linear.x, acc.linear.y, acc.linear.z), MAX_ACCELERATION_MPS2))


def attitude_setpoint_problem(msg) -> str | None:
    """None for a geometry_msgs/QuaternionStamped holding a unit quaternion."""
    q = msg.quaternion
    return _quaternion_problem(q.w, q.x, q.y, q.z)


def thrust_setpoint_problem(msg) -> str | None:
    """None for a geometry_msgs/Vector3Stamped whose ``vector.z`` is a thrust in [0, MAX_THRUST_N]
    (the body-z collective thrust of eq. 14; x and y must be 0)."""
    t = msg.vector
    problem = _vector_problem((t.x, t.y, t.z), MAX_THRUST_N)
    if problem is None and (t.z < 0.0 or t.x != 0.0 or t.y != 0.0):
        return OUT_OF_BOUNDS
    return problem


def rotor_command_problem(msg) -> str | None:
    """None for a sensor_msgs/JointState with the four rotors' speeds (names rotor_1..rotor_4 or
    none) in [0, MAX_ROTOR_SPEED_RADPS] rad/s."""
    speeds = msg.velocity
    if len(speeds) != 4 or (len(msg.name) and tuple(msg.name) != ROTOR_NAMES):
        return EMPTY
    problem = _vector_problem(speeds, MAX_ROTOR_SPEED_RADPS)
    if problem is None and min(speeds) < 0.0:
        return OUT_OF_BOUNDS
    return problem
