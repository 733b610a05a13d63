"""Position-loop node: odometry + reference → attitude and thrust setpoint (FPID/RFPID gains).

Thin adapter over the position law that ``law`` names, a controller plug-in
(:mod:`rfpid_control.controller_plugins`): :class:`rfpid_control.position_loop.PositionLoop` with
:mod:`rfpid_control.gain_schedule` (``cascade``, the default), or a law without PID gains to
schedule, which needs ``controller: pid`` and publishes neither ``position_loop/gains`` nor the
fuzzy and RBF internals: :class:`rfpid_control.se3_position_law.Se3PositionLaw` (``se3``, gains
``se3.*``) or an installed plug-in's (parameters ``NAME.*``). Runs on position ticks (every
``attitude_rate_hz / position_rate_hz`` lockstep ticks): in lockstep it waits
for the odometry and the reference stamped with that tick; in real time it
uses the newest odometry and the reference of that odometry's tick (the reference
is streamed ahead, so it is there; never a newer one).

Publishes ``attitude_setpoint``, ``thrust_setpoint`` and the adaptive
internals ``position_loop/gains`` (law cascade), ``position_loop/fuzzy`` (FPID, RFPID) and
``position_loop/rbf`` (RFPID), and ``position_loop/telemetry`` (the values a plug-in names in its
``telemetry``), all stamped with the tick. Frames from the node's namespace
(:func:`rfpid_common.ros_interface.vehicle_frames`): ``attitude_setpoint`` in the odom frame
(``map``, or ``uavN/odom`` under ``/uavN``), ``thrust_setpoint`` in the body frame.

At run time, through the standard parameter services: ``controller``
(pid/fpid/rfpid; law cascade only), every gain and limit (``se3.*`` too, and a plug-in's if it
has ``apply_params``; ``law`` is fixed),
``adaptation_enabled``, and the RBF learning rates. Services: ``~/reset_integrators``,
``~/reset_rbf`` (std_srvs/Trigger), ``~/enable_adaptation`` (std_srvs/SetBool).

Bad input: every message is checked before it is kept (:mod:`rfpid_common.message_checks`:
finite, unit quaternions, magnitudes inside physical bounds, a reference with its point; stamps
inside the lockstep window of :class:`~rfpid_common.ros_node_support.TickInbox`: the odometry of
the next position tick only, the reference up to ``LOCKSTEP_WINDOW_TICKS`` ahead); a refused one is
dropped, so it can neither be used nor block the valid message of its tick, logged once per kind
and counted in ``position_loop/status`` (latched JSON). In real time, odometry older than
``odometry_timeout_s`` freezes the loop: it holds its last setpoint and does not integrate.
Nothing non-finite is published: a law that raises or returns a non-finite or malformed setpoint
ends the node with one line naming it (exit 1), and the flight fails with that line.
"""

from __future__ import annotations

import sys
import time

from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from rfpid_common import quadrotor_params, sim_timing, tick_profile
from rfpid_common.cdr_codec import (
    JointStateEncoder,
    QuaternionStampedEncoder,
    Vector3StampedEncoder,
    decode_odometry,
    decode_reference,
)
from rfpid_common.config_files import default_config_dir
from rfpid_common.message_checks import EMPTY, odometry_values_problem, reference_point_problem
from rfpid_common.parameter_spec import ConfigError, ParamSpec
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.ros_interface import AXES, cdr_tick, reference_point_of, tick_ns, vehicle_frames
from rfpid_common.ros_node_support import (
    CONFLICTING,
    LOCKSTEP_WINDOW_TICKS,
    RELIABLE,
    CountedWarning,
    InputRejections,
    LawReads,
    NodeFailure,
    NodeStatus,
    RawMessage,
    SpecParameters,
    StartupError,
    TickInbox,
    read_raw,
    run_node,
)
from rfpid_common.sim_timing import SimTiming
from rfpid_common.state_estimate import StateEstimate
from rfpid_common.tick_profile import TickProfile
from rfpid_control import controller_plugins, gain_schedule, position_loop
from rfpid_control.controller_plugins import LawContext, Measured, PluginError, build_law, law_of
from rfpid_control.gain_schedule import GainScheduleConfig, build_schedules, load_rule_bases
from rfpid_control.position_loop import AttitudeSetpoint, PositionLoopConfig

NODE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("config_dir", "", "folder that relative file parameters (fuzzy.rules_file) are taken from; empty: the "
              "installed config (ament index)"),
    ParamSpec("seed", 0, "run seed: fixes the RBF networks' initial centres with rbf.seed", lo=0, hi=2**31 - 1),
    ParamSpec("real_time", False, "use the newest inputs instead of waiting for each tick's"),
    ParamSpec("odometry_timeout_s", 0.1, "real time: odometry older than this freezes the loop [s]", lo=0.001, hi=60.0),
)
SPECS = (quadrotor_params.SPECS + sim_timing.SPECS + position_loop.SPECS + gain_schedule.SPECS
         + controller_plugins.loop_specs("position") + tick_profile.SPECS + NODE_SPECS)
# Fixed for a run: the airframe, the rates, the control law, the structure of the networks and rule bases.
STRUCTURAL = {s.name for s in quadrotor_params.SPECS + sim_timing.SPECS + tick_profile.SPECS + NODE_SPECS} | {
    "law", "scheduled_loops", "fuzzy.rules_file", "velocity_fuzzy.rules_file"} | {
    f"{sec}.{k}" for sec in ("rbf", "velocity_rbf") for k in ("hidden_nodes", "centre_spread", "initial_width", "seed")}


def _validate(values) -> None:
    config = PositionLoopConfig.from_params(values)
    schedule = GainScheduleConfig.from_params(values)
    law_of("position", config.law, schedule.controller)


def _context(values, airframe: QuadrotorParams, timing: SimTiming) -> LawContext:
    """What the position law is built from (and given again when a parameter changes)."""
    return LawContext(values["law"], "position", values, PositionLoopConfig.from_params(values), airframe,
                      1.0 / timing.position_rate_hz, values["seed"])


class PositionLoopNode(Node):
    def __init__(self, args=None, **node_options):
        super().__init__("position_loop", **node_options)  # --composed: context, cli_args
        self.params = SpecParameters(self, SPECS, read_only=STRUCTURAL, validate=_validate, on_change=self.on_params)
        v = self.params.values
        self.airframe = QuadrotorParams.from_params(v)
        self.timing = SimTiming.from_params(v)
        config = PositionLoopConfig.from_params(v)
        schedule = GainScheduleConfig.from_params(v)
        try:
            self.loop = build_law("position", _context(v, self.airframe, self.timing), schedule.controller)
        except PluginError as err:
            raise StartupError(f"position_loop: {err}") from None
        if not callable(getattr(self.loop.law, "apply_params", None)):   # the law keeps its parameters for the run
            self.params.read_only |= {s.name for s in law_of("position", config.law).specs}
        self.params.read_only |= set(law_of("position", config.law).fixed)
        self.schedules = {}
        # A law with PID gains to schedule (the cascade) publishes them; FPID/RFPID schedule them.
        self.scheduled_law = "fpid" in law_of("position", config.law).gain_sources
        if self.scheduled_law:
            try:
                rule_bases = load_rule_bases(schedule, v["config_dir"] or default_config_dir())
            except ConfigError as err:
                raise StartupError(f"position_loop: {err}") from None
            self.schedules = build_schedules(schedule, rule_bases, self.loop.law, v["seed"])
        self.tick_ns = tick_ns(self.timing.attitude_rate_hz)
        self.every = self.timing.ticks_per_position_update
        real_time_tick_s = self.timing.tick_s if v["real_time"] else None
        self.odom = TickInbox(self.every, 0, real_time_tick_s)
        self.refs = TickInbox(self.every, LOCKSTEP_WINDOW_TICKS, real_time_tick_s)
        self.answered_odom: bytes | None = None
        self.last_ref = None
        self.last_sp: AttitudeSetpoint | None = None
        self.last_odom_wall = time.monotonic()
        self.stale = False
        self.rejected = InputRejections(self)
        self.profile = TickProfile(v["profile"])
        self.status = NodeStatus(self, "position_loop", self.rejected, lambda: {"inbox_high_water": {
            "odom": self.odom.high_water, "reference": self.refs.high_water}}, self.profile)
        self.stale_odom = CountedWarning(self, "odometry stale, loop frozen")
        self.pub_att = self.create_publisher(QuaternionStamped, "attitude_setpoint", RELIABLE)
        self.pub_thrust = self.create_publisher(Vector3Stamped, "thrust_setpoint", RELIABLE)
        self.pub_gains = self.create_publisher(JointState, "position_loop/gains", RELIABLE)
        self.pub_fuzzy = self.create_publisher(JointState, "position_loop/fuzzy", RELIABLE)
        self.pub_rbf = self.create_publisher(JointState, "position_loop/rbf", RELIABLE)
        self.pub_telemetry = (self.create_publisher(JointState, "position_loop/telemetry", RELIABLE)
                              if self.loop.telemetry_names else None)
        # Raw: only every ``every``-th tick is a position tick; the others are dropped by
        # their stamp without decoding; the rest is read with rfpid_common.cdr_codec.
        self.create_subscription(Odometry, "odom", self.on_odom, RELIABLE, raw=True)
        self.create_subscription(MultiDOFJointTrajectory, "reference", self.on_reference, RELIABLE, raw=True)
        # What the law reads besides the odometry (its `reads`), of the position tick.
        self.reads = LawReads(self.loop.reads, self.every, real_time_tick_s)
        for read in self.loop.reads:
            self.create_subscription(Imu if read == "imu" else JointState, read,
                                     lambda raw, read=read: self.on_read(read, raw), RELIABLE, raw=True)
        self.create_service(Trigger, "~/reset_integrators", self.srv_reset_integrators)
        self.create_service(Trigger, "~/reset_rbf", self.srv_reset_rbf)
        self.create_service(SetBool, "~/enable_adaptation", self.srv_enable_adaptation)
        if v["real_time"]:
            self.create_timer(v["odometry_timeout_s"] / 2.0, self.check_stale)
        frames = vehicle_frames(self.get_namespace())
        self.attitude_encoder = QuaternionStampedEncoder(frames.odom)
        self.thrust_encoder = Vector3StampedEncoder(frames.base)
        self.named_encoders: dict[tuple[str, ...], JointStateEncoder] = {}   # gains, fuzzy, rbf: by their names
        self.answer: list[tuple] = []   # (publisher, bytes) of the last position tick (answer to a re-send)

    # ------------------------------------------------------------ inputs
    def on_odom(self, raw: bytes) -> None:
        k = cdr_tick(raw, self.tick_ns)
        if k > 0 and k % self.every:
            return  # not a position tick: for the attitude loop
        if k >= 0 and k == self.odom.consumed and self.last_sp is not None:
            if raw == self.answered_odom:
                for publisher, data in self.answer:  # the plant re-sent a tick: our answer may have been lost
                    publisher.publish(data)
            else:
                values = read_raw(decode_odometry, raw)
                self.rejected("odom", (odometry_values_problem(*values[1:]) if values else EMPTY) or CONFLICTING,
                              f"tick {k}")
            return
        if self._put(self.odom, "odom", k, raw, decode_odometry, lambda v: odometry_values_problem(*v[1:])):
            self.last_odom_wall = time.monotonic()
            self.stale = False
            self.try_compute()

    def on_read(self, read: str, raw: bytes) -> None:
        k = cdr_tick(raw, self.tick_ns)
        if k > 0 and k % self.every:
            return  # not a position tick
        reason = self.reads.put(read, k, raw)
        if reason is not None:
            self.rejected(read, reason, f"tick {k}")
            return
        self.try_compute()

    def on_reference(self, raw: bytes) -> None:
        k = cdr_tick(raw, self.tick_ns)
        if k > 0 and k % self.every:
            return  # not a position tick
        if self._put(self.refs, "reference", k, raw, decode_reference, lambda v: reference_point_problem(v[1])):
            self.try_compute()

    def _put(self, inbox: TickInbox, topic: str, k: int, raw: bytes, decoder, problem_of) -> bool:
        """Keep the message for tick k if its stamp is in the inbox's window and it means
        something (decoded only then); else count why not (docs/architecture.md, "Timing")."""
        profile = self.profile
        t = profile.start()
        reason = inbox.refusal(k)
        if reason is None:
            values = read_raw(decoder, raw)
            t = profile.lap("decode", t)
            reason = EMPTY if values is None else problem_of(values) or inbox.keep(k, RawMessage(raw, values))
        profile.lap("check", t)
        if reason is not None:
            self.rejected(topic, reason, f"tick {k}")
            return False
        if self.params.values["real_time"] and inbox is self.odom:
            inbox.newest_only()
        return True

    def try_compute(self) -> None:
        real_time = self.params.values["real_time"]
        while self.odom.items:
            k = min(self.odom.items)
            if real_time:
                # The newest odometry, with the reference of its own tick (streamed ahead, so normally
                # in; else the newest older one): taking the newest reference instead would pair
                # odometry k with the reference of k + lookahead, a lead the lockstep run never has.
                ref_tick = max((t for t in self.refs.items if t <= k), default=None)
                if ref_tick is None and self.last_ref is None:
                    return
            elif not self.refs.has(k):
                return
            else:
                ref_tick = k
            if not self.reads.ready(k):
                return
            odom = self.odom.take(k)
            self.answered_odom = odom.raw
            ref = self.refs.take(ref_tick).msg if ref_tick is not None else None
            self.compute(k, odom.msg, ref, self.reads.take(k))

    def compute(self, k: int, odom: tuple, ref: tuple | None, read: dict | None = None) -> None:
        """Tick k from its decoded odometry and reference (``None``: the last reference, real time)."""
        profile = self.profile
        t = profile.start()
        ref = reference_point_of(ref[1]) if ref is not None else self.last_ref
        if ref is None:
            return
        self.last_ref = ref
        _, position, quaternion, velocity, angular_velocity = odom
        est = StateEstimate(k * self.timing.tick_s, position, quaternion, velocity, angular_velocity)
        try:
            measured = Measured(read.get("imu"), read.get("rotor_speeds")) if read else None
            sp = self.loop.update(est, ref, measured)
            telemetry = self.loop.telemetry()
        except PluginError as err:   # a law that breaks ends the node: the flight fails with its line
            raise NodeFailure(f"position_loop: tick {k}: {err}") from None
        self.last_sp = sp
        profile.lap("compute", t)
        self.publish(k, sp, telemetry)
        profile.tick()

    def check_stale(self) -> None:
        if time.monotonic() - self.last_odom_wall > self.params.values["odometry_timeout_s"] and not self.stale:
            self.stale = True
            self.stale_odom()

    # ------------------------------------------------------------ outputs
    def publish(self, k: int, sp: AttitudeSetpoint, telemetry: list[float]) -> None:
        """The setpoint of tick k, the adaptive internals and the law's telemetry, as CDR bytes (kept
        in ``answer``)."""
        profile = self.profile
        t = profile.start()
        t_ns = k * self.tick_ns
        answer = [(self.pub_att, self.attitude_encoder.encode(t_ns, sp.quaternion_wxyz)),
                  (self.pub_thrust, self.thrust_encoder.encode(t_ns, 0.0, 0.0, sp.thrust_n))]
        if self.pub_telemetry is not None:
            answer.append((self.pub_telemetry, self._named(list(self.loop.telemetry_names), t_ns, telemetry)))
        if self.scheduled_law:
            names, values = [], []
            for axis, g in zip(AXES, self.loop.gains_in_use):
                names += [f"{axis}.kp", f"{axis}.ki", f"{axis}.kd"]
                values += list(g)
            answer.append((self.pub_gains, self._named(names, t_ns, values)))
            sched = self.schedules.get("position")
            if sched is not None and sched.mode != "pid":
                names, values = [], []
                for axis, info in zip(AXES, sched.last):
                    names += [f"{axis}.kp0", f"{axis}.ki0", f"{axis}.kd0"]
                    values += list(info.k0)
                    if info.rule_activations is not None:
                        names += [f"{axis}.rule_{i + 1:02d}" for i in range(len(info.rule_activations))]
                        values += info.rule_activations.tolist()
                answer.append((self.pub_fuzzy, self._named(names, t_ns, values)))
                if sched.mode == "rfpid":
                    names, values = [], []
                    for axis, info in zip(AXES, sched.last):
                        names += [f"{axis}.kp1", f"{axis}.ki1", f"{axis}.kd1", f"{axis}.rbf_jacobian",
                                  f"{axis}.identification_error", f"{axis}.resets"]
                        values += list(info.k1) + [info.rbf_jacobian, info.identification_error, float(info.rbf_resets)]
                    answer.append((self.pub_rbf, self._named(names, t_ns, values)))
        t = profile.lap("encode", t)
        for publisher, data in answer:
            publisher.publish(data)
        profile.lap("publish", t)
        self.answer = answer

    def _named(self, names: list[str], t_ns: int, values: list[float]) -> bytes:
        """A JointState of ``names`` with ``values`` in ``position`` (one encoder per set of names)."""
        key = tuple(names)
        encoder = self.named_encoders.get(key)
        if encoder is None:
            encoder = self.named_encoders[key] = JointStateEncoder(key, "position")
        return encoder.encode(t_ns, values)

    # ------------------------------------------------------------ run-time changes
    def on_params(self, names: list[str]) -> None:
        v = self.params.values
        try:
            self.loop.apply_params(_context(v, self.airframe, self.timing))
        except PluginError as err:
            raise NodeFailure(f"position_loop: {err}") from None
        schedule = GainScheduleConfig.from_params(v)
        for sched in self.schedules.values():
            sched.apply_config(schedule)
        self.get_logger().info(f"parameters changed: {', '.join(names)}")

    def close(self) -> None:
        self.status.publish()

    def srv_reset_integrators(self, request, response):
        self.loop.reset()
        response.success = True
        response.message = f"{self.loop.name} position law reset"
        return response

    def srv_reset_rbf(self, request, response):
        for sched in self.schedules.values():
            sched.reset_rbf()
        response.success, response.message = True, f"RBF networks reset ({len(self.schedules) * 3})"
        return response

    def srv_enable_adaptation(self, request, response):
        from rclpy.parameter import Parameter

        result = self.set_parameters([Parameter("adaptation_enabled", value=bool(request.data))])[0]
        response.success, response.message = (result.successful,
                                               result.reason or f"adaptation {'on' if request.data else 'off'}")
        return response


def main(args=None) -> int:
    return run_node(PositionLoopNode, args)


if __name__ == "__main__":
    sys.exit(main())
