"""An rclpy node that watches one vehicle's flight and rebuilds its samples tick by tick.

The launcher uses it to show progress, to learn the plant's status and to
compute the same metrics as a headless run from what the graph published:
at tick k, the true state k (``odom``, or ``ground_truth/odom`` when the scenario's sensor
model makes ``odom`` differ from the truth), ``reference`` k, the setpoint of the latest position
tick ≤ k and ``rotor_command`` k — the very samples
:class:`rfpid_experiments.headless_run.ClosedLoop` logs.

It hears every publisher in the domain, so it guards what it keeps: a stamp off the tick grid,
more than ``LOCKSTEP_WINDOW_TICKS`` beyond the odometry received so far (contiguously from tick 0),
or a setpoint off a position tick is dropped and counted; a second, different message for a tick
is kept aside, and once the flight is over the messages of such a tick are checked for meaning
(:mod:`rfpid_common.message_checks`, what the nodes check): one meaningful message is the tick's,
two are cross-talk — another publisher in the domain said something else for the same tick — and
fail the flight (:meth:`FlightMonitor.cross_talk`). The plant's and the nodes' status messages are
taken only when they are JSON objects of the expected shape.
"""

from __future__ import annotations

import json

from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from rfpid_common.cdr_codec import (
    decode_joint_state,
    decode_odometry,
    decode_quaternion_stamped,
    decode_reference,
    decode_vector3_stamped,
)
from rfpid_common.message_checks import (
    attitude_setpoint_problem,
    attitude_values_problem,
    odometry_problem,
    reference_problem,
    rotor_command_problem,
    rotor_command_values_problem,
    thrust_setpoint_problem,
    thrust_values_problem,
)
from rfpid_common.ros_interface import cdr_tick
from rfpid_common.ros_node_support import CONFLICTING, LATCHED, LOCKSTEP_WINDOW_TICKS, RELIABLE_ALL
from rfpid_experiments.flight_metrics import FlightSamples

PROBLEM_OF = {"odom": odometry_problem, "truth": odometry_problem, "reference": reference_problem,
              "attitude_setpoint": attitude_setpoint_problem, "thrust_setpoint": thrust_setpoint_problem,
              "rotor_command": rotor_command_problem}
# What rfpid_experiments.run_analysis.flight_samples reads of each store's raw CDR (its MESSAGE_FIELDS, decoded
# without building message objects: the end-of-flight decoding grows with the flight).
RAW_FIELDS = {"odom": lambda raw: decode_odometry(raw)[1:3], "truth": lambda raw: decode_odometry(raw)[1:3],
              "reference": lambda raw: decode_reference(raw)[1][0],
              "rotor_command": lambda raw: decode_joint_state(raw)[3],
              "attitude_setpoint": lambda raw: decode_quaternion_stamped(raw)[1],
              "thrust_setpoint": lambda raw: decode_vector3_stamped(raw)[1][2]}
# The nodes' checks of the commands a tick may lack in real time, on RAW_FIELDS' values (see samples()).
COMMAND_PROBLEM_OF = {"rotor_command": lambda speeds: rotor_command_values_problem((), speeds),
                      "attitude_setpoint": attitude_values_problem,
                      "thrust_setpoint": lambda thrust_z: thrust_values_problem((0.0, 0.0, thrust_z))}
#: A tick may hold this many different messages of one topic; more, or more than
#: MAX_ALTERNATIVES in all, and the flight is reported as flooded.
ALTERNATIVES_PER_TICK = 4
MAX_ALTERNATIVES = 10_000
PLANT_STATES = ("running", "ok", "failed")
STATUS_NODES = ("position_loop", "attitude_loop", "trajectory")
SETPOINTS = ("attitude_setpoint", "thrust_setpoint")   # published on position ticks only


class CrossTalk(Exception):
    """Another publisher in the domain sent different messages for the flight's ticks."""


def _json_object(text: str) -> dict | None:
    try:
        value = json.loads(text)
    except ValueError:
        return None
    return value if isinstance(value, dict) else None


class FlightMonitor:
    """Subscriptions for one vehicle namespace on an existing node."""

    def __init__(self, node: Node, namespace: str, tick_ns: int, ticks_per_position_update: int,
                 state_topic: str = "odom"):
        self.node = node
        self.ns = namespace.rstrip("/")
        self.tick_ns = tick_ns
        self.every = ticks_per_position_update
        self.status: dict = {"state": "starting"}
        self.node_status: dict[str, dict] = {}
        self.latest_tick = -1       # odometry has arrived for every tick up to this one
        self.skipped_ticks = 0
        self.dropped = 0            # messages refused by stamp or shape
        self.alternatives: dict[str, dict[int, list[bytes]]] = {}   # store name → tick → other messages
        self.n_alternatives = 0
        self.flooded = False

        def topic(name):
            return f"{self.ns}/{name}"

        self.topics = [topic(n) for n in ("odom", "reference", "attitude_setpoint", "thrust_setpoint", "rotor_command")]
        self.scored = "odom" if state_topic == "odom" else "truth"   # the store the samples take the state from
        # Raw: bytes are kept by tick during the flight and decoded once it is over.
        self.types = {"odom": Odometry, "reference": MultiDOFJointTrajectory, "attitude_setpoint": QuaternionStamped,
                      "thrust_setpoint": Vector3Stamped, "rotor_command": JointState}
        if self.scored == "truth":
            self.types["truth"] = Odometry
        self.raw: dict[str, dict[int, bytes]] = {name: {} for name in self.types}
        self.topic_of = {name: topic(state_topic if name == "truth" else name) for name in self.types}
        for name, mtype in self.types.items():
            node.create_subscription(mtype, self.topic_of[name], lambda raw, name=name: self._keep(name, raw),
                                     RELIABLE_ALL, raw=True)
        node.create_subscription(String, topic("plant/status"), self.on_status, LATCHED)
        for name in STATUS_NODES:
            node.create_subscription(String, topic(f"{name}/status"),
                                     lambda msg, name=name: self.on_node_status(name, msg), LATCHED)

    def _keep(self, name: str, raw: bytes) -> None:
        store = self.raw[name]
        k = cdr_tick(raw, self.tick_ns)
        if k < 0 or k > self.latest_tick + LOCKSTEP_WINDOW_TICKS or (name in SETPOINTS and k % self.every):
            self.dropped += 1
            return
        held = store.get(k)
        if held is None:
            store[k] = raw
            if name == "odom":
                while self.latest_tick + 1 in store:
                    self.latest_tick += 1
        elif held != raw:
            others = self.alternatives.setdefault(name, {}).setdefault(k, [])
            if raw not in others:
                others.append(raw)
                self.n_alternatives += 1
                if len(others) > ALTERNATIVES_PER_TICK or self.n_alternatives > MAX_ALTERNATIVES:
                    self.flooded = True
                    others.pop()

    def on_status(self, msg) -> None:
        status = _json_object(msg.data)
        if status is None or status.get("state") not in PLANT_STATES or not isinstance(status.get("tick"), int):
            self.dropped += 1
            return
        self.status = status

    def on_node_status(self, name: str, msg) -> None:
        status = _json_object(msg.data)
        if status is None or not isinstance(status.get("rejected"), dict):
            self.dropped += 1
            return
        self.node_status[name] = status

    def rejected_inputs(self) -> dict:
        """``{node: {topic: {kind: n}}}`` of every input the graph's nodes refused (non-zero only)."""
        out = {name: status["rejected"] for name, status in self.node_status.items() if status.get("rejected")}
        if self.status.get("rejected"):
            out["plant"] = self.status["rejected"]
        return out

    def profiles(self) -> dict:
        """``{node: {"ticks": n, "seconds": {phase: s}}}`` of the nodes that profiled their phases."""
        statuses = {**self.node_status, "plant": self.status}
        return {name: status["profile"] for name, status in statuses.items() if isinstance(status.get("profile"), dict)}

    def conflict(self) -> str | None:
        """Cross-talk: a node of the graph got two different meaningful messages for one tick, or
        a node other than the vehicle's plant publishes its status (which ends the flight)."""
        status_topic = f"{self.ns}/plant/status"
        for info in self.node.get_publishers_info_by_topic(status_topic):
            full = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            if full != f"{self.ns}/plant" and info.node_name != "_NODE_NAME_UNKNOWN_":
                return f"cross-talk: node {full} publishes {status_topic}"
        for name, per_topic in self.rejected_inputs().items():
            for topic, kinds in per_topic.items():
                if kinds.get(CONFLICTING):
                    return (f"cross-talk: {self.ns}/{name} got {kinds[CONFLICTING]} times two different messages on "
                            f"{topic} for one tick (another publisher in the domain)")
        return None

    def resolve_alternatives(self) -> str | None:
        """Settle the ticks that got more than one message: keep the one meaningful message, or
        say which topic and tick had two (cross-talk) — ``None`` when all is settled."""
        if self.flooded:
            return f"cross-talk: {self.ns or '/'} got more than {ALTERNATIVES_PER_TICK} different messages for a tick"
        for name, store in self.raw.items():
            for k, others in sorted(self.alternatives.get(name, {}).items()):
                meaningful = [raw for raw in [store[k], *others]
                              if PROBLEM_OF[name](deserialize_message(raw, self.types[name])) is None]
                if len(meaningful) > 1:
                    return (f"cross-talk: two different messages on {self.topic_of[name]} for tick {k} (another "
                            f"publisher in the domain)")
                if meaningful:
                    store[k] = meaningful[0]
        self.alternatives.clear()
        return None

    def connected(self) -> bool:
        """Every topic this monitor reads has a publisher (except odom: the plant starts last)."""
        return all(self.node.count_publishers(t) >= 1 for t in self.topics[1:])

    def missing(self, last_tick: int) -> str | None:
        """None when every message of ticks 0..last_tick has arrived, else the first gap per topic."""
        gaps = []
        for name, step in ((self.scored, 1), ("reference", 1), ("rotor_command", 1),
                           ("attitude_setpoint", self.every), ("thrust_setpoint", self.every)):
            store = self.raw[name]
            lost = [k for k in range(0, last_tick + 1, step) if k not in store]
            if lost:
                gaps.append(f"{self.ns}/{name}: {len(lost)} ticks missing from {lost[0]}")
        return "; ".join(gaps) or None

    def recording_floor(self, last_tick: int) -> dict[str, int]:
        """The fewest messages per topic of this vehicle that a complete recording of ticks
        0..last_tick holds: as many as this monitor kept of each topic it reads, and one per tick of
        the plant's other per-tick streams (``imu``, ``rotor_speeds``)."""
        floor = {self.topic_of[name]: len(store) for name, store in self.raw.items()}
        for name in ("imu", "rotor_speeds"):
            floor[f"{self.ns}/{name}"] = last_tick + 1
        return floor

    def samples(self, last_tick: int, tick_s: float, require_all: bool = True) -> FlightSamples:
        """Samples for ticks 0..last_tick, built as ``rfpid analyze`` builds them from a recording
        (:func:`rfpid_experiments.run_analysis.flight_samples`). Lockstep: every tick must be there
        (see :meth:`missing`); real time (``require_all=False``): incomplete ticks are skipped and
        counted in ``skipped_ticks``."""
        from rfpid_experiments.run_analysis import flight_samples

        reason = self.resolve_alternatives()
        if reason is not None:
            raise CrossTalk(reason)

        fields = {name: {k: RAW_FIELDS[name](raw) for k, raw in store.items() if k <= last_tick}
                  for name, store in self.raw.items()}
        if not require_all:
            # Real time: a node that misses a tick sends nothing for it, so a command another
            # publisher sent for that tick, which the nodes refused, may be the only one there.
            # The tick's command is then unknown: the tick is incomplete, not one with that value.
            for name, problem in COMMAND_PROBLEM_OF.items():
                fields[name] = {k: v for k, v in fields[name].items() if problem(v) is None}
        samples, kept, self.skipped_ticks = flight_samples(
            fields[self.scored], fields["reference"], fields["rotor_command"], fields["attitude_setpoint"],
            fields["thrust_setpoint"], tick_s)
        if require_all and len(kept) != last_tick + 1:
            raise ValueError(f"{self.ns}: {last_tick + 1 - len(kept)} ticks incomplete")
        return samples
