"""Attitude-loop node: odometry + attitude/thrust setpoint → rotor speed commands.

Thin adapter over :class:`rfpid_control.attitude_loop.AttitudeLoop` (``law: cascade``, the
default) or :class:`rfpid_control.se3_control.Se3AttitudeLaw` (``law: se3``, gains
``se3.*``). Runs on
every lockstep tick k: it waits for the odometry stamped k and for the
setpoint of the latest position tick m ≤ k (m = k on a position tick), then
publishes ``rotor_command`` stamped k. In real time it answers each odometry
with the newest setpoint.

Gains and limits can be changed at run time through the parameter services (``law`` is
fixed); ``~/reset_integrators`` (std_srvs/Trigger) clears the rate integrators (law se3 has
none).

Bad input: every message is checked before it is kept (:mod:`rfpid_common.message_checks`:
finite, unit quaternions, magnitudes inside physical bounds; stamps inside the lockstep window of
:class:`~rfpid_common.ros_node_support.TickInbox`); a refused one is dropped, so it can neither be
used nor block the valid message of its tick, logged once per kind and counted in
``attitude_loop/status`` (latched JSON). A command that would not be finite repeats the last
valid one; a non-finite command is never published.
"""

from __future__ import annotations

import math
import sys

from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from rfpid_common import tick_profile
from rfpid_common.parameter_spec import ParamSpec
from rfpid_common.tick_profile import TickProfile
from rfpid_common.message_checks import attitude_setpoint_problem, odometry_problem, thrust_setpoint_problem
from rfpid_common.ros_interface import ROTOR_NAMES, fill_joint_state, odometry_estimate, tick_ns, tick_of
from rfpid_common.ros_node_support import (CONFLICTING, RELIABLE, CountedWarning, InputRejections, NodeStatus,
                                           SpecParameters, TickInbox, run_node)
from rfpid_control import attitude_loop, se3_control
from rfpid_control.attitude_loop import AttitudeLoopConfig
from rfpid_control.position_loop import AttitudeSetpoint
from rfpid_control.se3_control import Se3AttitudeGains, Se3AttitudeLaw, build_attitude_law
from rfpid_sim import quadrotor_params, sim_timing
from rfpid_sim.quadrotor_params import QuadrotorParams
from rfpid_sim.sim_timing import SimTiming

NODE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("real_time", False, "use the newest inputs instead of waiting for each tick's"),
)
SPECS = (quadrotor_params.SPECS + sim_timing.SPECS + attitude_loop.SPECS + se3_control.ATTITUDE_SPECS
         + tick_profile.SPECS + NODE_SPECS)
STRUCTURAL = {s.name for s in quadrotor_params.SPECS + sim_timing.SPECS + tick_profile.SPECS + NODE_SPECS} | {"law"}


def _validate(values) -> None:
    AttitudeLoopConfig.from_params(values)
    Se3AttitudeGains.from_params(values)


class AttitudeLoopNode(Node):
    def __init__(self, args=None, **node_options):
        super().__init__("attitude_loop", **node_options)  # --composed: context, cli_args
        self.params = SpecParameters(self, SPECS, read_only=STRUCTURAL, validate=_validate, on_change=self.on_params)
        v = self.params.values
        self.timing = SimTiming.from_params(v)
        self.loop = build_attitude_law(AttitudeLoopConfig.from_params(v), QuadrotorParams.from_params(v),
                                       self.timing.tick_s, v)
        self.tick_ns = tick_ns(self.timing.attitude_rate_hz)
        self.every = self.timing.ticks_per_position_update
        self.real_time = v["real_time"]
        real_time_tick_s = self.timing.tick_s if self.real_time else None
        self.odom = TickInbox(1, 0, real_time_tick_s)
        self.attitude = TickInbox(self.every, 0, real_time_tick_s)
        self.thrust = TickInbox(self.every, 0, real_time_tick_s)
        self.setpoint: AttitudeSetpoint | None = None
        self.setpoint_tick = -1
        self.last_command: list[float] | None = None
        self.answered_odom = None
        self.rejected = InputRejections(self)
        self.profile = TickProfile(v["profile"])
        self.status = NodeStatus(self, "attitude_loop", self.rejected, lambda: {"inbox_high_water": {
            "odom": self.odom.high_water, "attitude_setpoint": self.attitude.high_water,
            "thrust_setpoint": self.thrust.high_water}}, self.profile)
        self.bad_output = CountedWarning(self, "non-finite rotor command computed, last command repeated")
        self.pub_cmd = self.create_publisher(JointState, "rotor_command", RELIABLE)
        self.create_subscription(Odometry, "odom", self.on_odom, RELIABLE)
        self.create_subscription(QuaternionStamped, "attitude_setpoint", self.on_attitude, RELIABLE)
        self.create_subscription(Vector3Stamped, "thrust_setpoint", self.on_thrust, RELIABLE)
        self.create_service(Trigger, "~/reset_integrators", self.srv_reset_integrators)
        self.msg = JointState()

    def on_odom(self, msg: Odometry) -> None:
        k = tick_of(msg.header.stamp, self.tick_ns)
        if k >= 0 and k == self.odom.consumed and self.last_command is not None:
            if msg == self.answered_odom:
                self.pub_cmd.publish(self.msg)  # the plant re-sent a tick: our answer may have been lost
            else:
                self.rejected("odom", odometry_problem(msg) or CONFLICTING, f"tick {k}")
            return
        self._put(self.odom, "odom", k, msg, odometry_problem)

    def on_attitude(self, msg: QuaternionStamped) -> None:
        self._put(self.attitude, "attitude_setpoint", tick_of(msg.header.stamp, self.tick_ns), msg,
                  attitude_setpoint_problem)

    def on_thrust(self, msg: Vector3Stamped) -> None:
        self._put(self.thrust, "thrust_setpoint", tick_of(msg.header.stamp, self.tick_ns), msg,
                  thrust_setpoint_problem)

    def _put(self, inbox: TickInbox, topic: str, k: int, msg, problem_of) -> None:
        """Keep ``msg`` for tick k if its stamp is in the inbox's window and it means something;
        else count why not (docs/architecture.md, "Timing")."""
        t = self.profile.start()
        reason = inbox.refusal(k) or problem_of(msg) or inbox.keep(k, msg)
        self.profile.lap("check", t)
        if reason is not None:
            self.rejected(topic, reason, f"tick {k}")
            return
        if self.real_time:
            inbox.newest_only()
        self.try_compute()

    def _take_setpoint(self, m: int) -> None:
        q = self.attitude.take(m).quaternion
        self.setpoint = AttitudeSetpoint((q.w, q.x, q.y, q.z), self.thrust.take(m).vector.z)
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
            if self.setpoint is None:
                return
            self.answered_odom = self.odom.take(k)
            self.compute(k, self.answered_odom)

    def compute(self, k: int, odom_msg) -> None:
        profile = self.profile
        t = profile.start()
        est = odometry_estimate(odom_msg, k * self.timing.tick_s)
        t = profile.lap("decode", t)
        command = self.loop.update(est, self.setpoint)
        if not all(math.isfinite(c) for c in command):
            self.bad_output(f"tick {k}")
            command = self.last_command
        if command is None:
            return
        self.last_command = command
        t = profile.lap("compute", t)
        fill_joint_state(self.msg, k * self.tick_ns, ROTOR_NAMES, velocity=command)
        t = profile.lap("encode", t)
        self.pub_cmd.publish(self.msg)
        profile.lap("publish", t)
        profile.tick()

    def close(self) -> None:
        self.status.publish()

    def on_params(self, names: list[str]) -> None:
        v = self.params.values
        if isinstance(self.loop, Se3AttitudeLaw):
            self.loop.apply_config(AttitudeLoopConfig.from_params(v), Se3AttitudeGains.from_params(v))
        else:
            self.loop.apply_config(AttitudeLoopConfig.from_params(v))
        self.get_logger().info(f"parameters changed: {', '.join(names)}")

    def srv_reset_integrators(self, request, response):
        self.loop.reset()
        response.success = True
        response.message = ("law se3 has no integrators" if isinstance(self.loop, Se3AttitudeLaw)
                            else "rate integrators reset")
        return response


def main(args=None) -> int:
    return run_node(AttitudeLoopNode, args)


if __name__ == "__main__":
    sys.exit(main())
