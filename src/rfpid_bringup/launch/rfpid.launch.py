"""ROS 2 launch file of the RFPID node graph, for a full ROS 2 Jazzy install.

    ros2 launch rfpid_bringup rfpid.launch.py case:=figure8 controller:=rfpid seed:=0 \\
        [scenario:=windy] [duration:=S] [real_time:=true] [record:=/path/run.mcap] \\
        [vehicles:=N] [start_spacing:=M] [start_columns:=C] [foxglove:=PORT] [foxglove_host:=HOST]

It starts what ``rfpid launch`` starts (plant, trajectory, position loop, attitude loop
and, with ``record``, the recorder; with ``foxglove``, the Foxglove bridge), from the same description
(:func:`rfpid_bringup.graph_description.graph_nodes`) with the same parameters files,
validated the same way (its plant waits for the graph's own nodes by name, but for no
monitor). Unlike ``rfpid launch`` it keeps the domain and discovery range
of the calling shell, does not monitor the flight or compute its metrics (analyse the
recording with ``rfpid analyze``), and leaves the nodes running after the plant reports
the end of the flight (Ctrl-C ends them).

Written for machines with the ``launch`` and ``launch_ros`` packages; the wheels this
project installs into a venv do not include them, so it was not run there (its node list
is tested against ``rfpid launch``'s).
"""

import tempfile
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

from rfpid_bringup.graph_description import DEFAULT_START_SPACING_M, graph_nodes
from rfpid_common.config_files import default_config_dir
from rfpid_experiments.flight_setup import load_run_setup

ARGUMENTS = {  # name: (default, description)
    "case": ("figure8", "reference route: figure8, saddle, urban or a training route train_*"),
    "controller": ("pid", "controller variant of config/variants.yaml (pid, fpid, rfpid, rfpid_ff, ...)"),
    "seed": ("0", "seed of the disturbance (air drag, turbulence, odometry noise) and of the controller initialisation "
                  "(RBF centres)"),
    "scenario": ("nominal", "disturbances of config/scenarios/<scenario>.yaml: nominal, windy, gusty, heavy, "
                            "motor_fault, noisy"),
    "duration": ("", "flight time in sim seconds (empty: the route's own length)"),
    "real_time": ("false", "pace the plant to the wall clock instead of lockstep"),
    "record": ("", "MCAP file to record every topic into (empty: no recording)"),
    "vehicles": ("1", "number of vehicles, under namespaces /uav1 ... /uavN when more than one "
                      "(vehicle i flies seed + i)"),
    "start_spacing": (str(DEFAULT_START_SPACING_M), "metres between neighbouring vehicles on the start grid in map "
                                                    "(each vehicle flies in its own odom frame uavN/odom)"),
    "start_columns": ("", "vehicles per row of the start grid (empty: the square root of vehicles, rounded up)"),
    "foxglove": ("", "TCP port of a Foxglove WebSocket bridge (rfpid_foxglove_bridge; empty: none, 0: any free port)"),
    "foxglove_host": ("127.0.0.1", "address the Foxglove bridge binds to (0.0.0.0: reachable from other machines)"),
}


def launch_nodes(values: dict, params_dir: Path) -> list[dict]:
    """The keyword arguments of one ``launch_ros.actions.Node`` per graph node, from the
    launch arguments' string values; the parameters files are written into ``params_dir``."""
    duration = float(values["duration"]) if values["duration"] else None
    setup = load_run_setup(default_config_dir(), values["case"], values["controller"], int(values["seed"]), duration,
                           scenario=values["scenario"])
    record = Path(values["record"]) if values["record"] else None
    real_time = values["real_time"].lower() in ("true", "1", "yes")
    columns = int(values["start_columns"]) if values["start_columns"] else None
    foxglove = (values["foxglove_host"], int(values["foxglove"])) if values["foxglove"] else None
    nodes = graph_nodes(setup, real_time=real_time, vehicles=int(values["vehicles"]), record=record, monitor=None,
                        start_spacing_m=float(values["start_spacing"]), start_columns=columns, foxglove=foxglove)
    return [dict(package=node.executable.package, executable=node.executable.executable, name=node.name,
                 namespace=node.namespace or None, parameters=[str(node.write_params_file(params_dir))],
                 output="screen")
            for node in nodes]


def _nodes(context, *args, **kwargs):
    values = {name: context.launch_configurations[name] for name in ARGUMENTS}
    return [Node(**kwargs) for kwargs in launch_nodes(values, Path(tempfile.mkdtemp(prefix="rfpid_params_")))]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGUMENTS.items()]
        + [OpaqueFunction(function=_nodes)])
