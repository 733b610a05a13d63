"""The Foxglove bridge's own pieces, without DDS: topic names, named values, colours, the airframe
shape of a recording, docs/reference.md's channel table and the shipped layout. What a client receives
from a live graph and from a replay is in test_foxglove_graph.py."""

import json
import math

import pytest
from repo_paths import REPO

from rfpid_bringup.foxglove_bridge import (
    CHANNELS,
    FEEDS,
    AirframeShape,
    channel_topic,
    channels_markdown_table,
    named_values,
    rotor_rgba,
    split_topic,
)
from rfpid_bringup.foxglove_layout import foxglove_layout
from rfpid_common.ros_interface import TOPIC_BY_NAME


@pytest.mark.parametrize("topic, expected", [
    ("/odom", ("", "odom")),
    ("/uav2/odom", ("/uav2", "odom")),
    ("/uav2/ground_truth/odom", ("/uav2", "ground_truth/odom")),   # not ("/uav2/ground_truth", "odom")
    ("/ground_truth/odom", ("", "ground_truth/odom")),
    ("/uav11/position_loop/gains", ("/uav11", "position_loop/gains")),
    ("/plant/status", ("", "plant/status")),
    ("/clock", None), ("/rosout", None), ("/uav1/foxglove/gains", None), ("odom", None),
])
def test_a_topic_splits_into_vehicle_namespace_and_leaf(topic, expected):
    assert split_topic(topic) == expected


def test_channel_topics_sit_in_the_vehicle_namespace():
    assert channel_topic("", "gains") == "/foxglove/gains"
    assert channel_topic("/uav3", "transforms") == "/uav3/foxglove/transforms"


def test_named_values_nest_by_axis_and_turn_non_finite_into_null():
    names = ("x.kp", "x.ki", "y.kp", "z.rbf_jacobian", "speed")
    values = (1.5, 0.25, float("nan"), -3.0, float("inf"))
    assert named_values(names, values) == {"x": {"kp": 1.5, "ki": 0.25}, "y": {"kp": None},
                                           "z": {"rbf_jacobian": -3.0}, "speed": None}
    json.dumps(named_values(names, values), allow_nan=False)   # valid JSON: no NaN, no Infinity


def test_rotor_colours_run_blue_to_green_to_red_with_speed():
    def rgb(speed):
        return tuple(round(c, 6) for c in rotor_rgba(speed, 1000.0)[:3])

    assert rgb(0.0) == (0.1, 0.3, 1.0)
    assert rgb(500.0) == (0.1, 0.9, 0.2)
    assert rgb(1000.0) == (1.0, 0.15, 0.1)
    assert rgb(2000.0) == rgb(1000.0) and rgb(float("nan")) == rgb(1000.0)   # clipped at the bound
    assert rgb(-5.0) == rgb(0.0)
    assert rgb(250.0) == (0.1, 0.6, 0.6)                                        # halfway to green


def test_the_airframe_shape_comes_from_the_recorded_uav_yaml():
    config_yaml = ("# timing.yaml\n/**:\n  ros__parameters:\n    attitude_rate_hz: 250.0\n"
                   "# uav.yaml\n/**:\n  ros__parameters:\n    arm_length_m: 0.31\n    rotor_speed_max_radps: 900.0\n")
    assert AirframeShape.from_recording({"config_yaml": config_yaml}) == AirframeShape(0.31, 900.0)
    assert AirframeShape.from_recording({}) == AirframeShape()              # a foreign recording: the defaults
    assert AirframeShape.from_recording({"config_yaml": "# uav.yaml\n: [\n"}) == AirframeShape()


def test_every_scene_channel_is_fed_by_a_graph_topic():
    fed = {name for names in FEEDS.values() for name in names}
    assert fed == {c.name for c in CHANNELS}
    assert set(FEEDS) <= set(TOPIC_BY_NAME)


def test_readme_lists_the_bridge_channels():
    assert channels_markdown_table() in (REPO / "docs" / "reference.md").read_text()


def _paths(node) -> list[str]:
    """Every message path and topic a layout names."""
    out = []
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "value" and isinstance(value, str):
                out.append(value)
            elif key == "topics" and isinstance(value, dict):
                out += list(value)
            else:
                out += _paths(value)
    elif isinstance(node, list):
        for item in node:
            out += _paths(item)
    return out


def test_the_shipped_layout_is_the_generated_one_and_names_only_bridge_channels():
    shipped = json.loads((REPO / "docs" / "foxglove_layout.json").read_text())
    assert shipped == foxglove_layout("")
    names = {f"/foxglove/{c.name}" for c in CHANNELS}
    paths = _paths(shipped)
    assert paths and all(p.split(".")[0] in names for p in paths)
    three_d = shipped["content"]["items"][0]["content"]
    assert three_d["panelType"] == "ThreeDee" and three_d["config"]["followTf"] == "base_link"
    assert three_d["config"]["fixedFrame"] == "map"
    uav2 = foxglove_layout("/uav2")
    assert all(p.startswith("/uav2/foxglove/") for p in _paths(uav2))
    assert uav2["content"]["items"][0]["content"]["config"]["followTf"] == "uav2/base_link"


def test_json_channels_offer_their_fields_by_name():
    from rfpid_bringup.foxglove_bridge import JSON_SCHEMAS

    json_channels = {c.name for c in CHANNELS if c.schema == "JSON"}
    assert set(JSON_SCHEMAS) == json_channels
    assert set(JSON_SCHEMAS["gains"]["properties"]["x"]["properties"]) == {"kp", "ki", "kd"}
    assert set(JSON_SCHEMAS["tracking_error"]["properties"]) == {"x", "y", "z", "norm"}
    assert math.isfinite(len(JSON_SCHEMAS))


# ------------------------------------------------------------------ refusals, and the CLI's announcements
def _refused(capsys, *argv: str) -> str:
    """``rfpid argv``: exit 2 with one line on stderr (argparse's own usage line excepted)."""
    import signal

    from rfpid_bringup.cli import main

    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = main(list(argv))
    except SystemExit as exit_:   # argparse: usage + one error line
        code = exit_.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, (code, err)
    # The command's Ctrl-C handling is undone (a replay refused after installing it left it behind,
    # and later Ctrl-Cs in the process did nothing).
    assert {sig: signal.getsignal(sig) for sig in handlers} == handlers
    return err[-1]


@pytest.fixture
def busy_port():
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        yield sock.getsockname()[1]


LAUNCH = ("launch", "--case", "figure8", "--controller", "pid", "--duration", "0.5", "--no-record")


@pytest.mark.process
def test_a_port_in_use_is_refused_in_one_line_before_anything_starts(capsys, tmp_path, busy_port):
    err = _refused(capsys, *LAUNCH, "--log-dir", str(tmp_path / "logs"), "--foxglove", str(busy_port))
    assert err.startswith(f"rfpid launch: error: foxglove: cannot listen on 127.0.0.1:{busy_port} (")
    assert "choose another port, or 0 for any free one" in err
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize("argv, says", [
    (("--foxglove", "70000"), "must be a TCP port in 0-65535"),
    (("--foxglove", "eighty"), "not a port number: 'eighty'"),
    (("--foxglove", "0", "--foxglove-host", "no such host.invalid"), "foxglove-host: 'no such host.invalid' is not"),
])
def test_bad_foxglove_arguments_of_launch_are_refused_in_one_line(capsys, tmp_path, argv, says):
    assert says in _refused(capsys, *LAUNCH, "--log-dir", str(tmp_path / "logs"), *argv)
    assert not (tmp_path / "logs").exists()


@pytest.mark.process
def test_bad_foxglove_arguments_of_replay_are_refused_in_one_line(capsys, tmp_path, busy_port):
    from recorded_flight import record_flight

    from rfpid_experiments.flight_setup import load_run_setup

    bag = tmp_path / "run.mcap"
    record_flight(load_run_setup(REPO / "config", "figure8", "pid", 0, 0.2), bag)
    assert "--foxglove-wait: must be a number of seconds >= 0" in _refused(
        capsys, "replay", str(bag), "--foxglove", "0", "--foxglove-wait", "-1")
    err = _refused(capsys, "replay", str(bag), "--foxglove", str(busy_port), "--quiet")
    assert err.startswith(f"rfpid replay: error: foxglove: cannot listen on 127.0.0.1:{busy_port} (")


@pytest.mark.graph
def test_rfpid_launch_prints_the_domain_and_the_foxglove_address_before_the_flight(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "rfpid_bringup.cli", *LAUNCH, "--log-dir", str(tmp_path / "logs"),
                           "--foxglove", "0"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert lines[0].startswith("rfpid launch: graph: ROS_DOMAIN_ID=") and "(localhost only)" in lines[0]
    domain = lines[0].split("=")[1].split()[0]
    assert lines[1].startswith("rfpid launch: foxglove: ws://127.0.0.1:")
    assert lines[-1].startswith(f"graph: domain {domain}, ")   # the end line names the same domain
