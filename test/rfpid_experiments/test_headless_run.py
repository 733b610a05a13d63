"""rfpid_experiments.headless_run: the set-up of a flight (its closed loop is tested through whole
flights in test/rfpid_bringup/test_rfpid_run.py and against the graph in test/graph/test_graph.py).

Flights of one process share a route planned and validated once: these tests pin down what may be
shared (equal inputs) and what may not (other parameters, an edited file, a refused route)."""

from __future__ import annotations

import shutil

import pytest
from repo_paths import REPO

from rfpid_common.config_files import ConfigFileError
from rfpid_experiments.headless_run import load_run_setup


@pytest.fixture
def config_dir(tmp_path):
    shutil.copytree(REPO / "config", tmp_path / "config")
    return tmp_path / "config"


def test_flights_with_equal_route_inputs_share_one_route_and_others_do_not(config_dir):
    first = load_run_setup(config_dir, "figure8", "pid", 0, 3.0)
    assert load_run_setup(config_dir, "figure8", "rfpid", 5, 3.0, scenario="windy").route is first.route
    wider = load_run_setup(config_dir, "figure8", "pid", 0, 3.0, overrides={"trajectory.figure8.amplitude_m": 1.5})
    assert wider.route is not first.route
    assert tuple(wider.route.sample(4.0).position_m) != tuple(first.route.sample(4.0).position_m)
    assert load_run_setup(config_dir, "saddle", "pid", 0, 3.0).route is not first.route


def test_an_edited_obstacles_file_is_planned_anew(config_dir):
    before = load_run_setup(config_dir, "urban", "pid", 0, 3.0).route
    obstacles = config_dir / "urban_obstacles.yaml"
    text = obstacles.read_text()
    # The mall grows from 8 m to 10 m: the route is planned (and checked) in the edited map.
    obstacles.write_text(text.replace("max: [22.0, 24.0, 8.0]", "max: [22.0, 24.0, 10.0]"))
    after = load_run_setup(config_dir, "urban", "pid", 0, 3.0).route
    assert after is not before
    assert [float(b.max_m[2]) for r in (before, after) for b in r.obstacle_map.boxes if b.name == "mall"] == [8.0, 10.0]


def test_a_refused_route_is_refused_every_time(config_dir):
    too_fast = {"position_loop.max_speed_xy_mps": 0.5}
    for _ in range(2):
        with pytest.raises(ConfigFileError, match="max_speed_xy_mps"):
            load_run_setup(config_dir, "figure8", "pid", 0, 3.0, overrides=too_fast)
    assert load_run_setup(config_dir, "figure8", "pid", 0, 3.0).case == "figure8"   # the same route passes
