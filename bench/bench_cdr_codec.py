"""Cost of one message through rfpid_common.cdr_codec beside the rclpy path, per type of the lockstep chain.

    .venv/bin/python bench/bench_cdr_codec.py [calls]

For each type: µs per encode with the codec (``XEncoder.encode`` → bytes) and with the rclpy path
the nodes took before (fill a reused message object with ``ros_interface``'s fill functions or by
hand, then ``rclpy.serialization.serialize_message``); µs per decode with the codec
(``decode_x(bytes)`` → tuples) and with rclpy (``deserialize_message`` + reading the same fields
into tuples); and the ratio rclpy / codec. Best of 5 repeats of ``calls`` calls (default 20 000)
over 1000 different inputs, all in one run. Imu and Clock have no decoder (no node reads them).
"""

from __future__ import annotations

import math
import random
import sys
import time

from geometry_msgs.msg import QuaternionStamped, Transform, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from rfpid_common import cdr_codec as cdr
from rfpid_common.ros_interface import (
    ROTOR_NAMES,
    ReferencePoint,
    fill_joint_state,
    fill_odometry,
    fill_reference,
    set_stamp,
)
from rfpid_common.state_estimate import StateEstimate

TICK_NS = 4_000_000
GAIN_NAMES = tuple(f"{a}.{g}" for a in "xyz" for g in ("kp", "ki", "kd"))   # position_loop/gains


def per_call_us(fn, inputs, calls: int, repeats: int = 5) -> float:
    n = len(inputs)
    batch = [inputs[i % n] for i in range(calls)]
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for args in batch:
            fn(*args)
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def vec(rng, n):
    return tuple(rng.uniform(-10.0, 10.0) for _ in range(n))


def unit_quaternion(rng):
    q = vec(rng, 4)
    norm = math.sqrt(sum(c * c for c in q))
    return tuple(c / norm for c in q)


def cases(rng):
    """(name, codec encode, rclpy encode, encode inputs, codec decode, rclpy decode) per type."""
    odom_enc, odom_msg = cdr.OdometryEncoder(), Odometry()

    def odom_rclpy(t_ns, p, q, v, w):
        fill_odometry(odom_msg, t_ns, StateEstimate(t_ns * 1e-9, p, q, v, w))
        return serialize_message(odom_msg)

    def odom_read(raw):
        m = deserialize_message(raw, Odometry)
        s, p, q = m.header.stamp, m.pose.pose.position, m.pose.pose.orientation
        v, w = m.twist.twist.linear, m.twist.twist.angular
        return (s.sec * 10**9 + s.nanosec, (p.x, p.y, p.z), (q.w, q.x, q.y, q.z), (v.x, v.y, v.z), (w.x, w.y, w.z))

    imu_enc, imu_msg = cdr.ImuEncoder(), Imu()
    imu_msg.header.frame_id = "base_link"

    def imu_rclpy(t_ns, q, w, a):
        set_stamp(imu_msg.header.stamp, t_ns)
        o, g, acc = imu_msg.orientation, imu_msg.angular_velocity, imu_msg.linear_acceleration
        o.w, o.x, o.y, o.z = q
        g.x, g.y, g.z = w
        acc.x, acc.y, acc.z = a
        return serialize_message(imu_msg)

    def joint_case(names, field):
        enc, msg = cdr.JointStateEncoder(names, field), JointState()

        def rclpy_encode(t_ns, values):
            fill_joint_state(msg, t_ns, names, **{field: values})
            return serialize_message(msg)

        inputs = [(k * TICK_NS, vec(rng, len(names))) for k in range(1000)]
        return enc.encode, rclpy_encode, inputs

    def joint_read(raw):
        m = deserialize_message(raw, JointState)
        s = m.header.stamp
        return s.sec * 10**9 + s.nanosec, tuple(m.name), tuple(m.position), tuple(m.velocity), tuple(m.effort)

    v3_enc, v3_msg = cdr.Vector3StampedEncoder("base_link"), Vector3Stamped()
    v3_msg.header.frame_id = "base_link"

    def v3_rclpy(t_ns, x, y, z):
        set_stamp(v3_msg.header.stamp, t_ns)
        v3_msg.vector.x, v3_msg.vector.y, v3_msg.vector.z = x, y, z
        return serialize_message(v3_msg)

    def v3_read(raw):
        m = deserialize_message(raw, Vector3Stamped)
        return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, (m.vector.x, m.vector.y, m.vector.z)

    q_enc, q_msg = cdr.QuaternionStampedEncoder("map"), QuaternionStamped()
    q_msg.header.frame_id = "map"

    def q_rclpy(t_ns, q):
        set_stamp(q_msg.header.stamp, t_ns)
        qq = q_msg.quaternion
        qq.w, qq.x, qq.y, qq.z = q
        return serialize_message(q_msg)

    def q_read(raw):
        m = deserialize_message(raw, QuaternionStamped)
        q = m.quaternion
        return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, (q.w, q.x, q.y, q.z)

    ref_enc, ref_msg = cdr.ReferenceEncoder(), MultiDOFJointTrajectory()

    def ref_rclpy(t_ns, p, yaw, v, yaw_rate, a):
        fill_reference(ref_msg, t_ns, ReferencePoint(p, v, a, yaw, yaw_rate), MultiDOFJointTrajectoryPoint,
                       Transform, Twist)
        return serialize_message(ref_msg)

    def ref_read(raw):
        m = deserialize_message(raw, MultiDOFJointTrajectory)
        s = m.header.stamp
        pt = m.points[0]
        tf, vel, acc = pt.transforms[0], pt.velocities[0], pt.accelerations[0]
        t, r = tf.translation, tf.rotation
        return s.sec * 10**9 + s.nanosec, ((t.x, t.y, t.z), (r.w, r.x, r.y, r.z),
                                           (vel.linear.x, vel.linear.y, vel.linear.z),
                                           (vel.angular.x, vel.angular.y, vel.angular.z),
                                           (acc.linear.x, acc.linear.y, acc.linear.z))

    clock_enc, clock_msg = cdr.ClockEncoder(), Clock()

    def clock_rclpy(t_ns):
        set_stamp(clock_msg.clock, t_ns)
        return serialize_message(clock_msg)

    ticks = [k * TICK_NS for k in range(1000)]
    rotors = joint_case(ROTOR_NAMES, "velocity")
    gains = joint_case(GAIN_NAMES, "position")
    return [
        ("nav_msgs/Odometry", odom_enc.encode, odom_rclpy,
         [(t, vec(rng, 3), unit_quaternion(rng), vec(rng, 3), vec(rng, 3)) for t in ticks],
         cdr.decode_odometry, odom_read),
        ("sensor_msgs/Imu", imu_enc.encode, imu_rclpy,
         [(t, unit_quaternion(rng), vec(rng, 3), vec(rng, 3)) for t in ticks], None, None),
        ("sensor_msgs/JointState (4 rotors)", *rotors, cdr.decode_joint_state, joint_read),
        ("sensor_msgs/JointState (9 gains)", *gains, cdr.decode_joint_state, joint_read),
        ("geometry_msgs/Vector3Stamped", v3_enc.encode, v3_rclpy, [(t, *vec(rng, 3)) for t in ticks],
         cdr.decode_vector3_stamped, v3_read),
        ("geometry_msgs/QuaternionStamped", q_enc.encode, q_rclpy, [(t, unit_quaternion(rng)) for t in ticks],
         cdr.decode_quaternion_stamped, q_read),
        ("trajectory_msgs/MultiDOFJointTrajectory", ref_enc.encode, ref_rclpy,
         [(t, vec(rng, 3), rng.uniform(-3.0, 3.0), vec(rng, 3), rng.uniform(-1.0, 1.0), vec(rng, 3)) for t in ticks],
         cdr.decode_reference, ref_read),
        ("rosgraph_msgs/Clock", clock_enc.encode, clock_rclpy, [(t,) for t in ticks], None, None),
    ]


def main() -> None:
    calls = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
    rng = random.Random(0)
    print(f"µs per call, best of 5 x {calls} calls")
    print(f"{'type':42s} {'encode':>8s} {'rclpy':>8s} {'ratio':>6s}   {'decode':>8s} {'rclpy':>8s} {'ratio':>6s}")
    for name, encode, rclpy_encode, inputs, decode, rclpy_decode in cases(rng):
        enc_us = per_call_us(encode, inputs, calls)
        enc_rclpy_us = per_call_us(rclpy_encode, inputs, calls)
        line = f"{name:42s} {enc_us:8.2f} {enc_rclpy_us:8.2f} {enc_rclpy_us / enc_us:6.1f}"
        if decode is not None:
            raws = [(encode(*args),) for args in inputs]
            assert all(decode(*r) == rclpy_decode(*r) for r in raws[:50])
            dec_us = per_call_us(decode, raws, calls)
            dec_rclpy_us = per_call_us(rclpy_decode, raws, calls)
            line += f"   {dec_us:8.2f} {dec_rclpy_us:8.2f} {dec_rclpy_us / dec_us:6.1f}"
        else:
            line += f"   {'-':>8s} {'-':>8s} {'-':>6s}"
        print(line)


if __name__ == "__main__":
    main()
