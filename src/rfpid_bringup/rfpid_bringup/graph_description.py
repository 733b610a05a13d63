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
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rfpid_common.code_version import code_version
from rfpid_common.config_files import ParameterSet
from rfpid_common.ros_interface import tick_ns
from rfpid_experiments.headless_run import RunSetup, actuator_limits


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
}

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


#: The full name of the launcher's own node (its flight monitors); ``rfpid launch`` starts no
#: plant before it subscribes.
MONITOR_NODE = "/rfpid_launch"
RECORDER_NODE = "/recorder"


def run_overrides(setup: RunSetup, real_time: bool, vehicle: int, namespace: str, recorder: bool,
                  monitor: str | None, profile: bool = False) -> dict[str, dict]:
    """The parameters this run sets on top of config/*.yaml, per vehicle node. The plant starts
    once the vehicle's own trajectory, position-loop and attitude-loop nodes, the ``monitor``
    (the launcher's node; ``None`` under ``ros2 launch``) and the recorder subscribe to odometry,
    by name; the recorder to its other per-tick topics too, and the monitor to the true state
    when the scenario's sensor model makes odometry differ from it. ``profile``: the nodes time
    their phases (:mod:`rfpid_common.tick_profile`)."""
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
                  "start_after_observers": RECORDER_NODE if recorder else "",
                  "start_after_truth_nodes": ",".join(truth)},
    }


def graph_nodes(setup: RunSetup, *, real_time: bool = False, vehicles: int = 1,
                record: Path | None = None, monitor: str | None = MONITOR_NODE,
                profile: bool = False) -> list[GraphNode]:
    """Every node of the flight ``setup`` describes, in start order (the recorder, when
    ``record`` names an MCAP file, before the plants). ``monitor``: the node that watches the
    flight (the plants wait for it), ``None`` when nobody does (``ros2 launch``)."""
    parameter_set = ParameterSet(setup.config_dir, overrides=setup.layers)
    nodes: list[GraphNode] = []
    plants: list[GraphNode] = []
    for i, ns in enumerate(namespaces(vehicles)):
        for name, overrides in run_overrides(setup, real_time, i, ns, record is not None, monitor, profile).items():
            node = GraphNode(name, ns, {**parameter_set.node(name), **overrides})
            (plants if node.starts_last else nodes).append(node)
    if record is not None:
        nodes.append(GraphNode(RECORDER_NODE.lstrip("/"), "", {
            "output": str(Path(record).resolve()), "use_sim_time": True,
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
        "config_dir": str(Path(setup.config_dir).resolve()), "config_yaml": config,
        "code_version": code_version(), "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
