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
from rclpy.serialization import deserialize_message

from rfpid_sim.ros_interface import cdr_header_stamp_ns, odometry_estimate, reference_point
from rfpid_sim.ros_node_support import LATCHED, RELIABLE_ALL
from rfpid_sim.state_estimate import quaternion_to_euler


class FlightMonitor:
    """Subscriptions for one vehicle namespace on an existing node."""

    def __init__(self, node: Node, namespace: str, tick_ns: int, ticks_per_position_update: int):
        self.node = node
        self.ns = namespace.rstrip("/")
        self.tick_ns = tick_ns
        self.every = ticks_per_position_update
        self.status: dict = {"state": "starting"}
        self.latest_tick = -1
        self.skipped_ticks = 0
        topic = lambda name: f"{self.ns}/{name}"  # noqa: E731
        self.topics = [topic(n) for n in ("odom", "reference", "attitude_setpoint", "thrust_setpoint", "rotor_command")]
        # Raw: bytes are kept by tick during the flight and decoded once it is over.
        self.types = {"odom": Odometry, "reference": MultiDOFJointTrajectory, "attitude_setpoint": QuaternionStamped,
                      "thrust_setpoint": Vector3Stamped, "rotor_command": JointState}
        self.raw: dict[str, dict[int, bytes]] = {name: {} for name in self.types}
        for name, mtype in self.types.items():
            node.create_subscription(mtype, topic(name), lambda raw, store=self.raw[name]: self._keep(store, raw),
                                     RELIABLE_ALL, raw=True)
        node.create_subscription(String, topic("plant/status"), self.on_status, LATCHED)

    def _keep(self, store: dict, raw: bytes) -> None:
        k = cdr_header_stamp_ns(raw) // self.tick_ns
        store[k] = raw
        if store is self.raw["odom"] and k > self.latest_tick:
            self.latest_tick = k

    def on_status(self, msg) -> None:
        self.status = json.loads(msg.data)

    def connected(self) -> bool:
        """Every topic this monitor reads has a publisher (except odom: the plant starts last)."""
        return all(self.node.count_publishers(t) >= 1 for t in self.topics[1:])

    def missing(self, last_tick: int) -> str | None:
        """None when every message of ticks 0..last_tick has arrived, else the first gap per topic."""
        gaps = []
        for name, step in (("odom", 1), ("reference", 1), ("rotor_command", 1),
                           ("attitude_setpoint", self.every), ("thrust_setpoint", self.every)):
            store = self.raw[name]
            lost = [k for k in range(0, last_tick + 1, step) if k not in store]
            if lost:
                gaps.append(f"{self.ns}/{name}: {len(lost)} ticks missing from {lost[0]}")
        return "; ".join(gaps) or None

    def samples(self, last_tick: int, tick_s: float, require_all: bool = True) -> FlightSamples:
        """Samples for ticks 0..last_tick. Lockstep: every tick must be there (see :meth:`missing`).
        Real time (``require_all=False``): ticks that lack odometry, reference or command are
        skipped (counted in ``skipped_ticks``) and a tick uses the newest setpoint at or before it."""
        msg = {name: {k: deserialize_message(raw, self.types[name]) for k, raw in store.items() if k <= last_tick}
               for name, store in self.raw.items()}
        setpoint_ticks = sorted(set(msg["attitude_setpoint"]) & set(msg["thrust_setpoint"]))
        ticks = [k for k in range(last_tick + 1)
                 if k in msg["odom"] and k in msg["reference"] and k in msg["rotor_command"]
                 and setpoint_ticks and setpoint_ticks[0] <= k]
        if require_all and len(ticks) != last_tick + 1:
            raise ValueError(f"{self.ns}: {last_tick + 1 - len(ticks)} ticks incomplete")
        self.skipped_ticks = last_tick + 1 - len(ticks)
        odom = {k: odometry_estimate(msg["odom"][k], 0.0) for k in ticks}
        att, thrust, j = [], [], 0
        for k in ticks:
            while j + 1 < len(setpoint_ticks) and setpoint_ticks[j + 1] <= k:
                j += 1
            m = setpoint_ticks[j]
            q = msg["attitude_setpoint"][m].quaternion
            att.append(quaternion_to_euler(q.w, q.x, q.y, q.z))
            thrust.append(msg["thrust_setpoint"][m].vector.z)
        return FlightSamples(
            t_s=np.array([k * tick_s for k in ticks]),
            position_m=np.array([odom[k].position_m for k in ticks]),
            reference_m=np.array([reference_point(msg["reference"][k]).position_m for k in ticks]),
            euler_rad=np.array([odom[k].euler_rad for k in ticks]),
            euler_setpoint_rad=np.array(att),
            rotor_command_radps=np.array([tuple(msg["rotor_command"][k].velocity) for k in ticks]),
            thrust_setpoint_n=np.array(thrust),
        )
