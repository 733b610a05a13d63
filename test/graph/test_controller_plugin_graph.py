"""Controller plug-ins through the node graph: the example plug-in (examples/rfpid_example_controller)
flies the launched graph as `rfpid run` flies it, its telemetry recorded; a plug-in that breaks
in flight fails the flight with its line and the recording keeps the ticks before; a node started
alone refuses a law that is not installed in one line."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from fake_plugins import installed_in
from rfpid_example_controller.pd_ff import PdFfLaw
from ros_graph import CONFIG_DIR
from rosbags.highlevel import AnyReader

from rfpid_bringup.launcher import LaunchError, launch_flight
from rfpid_bringup.ros_environment import isolated_ros_env
from rfpid_common.state_estimate import StateEstimate
from rfpid_control.controller_plugins import LawContext
from rfpid_experiments.flight_metrics import METRIC_KEYS
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import run_flight
from rfpid_experiments.run_analysis import load_flight

pytestmark = pytest.mark.graph


class _Ref:
    def __init__(self, msg):
        point = msg.points[0]
        t, v, a = point.transforms[0].translation, point.velocities[0].linear, point.accelerations[0].linear
        q = point.transforms[0].rotation
        self.position_m, self.velocity_mps = np.array([t.x, t.y, t.z]), np.array([v.x, v.y, v.z])
        self.acceleration_mps2 = np.array([a.x, a.y, a.z])
        self.yaw_rad = float(np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))


@pytest.mark.parametrize("composed", [False, True], ids=["processes", "composed"])
def test_the_example_plugin_flies_the_graph_as_headless_and_its_telemetry_is_recorded(tmp_path, composed):
    path = tmp_path / "run.mcap"
    launched = launch_flight(CONFIG_DIR, "figure8", "pd_ff", seed=1, duration_s=2.0, record=path, progress=False,
                             log_dir=tmp_path / "logs", composed=composed)
    graph = launched.summaries()[0]
    headless = run_flight(CONFIG_DIR, "figure8", "pd_ff", seed=1, duration_s=2.0).summary()
    assert graph["status"] == headless["status"] == "ok"
    assert {k: graph[k] for k in METRIC_KEYS} == {k: headless[k] for k in METRIC_KEYS}   # bit for bit
    # rosbags (an independent reader) sees the telemetry; fed the recorded odometry and reference of
    # each position tick, a fresh PdFfLaw gives the recorded setpoints and telemetry exactly.
    by_topic: dict[str, dict[int, object]] = {}
    with AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            if conn.topic in ("/odom", "/reference", "/attitude_setpoint", "/position_loop/telemetry"):
                msg = reader.deserialize(raw, conn.msgtype)
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                by_topic.setdefault(conn.topic, {})[stamp] = msg
    telemetry = by_topic["/position_loop/telemetry"]
    assert len(telemetry) == len(by_topic["/attitude_setpoint"]) == 101      # 2 s at 50 Hz, ticks 0 ... 100
    assert list(next(iter(telemetry.values())).name) == ["a_cmd.x", "a_cmd.y", "a_cmd.z"]
    setup = load_run_setup(CONFIG_DIR, "figure8", "pd_ff", seed=1, duration_s=2.0)
    law = PdFfLaw(LawContext("pd_ff", "position", setup.position_values, setup.position, setup.airframe, 0.02))
    for stamp in sorted(telemetry):
        odom = by_topic["/odom"][stamp]
        pose, twist = odom.pose.pose, odom.twist.twist
        est = StateEstimate(stamp / 1e9, (pose.position.x, pose.position.y, pose.position.z),
                            (pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z),
                            (twist.linear.x, twist.linear.y, twist.linear.z),
                            (twist.angular.x, twist.angular.y, twist.angular.z))
        sp = law.update(est, _Ref(by_topic["/reference"][stamp]))
        q = by_topic["/attitude_setpoint"][stamp].quaternion
        assert (q.w, q.x, q.y, q.z) == sp.quaternion_wxyz
        assert list(telemetry[stamp].position) == law.telemetry()
    assert load_flight(path).telemetry["position"].names == ("a_cmd.x", "a_cmd.y", "a_cmd.z")


@pytest.mark.parametrize("composed", [False, True], ids=["processes", "composed"])
def test_a_plugin_that_breaks_in_flight_fails_the_graph_flight_with_its_line_and_the_recording_is_kept(
        tmp_path, monkeypatch, composed):
    folder = tmp_path / "site"
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (str(folder), os.environ.get("PYTHONPATH")) if p))
    path = tmp_path / "run.mcap"
    with installed_in(folder):
        with pytest.raises(LaunchError) as err:
            launch_flight(CONFIG_DIR, "figure8", "raises_late", seed=0, duration_s=1.0, record=path, progress=False,
                          log_dir=tmp_path / "logs", composed=composed)
    assert "node 'position_loop'" in str(err.value)
    assert "plug-in raises_late: position law: update raised RuntimeError: boom" in str(err.value)
    assert "\n" not in str(err.value)
    with AnyReader([path]) as reader:   # what was recorded before the law broke at t = 0.5 s is there
        stamps = [t for conn, t, _ in reader.messages() if conn.topic == "/attitude_setpoint"]
    assert len(stamps) == 25   # position ticks 0 ... 24 (t < 0.5 s)


def test_a_node_alone_refuses_a_law_that_is_not_installed_in_one_line():
    proc = subprocess.run([sys.executable, "-m", "rfpid_control.position_loop_node", "--ros-args", "-p", "law:=lqr"],
                          env=isolated_ros_env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "law: plug-in lqr: not installed (installed: cascade, " in proc.stderr


@pytest.mark.slow
def test_a_replayed_plugin_flight_serves_its_telemetry_on_the_foxglove_channel(tmp_path):
    """Recorded, then `rfpid replay --foxglove`: the telemetry channel carries each recorded
    position_loop/telemetry message, its names nested ({"a_cmd": {"x": …}})."""
    import re
    import time

    from foxglove_client import FoxgloveClient, decode_json

    record = tmp_path / "run.mcap"
    launch_flight(CONFIG_DIR, "figure8", "pd_ff", seed=0, duration_s=1.0, record=record, progress=False,
                  log_dir=tmp_path / "logs", composed=True)
    with AnyReader([record]) as reader:
        recorded = {t: dict(zip(m.name, m.position)) for conn, t, raw in reader.messages()
                    if conn.topic == "/position_loop/telemetry"
                    for m in [reader.deserialize(raw, conn.msgtype)]}
    proc = subprocess.Popen([sys.executable, "-m", "rfpid_bringup.cli", "replay", str(record), "--foxglove", "0",
                             "--rate", "1", "--quiet"], stderr=subprocess.PIPE, text=True, env=isolated_ros_env())
    try:
        line, deadline = "", time.monotonic() + 60
        while "ws://" not in line and time.monotonic() < deadline:
            line = proc.stderr.readline()
            assert line or proc.poll() is None, "replay ended before serving"
        client = FoxgloveClient(re.search(r"ws://[\d.]+:\d+", line).group(0), max_queue=None)
        client.wait_for_channels(["/foxglove/telemetry"])
        assert client.channels["/foxglove/telemetry"]["schemaName"] == "rfpid.telemetry"
        client.subscribe(list(client.channels))
        client.collect(timeout_s=120.0)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    served = client.messages["/foxglove/telemetry"]
    assert len(served) == len(recorded) == 51
    for message in served:   # the recorder logs each message at its header stamp
        named = decode_json(message.payload)
        assert {f"a_cmd.{k}": v for k, v in named["a_cmd"].items()} == recorded[message.log_time_ns]


def test_a_law_that_reads_the_imu_and_rotor_speeds_gets_the_same_ticks_values_in_the_graph_as_headless(
        tmp_path, monkeypatch):
    """reads=("imu", "rotor_speeds"): the attitude node waits for both of each tick, as for the
    odometry; what the law read (its telemetry) equals the recorded imu and rotor_speeds of that tick
    and, value for value, what the headless loop gave it; the flight, which they move, is bit-equal."""
    from rfpid_experiments.headless_run import ClosedLoop

    folder = tmp_path / "site"
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (str(folder), os.environ.get("PYTHONPATH")) if p))
    path = tmp_path / "run.mcap"
    with installed_in(folder):
        launched = launch_flight(CONFIG_DIR, "figure8", "reads_both", seed=0, duration_s=1.0, record=path,
                                 progress=False, log_dir=tmp_path / "logs")
        loop = ClosedLoop(load_run_setup(CONFIG_DIR, "figure8", "reads_both", seed=0, duration_s=1.0))
        headless = loop.run()
    graph = launched.summaries()[0]
    assert graph["status"] == headless.status == "ok" and graph["rejected_inputs"] == {}
    assert {k: graph[k] for k in METRIC_KEYS} == {k: headless.summary()[k] for k in METRIC_KEYS}
    by_topic: dict[str, dict[int, object]] = {}
    with AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            if conn.topic in ("/imu", "/rotor_speeds", "/attitude_loop/telemetry"):
                msg = reader.deserialize(raw, conn.msgtype)
                by_topic.setdefault(conn.topic, {})[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = msg
    telemetry = [by_topic["/attitude_loop/telemetry"][t] for t in sorted(by_topic["/attitude_loop/telemetry"])]
    assert len(telemetry) == 251
    for stamp, msg in by_topic["/attitude_loop/telemetry"].items():
        imu, rotors = by_topic["/imu"][stamp], by_topic["/rotor_speeds"][stamp]
        acc = imu.linear_acceleration
        assert list(msg.position) == [acc.x, acc.y, acc.z, *rotors.velocity]
    assert [tuple(m.position) for m in telemetry] == loop.attitude_loop.law.seen[:251]


def test_a_plugins_parameters_change_at_run_time_through_apply_params_or_are_refused_as_fixed(tmp_path, monkeypatch):
    """SetParameters on a plug-in's parameters: checked by its spec like ours; taken by a law with
    apply_params (pd_ff); refused in one line by a loop whose law has none (fixed_params)."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from ros_graph import nodes

    folder = tmp_path / "site"
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (str(folder), os.environ.get("PYTHONPATH")) if p))
    with installed_in(folder), nodes(tmp_path, ("position_loop", {"law": "pd_ff"}),
                                     ("attitude_loop", {"law": "fixed_params"})) as (group, probe):
        def set_on(node: str, name: str, value):
            client = probe.node.create_client(SetParameters, f"/{node}/set_parameters")
            assert client.wait_for_service(timeout_sec=30.0)
            future = client.call_async(SetParameters.Request(parameters=[Parameter(name, value=value)
                                                                         .to_parameter_msg()]))
            probe.spin_until(future.done, 10.0, "SetParameters")
            return future.result().results[0]

        taken = set_on("position_loop", "pd_ff.kp_per_s2", [2.0, 2.0, 4.0])
        refused = set_on("position_loop", "pd_ff.kp_per_s2", [2.0, -1.0, 4.0])
        fixed = set_on("attitude_loop", "fixed_params.gain", 2.0)
        assert taken.successful, taken.reason
        assert not refused.successful and refused.reason.startswith("pd_ff.kp_per_s2[1]: must be in [0, 1000]")
        assert not fixed.successful and fixed.reason == "fixed_params.gain: cannot change while running"
        assert group.exited() == []


@pytest.mark.parametrize("controller, names", [
    ("indi", ("d_hat.x", "d_hat.y", "d_hat.z")),
    ("pid_ff_l1", ("sigma_hat.x", "sigma_hat.y", "sigma_hat.z", "u_ad.x", "u_ad.y", "u_ad.z"))])
def test_the_adaptive_laws_fly_the_graph_as_headless_with_their_estimates_recorded(tmp_path, controller, names):
    """INDI (it reads the IMU and the rotor speeds) and L1 under the unknown payload: the graph's
    flight equals `rfpid run`'s bit for bit, and the recorded telemetry is the law's estimate."""
    path = tmp_path / "run.mcap"
    launched = launch_flight(CONFIG_DIR, "figure8", controller, seed=1, duration_s=3.0, scenario="heavy", record=path,
                             progress=False, log_dir=tmp_path / "logs", composed=True)
    graph = launched.summaries()[0]
    headless = run_flight(CONFIG_DIR, "figure8", controller, seed=1, duration_s=3.0, scenario="heavy").summary()
    assert graph["status"] == headless["status"] == "ok"
    assert {k: graph[k] for k in METRIC_KEYS} == {k: headless[k] for k in METRIC_KEYS}   # bit for bit
    telemetry = load_flight(path).telemetry["position"]
    assert telemetry.names == names
    assert telemetry.values[-1][2] < -0.5   # the payload's downward acceleration is being estimated


def test_l1_takes_its_rates_at_run_time_but_not_another_base_law(tmp_path):
    """The position loop with law l1 on the feed-forward cascade: SetParameters takes a new cutoff
    (apply_params) and refuses l1.base_law in one line (ControlLaw.fixed), and the node flies on."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from ros_graph import nodes

    with nodes(tmp_path, ("position_loop", {"law": "l1", "acceleration_feedforward": True})) as (group, probe):
        def set_on(name: str, value):
            client = probe.node.create_client(SetParameters, "/position_loop/set_parameters")
            assert client.wait_for_service(timeout_sec=30.0)
            future = client.call_async(SetParameters.Request(parameters=[Parameter(name, value=value)
                                                                         .to_parameter_msg()]))
            probe.spin_until(future.done, 10.0, "SetParameters")
            return future.result().results[0]

        taken = set_on("l1.cutoff_radps", 20.0)
        fixed = set_on("l1.base_law", "se3")
        assert taken.successful, taken.reason
        assert not fixed.successful and fixed.reason == "l1.base_law: cannot change while running"
        assert group.exited() == []
