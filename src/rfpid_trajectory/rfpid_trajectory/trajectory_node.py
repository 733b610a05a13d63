"""Trajectory node: publishes the reference of the selected route, tick by tick.

Thin adapter over :func:`rfpid_trajectory.routes.make_route`. Before anything is published the
whole route is checked (:func:`rfpid_trajectory.route_validation.validate_route`, as ``rfpid run``
checks it) against the vehicle of the configuration folder (``config_dir``: its ``plant`` and
``position_loop`` sections): a refused route is one line and exit 2 (``StartupError``).

- ``reference`` (trajectory_msgs/MultiDOFJointTrajectory, one point) for
  every lockstep tick, stamped with the tick's sim time. The reference does
  not depend on the vehicle, so the node streams it ahead: on odometry of
  tick k it makes sure ticks up to k + ``lookahead_ticks`` are out. A repeated
  odometry stamp (the plant re-sending a tick nobody answered) makes it
  re-send its window, for subscribers that joined late. Odometry stamped off the tick grid,
  more than ``lookahead_ticks`` back or beyond the next tick (real time: beyond the ticks the
  wall clock allows) is dropped and counted in ``trajectory/status`` (latched JSON).
- ``route`` (nav_msgs/Path) and, for the urban case (and waypoints with an obstacle file),
  ``obstacles`` (visualization_msgs/MarkerArray), once, latched (transient local).

Frames from the node's namespace (:func:`rfpid_common.ros_interface.vehicle_frames`): everything
is in the odom frame (``map``, or ``uavN/odom`` under ``/uavN``), the reference's joint is the body
frame (``base_link``, ``uavN/base_link``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from rfpid_common import quadrotor_params, sim_timing, tick_profile
from rfpid_common.cdr_codec import ReferenceEncoder
from rfpid_common.config_files import ConfigFileError, default_config_dir
from rfpid_common.parameter_spec import ConfigError, ParamSpec, select
from rfpid_common.ros_interface import cdr_tick, tick_ns, vehicle_frames
from rfpid_common.ros_node_support import (
    LATCHED,
    LOCKSTEP_WINDOW_TICKS,
    OFF_GRID,
    OUTSIDE_WINDOW,
    PAST_TICK,
    RELIABLE,
    InputRejections,
    NodeStatus,
    SpecParameters,
    StartupError,
    run_node,
)
from rfpid_common.sim_timing import SimTiming
from rfpid_common.tick_profile import TickProfile
from rfpid_trajectory import route_validation, routes
from rfpid_trajectory.planner import PlanningError

NODE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("case", "figure8", "route: figure8 (eq. 28), saddle (eq. 29), urban, a training route (train_*), "
              "or waypoints (the file of waypoints.file)", choices=routes.CASES),
    ParamSpec("config_dir", "", "folder that relative file parameters (urban.obstacles_file, waypoints.file) are taken "
              "from, whose plant and position_loop sections the route is validated against; empty: the installed "
              "config (ament index)"),
    ParamSpec("lookahead_ticks", 25, "how many ticks of reference are streamed ahead of the odometry "
              "(at most the position loop's window, LOCKSTEP_WINDOW_TICKS)", lo=1, hi=LOCKSTEP_WINDOW_TICKS),
    ParamSpec("real_time", False, "the graph runs in real time: odometry may skip ticks the wall clock allows"),
    ParamSpec("path_points", 2000, "samples of the route in the latched nav_msgs/Path", lo=2, hi=1000000),
)
SPECS = quadrotor_params.SPECS + sim_timing.SPECS + routes.SPECS + tick_profile.SPECS + NODE_SPECS


class TrajectoryNode(Node):
    def __init__(self, args=None, **node_options):
        super().__init__("trajectory", **node_options)  # --composed: context, cli_args
        self.params = SpecParameters(self, SPECS, read_only=[s.name for s in SPECS])
        v = self.params.values
        self.timing = SimTiming.from_params(v)
        config_dir = Path(v["config_dir"] or default_config_dir())
        try:
            self.route = routes.make_route(v["case"], select(v, routes.SPECS), config_dir)
            route_validation.validate_route(self.route, route_validation.vehicle_limits_from_config(config_dir, v),
                                            name=v["case"], tick_s=self.timing.tick_s)
        except (ConfigError, ConfigFileError) as err:
            raise StartupError(f"trajectory: {err}") from None
        except PlanningError as err:  # no route through the obstacles: name their file
            obstacles = Path(v["urban.obstacles_file"])
            raise StartupError(f"trajectory: no urban route: {err}",
                               source=obstacles if obstacles.is_absolute() else config_dir / obstacles) from None
        self.tick_ns = tick_ns(self.timing.attitude_rate_hz)
        self.lookahead = v["lookahead_ticks"]
        self.sent_until = -1
        self.pub_ref = self.create_publisher(MultiDOFJointTrajectory, "reference", RELIABLE)
        self.frames = vehicle_frames(self.get_namespace())
        # CDR bytes (rfpid_common.cdr_codec), no message objects
        self.reference_encoder = ReferenceEncoder(self.frames.odom, self.frames.base)
        self.pub_path = self.create_publisher(PathMsg, "route", LATCHED)
        self.pub_obstacles = self.create_publisher(MarkerArray, "obstacles", LATCHED)
        self.create_subscription(Odometry, "odom", self.on_odom, RELIABLE, raw=True)  # only its stamp is read
        self.last_odom_tick = -1
        self.last_odom_wall = time.monotonic()
        self.real_time_tick_s = self.timing.tick_s if v["real_time"] else None
        self.rejected = InputRejections(self)
        self.profile = TickProfile(v["profile"])
        self.status = NodeStatus(self, "trajectory", self.rejected, dict, self.profile)
        self.publish_route(v["path_points"])

    def publish_reference(self, k: int) -> None:
        profile = self.profile
        t = profile.start()
        sample = self.route.sample(k * self.timing.tick_s)
        t = profile.lap("compute", t)
        data = self.reference_encoder.encode(k * self.tick_ns, sample.position_m, sample.yaw_rad, sample.velocity_mps,
                                             sample.yaw_rate_radps, sample.acceleration_mps2)
        t = profile.lap("encode", t)
        self.pub_ref.publish(data)
        profile.lap("publish", t)
        profile.tick()

    def odometry_refusal(self, k: int) -> str | None:
        """Odometry drives the stream only from the tick after the last one seen (a re-send may
        repeat up to ``lookahead_ticks`` back); real time allows the ticks the wall clock says
        have passed. Anything else would make the node publish ticks nobody asked for."""
        if k < 0:
            return OFF_GRID
        if k < self.last_odom_tick - self.lookahead:
            return PAST_TICK
        ahead = 1
        if self.real_time_tick_s is not None:
            ahead += int((time.monotonic() - self.last_odom_wall) / self.real_time_tick_s) + 1
        return OUTSIDE_WINDOW if k > self.last_odom_tick + ahead else None

    def on_odom(self, raw: bytes) -> None:
        t = self.profile.start()
        k = cdr_tick(raw, self.tick_ns)
        t = self.profile.lap("decode", t)
        reason = self.odometry_refusal(k)
        self.profile.lap("check", t)
        if reason is not None:
            self.rejected("odom", reason, f"tick {k}")
            return
        if k > self.last_odom_tick:
            self.last_odom_wall = time.monotonic()
        start = self.sent_until + 1
        if k <= self.last_odom_tick:  # a re-sent tick: someone may have missed our window
            start = k
        self.last_odom_tick = max(self.last_odom_tick, k)
        for j in range(start, k + self.lookahead + 1):
            self.publish_reference(j)
        self.sent_until = max(self.sent_until, k + self.lookahead)

    def close(self) -> None:
        self.status.publish()

    def publish_route(self, n: int) -> None:
        path = PathMsg()
        path.header.frame_id = self.frames.odom
        for point in self.route.path_points(n):
            pose = PoseStamped()
            pose.header.frame_id = self.frames.odom
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(c) for c in point)
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        self.pub_path.publish(path)
        obstacle_map = getattr(self.route, "obstacle_map", None)
        markers = MarkerArray()
        if obstacle_map is not None:
            for i, box in enumerate(obstacle_map.boxes):
                m = Marker()
                m.header.frame_id = self.frames.odom
                m.ns, m.id, m.type, m.action = "obstacles", i, Marker.CUBE, Marker.ADD
                centre, size = (box.min_m + box.max_m) / 2.0, box.max_m - box.min_m
                m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(c) for c in centre)
                m.pose.orientation.w = 1.0
                m.scale.x, m.scale.y, m.scale.z = (float(c) for c in size)
                m.color.r, m.color.g, m.color.b, m.color.a = 0.6, 0.6, 0.65, 0.8
                m.text = box.name
                markers.markers.append(m)
        self.pub_obstacles.publish(markers)


def main(args=None) -> int:
    return run_node(TrajectoryNode, args)


if __name__ == "__main__":
    sys.exit(main())
