"""An rclpy node that watches one vehicle's flight and rebuilds its samples tick by tick.

The launcher uses it to show progress, to learn the plant's status and to
compute the same metrics as a headless run from what the graph published:
at tick k, ``odom`` k, ``reference`` k, the setpoint of the latest position
tick ≤ k and ``rotor_command`` k — the very samples
:class:`rfpid_bringup.headless_run.ClosedLoop` logs.
"""

from __future__ import annotations

import json

import numpy as np
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from rfpid_bringup.flight_metrics import FlightSamples
from rfpid_sim.ros_interface import odometry_estimate, reference_point, stamp_ns
from rfpid_sim.ros_node_support import LATCHED, RELIABLE_ALL
from rfpid_sim.state_estimate import quaternion_to_euler


class FlightMonitor:
    """Subscriptions for one vehicle namespace on an existing node."""

    def __init__(self, node: Node, namespace: str, tick_ns: int, ticks_per_position_update: int):
        self.node = node
        self.ns = namespace.rstrip("/")
        self.tick_ns = tick_ns
        self.every = ticks_per_position_update
        self.odom: dict[int, tuple] = {}
        self.ref: dict[int, tuple] = {}
        self.att: dict[int, tuple] = {}
        self.thrust: dict[int, float] = {}
        self.cmd: dict[int, tuple] = {}
        self.status: dict = {"state": "starting"}
        self.latest_tick = -1
        topic = lambda name: f"{self.ns}/{name}"  # noqa: E731
        self.topics = [topic(n) for n in ("odom", "reference", "attitude_setpoint", "thrust_setpoint", "rotor_command")]
        node.create_subscription(Odometry, topic("odom"), self.on_odom, RELIABLE_ALL)
        node.create_subscription(MultiDOFJointTrajectory, topic("reference"), self.on_ref, RELIABLE_ALL)
        node.create_subscription(QuaternionStamped, topic("attitude_setpoint"), self.on_att, RELIABLE_ALL)
        node.create_subscription(Vector3Stamped, topic("thrust_setpoint"), self.on_thrust, RELIABLE_ALL)
        node.create_subscription(JointState, topic("rotor_command"), self.on_cmd, RELIABLE_ALL)
        node.create_subscription(String, topic("plant/status"), self.on_status, LATCHED)

    def _tick(self, stamp) -> int:
        return stamp_ns(stamp) // self.tick_ns

    def on_odom(self, msg) -> None:
        k = self._tick(msg.header.stamp)
        est = odometry_estimate(msg, 0.0)
        self.odom[k] = (est.position_m, est.euler_rad)
        self.latest_tick = max(self.latest_tick, k)

    def on_ref(self, msg) -> None:
        self.ref[self._tick(msg.header.stamp)] = reference_point(msg).position_m

    def on_att(self, msg) -> None:
        q = msg.quaternion
        self.att[self._tick(msg.header.stamp)] = quaternion_to_euler(q.w, q.x, q.y, q.z)

    def on_thrust(self, msg) -> None:
        self.thrust[self._tick(msg.header.stamp)] = msg.vector.z

    def on_cmd(self, msg) -> None:
        self.cmd[self._tick(msg.header.stamp)] = tuple(msg.velocity)

    def on_status(self, msg) -> None:
        self.status = json.loads(msg.data)

    def connected(self) -> bool:
        """Every topic this monitor reads has a publisher (except odom: the plant starts last)."""
        return all(self.node.count_publishers(t) >= 1 for t in self.topics[1:])

    def missing(self, last_tick: int) -> str | None:
        """None when every message of ticks 0..last_tick has arrived, else the first gap per topic."""
        gaps = []
        for name, store, step in (("odom", self.odom, 1), ("reference", self.ref, 1), ("rotor_command", self.cmd, 1),
                                  ("attitude_setpoint", self.att, self.every), ("thrust_setpoint", self.thrust, self.every)):
            lost = [k for k in range(0, last_tick + 1, step) if k not in store]
            if lost:
                gaps.append(f"{self.ns}/{name}: {len(lost)} ticks missing from {lost[0]}")
        return "; ".join(gaps) or None

    def samples(self, last_tick: int, tick_s: float) -> FlightSamples:
        """Samples for ticks 0..last_tick (all must have arrived: see :meth:`complete`)."""
        ticks = range(last_tick + 1)
        att, thrust, cmd = [], [], []
        for k in ticks:
            m = k - k % self.every
            att.append(self.att[m])
            thrust.append(self.thrust[m])
            cmd.append(self.cmd[k])
        return FlightSamples(
            t_s=np.array([k * tick_s for k in ticks]),
            position_m=np.array([self.odom[k][0] for k in ticks]),
            reference_m=np.array([self.ref[k] for k in ticks]),
            euler_rad=np.array([self.odom[k][1] for k in ticks]),
            euler_setpoint_rad=np.array(att),
            rotor_command_radps=np.array(cmd),
            thrust_setpoint_n=np.array(thrust),
        )
