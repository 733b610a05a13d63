"""Test helper: turn a headless flight into the MCAP recording the node graph would leave.

No DDS: every tick of a :class:`~rfpid_experiments.headless_run.ClosedLoop` run is
converted into the messages of :mod:`rfpid_common.ros_interface` (real message
classes from the ROS 2 wheels, ``fill_*`` functions, serialised with
``rclpy.serialization.serialize_message``) and written with
:class:`~rfpid_recording.mcap_writer.Rosbag2McapWriter`, with the launcher's
``rfpid`` metadata record.

Two ways in:

* :func:`record_flight` flies a :class:`RunSetup` with a :class:`TickTrace`
  attached and writes exactly what the graph publishes (full odometry, the
  setpoint quaternion, the gains in use at each position tick and, for FPID
  and RFPID, ``position_loop/fuzzy`` and ``position_loop/rbf`` from the gain
  schedule's ``last`` internals);
* :func:`write_recording` takes a finished :class:`RunResult` alone and rebuilds
  the messages from its samples (quaternions from the logged Euler angles, body
  velocities left at zero), for tests that only have a result.

Obstacles (urban case) go on ``obstacles`` as ``visualization_msgs/Marker``
CUBE markers (centre in ``pose.position``, size in ``scale``, name in ``text``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from geometry_msgs.msg import PoseStamped, QuaternionStamped, Transform, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from rfpid_common.ros_interface import (
    AXES,
    ROTOR_NAMES,
    TOPIC_BY_NAME,
    ReferencePoint,
    fill_joint_state,
    fill_odometry,
    fill_reference,
    set_stamp,
)
from rfpid_common.state_estimate import StateEstimate, euler_to_quaternion
from rfpid_experiments.flight_setup import RunSetup, actuator_limits
from rfpid_experiments.headless_run import ClosedLoop, RunResult
from rfpid_recording.mcap_writer import TRANSIENT_LOCAL_QOS_YAML, Rosbag2McapWriter

GAIN_NAMES = tuple(f"{a}.{g}" for a in AXES for g in ("kp", "ki", "kd"))


class TickTrace:
    """Watches a ClosedLoop's controllers (wraps their ``update`` methods on the instance; the
    calls and results are unchanged) and keeps, per tick, the odometry, setpoint and command the
    attitude loop saw, and per position tick the setpoint and the gains in use."""

    def __init__(self, loop: ClosedLoop):
        self.ticks: list[tuple[StateEstimate, object, list[float]]] = []
        self.position_ticks: list[tuple[object, tuple]] = []  # (setpoint, gains per axis)
        # Per position tick, what position_loop/fuzzy and position_loop/rbf carry (FPID / RFPID only).
        self.fuzzy: list[list[float]] = []
        self.rbf: list[list[float]] = []
        self.fuzzy_names: tuple[str, ...] = ()
        self.rbf_names = tuple(f"{a}.{k}" for a in AXES
                               for k in ("kp1", "ki1", "kd1", "rbf_jacobian", "identification_error", "resets"))
        position_update, attitude_update = loop.position_loop.update, loop.attitude_loop.update
        schedule = loop.position_loop.gain_schedule
        mode = getattr(schedule, "mode", "pid")

        def on_position(est, ref):
            sp = position_update(est, ref)
            self.position_ticks.append((sp, tuple(tuple(g) for g in loop.position_loop.gains_in_use)))
            if mode in ("fpid", "rfpid"):
                last = schedule.last
                if not self.fuzzy_names:
                    n_rules = len(last[0].rule_activations)
                    self.fuzzy_names = tuple(f"{a}.{k}" for a in AXES for k in
                                             ("kp0", "ki0", "kd0", *(f"rule_{r:02d}" for r in range(1, n_rules + 1))))
                self.fuzzy.append([float(v) for c in last for v in (*c.k0, *c.rule_activations)])
                if mode == "rfpid":
                    self.rbf.append([float(v) for c in last for v in
                                     (*c.k1, c.rbf_jacobian, c.identification_error, c.rbf_resets)])
            return sp

        def on_attitude(est, sp):
            cmd = attitude_update(est, sp)
            self.ticks.append((est, sp, list(cmd)))
            return cmd

        loop.position_loop.update = on_position
        loop.attitude_loop.update = on_attitude


def metadata(result: RunResult, status: str | None = None) -> dict[str, str]:
    """The launcher's ``rfpid`` metadata of a run (floats as repr, exact)."""
    s = result.setup
    lim = actuator_limits(s)
    md = {
        "case": s.case, "controller": s.controller, "seed": str(s.seed),
        "tick_ns": str(int(round(s.timing.tick_s * 1e9))),
        "rotor_speed_max_radps": repr(lim.rotor_speed_max_radps), "thrust_min_n": repr(lim.thrust_min_n),
        "thrust_max_n": repr(lim.thrust_max_n), "hover_rotor_speed_radps": repr(lim.hover_rotor_speed_radps),
        "status": result.status if status is None else status,
    }
    return md


def _topic(ns: str, name: str) -> str:
    return f"{ns}/{name}"


def write_recording(result: RunResult, path: str | Path, namespace: str = "", *, trace: TickTrace | None = None,
                    metadata_override: Mapping[str, str | None] | None = None,
                    skip_topics: Sequence[str] = (),
                    extra_joint_states: Mapping[str, tuple[Sequence[str], np.ndarray]] | None = None) -> Path:
    """Write ``result`` as a graph recording at ``path`` (must not exist); returns the path.

    ``namespace``: ``""`` or ``"/uav1"``. ``trace``: the run's :class:`TickTrace` for the exact
    messages (else rebuilt from the samples). ``metadata_override``: keys to change, None to drop.
    ``skip_topics``: relative topic names not to write. ``extra_joint_states``: relative topic →
    (names, values (P, n)) written on the position ticks (e.g. ``position_loop/fuzzy``)."""
    path = Path(path)
    ns = "" if namespace in ("", "/") else "/" + namespace.strip("/")
    s = result.setup
    tick_ns = int(round(s.timing.tick_s * 1e9))
    every = s.timing.ticks_per_position_update
    md = metadata(result)
    for k, v in (metadata_override or {}).items():
        if v is None:
            md.pop(k, None)
        else:
            md[k] = v
    samples = result.samples
    n = len(samples.t_s)
    if trace is not None:
        ticks = trace.ticks[:n]
        estimates = [t[0] for t in ticks]
        setpoints = [(t[1].quaternion_wxyz, t[1].thrust_n) for t in ticks]
        commands = [t[2] for t in ticks]
        gains = [g for _, g in trace.position_ticks]
        extra_joint_states = dict(extra_joint_states or {})
        if trace.fuzzy:
            extra_joint_states.setdefault("position_loop/fuzzy", (trace.fuzzy_names, np.array(trace.fuzzy)))
        if trace.rbf:
            extra_joint_states.setdefault("position_loop/rbf", (trace.rbf_names, np.array(trace.rbf)))
    else:
        estimates = [StateEstimate(float(samples.t_s[k]), tuple(samples.position_m[k]),
                                   euler_to_quaternion(*samples.euler_rad[k]), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
                     for k in range(n)]
        setpoints = [(euler_to_quaternion(*samples.euler_setpoint_rad[k]), float(samples.thrust_setpoint_n[k]))
                     for k in range(n)]
        commands = [list(samples.rotor_command_radps[k]) for k in range(n)]
        c = s.position
        gains = [tuple((c.position_kp[i], c.position_ki[i], c.position_kd[i]) for i in range(3))] * (n // every + 1)

    with Rosbag2McapWriter(path, metadata=md) as w:
        def add(name: str) -> bool:
            if name in skip_topics:
                return False
            t = TOPIC_BY_NAME[name]
            w.add_topic(_topic(ns, name), t.type, TRANSIENT_LOCAL_QOS_YAML if t.qos == "latched" else None)
            return True

        on = {name: add(name) for name in ("odom", "reference", "attitude_setpoint", "thrust_setpoint",
                                            "rotor_command", "position_loop/gains", "route")}
        for name in extra_joint_states or {}:
            on[name] = add(name)
        route = s.route
        if on["route"]:
            msg = PathMsg()
            msg.header.frame_id = "map"
            for p in route.path_points(max(2, int(route.duration_s / 0.05) + 1)):
                pose = PoseStamped()
                pose.header.frame_id = "map"
                pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(c) for c in p)
                pose.pose.orientation.w = 1.0
                msg.poses.append(pose)
            w.write(_topic(ns, "route"), serialize_message(msg), 0)
        obstacle_map = getattr(route, "obstacle_map", None)
        if obstacle_map is not None and add("obstacles"):
            arr = MarkerArray()
            for i, box in enumerate(obstacle_map.boxes):
                m = Marker()
                m.header.frame_id = "map"
                m.ns, m.id, m.type, m.action, m.text = "obstacles", i, Marker.CUBE, Marker.ADD, box.name
                centre, size = (box.min_m + box.max_m) / 2.0, box.max_m - box.min_m
                m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(c) for c in centre)
                m.pose.orientation.w = 1.0
                m.scale.x, m.scale.y, m.scale.z = (float(c) for c in size)
                m.color.r = m.color.g = m.color.b = 0.5
                m.color.a = 0.6
                arr.markers.append(m)
            w.write(_topic(ns, "obstacles"), serialize_message(arr), 0)

        for k in range(n):
            t_ns = k * tick_ns
            if on["odom"]:
                msg = Odometry()
                fill_odometry(msg, t_ns, estimates[k])
                w.write(_topic(ns, "odom"), serialize_message(msg), t_ns)
            if on["reference"]:
                r = route.sample(k * s.timing.tick_s)
                msg = MultiDOFJointTrajectory()
                fill_reference(msg, t_ns, ReferencePoint(tuple(r.position_m), tuple(r.velocity_mps),
                                                         tuple(r.acceleration_mps2), r.yaw_rad, r.yaw_rate_radps),
                               MultiDOFJointTrajectoryPoint, Transform, Twist)
                w.write(_topic(ns, "reference"), serialize_message(msg), t_ns)
            if k % every == 0:
                j = k // every
                q, thrust = setpoints[k]
                if on["attitude_setpoint"]:
                    msg = QuaternionStamped()
                    set_stamp(msg.header.stamp, t_ns)
                    msg.header.frame_id = "map"
                    msg.quaternion.w, msg.quaternion.x, msg.quaternion.y, msg.quaternion.z = (float(c) for c in q)
                    w.write(_topic(ns, "attitude_setpoint"), serialize_message(msg), t_ns)
                if on["thrust_setpoint"]:
                    msg = Vector3Stamped()
                    set_stamp(msg.header.stamp, t_ns)
                    msg.header.frame_id = "base_link"
                    msg.vector.z = float(thrust)
                    w.write(_topic(ns, "thrust_setpoint"), serialize_message(msg), t_ns)
                if on["position_loop/gains"] and j < len(gains):
                    msg = JointState()
                    fill_joint_state(msg, t_ns, GAIN_NAMES, position=[v for axis in gains[j] for v in axis])
                    w.write(_topic(ns, "position_loop/gains"), serialize_message(msg), t_ns)
                for name, (names, values) in (extra_joint_states or {}).items():
                    if on[name] and j < len(values):
                        msg = JointState()
                        fill_joint_state(msg, t_ns, names, position=values[j])
                        w.write(_topic(ns, name), serialize_message(msg), t_ns)
            if on["rotor_command"]:
                msg = JointState()
                fill_joint_state(msg, t_ns, ROTOR_NAMES, velocity=commands[k])
                w.write(_topic(ns, "rotor_command"), serialize_message(msg), t_ns)
    return path


def record_flight(setup: RunSetup, path: str | Path, namespace: str = "", **kwargs) -> RunResult:
    """Fly ``setup`` headless and write its recording (exact messages) to ``path``."""
    loop = ClosedLoop(setup)
    trace = TickTrace(loop)
    result = loop.run()
    write_recording(result, path, namespace, trace=trace, **kwargs)
    return result
