"""Attitude-loop node: odometry + attitude/thrust setpoint → rotor speed commands.

Thin adapter over the attitude law that ``law`` names, a controller plug-in
(:mod:`rfpid_control.controller_plugins`): :class:`rfpid_control.attitude_loop.AttitudeLoop`
(``cascade``, the default), :class:`rfpid_control.se3_attitude_law.Se3AttitudeLaw` (``se3``,
gains ``se3.*``) or an installed plug-in's, with its parameters ``NAME.*``. Runs on
every lockstep tick k: it waits for the odometry stamped k and for the
setpoint of the latest position tick m ≤ k (m = k on a position tick), then
publishes ``rotor_command`` stamped k. In real time it answers each odometry
with the newest setpoint.

Gains and limits can be changed at run time through the parameter services (``law`` is
fixed; a plug-in without ``apply_params`` keeps its own for the run); ``~/reset_integrators``
(std_srvs/Trigger) resets the law (the cascade's rate integrators; se3 has none).

Bad input: every message is checked before it is kept (:mod:`rfpid_common.message_checks`:
finite, unit quaternions, magnitudes inside physical bounds; stamps inside the lockstep window of
:class:`~rfpid_common.ros_node_support.TickInbox`); a refused one is dropped, so it can neither be
used nor block the valid message of its tick, logged once per kind and counted in
``attitude_loop/status`` (latched JSON). A law that raises, or returns anything but four finite
rotor speeds, ends the node with one line naming it (exit 1): a non-finite command is never
published, and the flight fails with that line.
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from rfpid_common import quadrotor_params, sim_timing, tick_profile
from rfpid_common.cdr_codec import JointStateEncoder, decode_odometry, decode_quaternion_stamped, decode_vector3_stamped
from rfpid_common.message_checks import EMPTY, attitude_values_problem, odometry_values_problem, thrust_values_problem
from rfpid_common.parameter_spec import ParamSpec
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.ros_interface import ROTOR_NAMES, cdr_tick, tick_ns, tick_of_ns
from rfpid_common.ros_node_support import (
    CONFLICTING,
    RELIABLE,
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
from rfpid_control import attitude_loop, controller_plugins
from rfpid_control.attitude_loop import AttitudeLoopConfig
from rfpid_control.controller_plugins import LawContext, Measured, PluginError, build_law, law_of
from rfpid_control.position_loop import AttitudeSetpoint

NODE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("real_time", False, "use the newest inputs instead of waiting for each tick's"),
)
SPECS = (quadrotor_params.SPECS + sim_timing.SPECS + attitude_loop.SPECS + controller_plugins.loop_specs("attitude")
         + tick_profile.SPECS + NODE_SPECS)
STRUCTURAL = {s.name for s in quadrotor_params.SPECS + sim_timing.SPECS + tick_profile.SPECS + NODE_SPECS} | {"law"}


def _validate(values) -> None:
    AttitudeLoopConfig.from_params(values)
    law_of("attitude", values["law"])


def _context(values, timing: SimTiming) -> LawContext:
    """What the attitude law is built from (and given again when a parameter changes)."""
    return LawContext(values["law"], "attitude", values, AttitudeLoopConfig.from_params(values),
                      QuadrotorParams.from_params(values), timing.tick_s)


class AttitudeLoopNode(Node):
    def __init__(self, args=None, **node_options):
        super().__init__("attitude_loop", **node_options)  # --composed: context, cli_args
        self.params = SpecParameters(self, SPECS, read_only=STRUCTURAL, validate=_validate, on_change=self.on_params)
        v = self.params.values
        self.timing = SimTiming.from_params(v)
        try:
            self.loop = build_law("attitude", _context(v, self.timing))
        except PluginError as err:
            raise StartupError(f"attitude_loop: {err}") from None
        if not callable(getattr(self.loop.law, "apply_params", None)):   # the law keeps its parameters for the run
            self.params.read_only |= {s.name for s in law_of("attitude", self.loop.name).specs}
        self.tick_ns = tick_ns(self.timing.attitude_rate_hz)
        self.every = self.timing.ticks_per_position_update
        self.real_time = v["real_time"]
        real_time_tick_s = self.timing.tick_s if self.real_time else None
        self.odom = TickInbox(1, 0, real_time_tick_s)
        self.attitude = TickInbox(self.every, 0, real_time_tick_s)
        self.thrust = TickInbox(self.every, 0, real_time_tick_s)
        self.setpoint: AttitudeSetpoint | None = None
        self.setpoint_tick = -1
        self.answered_odom = None
        self.rejected = InputRejections(self)
        self.profile = TickProfile(v["profile"])
        self.status = NodeStatus(self, "attitude_loop", self.rejected, lambda: {"inbox_high_water": {
            "odom": self.odom.high_water, "attitude_setpoint": self.attitude.high_water,
            "thrust_setpoint": self.thrust.high_water}}, self.profile)
        self.pub_cmd = self.create_publisher(JointState, "rotor_command", RELIABLE)
        names = self.loop.telemetry_names
        self.pub_telemetry = self.create_publisher(JointState, "attitude_loop/telemetry", RELIABLE) if names else None
        self.telemetry_encoder = JointStateEncoder(names, "position") if names else None
        # Raw: read with rfpid_common.cdr_codec, no message objects on the lockstep chain.
        self.create_subscription(Odometry, "odom", self.on_odom, RELIABLE, raw=True)
        self.create_subscription(QuaternionStamped, "attitude_setpoint", self.on_attitude, RELIABLE, raw=True)
        self.create_subscription(Vector3Stamped, "thrust_setpoint", self.on_thrust, RELIABLE, raw=True)
        # What the law reads besides the odometry (its `reads`), of the same tick.
        self.reads = LawReads(self.loop.reads, 1, real_time_tick_s)
        for read in self.loop.reads:
            self.create_subscription(Imu if read == "imu" else JointState, read,
                                     lambda raw, read=read: self.on_read(read, raw), RELIABLE, raw=True)
        self.create_service(Trigger, "~/reset_integrators", self.srv_reset_integrators)
        self.command_encoder = JointStateEncoder(ROTOR_NAMES, "velocity")
        self.command_bytes: bytes | None = None   # the last command published (answer to a re-sent tick)

    def on_odom(self, raw: bytes) -> None:
        t = self.profile.start()
        values = read_raw(decode_odometry, raw)
        self.profile.lap("decode", t)
        k = tick_of_ns(values[0], self.tick_ns) if values is not None else -1
        if k >= 0 and k == self.odom.consumed and self.command_bytes is not None:
            if raw == self.answered_odom.raw:
                self.pub_cmd.publish(self.command_bytes)  # the plant re-sent a tick: our answer may have been lost
            else:
                self.rejected("odom", odometry_values_problem(*values[1:]) or CONFLICTING, f"tick {k}")
            return
        self._put(self.odom, "odom", raw, values, odometry_values_problem)

    def on_read(self, read: str, raw: bytes) -> None:
        k = cdr_tick(raw, self.tick_ns)
        reason = self.reads.put(read, k, raw)
        if reason is not None:
            self.rejected(read, reason, f"tick {k}")
            return
        self.try_compute()

    def on_attitude(self, raw: bytes) -> None:
        self._put(self.attitude, "attitude_setpoint", raw, read_raw(decode_quaternion_stamped, raw),
                  attitude_values_problem)

    def on_thrust(self, raw: bytes) -> None:
        self._put(self.thrust, "thrust_setpoint", raw, read_raw(decode_vector3_stamped, raw), thrust_values_problem)

    def _put(self, inbox: TickInbox, topic: str, raw: bytes, values: tuple | None, problem_of) -> None:
        """Keep a message (its ``raw`` bytes, decoded to ``values``: stamp first) for its tick if the
        stamp is in the inbox's window and it means something; else count why not
        (docs/architecture.md, "Timing")."""
        t = self.profile.start()
        if values is None:
            k, reason = -1, EMPTY
        else:
            k = tick_of_ns(values[0], self.tick_ns)
            reason = inbox.refusal(k) or problem_of(*values[1:]) or inbox.keep(k, RawMessage(raw, values))
        self.profile.lap("check", t)
        if reason is not None:
            self.rejected(topic, reason, f"tick {k}")
            return
        if self.real_time:
            inbox.newest_only()
        self.try_compute()

    def _take_setpoint(self, m: int) -> None:
        quaternion = self.attitude.take(m).msg[1]
        self.setpoint = AttitudeSetpoint(quaternion, self.thrust.take(m).msg[1][2])
        self.setpoint_tick = m

    def try_compute(self) -> None:
        while self.odom.items:
            k = min(self.odom.items)
            if self.real_time:
                common = set(self.attitude.items) & set(self.thrust.items)
                if common:
                    self._take_setpoint(max(common))
            else:
                m = k - k % self.every
                if self.setpoint_tick != m:
                    if not (self.attitude.has(m) and self.thrust.has(m)):
                        return
                    self._take_setpoint(m)
            if self.setpoint is None or not self.reads.ready(k):
                return
            self.answered_odom = self.odom.take(k)
            self.compute(k, self.answered_odom, self.reads.take(k))

    def compute(self, k: int, odom: RawMessage, read: dict) -> None:
        profile = self.profile
        t = profile.start()
        _, position, quaternion, velocity, angular_velocity = odom.msg
        est = StateEstimate(k * self.timing.tick_s, position, quaternion, velocity, angular_velocity)
        try:
            measured = Measured(read.get("imu"), read.get("rotor_speeds")) if read else None
            command = self.loop.update(est, self.setpoint, measured)
            telemetry = self.loop.telemetry()
        except PluginError as err:   # a law that breaks ends the node: the flight fails with its line
            raise NodeFailure(f"attitude_loop: tick {k}: {err}") from None
        t = profile.lap("compute", t)
        self.command_bytes = self.command_encoder.encode(k * self.tick_ns, command)
        t = profile.lap("encode", t)
        self.pub_cmd.publish(self.command_bytes)
        if self.pub_telemetry is not None:
            self.pub_telemetry.publish(self.telemetry_encoder.encode(k * self.tick_ns, telemetry))
        profile.lap("publish", t)
        profile.tick()

    def close(self) -> None:
        self.status.publish()

    def on_params(self, names: list[str]) -> None:
        try:
            self.loop.apply_params(_context(self.params.values, self.timing))
        except PluginError as err:
            raise NodeFailure(f"attitude_loop: {err}") from None
        self.get_logger().info(f"parameters changed: {', '.join(names)}")

    def srv_reset_integrators(self, request, response):
        self.loop.reset()
        response.success = True
        response.message = f"{self.loop.name} attitude law reset"
        return response


def main(args=None) -> int:
    return run_node(AttitudeLoopNode, args)


if __name__ == "__main__":
    sys.exit(main())
