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
is kept aside, and once the flight is over (or the tick leaves memory, :mod:`rfpid_bringup.tick_store`)
the messages of such a tick are checked for meaning
(:mod:`rfpid_common.message_checks`, what the nodes check): one meaningful message is the tick's,
two are cross-talk — another publisher in the domain said something else for the same tick — and
fail the flight (:meth:`FlightMonitor.cross_talk`). The plant's and the nodes' status messages are
taken only when they are JSON objects of the expected shape. Each message is decoded at arrival
(:mod:`rfpid_common.cdr_codec`) into a row of a :class:`~rfpid_bringup.tick_store.TickStore`,
which moves the rows the flight left behind to disk: the monitor's memory does not grow with the
flight's length (about one byte per tick and topic).
"""

from __future__ import annotations

import json
from typing import Any, Callable, NamedTuple

import numpy as np
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from rfpid_bringup.tick_store import NEW, OTHER, STALE, TickStore
from rfpid_common.cdr_codec import (
    decode_joint_state,
    decode_odometry,
    decode_quaternion_stamped,
    decode_reference,
    decode_vector3_stamped,
)
from rfpid_common.message_checks import (
    EMPTY,
    attitude_values_problem,
    odometry_values_problem,
    reference_point_problem,
    rotor_command_values_problem,
    thrust_values_problem,
)
from rfpid_common.ros_interface import ROTOR_NAMES, cdr_tick
from rfpid_common.ros_node_support import CONFLICTING, LATCHED, LOCKSTEP_WINDOW_TICKS, RELIABLE_ALL
from rfpid_experiments.flight_metrics import FlightSamples


def _odometry_row(raw):
    _, p, q, v, w = decode_odometry(raw)
    return (*p, *q, *v, *w)


def _reference_row(raw):
    point = decode_reference(raw)[1]
    return None if point is None else tuple(c for part in point for c in part)


def _rotor_command_row(raw):
    _, names, _, speeds, _ = decode_joint_state(raw)   # the fifth column: the names are rotor_1..4 or none
    return (*speeds, float(not names or names == ROTOR_NAMES)) if len(speeds) == 4 else None


class StoreLayout(NamedTuple):
    """How a topic's message is kept as a row of a TickStore."""

    columns: int
    read: Callable[[bytes], Any]           # raw CDR → the row's values (None: not readable as one)
    problem: Callable[[Any], str | None]   # row → what the nodes would refuse it for (rfpid_common.message_checks)
    sampled: slice                         # the columns rfpid_experiments.run_analysis.flight_samples reads


_ODOMETRY = StoreLayout(13, _odometry_row, lambda r: odometry_values_problem(r[0:3], r[3:7], r[7:10], r[10:13]),
                        slice(0, 7))
STORES = {
    "odom": _ODOMETRY, "truth": _ODOMETRY,
    "reference": StoreLayout(16, _reference_row, lambda r: reference_point_problem(
        (r[0:3], r[3:7], r[7:10], r[10:13], r[13:16])), slice(0, 3)),
    "rotor_command": StoreLayout(5, _rotor_command_row,
                                 lambda r: rotor_command_values_problem((), r[0:4]) if r[4] else EMPTY, slice(0, 4)),
    "attitude_setpoint": StoreLayout(4, lambda raw: decode_quaternion_stamped(raw)[1], attitude_values_problem,
                                     slice(0, 4)),
    "thrust_setpoint": StoreLayout(3, lambda raw: decode_vector3_stamped(raw)[1], thrust_values_problem, slice(2, 3)),
}
#: A tick may hold this many different messages of one topic; more, or more than
#: MAX_ALTERNATIVES in all, and the flight is reported as flooded.
ALTERNATIVES_PER_TICK = 4
MAX_ALTERNATIVES = 10_000
PLANT_STATES = ("running", "ok", "failed")
STATUS_NODES = ("position_loop", "attitude_loop", "trajectory")
SETPOINTS = ("attitude_setpoint", "thrust_setpoint")   # published on position ticks only
SPILL_EVERY_TICKS = 1024   # how often the stores are offered to move the rows left behind to disk
COMMANDS = ("rotor_command", *SETPOINTS)   # what a node may fail to send for a tick in real time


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
        self.alternatives: dict[str, dict[int, list[bytes]]] = {}   # store name → row → other messages
        self.n_alternatives = 0
        self.flooded = False
        self.cross_talk: str | None = None   # found while settling rows that leave memory
        self.next_spill_tick = SPILL_EVERY_TICKS

        def topic(name):
            return f"{self.ns}/{name}"

        self.topics = [topic(n) for n in ("odom", "reference", "attitude_setpoint", "thrust_setpoint", "rotor_command")]
        self.scored = "odom" if state_topic == "odom" else "truth"   # the store the samples take the state from
        self.types = {"odom": Odometry, "reference": MultiDOFJointTrajectory, "attitude_setpoint": QuaternionStamped,
                      "thrust_setpoint": Vector3Stamped, "rotor_command": JointState}
        if self.scored == "truth":
            self.types["truth"] = Odometry
        # One row a tick (a position tick for the setpoints: row k // every), decoded at arrival; the
        # rows the flight left LOCKSTEP_WINDOW_TICKS behind are settled and go to disk (tick_store).
        self.step = {name: self.every if name in SETPOINTS else 1 for name in self.types}
        self.stores = {name: TickStore(STORES[name].columns, STORES[name].read,
                                       -(-LOCKSTEP_WINDOW_TICKS // self.step[name]))
                       for name in self.types}
        self.topic_of = {name: topic(state_topic if name == "truth" else name) for name in self.types}
        for name, mtype in self.types.items():
            node.create_subscription(mtype, self.topic_of[name], lambda raw, name=name: self._keep(name, raw),
                                     RELIABLE_ALL, raw=True)
        node.create_subscription(String, topic("plant/status"), self.on_status, LATCHED)
        for name in STATUS_NODES:
            node.create_subscription(String, topic(f"{name}/status"),
                                     lambda msg, name=name: self.on_node_status(name, msg), LATCHED)

    def _keep(self, name: str, raw: bytes) -> None:
        store = self.stores[name]
        k = cdr_tick(raw, self.tick_ns)
        if k < 0 or k > self.latest_tick + LOCKSTEP_WINDOW_TICKS or (name in SETPOINTS and k % self.every):
            self.dropped += 1
            return
        row = k // self.step[name]
        kept = store.put(row, raw)
        if kept == STALE:
            self.dropped += 1
        elif kept == NEW and name == "odom":
            odom = self.stores["odom"]
            while odom.has(self.latest_tick + 1):
                self.latest_tick += 1
            if self.latest_tick >= self.next_spill_tick:
                self._spill()
                self.next_spill_tick = self.latest_tick + SPILL_EVERY_TICKS
        elif kept == OTHER:
            others = self.alternatives.setdefault(name, {}).setdefault(row, [])
            if raw not in others:
                others.append(raw)
                self.n_alternatives += 1
                if len(others) > ALTERNATIVES_PER_TICK or self.n_alternatives > MAX_ALTERNATIVES:
                    self.flooded = True
                    others.pop()

    def _spill(self) -> None:
        """Settle the rows every store's horizon has left behind and move them to disk."""
        for name, store in self.stores.items():
            front = self.latest_tick // self.step[name]
            for start, end in store.blocks_behind(front):
                self._settle(name, start, end)
            store.spill(front)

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
        for name in self.stores:
            self._settle(name, 0, None)
        return self.cross_talk

    def _settle(self, name: str, start: int, end: int | None) -> None:
        """Settle store ``name``'s rows in [start, end) that got other messages (the first cross-talk
        found is kept in ``cross_talk``)."""
        pending = self.alternatives.get(name, {})
        store, problem = self.stores[name], STORES[name].problem
        for row in sorted(r for r in pending if r >= start and (end is None or r < end)):
            candidates = [store.row(row), *(store.read_row(raw) for raw in pending.pop(row))]
            meaningful = [c for c in candidates   # checked as Python floats, as the nodes check them
                          if c is not None and len(c) == store.columns and problem(c.tolist()) is None]
            if len(meaningful) > 1:
                self.cross_talk = self.cross_talk or (
                    f"cross-talk: two different messages on {self.topic_of[name]} for tick {row * self.step[name]} "
                    f"(another publisher in the domain)")
            elif meaningful:
                store.replace(row, meaningful[0].copy())

    def connected(self) -> bool:
        """Every topic this monitor reads has a publisher (except odom: the plant starts last)."""
        return all(self.node.count_publishers(t) >= 1 for t in self.topics[1:])

    def missing(self, last_tick: int) -> str | None:
        """None when every message of ticks 0..last_tick has arrived, else the first gap per topic."""
        gaps = []
        for name in (self.scored, "reference", "rotor_command", "attitude_setpoint", "thrust_setpoint"):
            lost, first = self.stores[name].absent(last_tick // self.step[name])
            if lost:
                gaps.append(f"{self.ns}/{name}: {lost} ticks missing from {first * self.step[name]}")
        return "; ".join(gaps) or None

    def recording_floor(self, last_tick: int) -> dict[str, int]:
        """The fewest messages per topic of this vehicle that a complete recording of ticks
        0..last_tick holds: as many as this monitor kept of each topic it reads, and one per tick of
        the plant's other per-tick streams (``imu``, ``rotor_speeds``)."""
        floor = {self.topic_of[name]: store.count for name, store in self.stores.items()}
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
        columns = {}
        for name, store in self.stores.items():
            step, layout = self.step[name], STORES[name]
            rows, values = store.rows(last_tick // step)
            if not require_all and name in COMMANDS:
                # Real time: a node that misses a tick sends nothing for it, so a command another
                # publisher sent for that tick, which the nodes refused, may be the only one there.
                # The tick's command is then unknown: the tick is incomplete, not one with that value.
                usable = np.array([layout.problem(v) is None for v in values.tolist()], dtype=bool)
                rows, values = rows[usable], values[usable]
            columns[name] = (rows * step, values[:, layout.sampled])
        samples, kept, self.skipped_ticks = flight_samples(
            columns[self.scored], columns["reference"], columns["rotor_command"], columns["attitude_setpoint"],
            columns["thrust_setpoint"], tick_s)
        if require_all and len(kept) != last_tick + 1:
            raise ValueError(f"{self.ns}: {last_tick + 1 - len(kept)} ticks incomplete")
        return samples
