"""launch/rfpid.launch.py starts what `rfpid launch` starts: same nodes, executables and parameters files.

The ``launch`` and ``launch_ros`` packages are not on this machine's package index, so the
launch file's own code runs here against small stand-ins for those two libraries that only
record what the file asks of them (``DeclareLaunchArgument``, ``OpaqueFunction``, ``Node``).
What it asks for is compared with a real ``rfpid launch`` of the same flight: the processes it
started (their log files) and the parameters files it wrote.
"""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest
import yaml
from repo_paths import REPO

from rfpid_bringup.graph_description import EXECUTABLES

LAUNCH_FILE = REPO / "src" / "rfpid_bringup" / "launch" / "rfpid.launch.py"


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def load_launch_file(monkeypatch):
    """The launch file as a module, with stand-ins for launch / launch.actions / launch_ros.actions."""
    launch = types.ModuleType("launch")
    launch.LaunchDescription = type("LaunchDescription", (_Recorded,), {})
    actions = types.ModuleType("launch.actions")
    actions.DeclareLaunchArgument = type("DeclareLaunchArgument", (_Recorded,), {})
    actions.OpaqueFunction = type("OpaqueFunction", (_Recorded,), {})
    launch_ros = types.ModuleType("launch_ros")
    ros_actions = types.ModuleType("launch_ros.actions")
    ros_actions.Node = type("Node", (_Recorded,), {})
    for name, module in {"launch": launch, "launch.actions": actions, "launch_ros": launch_ros,
                         "launch_ros.actions": ros_actions}.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("rfpid_launch_file", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def launch_file_nodes(monkeypatch, **arguments) -> tuple[set[str], list]:
    """(declared argument names, Node actions) of ``ros2 launch rfpid_bringup rfpid.launch.py`` + arguments."""
    module = load_launch_file(monkeypatch)
    (entities,) = module.generate_launch_description().args
    declared = {e.args[0]: e.kwargs["default_value"] for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    opaque = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    assert len(opaque) == 1
    context = types.SimpleNamespace(launch_configurations={**declared, **arguments})
    return set(declared), opaque[0].kwargs["function"](context)


def console_script_modules() -> dict[tuple[str, str], str]:
    """``{(package, executable): module}`` from every package's setup.py."""
    out = {}
    for setup in (REPO / "src").glob("*/setup.py"):
        text = setup.read_text()
        for exe, module in re.findall(r"'(\w+) = ([\w.]+):main'", text):
            out[setup.parent.name, exe] = module
    return out


def test_launch_file_declares_the_issue_arguments(monkeypatch):
    declared, _ = launch_file_nodes(monkeypatch)
    assert declared == {"case", "controller", "seed", "scenario", "duration", "real_time", "record",
                        "vehicles", "start_spacing", "start_columns", "foxglove", "foxglove_host"}


def test_launch_file_starts_the_foxglove_bridge_before_the_plants(monkeypatch):
    _, actions = launch_file_nodes(monkeypatch, foxglove="8766", foxglove_host="0.0.0.0")
    names = [a.kwargs["name"] for a in actions]
    assert names.index("foxglove_bridge") < names.index("plant")
    bridge = next(a.kwargs for a in actions if a.kwargs["name"] == "foxglove_bridge")
    assert (bridge["package"], bridge["executable"]) == ("rfpid_bringup", "rfpid_foxglove_bridge")
    (file,) = bridge["parameters"]
    params = yaml.safe_load(Path(file).read_text())["/foxglove_bridge"]["ros__parameters"]
    assert (params["host"], params["port"]) == ("0.0.0.0", 8766)
    plant = next(a.kwargs for a in actions if a.kwargs["name"] == "plant")
    (file,) = plant["parameters"]
    waits = yaml.safe_load(Path(file).read_text())["/plant"]["ros__parameters"]["start_after_observers"]
    assert "/foxglove_bridge" in waits.split(",")


def test_launch_file_places_several_vehicles_on_the_start_grid(monkeypatch):
    """vehicles:=3 start_spacing:=7: namespaces /uav1../uav3, plants' odom frames at (0, 0), (7, 0),
    (0, 7) in map (2 columns, ceil(sqrt 3)); start_columns:=3 puts them in one row."""
    def origins(**arguments):
        _, actions = launch_file_nodes(monkeypatch, vehicles="3", start_spacing="7", **arguments)
        plants = [a.kwargs for a in actions if a.kwargs["name"] == "plant"]
        out = {}
        for plant in plants:
            (file,) = plant["parameters"]
            out[plant["namespace"]] = yaml.safe_load(Path(file).read_text())[
                f"{plant['namespace']}/plant"]["ros__parameters"]["odom_origin_m"]
        return out, sorted({a.kwargs["namespace"] for a in actions} - {None})
    grid, spaces = origins()
    assert spaces == ["/uav1", "/uav2", "/uav3"]
    assert grid == {"/uav1": [0.0, 0.0, 0.0], "/uav2": [7.0, 0.0, 0.0], "/uav3": [0.0, 7.0, 0.0]}
    row, _ = origins(start_columns="3")
    assert row == {"/uav1": [0.0, 0.0, 0.0], "/uav2": [7.0, 0.0, 0.0], "/uav3": [14.0, 0.0, 0.0]}


@pytest.mark.slow
@pytest.mark.graph
def test_launch_file_nodes_equal_what_rfpid_launch_starts(monkeypatch, tmp_path, ros_env):
    record = tmp_path / "run.mcap"
    _, actions = launch_file_nodes(monkeypatch, case="urban", controller="rfpid", seed="3", duration="1.0",
                                   record=str(record), scenario="windy")
    launched = [a.kwargs for a in actions]
    # ros2 launch: package + executable must be a console script of that package, the same
    # entry point rfpid launch runs with `python -m`.
    scripts = console_script_modules()
    for node in launched:
        assert scripts[node["package"], node["executable"]] == EXECUTABLES[node["name"]].module
    # the real rfpid launch of the same flight (it records to the same path)
    logs = tmp_path / "logs"
    proc = subprocess.run([str(Path(sys.executable).with_name("rfpid")), "launch", "--processes", "--case", "urban",
                           "--controller", "rfpid", "--seed", "3", "--duration", "1.0", "--scenario", "windy",
                           "--record", str(record),
                           "--log-dir", str(logs), "--json"], env=ros_env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(proc.stdout)["status"] == "ok"
    started = sorted(p.stem for p in logs.glob("*.log") if not p.stem.startswith("python_"))  # not rcl's own logs
    assert sorted(n["name"] for n in launched) == started == ["attitude_loop", "plant", "position_loop",
                                                              "recorder", "trajectory"]

    def params(path: str | Path) -> dict:
        document = yaml.safe_load(Path(path).read_text())
        for body in document.values():
            metadata = body["ros__parameters"].get("metadata_json")
            if metadata is not None:  # the recording's metadata: equal but for its creation time
                body["ros__parameters"]["metadata_json"] = {k: v for k, v in json.loads(metadata).items()
                                                            if k != "created_utc"}
        return document

    for node in launched:
        assert node["namespace"] is None
        (file,) = node["parameters"]
        flown_by_launch = params(logs / f"{node['name']}.params.yaml")
        if node["name"] == "plant":  # rfpid launch's plant also waits for the launcher's monitor; ros2 launch has none
            gate = flown_by_launch["/plant"]["ros__parameters"]
            assert gate["start_after_nodes"] == "/trajectory,/position_loop,/attitude_loop,/rfpid_launch"
            gate["start_after_nodes"] = "/trajectory,/position_loop,/attitude_loop"
            assert gate["start_after_observers"] == "/recorder"
        assert params(file) == flown_by_launch, node["name"]
    (plant,) = [n for n in launched if n["name"] == "plant"]
    flown = params(plant["parameters"][0])["/plant"]["ros__parameters"]
    assert flown["wind"]["steady_mps"] == [5.0, 0.0, 0.0]      # the scenario reaches the plant node


def test_launch_file_is_installed_where_ros2_launch_looks():
    """pip (like colcon) installs it into share/rfpid_bringup/launch of the prefix."""
    installed = Path(sys.prefix) / "share" / "rfpid_bringup" / "launch" / "rfpid.launch.py"
    assert installed.read_text() == LAUNCH_FILE.read_text()


def test_launch_file_flies_a_controller_plugin_by_its_name(monkeypatch):
    """`ros2 launch rfpid_bringup rfpid.launch.py controller:=pd_ff`: the example plug-in's law reaches the
    position-loop node's parameters file (the attitude loop keeps the cascade; the node declares the
    plug-in's parameters with their defaults, test_controller_plugin_graph flies it)."""
    _, actions = launch_file_nodes(monkeypatch, case="figure8", controller="pd_ff", seed="0", duration="1.0")
    files = {a.kwargs["name"]: yaml.safe_load(Path(a.kwargs["parameters"][0]).read_text()) for a in actions}
    position = files["position_loop"]["/position_loop"]["ros__parameters"]
    attitude = files["attitude_loop"]["/attitude_loop"]["ros__parameters"]
    assert position["law"] == "pd_ff" and attitude.get("law", "cascade") == "cascade"
