"""Plant simulator node: owns sim time, publishes the vehicle's state, applies rotor commands.

Thin adapter over :class:`rfpid_sim.quadrotor_plant.QuadrotorPlant` (topics and
units: :mod:`rfpid_common.ros_interface`).

Lockstep (default): the plant publishes ``/clock``, ``odom``, ``imu`` and
``rotor_speeds`` (and, when the scenario has them, ``wind`` and
``ground_truth/odom``) for tick k, then waits for the ``rotor_command``
stamped k; only then does it integrate one tick and publish k+1. Until the
command arrives it re-sends tick k every ``lockstep_resend_s`` of wall time
(so nodes that started late still get it; they drop duplicates by stamp).

Real time (``real_time: true``): a wall-clock timer steps the plant once per
tick with the latest valid command, whatever its stamp, and counts deadline
misses (a step that starts more than one tick late).

Bad commands (:mod:`rfpid_common.message_checks`: not four rotors, non-finite, negative or
beyond the physical bound) and commands stamped for another tick are dropped, logged once per
kind and counted in ``plant/status`` (``rejected``, ``bad_commands``, ``wrong_tick_commands``,
``conflicting_commands``): in lockstep the plant waits for a valid command of its tick (and re-sends
the tick), in real time it keeps the last valid one. Failsafe: if no valid command has arrived
for ``command_timeout_s`` of wall time (real-time mode), the rotors are set to
``failsafe_rotor_fraction`` of the hover speed, a slow descent, until commands
return.

Disturbances (``wind.*``, ``mismatch.*``, ``fault.*``, ``sensor.*``: a scenario's parameters,
:mod:`rfpid_sim.disturbances`) act in the plant; ``odom`` is what the sensor model makes of the
true state, measured once per tick (a re-send repeats it).

Frames (:func:`rfpid_common.ros_interface.vehicle_frames` of the node's namespace): ``odom`` and
``ground_truth/odom`` from the odom frame (``map``, or ``uavN/odom`` under ``/uavN``) to the body
frame (``base_link``, ``uavN/base_link``), ``imu`` in the body frame, ``wind`` in the odom frame.
The vehicle flies in its odom frame from ``initial_position_m``; ``odom_origin_m`` says where that
frame sits in ``map`` (its place on the launcher's start grid), published once, latched, on
``odom_origin`` (geometry_msgs/PoseStamped in ``map``, stamp 0, identity orientation). It moves
nothing the vehicle computes.

``plant/status`` (std_msgs/String, latched) carries a JSON object: ``state``
(``running``, ``ok`` when ``duration_s`` is reached, ``failed``), ``reason``,
``tick``, ``t_s``, counts of refused commands and (lockstep) ``resends``, and in
real-time mode loop-period statistics (p50, p99, max of a fixed-memory histogram,
:mod:`rfpid_common.period_histogram`, and the deadline misses).
"""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSCompatibility, qos_check_compatible
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String

from rfpid_common import quadrotor_params, sim_timing, tick_profile
from rfpid_common.cdr_codec import (
    ClockEncoder,
    ImuEncoder,
    JointStateEncoder,
    OdometryEncoder,
    Vector3StampedEncoder,
    decode_joint_state,
)
from rfpid_common.message_checks import EMPTY, rotor_command_values_problem
from rfpid_common.parameter_spec import ParamSpec
from rfpid_common.period_histogram import PeriodHistogram
from rfpid_common.quadrotor_params import QuadrotorParams, check_true_vehicle
from rfpid_common.ros_interface import ODOM_ORIGIN_BOUND_M, ROTOR_NAMES, TOPICS, tick_ns, tick_of_ns, vehicle_frames
from rfpid_common.ros_node_support import (
    CONFLICTING,
    LATCHED,
    LOCKSTEP_WINDOW_TICKS,
    OFF_GRID,
    OUTSIDE_WINDOW,
    PAST_TICK,
    RELIABLE,
    CountedWarning,
    InputRejections,
    SpecParameters,
    read_raw,
    run_node,
)
from rfpid_common.sim_timing import SimTiming
from rfpid_common.tick_profile import TickProfile
from rfpid_sim import disturbances, flight_envelope, tracking_envelope
from rfpid_sim.disturbances import Disturbances
from rfpid_sim.flight_envelope import FlightEnvelope

NODE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("seed", 0, "seed of the disturbance (air drag, turbulence) and sensor-noise streams", lo=0, hi=2**31 - 1),
    ParamSpec("duration_s", 0.0, "stop stepping after this much sim time and report ok (0: run until stopped) [s]",
              lo=0.0, hi=sim_timing.MAX_FLIGHT_DURATION_S),
    ParamSpec("real_time", False, "pace the plant to the wall clock instead of lockstep"),
    ParamSpec("publish_clock", True, "publish /clock (one plant per graph does)"),
    ParamSpec("clock_every_ticks", 5, "publish /clock every this many ticks: nodes with use_sim_time subscribe to it, "
              "the lockstep itself runs on message stamps, so 50 Hz is plenty", lo=1, hi=100000),
    ParamSpec("lockstep_resend_s", 0.5, "lockstep: re-send the current tick if its command has not come after this "
              "wall time [s]", lo=0.01, hi=60.0),
    ParamSpec("command_timeout_s", 0.1, "real time: a command older than this triggers the failsafe [s]",
              lo=0.001, hi=60.0),
    ParamSpec("failsafe_rotor_fraction", 0.95, "failsafe rotor speed as a fraction of the hover speed", lo=0.0, hi=1.0),
    ParamSpec("start_after_nodes", "", "publish tick 0 only once these nodes (full names, comma-separated, e.g. "
              "/attitude_loop,/position_loop) subscribe to odom and one of them publishes rotor_command "
              "(empty: at once)"),
    ParamSpec("start_after_observers", "", "also wait until these nodes subscribe to every other per-tick output "
              "(imu, rotor_speeds, wind, ground_truth/odom) and to the vehicle's per-tick topics of the other nodes "
              "that have a publisher (reference, setpoints, rotor_command, telemetry): recorders, so they miss no "
              "message of tick 0"),
    ParamSpec("start_after_truth_nodes", "", "also wait until these nodes subscribe to ground_truth/odom (published "
              "when the sensor model is not ideal: the launcher's monitor)"),
    ParamSpec("initial_position_m", (0.0, 0.0, 0.0), "start position in the vehicle's odom frame (map with one "
              "vehicle) [m] (the paper starts at the origin)", length=3,
              lo=-ODOM_ORIGIN_BOUND_M, hi=ODOM_ORIGIN_BOUND_M),
    ParamSpec("odom_origin_m", (0.0, 0.0, 0.0), "where the vehicle's odom frame sits in map (its place on the start "
              "grid), published on odom_origin; the flight itself is in the odom frame [m]", length=3,
              lo=-ODOM_ORIGIN_BOUND_M, hi=ODOM_ORIGIN_BOUND_M),
)
# tracking_envelope: declared (config/uav.yaml sets it for the plant) but not checked here: the plant never
# sees the reference; the launcher checks it on the monitor's samples (rfpid_experiments.flight_outcome).
SPECS = (quadrotor_params.SPECS + sim_timing.SPECS + flight_envelope.SPECS + tracking_envelope.SPECS
         + disturbances.SPECS + tick_profile.SPECS + NODE_SPECS)


def _validate(values) -> None:
    airframe = QuadrotorParams.from_params(values)
    SimTiming.from_params(values)
    FlightEnvelope.from_params(values)
    check_true_vehicle(airframe, Disturbances.from_params(values).mismatch)


class PlantNode(Node):
    """The plant node (see the module docstring)."""

    def __init__(self, args=None, **node_options):
        super().__init__("plant", **node_options)  # --composed: context, cli_args
        node = self
        self.params = SpecParameters(node, SPECS, read_only=[s.name for s in SPECS], validate=_validate)
        v = self.params.values
        self.airframe = QuadrotorParams.from_params(v)
        self.timing = SimTiming.from_params(v)
        self.envelope = FlightEnvelope.from_params(v)
        scenario = Disturbances.from_params(v)
        self.plant = scenario.plant(self.airframe, self.timing.physics_rate_hz, v["seed"], v["initial_position_m"])
        self.sensor = scenario.sensor_model(v["seed"])
        self.measured = self.sensor.measure(self.plant.estimate(), self.plant.on_ground)
        self.tick_ns = tick_ns(self.timing.attitude_rate_hz)
        self.tick_s = self.timing.tick_s
        self.n_ticks = int(round(v["duration_s"] / self.tick_s)) if v["duration_s"] > 0.0 else None
        self.k = 0
        self.state = "running"
        self.reason = ""
        hover = self.airframe.hover_rotor_speed_radps
        self.last_command = [0.0] * 4
        self.failsafe_command = [v["failsafe_rotor_fraction"] * hover] * 4
        self.last_command_wall = time.monotonic()
        self.rejected = InputRejections(node)
        self.profile = TickProfile(v["profile"])
        self.applied_tick = -1          # the tick whose command was applied last, and that command
        self.applied_command: list[float] | None = None
        self.failsafe = CountedWarning(node, "no valid rotor command within command_timeout_s: failsafe descent")

        self.pub_clock = node.create_publisher(Clock, "/clock", RELIABLE) if v["publish_clock"] else None
        self.pub_odom = node.create_publisher(Odometry, "odom", RELIABLE)
        self.pub_imu = node.create_publisher(Imu, "imu", RELIABLE)
        self.pub_rotors = node.create_publisher(JointState, "rotor_speeds", RELIABLE)
        self.pub_status = node.create_publisher(String, "plant/status", LATCHED)
        self.pub_wind = node.create_publisher(Vector3Stamped, "wind", RELIABLE) if self.plant.wind is not None else None
        self.pub_truth = (node.create_publisher(Odometry, "ground_truth/odom", RELIABLE)
                          if not scenario.sensor.is_ideal else None)
        self.frames = vehicle_frames(node.get_namespace())
        self.pub_odom_origin = node.create_publisher(PoseStamped, "odom_origin", LATCHED)
        self.publish_odom_origin(v["odom_origin_m"])
        # CDR bytes written by rfpid_common.cdr_codec, and the command read raw: no message objects per tick.
        frames = self.frames
        self.encoders = SimpleNamespace(odom=OdometryEncoder(frames.odom, frames.base), imu=ImuEncoder(frames.base),
                                        clock=ClockEncoder(), rotors=JointStateEncoder(ROTOR_NAMES, "velocity"),
                                        wind=Vector3StampedEncoder(frames.odom))
        node.create_subscription(JointState, "rotor_command", self.on_command, RELIABLE, raw=True)
        self.periods = PeriodHistogram()   # fixed memory over an hour of real time
        self._start_wall: float | None = None
        self.deadline_misses = 0
        self.resends = 0  # lockstep ticks published again because their command was late
        self._last_step_wall: float | None = None
        self.publish_status()
        self.start_after = {key: [n.strip() for n in v[key].split(",") if n.strip()]
                            for key in ("start_after_nodes", "start_after_observers", "start_after_truth_nodes")}
        self.started = not any(self.start_after.values())
        if v["real_time"]:
            self.step_timer = node.create_timer(self.tick_s, self.real_time_step)
        else:
            if self.started:
                self.publish_tick()
            self.step_timer = node.create_timer(0.01, self.resend)
        self._sent_wall = time.monotonic()

    # ------------------------------------------------------------ publishing
    def publish_odom_origin(self, origin_m) -> None:
        """Once, latched: this vehicle's odom frame in ``map`` (position ``origin_m`` [m], no rotation, stamp 0)."""
        msg = PoseStamped()
        msg.header.frame_id = "map"
        p = msg.pose.position
        p.x, p.y, p.z = (float(c) for c in origin_m)
        msg.pose.orientation.w = 1.0
        self.pub_odom_origin.publish(msg)

    def publish_tick(self) -> None:
        if self._start_wall is None:
            self._start_wall = time.monotonic()
        profile = self.profile
        t = profile.start()
        t_ns = self.k * self.tick_ns
        enc = self.encoders
        est = self.measured
        # Odometry first: the attitude loop waits for it, the rest can follow.
        odom = enc.odom.encode(t_ns, est.position_m, est.quaternion_wxyz, est.velocity_body_mps,
                               est.angular_velocity_radps)
        t = profile.lap("encode", t)
        self.pub_odom.publish(odom)
        t = profile.lap("publish", t)
        if self.pub_truth is not None:
            truth = self.plant.estimate()
            self.pub_truth.publish(enc.odom.encode(t_ns, truth.position_m, truth.quaternion_wxyz,
                                                   truth.velocity_body_mps, truth.angular_velocity_radps))
        if self.pub_wind is not None:
            self.pub_wind.publish(enc.wind.encode(t_ns, *self.plant.wind_mps))
        if self.pub_clock is not None and self.k % self.params.values["clock_every_ticks"] == 0:
            self.pub_clock.publish(enc.clock.encode(t_ns))
        t = profile.lap("publish", t)
        specific = self.plant.specific_force_body()
        t = profile.lap("compute", t)
        imu = enc.imu.encode(t_ns, est.quaternion_wxyz, est.angular_velocity_radps, specific)
        rotors = enc.rotors.encode(t_ns, self.plant.rotor_speeds_radps)
        t = profile.lap("encode", t)
        self.pub_imu.publish(imu)
        self.pub_rotors.publish(rotors)
        profile.lap("publish", t)
        self._sent_wall = time.monotonic()

    def publish_status_if_refused(self) -> None:
        if self.rejected.changed and time.monotonic() - self._status_wall >= 0.05:
            self.publish_status()

    def publish_status(self) -> None:
        self.rejected.changed = False
        self._status_wall = time.monotonic()
        status = {"state": self.state, "reason": self.reason, "tick": self.k, "t_s": self.k * self.tick_s}
        if self._start_wall is not None:
            wall = time.monotonic() - self._start_wall
            status.update(flight_wall_s=wall, real_time_factor=self.k * self.tick_s / wall if wall > 0 else None)
        if self.params.values["real_time"] and self.periods.count:
            p = self.periods
            status.update(period_p50_ms=p.percentile_s(50) * 1e3, period_p99_ms=p.percentile_s(99) * 1e3,
                          period_max_ms=p.max_s * 1e3, deadline_misses=self.deadline_misses, steps=p.count)
        refused = self.rejected.counts.get("rotor_command", {})
        stamp_kinds = (PAST_TICK, OUTSIDE_WINDOW, OFF_GRID)
        status.update(bad_commands=sum(n for kind, n in refused.items() if kind not in stamp_kinds + (CONFLICTING,)),
                      wrong_tick_commands=sum(refused.get(kind, 0) for kind in stamp_kinds),
                      conflicting_commands=refused.get(CONFLICTING, 0), rejected=self.rejected.counts,
                      failsafe_steps=self.failsafe.count, resends=self.resends)
        if self.profile.enabled:
            status["profile"] = self.profile.report()
        self.pub_status.publish(String(data=json.dumps(status)))

    # ------------------------------------------------------------ stepping
    def command_refusal(self, tick: int, values: list[float]) -> str | None:
        """Why a well-formed command stamped ``tick`` is not applied now (None: apply it).

        Lockstep: only the command of the current tick k steps the plant; a repeat of the one
        just applied (the attitude loop answering a re-sent tick) is silently ignored, a
        different one for that tick conflicts. Real time: the newest command of a tick not
        after k and not older than the last applied one."""
        if tick < 0:
            return OFF_GRID
        if tick == self.applied_tick and values != self.applied_command:
            return CONFLICTING
        if tick > self.k:
            return OUTSIDE_WINDOW
        if tick < self.applied_tick or (tick < self.k and not self.params.values["real_time"]
                                        and tick != self.applied_tick):
            return PAST_TICK
        if self.params.values["real_time"] and self.k - tick > LOCKSTEP_WINDOW_TICKS:
            return PAST_TICK
        return None

    def on_command(self, raw: bytes) -> None:
        if self.state != "running":
            return
        profile = self.profile
        t = profile.start()
        command = read_raw(decode_joint_state, raw)   # (t_ns, names, position, velocity, effort)
        t = profile.lap("decode", t)
        tick = tick_of_ns(command[0], self.tick_ns) if command is not None else -1
        problem = EMPTY if command is None else rotor_command_values_problem(command[1], command[3])
        values = list(command[3]) if problem is None else None
        reason = problem or self.command_refusal(tick, values)
        profile.lap("check", t)
        if reason is not None:
            self.rejected("rotor_command", reason, f"tick {tick} while at {self.k}")
            return
        if tick == self.applied_tick and not self.params.values["real_time"]:
            return  # a repeat of the command already applied
        self.last_command = values
        self.last_command_wall = time.monotonic()
        self.applied_tick, self.applied_command = tick, values
        if not self.params.values["real_time"]:
            self.step(self.last_command)

    def step(self, command: list[float]) -> None:
        t = self.profile.start()
        self.plant.advance(command, self.tick_s)
        self.k += 1
        self.measured = self.sensor.measure(self.plant.estimate(), self.plant.on_ground)
        reason = self.envelope.violation(self.plant)
        self.profile.lap("compute", t)
        self.profile.tick()
        if reason is not None:
            self.finish("failed", reason)
        elif self.n_ticks is not None and self.k >= self.n_ticks:
            self.publish_tick()
            self.finish("ok", "")
        else:
            self.publish_tick()

    def finish(self, state: str, reason: str) -> None:
        self.state, self.reason = state, reason
        self.publish_status()
        if state == "failed":
            self.get_logger().error(f"flight stopped: {reason}")

    def graph_connected(self) -> bool:
        """Do the named nodes subscribe (``start_after_*``), is every compatible subscriber the
        graph knows of matched, and does one of the named nodes publish rotor_command?

        By name, not by count: an extra subscriber (``ros2 topic echo odom``) neither opens the
        gate early nor keeps it shut."""
        nodes, observers, truth = (self.start_after[k] for k in
                                   ("start_after_nodes", "start_after_observers", "start_after_truth_nodes"))
        gates = [(self.pub_odom, nodes + observers)] + [(p, observers) for p in self.observed_publishers()]
        if self.pub_truth is not None:
            gates.append((self.pub_truth, observers + truth))
        if not all(_subscribed_by(self, pub, names) for pub, names in gates):
            return False
        if observers and not all(_subscribers_include(self, topic, observers) for topic in self.others_per_tick_topics()
                                 if self.get_publishers_info_by_topic(topic)):
            return False
        command_publishers = {_full_name(i)
                              for i in self.get_publishers_info_by_topic(self.resolve_topic_name("rotor_command"))}
        return not nodes or bool(command_publishers & set(nodes))

    def others_per_tick_topics(self) -> list[str]:
        """The vehicle's per-tick topics the other nodes publish (reference, setpoints, telemetry,
        rotor_command: the reliable streams of the topic contract), resolved in this namespace."""
        return [self.resolve_topic_name(t.name) for t in TOPICS
                if t.publisher != "plant" and t.qos == "reliable" and not t.name.startswith("/")]

    def observed_publishers(self) -> list:
        """The per-tick outputs other than odometry (a recorder must hear each from tick 0)."""
        return [p for p in (self.pub_imu, self.pub_rotors, self.pub_wind, self.pub_truth) if p is not None]

    def resend(self) -> None:
        """Lockstep timer: start once the graph is connected; re-send a tick nobody answered;
        publish the status when a command was refused (at most every 50 ms)."""
        if self.state != "running":
            return
        self.publish_status_if_refused()
        if not self.started:
            if self.graph_connected():
                self.started = True
                self.publish_tick()
            return
        if time.monotonic() - self._sent_wall >= self.params.values["lockstep_resend_s"]:
            self.resends += 1
            self.publish_tick()

    def real_time_step(self) -> None:
        if self.state != "running":
            return
        self.publish_status_if_refused()
        if not self.started:
            if not self.graph_connected():
                return
            self.started = True
            self.publish_tick()
            self.last_command_wall = time.monotonic()
            return
        now = time.monotonic()
        if self._last_step_wall is not None:
            period = now - self._last_step_wall
            self.periods.add(period)
            if period > 2.0 * self.tick_s:
                self.deadline_misses += 1
        self._last_step_wall = now
        command = self.last_command
        if now - self.last_command_wall > self.params.values["command_timeout_s"]:
            self.failsafe()
            command = self.failsafe_command
        self.step(command)
        if self.k % int(self.timing.attitude_rate_hz) == 0:
            self.publish_status()

    def close(self) -> None:
        if self.state == "running":
            self.publish_status()


def _full_name(info) -> str:
    return f"{info.node_namespace.rstrip('/')}/{info.node_name}"


def _subscribers_include(node: Node, topic: str, names: list[str]) -> bool:
    """Every node of ``names`` has a subscription on ``topic``."""
    return set(names) <= {_full_name(i) for i in node.get_subscriptions_info_by_topic(topic)}


def _subscribed_by(node: Node, pub, names: list[str]) -> bool:
    """Every node of ``names`` has a subscription on ``pub``'s topic, and the publisher has
    matched every subscription of the graph whose QoS can match it."""
    if not _subscribers_include(node, pub.topic_name, names):
        return False
    infos = node.get_subscriptions_info_by_topic(pub.topic_name)
    compatible = sum(1 for i in infos
                     if qos_check_compatible(pub.qos_profile, i.qos_profile)[0] != QoSCompatibility.ERROR)
    return pub.get_subscription_count() >= compatible


def main(args=None) -> int:
    return run_node(PlantNode, args)


if __name__ == "__main__":
    import sys
    sys.exit(main())
