"""The node graph of one flight: which nodes, from which package, with which parameters.

One description serves both ways of bringing the graph up:

- ``rfpid launch`` (:mod:`rfpid_bringup.launcher`) starts each :class:`GraphNode` as
  ``python -m <module>`` with its parameters file, here and without ``ros2``;
- ``launch/rfpid.launch.py`` hands the same nodes to ``ros2 launch`` on a full ROS 2
  install (``launch_ros.actions.Node(package, executable, name, namespace,
  parameters=[params file])``).

A node's parameters file holds the configuration files as that node reads them (the
``/**`` sections, then its own, in :data:`~rfpid_common.config_files.PARAMETER_FILES`
order) plus the run's overrides (case, controller, seed, duration, mode), keyed by the
node's full name: a ``-p`` override or a second file would lose to a node-specific entry
of ``config/*.yaml`` (rcl applies ``-p`` under ``/**``), and a short name would not
match inside a namespace.

Several vehicles (REP-105 multi-robot): each flies in its own odom frame (``uavN/odom``, the
frames :func:`rfpid_common.ros_interface.vehicle_frames` gives its nodes) from that frame's
origin, exactly as one vehicle flies alone; :func:`start_grid` places the odom frames in ``map``
(the plant's ``odom_origin_m``, published on ``odom_origin``), so that the vehicles start apart.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rfpid_common.code_version import code_version
from rfpid_common.config_files import ConfigFileError, ParameterSet
from rfpid_common.ros_interface import ODOM_ORIGIN_BOUND_M, tick_ns
from rfpid_experiments.flight_setup import RunSetup, actuator_limits, tracking_from_s


@dataclass(frozen=True)
class NodeExecutable:
    package: str
    executable: str   # console script: ``ros2 run <package> <executable>``
    module: str       # the same entry point, ``python -m <module>``
    node_class: str   # the rclpy Node subclass of ``module`` (``rfpid launch --composed`` builds it)


EXECUTABLES: dict[str, NodeExecutable] = {  # node name → where it lives
    "trajectory": NodeExecutable("rfpid_trajectory", "rfpid_trajectory", "rfpid_trajectory.trajectory_node",
                                 "TrajectoryNode"),
    "position_loop": NodeExecutable("rfpid_control", "rfpid_position_loop", "rfpid_control.position_loop_node",
                                    "PositionLoopNode"),
    "attitude_loop": NodeExecutable("rfpid_control", "rfpid_attitude_loop", "rfpid_control.attitude_loop_node",
                                    "AttitudeLoopNode"),
    "plant": NodeExecutable("rfpid_sim", "rfpid_plant", "rfpid_sim.plant_node", "PlantNode"),
    "recorder": NodeExecutable("rfpid_recording", "rfpid_recorder", "rfpid_recording.recorder_node", "Recorder"),
    "foxglove_bridge": NodeExecutable("rfpid_bringup", "rfpid_foxglove_bridge", "rfpid_bringup.foxglove_bridge_node",
                                      "FoxgloveBridgeNode"),
}
#: Nodes that run in a process of their own even in ``rfpid launch --composed`` (their work is
#: not the lockstep's: the recorder writes the file, the bridge serves the Foxglove clients).
OWN_PROCESS = ("recorder", "foxglove_bridge")

VEHICLE_NODES = ("trajectory", "position_loop", "attitude_loop", "plant")  # per vehicle, in start order


@dataclass(frozen=True)
class GraphNode:
    """One node of the graph and everything needed to start it."""

    name: str
    namespace: str                  # "" (one vehicle) or "/uavN"
    parameters: dict[str, Any]      # flattened keys ("rbf.eta_p"), as the node reads them

    @property
    def executable(self) -> NodeExecutable:
        return EXECUTABLES[self.name]

    @property
    def full_name(self) -> str:
        return f"{self.namespace}/{self.name}"

    @property
    def process_name(self) -> str:
        """Name of its process and log file: ``plant``, ``uav2.plant``."""
        return f"{self.namespace.strip('/')}.{self.name}" if self.namespace else self.name

    @property
    def starts_last(self) -> bool:
        """The plants start once the rest of the graph is up (they own sim time)."""
        return self.name == "plant"

    def params_document(self) -> dict:
        """The ROS 2 parameters file of this node: nested ``ros__parameters`` under its full name."""
        nested: dict = {}
        for key, value in self.parameters.items():
            *parents, leaf = key.split(".")
            level = nested
            for part in parents:
                level = level.setdefault(part, {})
            level[leaf] = list(value) if isinstance(value, tuple) else value
        return {self.full_name: {"ros__parameters": nested}}

    def write_params_file(self, folder: Path) -> Path:
        path = Path(folder) / f"{self.process_name}.params.yaml"
        path.write_text(yaml.safe_dump(self.params_document(), sort_keys=False))
        return path


def namespaces(vehicles: int) -> list[str]:
    return [""] if vehicles == 1 else [f"/uav{i + 1}" for i in range(vehicles)]


#: Distance between neighbouring vehicles on the start grid [m] (``rfpid launch --start-spacing``).
DEFAULT_START_SPACING_M = 5.0
#: The largest start-grid spacing accepted [m].
MAX_START_SPACING_M = 1000.0


def start_grid(vehicles: int, spacing_m: float, columns: int | None = None) -> list[tuple[float, float, float]]:
    """Where each vehicle's odom frame sits in ``map`` [m]: a row-major grid on the ground.

    Vehicle i (0-based) is at ``(col · spacing_m, row · spacing_m, 0)`` with ``col = i mod
    columns``, ``row = i div columns``; vehicle 1 at the origin. ``columns`` defaults to
    ⌈√vehicles⌉ (a square-ish grid). Refused, as a one-line :class:`ConfigFileError` naming the
    ``rfpid launch`` argument: a spacing that is not a finite number in [0, 1000] m, ``columns``
    that is not an integer in [1, vehicles], and a grid reaching beyond the plant's
    ``odom_origin_m`` bound (:data:`~rfpid_common.ros_interface.ODOM_ORIGIN_BOUND_M` per axis)."""
    number = isinstance(spacing_m, (int, float)) and not isinstance(spacing_m, bool)
    if not (number and math.isfinite(spacing_m) and 0.0 <= spacing_m <= MAX_START_SPACING_M):
        got = repr(float(spacing_m)) if number else repr(spacing_m)
        raise ConfigFileError(f"start-spacing: must be a finite number of metres in [0, {MAX_START_SPACING_M:g}] "
                              f"(got {got})")
    if not isinstance(vehicles, int) or isinstance(vehicles, bool) or vehicles < 1:
        raise ConfigFileError(f"vehicles: must be an integer of at least 1 (got {vehicles!r})")
    if columns is None:
        columns = math.isqrt(vehicles)
        columns += columns * columns < vehicles
    elif not isinstance(columns, int) or isinstance(columns, bool) or not 1 <= columns <= vehicles:
        raise ConfigFileError(f"start-columns: must be an integer in [1, {vehicles}], at most the number of vehicles "
                              f"(got {columns!r})")
    rows = -(-vehicles // columns)
    reach_m = (max(columns, rows) - 1) * float(spacing_m)
    if reach_m > ODOM_ORIGIN_BOUND_M:
        raise ConfigFileError(f"start-spacing: {vehicles} vehicles {spacing_m:g} m apart, {columns} to a row, reach "
                              f"{reach_m:g} m from the origin, beyond the plant's bound of {ODOM_ORIGIN_BOUND_M:g} m "
                              f"(odom_origin_m)")
    return [(float(i % columns) * spacing_m, float(i // columns) * spacing_m, 0.0) for i in range(vehicles)]


#: The full name of the launcher's own node (its flight monitors); ``rfpid launch`` starts no
#: plant before it subscribes.
MONITOR_NODE = "/rfpid_launch"
RECORDER_NODE = "/recorder"
#: How often a launch's recorder publishes its counts [s] (its own default is 0.5 s): the launcher
#: stops it once a few of them carry the same count.
RECORDER_STATS_INTERVAL_S = 0.1
BRIDGE_NODE = "/foxglove_bridge"


def run_overrides(setup: RunSetup, real_time: bool, vehicle: int, namespace: str, observers: list[str],
                  monitor: str | None, profile: bool = False,
                  odom_origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> dict[str, dict]:
    """The parameters this run sets on top of config/*.yaml, per vehicle node. The plant starts
    once the vehicle's own trajectory, position-loop and attitude-loop nodes, the ``monitor``
    (the launcher's node; ``None`` under ``ros2 launch``) and the ``observers`` (the recorder, the
    Foxglove bridge: full names) subscribe to odometry, by name; the observers to its other
    per-tick topics too, and the monitor to the true state when the scenario's sensor model makes
    odometry differ from it. ``profile``: the nodes time
    their phases (:mod:`rfpid_common.tick_profile`). ``odom_origin_m``: the vehicle's place on the
    start grid (:func:`start_grid`), the plant's ``odom_origin_m`` [m]."""
    config_dir = str(Path(setup.config_dir).resolve())
    seed, init_seed = setup.seed + vehicle, setup.init_seed + vehicle
    own = [f"{namespace}/{name}" for name in ("trajectory", "position_loop", "attitude_loop")]
    truth = [monitor] if monitor and not setup.disturbances.sensor.is_ideal else []
    return {
        "trajectory": {"case": setup.case, "config_dir": config_dir, "real_time": real_time, "use_sim_time": True,
                       "profile": profile},
        "position_loop": {"controller": setup.mode, "seed": init_seed, "config_dir": config_dir,
                          "real_time": real_time, "use_sim_time": True, "profile": profile},
        "attitude_loop": {"real_time": real_time, "use_sim_time": True, "profile": profile},
        "plant": {"seed": seed, "duration_s": setup.duration_s, "real_time": real_time, "profile": profile,
                  "publish_clock": vehicle == 0, "use_sim_time": False,
                  "start_after_nodes": ",".join(own + ([monitor] if monitor else [])),
                  "start_after_observers": ",".join(observers),
                  "start_after_truth_nodes": ",".join(truth),
                  "odom_origin_m": tuple(float(c) for c in odom_origin_m)},
    }


def graph_nodes(setup: RunSetup, *, real_time: bool = False, vehicles: int = 1,
                record: Path | None = None, monitor: str | None = MONITOR_NODE,
                profile: bool = False, start_spacing_m: float = DEFAULT_START_SPACING_M,
                start_columns: int | None = None, foxglove: tuple[str, int] | None = None) -> list[GraphNode]:
    """Every node of the flight ``setup`` describes, in start order (the recorder, when
    ``record`` names an MCAP file, before the plants). ``monitor``: the node that watches the
    flight (the plants wait for it), ``None`` when nobody does (``ros2 launch``).
    ``start_spacing_m`` [m], ``start_columns``: the start grid (:func:`start_grid`) that places
    each vehicle's odom frame in ``map`` (one vehicle: at the origin). ``foxglove`` (host, port):
    a Foxglove bridge (:mod:`rfpid_bringup.foxglove_bridge_node`) joins the graph before the
    plants, which wait for it as for the recorder."""
    grid = start_grid(vehicles, start_spacing_m, start_columns)
    observers = [RECORDER_NODE] * (record is not None) + [BRIDGE_NODE] * (foxglove is not None)
    parameter_set = ParameterSet(setup.config_dir, overrides=setup.layers)
    nodes: list[GraphNode] = []
    plants: list[GraphNode] = []
    for i, ns in enumerate(namespaces(vehicles)):
        for name, overrides in run_overrides(setup, real_time, i, ns, observers, monitor, profile, grid[i]).items():
            node = GraphNode(name, ns, {**parameter_set.node(name), **overrides})
            (plants if node.starts_last else nodes).append(node)
    if foxglove is not None:
        host, port = foxglove
        nodes.append(GraphNode(BRIDGE_NODE.lstrip("/"), "", {**parameter_set.node(BRIDGE_NODE.lstrip("/")),
                                                              "host": host, "port": port, "use_sim_time": False}))
    if record is not None:
        nodes.append(GraphNode(RECORDER_NODE.lstrip("/"), "", {
            "output": str(Path(record).resolve()), "use_sim_time": True, "stats_interval_s": RECORDER_STATS_INTERVAL_S,
            "metadata_json": json.dumps(recording_metadata(setup, real_time, vehicles))}))
    return nodes + plants


def recording_metadata(setup: RunSetup, real_time: bool, vehicles: int) -> dict[str, str]:
    """The ``rfpid`` metadata record of a launched run: what ``rfpid analyze`` needs, the
    configuration as the nodes read it, and the code version."""
    limits = actuator_limits(setup)
    files = sorted(Path(setup.config_dir).glob("*.yaml")) + ([setup.tuned.path] if setup.tuned else []) \
        + ([setup.scenario.path] if setup.scenario and setup.scenario.path else [])
    config = "\n".join(f"# {path.name}\n{path.read_text()}" for path in files)
    return {
        "case": setup.case, "controller": setup.controller, "mode": setup.mode, "seed": str(setup.seed),
        "scenario": setup.scenario.name if setup.scenario else "nominal",
        "scenario_json": json.dumps(setup.scenario.metadata() if setup.scenario else {"name": "nominal"}),
        "init_seed": str(setup.init_seed), "tuned": str(setup.tuned.path) if setup.tuned else "untuned",
        "duration_s": repr(setup.duration_s), "timing": "real_time" if real_time else "lockstep",
        "vehicles": str(vehicles), "tick_ns": str(tick_ns(setup.timing.attitude_rate_hz)),
        "rotor_speed_max_radps": repr(limits.rotor_speed_max_radps), "thrust_min_n": repr(limits.thrust_min_n),
        "thrust_max_n": repr(limits.thrust_max_n), "hover_rotor_speed_radps": repr(limits.hover_rotor_speed_radps),
        "envelope.max_tracking_error_m": repr(setup.tracking.max_tracking_error_m),
        "envelope.lost_track_after_s": repr(setup.tracking.lost_track_after_s),
        "tracking_from_s": repr(tracking_from_s(setup.route)),
        "config_dir": str(Path(setup.config_dir).resolve()), "config_yaml": config,
        "code_version": code_version(), "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
