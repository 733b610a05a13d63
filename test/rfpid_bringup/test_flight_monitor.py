"""FlightMonitor over a flight longer than its memory: the samples it rebuilds after moving the early
ticks to disk are the messages it was given, and cross-talk settled when a tick left memory still
fails the flight. The messages are real CDR (rclpy's serializer), handed to the monitor's
subscription callback as DDS would hand them; the expected samples are written down from the
values published, not from the monitor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import QuaternionStamped, Transform, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from ros_graph import Probe
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from rfpid_bringup.flight_monitor import CrossTalk, FlightMonitor
from rfpid_common.ros_interface import ROTOR_NAMES, fill_joint_state, fill_odometry, fill_reference, set_stamp
from rfpid_common.state_estimate import StateEstimate
from rfpid_trajectory.reference import ReferenceSample

pytestmark = pytest.mark.graph

TICK_NS = 4_000_000
EVERY = 2                 # a position tick every second tick
N_TICKS = 6_000           # beyond the first block (4 096 ticks) plus the window (1 000)


def odometry(k: int, x: float) -> bytes:
    msg = Odometry()
    fill_odometry(msg, k * TICK_NS, StateEstimate(k * 0.004, (x, 0.5, 2.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                                  (0.0, 0.0, 0.0)))
    return serialize_message(msg)


def reference(k: int) -> bytes:
    msg = MultiDOFJointTrajectory()
    sample = ReferenceSample(np.array([k * 1e-3, 0.0, 2.0]), np.zeros(3), np.zeros(3), 0.0, 0.0)
    fill_reference(msg, k * TICK_NS, sample, MultiDOFJointTrajectoryPoint, Transform, Twist)
    return serialize_message(msg)


def rotor_command(k: int) -> bytes:
    msg = JointState()
    fill_joint_state(msg, k * TICK_NS, ROTOR_NAMES, velocity=[400.0 + k % 7] * 4)
    return serialize_message(msg)


def setpoints(k: int) -> tuple[bytes, bytes]:
    att, thrust = QuaternionStamped(), Vector3Stamped()
    set_stamp(att.header.stamp, k * TICK_NS)
    set_stamp(thrust.header.stamp, k * TICK_NS)
    half = 0.5 * (k % 11) * 1e-3       # a roll setpoint of (k mod 11) mrad
    att.quaternion.w, att.quaternion.x = math.cos(half), math.sin(half)
    thrust.vector.z = 14.0 + k * 1e-4
    return serialize_message(att), serialize_message(thrust)


@pytest.fixture
def monitor():
    probe = Probe("monitor_test")
    try:
        yield FlightMonitor(probe.node, "", TICK_NS, EVERY)
    finally:
        probe.node.destroy_node()
        probe.rclpy.shutdown(context=probe.context)


def fly(m: FlightMonitor, odom_x, before=()) -> None:
    """Hand the monitor each tick's messages in the graph's order (``before``: extra messages first)."""
    for topic, raw in before:
        m._keep(topic, raw)
    for k in range(N_TICKS + 1):
        m._keep("reference", reference(k))
        if k % EVERY == 0:
            att, thrust = setpoints(k)
            m._keep("attitude_setpoint", att)
            m._keep("thrust_setpoint", thrust)
        m._keep("rotor_command", rotor_command(k))
        m._keep("odom", odometry(k, odom_x(k)))


def test_samples_after_the_early_ticks_went_to_disk_are_the_published_values(monitor):
    fly(monitor, lambda k: 0.01 * k)
    assert monitor.stores["odom"].spilled_below >= 4096, "the first block left memory"
    assert monitor.missing(N_TICKS) is None
    s = monitor.samples(N_TICKS, 0.004)
    k = np.arange(N_TICKS + 1)
    assert np.array_equal(s.position_m[:, 0], 0.01 * k)
    assert np.array_equal(s.reference_m[:, 0], k * 1e-3)
    assert np.array_equal(s.rotor_command_radps[:, 2], 400.0 + k % 7)
    position_tick = k - k % EVERY
    assert np.array_equal(s.thrust_setpoint_n, 14.0 + position_tick * 1e-4)
    assert np.allclose(s.euler_setpoint_rad[:, 0], (position_tick % 11) * 1e-3, rtol=0, atol=1e-15)
    assert monitor.recording_floor(N_TICKS)["/odom"] == N_TICKS + 1


def test_a_message_for_a_tick_on_disk_is_dropped_and_counted(monitor):
    fly(monitor, lambda k: 0.01 * k)
    dropped = monitor.dropped
    monitor._keep("odom", odometry(3, 99.0))      # tick 3 left memory long ago
    assert monitor.dropped == dropped + 1
    assert monitor.samples(N_TICKS, 0.004).position_m[3, 0] == 0.03


def test_junk_first_then_the_real_message_is_settled_when_the_tick_leaves_memory(monitor):
    junk = odometry(5, float("nan"))
    fly(monitor, lambda k: 0.01 * k, before=[("odom", junk)])
    assert monitor.stores["odom"].spilled_below > 5
    assert monitor.samples(N_TICKS, 0.004).position_m[5, 0] == 0.05


def test_two_meaningful_messages_for_a_tick_that_went_to_disk_are_cross_talk(monitor):
    fly(monitor, lambda k: 0.01 * k, before=[("odom", odometry(1, 7.0))])
    assert monitor.stores["odom"].spilled_below > 1
    assert monitor.cross_talk is not None and "/odom for tick 1" in monitor.cross_talk
    with pytest.raises(CrossTalk, match="two different messages on /odom for tick 1"):
        monitor.samples(N_TICKS, 0.004)
