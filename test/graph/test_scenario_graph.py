"""Scenarios through the real node graph (isolated DDS domain): the plant node flies the same
disturbances as the headless loop, to the last bit, and publishes and records what it did. The
graphs are composed, as `rfpid launch` brings them up by default (a process per node flies the same
nodes: test_graph_modes.py)."""

import json

import numpy as np
import pytest
from bag_helpers import read_all
from ros_graph import CONFIG_DIR

from rfpid_bringup.launcher import launch_flight
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop
from rfpid_experiments.run_analysis import load_flight

pytestmark = pytest.mark.graph


def _headless(case, controller, seed, duration_s, scenario):
    return ClosedLoop(load_run_setup(CONFIG_DIR, case, controller, seed, duration_s, scenario=scenario)).run()


def _assert_equal_flights(graph, headless):
    assert graph.status == headless.status == "ok"
    assert graph.samples.position_m.shape == headless.samples.position_m.shape
    assert np.max(np.abs(graph.samples.position_m - headless.samples.position_m)) <= 1e-9
    assert np.max(np.abs(graph.samples.euler_rad - headless.samples.euler_rad)) <= 1e-9
    assert np.max(np.abs(graph.samples.rotor_command_radps - headless.samples.rotor_command_radps)) <= 1e-9


@pytest.fixture(scope="module")
def windy_recording(tmp_path_factory):
    folder = tmp_path_factory.mktemp("windy")
    path = folder / "windy.mcap"
    result = launch_flight(CONFIG_DIR, "figure8", "rfpid", seed=4, duration_s=4.0, scenario="windy", progress=False,
                           log_dir=folder, record=path, composed=True)
    return result, path


@pytest.mark.slow
def test_windy_rfpid_graph_equals_headless_to_1e9(windy_recording):
    result, _ = windy_recording
    headless = _headless("figure8", "rfpid", 4, 4.0, "windy")
    _assert_equal_flights(result.vehicles[0], headless)
    nominal = _headless("figure8", "rfpid", 4, 4.0, "nominal")
    # The wind really acts: the same seed without it flies measurably elsewhere.
    assert np.max(np.abs(nominal.samples.position_m - headless.samples.position_m)) > 1e-3
    assert result.summaries()[0]["scenario"] == "windy"


def test_windy_recording_carries_the_wind_and_the_scenario(windy_recording):
    _, path = windy_recording
    messages = read_all(path)            # rosbags: the independent reader
    wind = messages["/wind"]
    assert len(wind) == len(messages["/odom"])
    first = wind[0][1]
    assert first.header.frame_id == "map"
    speeds = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in wind])
    # Steady 5 m/s toward +x plus turbulence from the first tick on (sigma_u ~ 3 m/s near the
    # ground, correlation time L_u / V ~ 4.6 s, so a 4 s mean may sit a few m/s off 5).
    assert speeds[0, 0] != 0.0 and abs(speeds[:, 0].mean() - 5.0) < 9.0
    assert all(speeds[:, i].std() > 0.01 for i in range(3))
    assert "/ground_truth/odom" not in messages   # ideal odometry: odom is the truth
    flight = load_flight(path)
    assert flight.scenario == "windy" and flight.wind_mps.shape == (len(wind), 4)
    meta = json.loads(flight.metadata["scenario_json"])
    assert meta["plant"]["wind.steady_mps"] == [5.0, 0.0, 0.0]


@pytest.mark.slow
def test_motor_fault_pid_graph_equals_headless_to_1e9(tmp_path):
    # The fault starts at 8 s: fly past it.
    result = launch_flight(CONFIG_DIR, "figure8", "pid", seed=2, duration_s=9.0, scenario="motor_fault", progress=False,
                           log_dir=tmp_path, composed=True)
    headless = _headless("figure8", "pid", 2, 9.0, "motor_fault")
    _assert_equal_flights(result.vehicles[0], headless)
    nominal = _headless("figure8", "pid", 2, 9.0, "nominal")
    after = headless.samples.t_s > 8.05
    before = headless.samples.t_s < 8.0
    # Same flight until the fault, then the faulty rotor must be driven harder than before.
    assert np.array_equal(nominal.samples.position_m[before], headless.samples.position_m[before])
    assert np.max(np.abs(nominal.samples.rotor_command_radps[after]
                         - headless.samples.rotor_command_radps[after])) > 1.0


@pytest.mark.slow
def test_noisy_graph_scores_the_true_state_and_equals_headless(tmp_path):
    path = tmp_path / "noisy.mcap"
    result = launch_flight(CONFIG_DIR, "figure8", "pid", seed=6, duration_s=3.0, scenario="noisy", progress=False,
                           log_dir=tmp_path, record=path, composed=True)
    headless = _headless("figure8", "pid", 6, 3.0, "noisy")
    _assert_equal_flights(result.vehicles[0], headless)
    messages = read_all(path)
    odom = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                     for _, m in messages["/odom"]])
    truth = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                      for _, m in messages["/ground_truth/odom"]])
    assert odom.shape == truth.shape
    airborne = truth[:, 2] > 0.5
    # 2 cm noise and 8 ms latency separate what the controllers saw from the truth ...
    assert 0.005 < np.std(odom[airborne] - truth[airborne]) < 0.1
    # ... and the analysis of the recording scores the truth, as the headless run does.
    flight = load_flight(path)
    assert np.max(np.abs(flight.samples.position_m - headless.samples.position_m)) <= 1e-9


@pytest.mark.slow
def test_se3_graph_equals_headless_to_1e9_in_gusts(tmp_path):
    """The SE(3) law runs in the position- and attitude-loop nodes exactly as headless, through
    the first gust of the gusty scenario (6 s)."""
    result = launch_flight(CONFIG_DIR, "figure8", "se3", seed=5, duration_s=7.0, scenario="gusty", progress=False,
                           log_dir=tmp_path, composed=True)
    headless = _headless("figure8", "se3", 5, 7.0, "gusty")
    _assert_equal_flights(result.vehicles[0], headless)
    cascade = _headless("figure8", "pid_ff", 5, 7.0, "gusty")
    assert np.max(np.abs(cascade.samples.rotor_command_radps - headless.samples.rotor_command_radps)) > 1.0
