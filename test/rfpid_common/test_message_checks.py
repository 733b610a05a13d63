"""Each bound of rfpid_common.message_checks, at the bound and just past it, on real messages.

The bounds are written out here as numbers (not read from the module), so widening or narrowing
one fails a test: |‖q‖ − 1| ≤ 1e-3, position 1e7 m, speed 1e3 m/s, body rate 1e4 rad/s, reference
acceleration 1e4 m/s², yaw rate 1e4 rad/s, thrust 1e5 N, rotor speed 1e5 rad/s.
"""

from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import QuaternionStamped, Transform, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from rfpid_common import message_checks as mc

EMPTY, NON_FINITE, NOT_UNIT, OUT = ("empty or malformed message", "non-finite value", "not a unit quaternion",
                                    "value beyond its physical bound")


def past(bound: float) -> float:
    """The next double beyond ``bound`` (away from zero)."""
    return math.nextafter(bound, math.copysign(math.inf, bound))


def odometry(position=(0.0, 0.0, 1.0), q=(1.0, 0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0), rate=(0.0, 0.0, 0.0)):
    msg = Odometry()
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = position
    o.w, o.x, o.y, o.z = q
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    v.x, v.y, v.z = velocity
    w.x, w.y, w.z = rate
    return msg


def reference(translation=(0.0, 0.0, 1.0), q=(1.0, 0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0),
              angular=(0.0, 0.0, 0.0), acceleration=(0.0, 0.0, 0.0)):
    msg = MultiDOFJointTrajectory()
    point = MultiDOFJointTrajectoryPoint()
    tf, tw, acc = Transform(), Twist(), Twist()
    tf.translation.x, tf.translation.y, tf.translation.z = translation
    tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z = q
    tw.linear.x, tw.linear.y, tw.linear.z = velocity
    tw.angular.x, tw.angular.y, tw.angular.z = angular
    acc.linear.x, acc.linear.y, acc.linear.z = acceleration
    point.transforms, point.velocities, point.accelerations = [tf], [tw], [acc]
    msg.points = [point]
    return msg


def attitude(q):
    msg = QuaternionStamped()
    msg.quaternion.w, msg.quaternion.x, msg.quaternion.y, msg.quaternion.z = q
    return msg


def thrust(x=0.0, y=0.0, z=15.0):
    msg = Vector3Stamped()
    msg.vector.x, msg.vector.y, msg.vector.z = x, y, z
    return msg


def rotors(speeds, names=("rotor_1", "rotor_2", "rotor_3", "rotor_4")):
    msg = JointState()
    msg.name, msg.velocity = list(names), list(speeds)
    return msg


# ----------------------------------------------------------------------------- quaternion norm
# ‖q‖ = |w| for (w, 0, 0, 0): 1 ± 0.0009 is a unit quaternion, 1 ± 0.0011 is not, on every topic
# that carries one; a tolerance widened (or narrowed) past 1e-3 by 1e-4 fails here.
UNIT_NORMS = (1.0009, 0.9991, 1.0)
NON_UNIT_NORMS = (1.0011, 0.9989, 0.0, 2.0)


@pytest.mark.parametrize("norm", UNIT_NORMS)
def test_a_quaternion_within_a_thousandth_of_unit_norm_passes(norm):
    q = (norm, 0.0, 0.0, 0.0)
    assert mc.odometry_problem(odometry(q=q)) is None
    assert mc.reference_problem(reference(q=q)) is None
    assert mc.attitude_setpoint_problem(attitude(q)) is None


@pytest.mark.parametrize("norm", NON_UNIT_NORMS)
def test_a_quaternion_beyond_a_thousandth_of_unit_norm_is_refused(norm):
    q = (norm, 0.0, 0.0, 0.0)
    assert mc.odometry_problem(odometry(q=q)) == NOT_UNIT
    assert mc.reference_problem(reference(q=q)) == NOT_UNIT
    assert mc.attitude_setpoint_problem(attitude(q)) == NOT_UNIT


def test_the_norm_counts_every_component():
    # (0.6, 0.8·s, 0, 0): ‖q‖ = sqrt(0.36 + 0.64 s²); s = 1.0012 gives ‖q‖ ≈ 1.000768 (passes),
    # s = 1.0016 gives ≈ 1.001025 (refused); the same on y and z.
    for axis in (1, 2, 3):
        inside, outside = [0.6, 0.0, 0.0, 0.0], [0.6, 0.0, 0.0, 0.0]
        inside[axis], outside[axis] = 0.8 * 1.0012, 0.8 * 1.0016
        assert mc.attitude_values_problem(tuple(inside)) is None
        assert mc.attitude_values_problem(tuple(outside)) == NOT_UNIT


@pytest.mark.parametrize("bad", (math.nan, math.inf, -math.inf))
def test_a_non_finite_quaternion_component_is_non_finite_not_merely_not_unit(bad):
    for axis in range(4):
        q = [1.0, 0.0, 0.0, 0.0]
        q[axis] = bad
        assert mc.attitude_values_problem(tuple(q)) == NON_FINITE
        assert mc.odometry_problem(odometry(q=tuple(q))) == NON_FINITE


# ----------------------------------------------------------------------------- odometry bounds
@pytest.mark.parametrize("field, bound", [("position", 1.0e7), ("velocity", 1.0e3), ("rate", 1.0e4)])
def test_odometry_bounds_at_and_just_past(field, bound):
    for axis in range(3):
        for sign in (1.0, -1.0):
            at, beyond = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
            at[axis], beyond[axis] = sign * bound, past(sign * bound)
            assert mc.odometry_problem(odometry(**{field: tuple(at)})) is None, (field, axis, sign)
            assert mc.odometry_problem(odometry(**{field: tuple(beyond)})) == OUT, (field, axis, sign)
            beyond[axis] = math.nan
            assert mc.odometry_problem(odometry(**{field: tuple(beyond)})) == NON_FINITE


def test_odometry_checks_its_fields_in_order_position_first():
    # Two problems at once: the first field's is the one reported (what the counters show).
    assert mc.odometry_problem(odometry(position=(math.inf, 0.0, 0.0), q=(0.0, 0.0, 0.0, 0.0))) == NON_FINITE
    assert mc.odometry_problem(odometry(position=(2e7, 0.0, 0.0), q=(0.0, 0.0, 0.0, 0.0))) == OUT
    assert mc.odometry_problem(odometry(q=(0.0, 0.0, 0.0, 0.0), velocity=(math.nan, 0.0, 0.0))) == NOT_UNIT


# ----------------------------------------------------------------------------- reference bounds
@pytest.mark.parametrize("field, bound", [("translation", 1.0e7), ("velocity", 1.0e3), ("acceleration", 1.0e4)])
def test_reference_bounds_at_and_just_past(field, bound):
    for axis in range(3):
        at, beyond = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        at[axis], beyond[axis] = -bound, past(-bound)
        assert mc.reference_problem(reference(**{field: tuple(at)})) is None
        assert mc.reference_problem(reference(**{field: tuple(beyond)})) == OUT


def test_the_reference_checks_only_the_yaw_rate_of_its_angular_velocity():
    assert mc.reference_problem(reference(angular=(0.0, 0.0, 1.0e4))) is None
    assert mc.reference_problem(reference(angular=(0.0, 0.0, past(1.0e4)))) == OUT
    assert mc.reference_problem(reference(angular=(0.0, 0.0, math.nan))) == NON_FINITE
    # Roll and pitch rates of a yaw-only reference are not read.
    assert mc.reference_problem(reference(angular=(1e9, math.nan, 0.0))) is None


def test_a_reference_without_a_point_or_with_a_part_missing_is_empty():
    assert mc.reference_problem(MultiDOFJointTrajectory()) == EMPTY
    assert mc.reference_point_problem(None) == EMPTY
    for missing in ("transforms", "velocities", "accelerations"):
        msg = reference()
        setattr(msg.points[0], missing, [])
        assert mc.reference_problem(msg) == EMPTY, missing


# ----------------------------------------------------------------------------- thrust
def test_thrust_from_zero_to_its_bound_along_body_z_only():
    assert mc.thrust_setpoint_problem(thrust(z=0.0)) is None
    assert mc.thrust_setpoint_problem(thrust(z=1.0e5)) is None
    assert mc.thrust_setpoint_problem(thrust(z=past(1.0e5))) == OUT
    assert mc.thrust_setpoint_problem(thrust(z=-5e-324)) == OUT          # the least negative double
    assert mc.thrust_setpoint_problem(thrust(x=5e-324)) == OUT           # any sideways component
    assert mc.thrust_setpoint_problem(thrust(y=-5e-324)) == OUT
    assert mc.thrust_setpoint_problem(thrust(z=math.nan)) == NON_FINITE
    assert mc.thrust_setpoint_problem(thrust(x=math.inf)) == NON_FINITE


# ----------------------------------------------------------------------------- rotor command
def test_rotor_speeds_from_zero_to_their_bound():
    assert mc.rotor_command_problem(rotors([0.0, 0.0, 0.0, 0.0])) is None
    assert mc.rotor_command_problem(rotors([1.0e5] * 4)) is None
    assert mc.rotor_command_problem(rotors([1.0e5, 1.0e5, 1.0e5, past(1.0e5)])) == OUT
    assert mc.rotor_command_problem(rotors([300.0, -5e-324, 300.0, 300.0])) == OUT
    assert mc.rotor_command_problem(rotors([300.0, 300.0, math.nan, 300.0])) == NON_FINITE


def test_rotor_names_are_the_four_in_order_or_none():
    assert mc.rotor_command_problem(rotors([300.0] * 4, names=())) is None
    assert mc.rotor_command_problem(rotors([300.0] * 4, names=("rotor_2", "rotor_1", "rotor_3", "rotor_4"))) == EMPTY
    assert mc.rotor_command_problem(rotors([300.0] * 4, names=("rotor_1", "rotor_2", "rotor_3"))) == EMPTY
    for n in (0, 3, 5):
        assert mc.rotor_command_problem(rotors([300.0] * n, names=())) == EMPTY, n


def test_all_finite_looks_into_every_sequence():
    from rfpid_common.message_checks import all_finite

    assert all_finite((1.0, -2.0), (3.0,)) and all_finite()
    assert not all_finite((1.0,), (0.0, math.nan))
    assert not all_finite((-math.inf,))
