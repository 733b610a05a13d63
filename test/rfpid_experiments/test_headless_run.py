"""rfpid_experiments.headless_run: the set-up of a flight (its closed loop is tested through whole
flights in test/rfpid_bringup/test_rfpid_run.py and against the graph in test/graph/test_graph.py).

Flights of one process share a route planned and validated once: these tests pin down what may be
shared (equal inputs) and what may not (other parameters, an edited file, a refused route)."""

from __future__ import annotations

import shutil

import pytest
from repo_paths import REPO

from rfpid_common.config_files import ConfigFileError
from rfpid_experiments.flight_setup import load_run_setup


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


def test_a_value_a_user_set_that_the_variant_replaces_is_named_once_with_its_layer(tmp_path, capsys):
    """Edit position_kp in a copy of controller.yaml: the tuned pid variant flies its own gain, and
    `rfpid run` says which key of which file the tuned file replaced; the shipped values say nothing."""
    from rfpid_bringup.cli import main

    config = tmp_path / "config"
    shutil.copytree(REPO / "config", config)
    text = (config / "controller.yaml").read_text()
    assert "position_kp: [3.0, 3.0, 3.0]" in text
    (config / "controller.yaml").write_text(text.replace("position_kp: [3.0, 3.0, 3.0]",
                                                         "position_kp: [4.0, 4.0, 4.0]"))
    setup = load_run_setup(config, "figure8", "pid", duration_s=1.0)
    tuned = setup.tuned.parameters["position_loop"]["position_kp"]
    assert setup.replaced == (f"position_loop.position_kp (controller.yaml: [4.0, 4.0, 4.0] -> tuned/pid.yaml: "
                              f"{tuned!r})",)
    assert load_run_setup(REPO / "config", "figure8", "pid", duration_s=1.0).replaced == ()   # the shipped files
    assert load_run_setup(config, "figure8", "pid", duration_s=1.0, use_tuned=False).replaced == ()
    assert main(["run", "--case", "figure8", "--controller", "pid", "--duration", "1", "--json",
                 "--config-dir", str(config)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["rfpid run: note: the controller variant replaces 1 value set in the configuration files: "
                   f"position_loop.position_kp (controller.yaml: [4.0, 4.0, 4.0] -> tuned/pid.yaml: {tuned!r})"]


@pytest.mark.parametrize("controller", ["pid", "fpid", "rfpid", "rfpid_ff", "se3"])
def test_the_shipped_configuration_names_no_value_of_a_user(controller):
    """The shipped files set keys a tuned file replaces (rfpid's k1 bounds): they are not a user's edit."""
    assert load_run_setup(REPO / "config", "figure8", controller, duration_s=1.0).replaced == ()

