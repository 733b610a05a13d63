"""Both ways of bringing the graph up (a process per node, or composed in the launcher's process)
fly every route and every controller equal to headless (composed: every pair); composed flies
several vehicles; a profiled launch reports every node's phases."""

from functools import lru_cache

import numpy as np
import pytest
from ros_graph import CONFIG_DIR

from rfpid_bringup.launcher import launch_flight
from rfpid_common.tick_profile import PHASES
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop

pytestmark = pytest.mark.graph

DURATION_S = 5.0   # the take-off and the first seconds of the route: every law and schedule acts
TICKS = int(DURATION_S * 250)


@lru_cache(maxsize=None)
def headless(case: str, controller: str, seed: int):
    return ClosedLoop(load_run_setup(CONFIG_DIR, case, controller, seed, DURATION_S)).run()


def assert_equal_to_headless(vehicle, reference) -> None:
    assert vehicle.status == reference.status == "ok"
    assert vehicle.samples.position_m.shape == reference.samples.position_m.shape
    for field in ("position_m", "euler_rad", "rotor_command_radps"):
        assert np.max(np.abs(getattr(vehicle.samples, field) - getattr(reference.samples, field))) <= 1e-9, field
    for key in ("rmse_m", "length_ratio", "max_error_m", "control_effort_rms_radps"):
        assert vehicle.metrics[key] == pytest.approx(reference.metrics[key], abs=1e-9), key


ROUTES_AND_CONTROLLERS = [(case, controller) for case in ("figure8", "saddle", "urban")
                          for controller in ("pid", "fpid", "rfpid")]
# A process per node: each route once and each controller once (the laws in a node do not depend
# on where the node runs; what the processes add is DDS between processes, which every pair
# crosses alike). Composed: every pair.
PROCESS_PAIRS = [("figure8", "pid"), ("saddle", "fpid"), ("urban", "rfpid")]


@pytest.mark.slow
@pytest.mark.parametrize("composed,case,controller",
                         [(False, *pair) for pair in PROCESS_PAIRS]
                         + [(True, *pair) for pair in ROUTES_AND_CONTROLLERS],
                         ids=[f"processes-{c}-{k}" for c, k in PROCESS_PAIRS]
                         + [f"composed-{c}-{k}" for c, k in ROUTES_AND_CONTROLLERS])
def test_every_route_and_controller_flies_the_graph_equal_to_headless(composed, case, controller, tmp_path):
    result = launch_flight(CONFIG_DIR, case, controller, seed=4, duration_s=DURATION_S, progress=False,
                           log_dir=tmp_path, composed=composed)
    assert result.composed is composed and result.summaries()[0]["composed"] is composed
    assert_equal_to_headless(result.vehicles[0], headless(case, controller, 4))


def test_composed_flies_two_vehicles_each_equal_to_its_headless_flight(tmp_path):
    result = launch_flight(CONFIG_DIR, "saddle", "rfpid", seed=6, duration_s=DURATION_S, vehicles=2, progress=False,
                           log_dir=tmp_path, composed=True)
    assert [v.namespace for v in result.vehicles] == ["/uav1", "/uav2"]
    for i, vehicle in enumerate(result.vehicles):   # vehicle i flies seed + i (disturbance and initialisation)
        setup = load_run_setup(CONFIG_DIR, "saddle", "rfpid", 6 + i, DURATION_S, init_seed=6 + i)
        assert_equal_to_headless(vehicle, ClosedLoop(setup).run())


@pytest.mark.parametrize("composed", [False, True], ids=["processes", "composed"])
def test_a_profiled_launch_reports_every_nodes_phases_and_process_cpu(composed, tmp_path):
    result = launch_flight(CONFIG_DIR, "figure8", "rfpid", seed=0, duration_s=2.0, progress=False, log_dir=tmp_path,
                           profile=True, composed=composed)
    vehicle = result.vehicles[0]
    assert vehicle.status == "ok"
    profile = vehicle.profile
    assert set(profile) == {"plant", "trajectory", "position_loop", "attitude_loop"}
    ticks = 500
    # Every node counts the ticks it computed: the plant steps 500 times; the attitude loop answers
    # the odometries of ticks 0..499 and the position loop those of ticks 0, 5, ..., 495 (the last
    # odometry, tick 500, comes with the plant's "ok" and may be answered after the status was
    # read); the trajectory streams ahead of the plant.
    assert profile["plant"]["ticks"] == ticks
    assert profile["attitude_loop"]["ticks"] in (ticks, ticks + 1)
    assert profile["position_loop"]["ticks"] in (ticks // 5, ticks // 5 + 1)
    assert profile["trajectory"]["ticks"] > ticks
    for node, report in profile.items():
        assert set(report["seconds"]) == set(PHASES)
        assert all(s >= 0.0 for s in report["seconds"].values())
        assert report["seconds"]["compute"] > 0.0, node
    expected = {"launcher"} if composed else {"launcher", "plant", "trajectory", "position_loop", "attitude_loop"}
    assert set(result.process_cpu_s) == expected
    assert all(cpu > 0.0 for cpu in result.process_cpu_s.values())
