"""Case 3: obstacle file, planner, time parameterisation and the assembled urban route."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from repo_paths import CONFIG_DIR

from rfpid_common.config_files import load_parameter_file
from rfpid_common.parameter_spec import ConfigError
from rfpid_trajectory.obstacles import load_obstacle_map, parse_obstacle_map
from rfpid_trajectory.planner import PlanningError, plan_waypoints
from rfpid_trajectory.routes import make_route
from rfpid_trajectory.time_parameterisation import time_parameterise
from rfpid_trajectory.urban import UrbanConfig, UrbanRoute

PARAMS = load_parameter_file(CONFIG_DIR / "routes.yaml")["trajectory"]
CFG = UrbanConfig.from_params(PARAMS)
START, GOAL = np.array([4.0, 4.0, 2.0]), np.array([60.0, 70.0, 15.0])


def box_distance(points, lo, hi):
    """Independent oracle: Euclidean distance from points to one closed box."""
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.sqrt((gap ** 2).sum(axis=1))


@pytest.fixture(scope="module")
def raw_obstacles():
    return yaml.safe_load((CONFIG_DIR / "urban_obstacles.yaml").read_text())


@pytest.fixture(scope="module")
def route():
    return make_route("urban", PARAMS, CONFIG_DIR)


@pytest.fixture(scope="module")
def dense(route):
    """Samples every 5 ms over the whole flight, and a little hold."""
    times = np.arange(0.0, route.duration_s + 1.0, 0.005)
    samples = [route.sample(float(t)) for t in times]
    return (times, np.array([s.position_m for s in samples]), np.array([s.velocity_mps for s in samples]),
            np.array([s.acceleration_mps2 for s in samples]))


# --- the obstacle set -------------------------------------------------------------------------

def test_obstacle_file_matches_the_paper_setting(raw_obstacles):
    om = load_obstacle_map(CONFIG_DIR / "urban_obstacles.yaml")
    assert len(om.boxes) == 12
    np.testing.assert_array_equal(om.space_min_m, [0, 0, 0])
    np.testing.assert_array_equal(om.space_max_m, [80, 80, 25])
    np.testing.assert_array_equal(om.start_m, START)
    np.testing.assert_array_equal(om.goal_m, GOAL)
    assert max(b.max_m[2] for b in om.boxes) <= 25.0


def test_straight_line_is_blocked(raw_obstacles):
    # Independent check on the raw YAML: some point of the straight line lies inside a box.
    line = START + np.linspace(0.0, 1.0, 10001)[:, None] * (GOAL - START)
    inside = np.zeros(len(line), dtype=bool)
    for ob in raw_obstacles["obstacles"]:
        inside |= np.all((line >= ob["min"]) & (line <= ob["max"]), axis=1)
    assert inside.any()
    assert np.linalg.norm(GOAL - START) == pytest.approx(87.527, abs=1e-3)


# --- the assembled route ----------------------------------------------------------------------

def test_route_is_collision_free_with_the_clearance(route, dense, raw_obstacles):
    _, p, _, _ = dense
    for ob in raw_obstacles["obstacles"]:
        d = box_distance(p, np.array(ob["min"], float), np.array(ob["max"], float))
        assert d.min() >= CFG.clearance_m - 1e-6, ob["name"]
    assert np.all(p >= -1e-9) and np.all(p <= np.array([80.0, 80.0, 25.0]) + 1e-9)


def test_route_starts_at_origin_passes_start_and_ends_at_goal(route):
    s0 = route.sample(0.0)
    np.testing.assert_allclose(s0.position_m, 0.0, atol=1e-12)
    np.testing.assert_allclose(s0.velocity_mps, 0.0, atol=1e-12)
    at_start = route.sample(route.takeoff_s)
    np.testing.assert_allclose(at_start.position_m, START, atol=1e-12)
    np.testing.assert_allclose(at_start.velocity_mps, 0.0, atol=1e-12)
    for t in (route.duration_s, route.duration_s + 10.0, 1e12):
        end = route.sample(t)
        np.testing.assert_allclose(end.position_m, GOAL, atol=1e-9)
        np.testing.assert_allclose(end.velocity_mps, 0.0)
    # just before the end it is already (nearly) there and (nearly) at rest
    late = route.sample(route.duration_s - 1e-6)
    np.testing.assert_allclose(late.position_m, GOAL, atol=1e-6)


def test_speed_and_acceleration_limits_after_takeoff(route, dense):
    t, _, v, a = dense
    after = t >= route.takeoff_s
    assert np.linalg.norm(v[after], axis=1).max() <= CFG.max_speed_mps * (1 + 1e-9)
    assert np.linalg.norm(a[after], axis=1).max() <= CFG.max_accel_mps2 * (1 + 1e-9)
    # and the limits are used, not just respected
    assert np.linalg.norm(v[after], axis=1).max() > 0.9 * CFG.max_speed_mps


def test_jerk_limit_after_takeoff(route, dense):
    t, _, _, a = dense
    after = t >= route.takeoff_s
    jerk = np.linalg.norm(np.diff(a[after], axis=0), axis=1) / (t[1] - t[0])
    assert jerk.max() <= CFG.max_jerk_mps3 * (1 + 1e-6)


def test_velocity_and_acceleration_are_continuous_derivatives(route, dense):
    t, p, v, a = dense
    dt = t[1] - t[0]
    # central differences of the dense samples (interior points)
    # (the error of a central difference is at most max|jerk|·dt; the climb's jerk peaks at
    # 60·|Δp|/T³ = 45 m/s³)
    np.testing.assert_allclose((p[2:] - p[:-2]) / (2 * dt), v[1:-1], atol=2e-3)
    np.testing.assert_allclose((v[2:] - v[:-2]) / (2 * dt), a[1:-1], atol=45.0 * dt)
    # no jumps anywhere, including phase boundaries and the takeoff junction
    for tb in route.breakpoints_s():
        if 0.0 < tb < route.duration_s:
            lo, hi = route.sample(tb - 1e-9), route.sample(tb)
            np.testing.assert_allclose(lo.position_m, hi.position_m, atol=1e-7)
            np.testing.assert_allclose(lo.velocity_mps, hi.velocity_mps, atol=1e-6)
            np.testing.assert_allclose(lo.acceleration_mps2, hi.acceleration_mps2, atol=1e-5)


def test_planned_route_is_longer_than_the_straight_line(route):
    length = route.path.reference_length_m()
    assert 87.53 < length < 100.0
    pts = route.path_points(60001)
    polyline = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    assert route.reference_length_m() == pytest.approx(polyline, rel=1e-3)


def test_planned_polyline_keeps_the_grown_clearance(route):
    w = route.waypoints_m
    np.testing.assert_array_equal(w[0], START)
    np.testing.assert_array_equal(w[-1], GOAL)
    grown = CFG.clearance_m + CFG.corner_margin_m
    om = route.obstacle_map
    for a, b in zip(w[:-1], w[1:]):
        seg = a + np.linspace(0.0, 1.0, 2001)[:, None] * (b - a)
        assert om.distance_m(seg).min() > grown - 1e-9


def test_planning_is_deterministic(route):
    again = make_route("urban", PARAMS, CONFIG_DIR)
    np.testing.assert_array_equal(again.waypoints_m, route.waypoints_m)
    assert again.duration_s == route.duration_s


@settings(max_examples=100, deadline=None)
@given(t=st.one_of(st.floats(min_value=0.0, max_value=40.0), st.floats(min_value=0.0, allow_infinity=True)))
def test_sample_is_finite_for_any_time(route, t):
    s = route.sample(t)
    for x in (s.position_m, s.velocity_mps, s.acceleration_mps2):
        assert x.shape == (3,) and np.all(np.isfinite(x))


# --- planner and time parameterisation on their own -------------------------------------------

def _open_map(obstacles, start=(2.0, 2.0, 2.0), goal=(18.0, 18.0, 2.0)):
    return parse_obstacle_map({"space": {"min": [0, 0, 0], "max": [20, 20, 10]}, "start": list(start),
                               "goal": list(goal), "obstacles": obstacles})


def test_planner_goes_straight_in_free_space():
    w = plan_waypoints(_open_map([]), 1.0, 1.0)
    np.testing.assert_allclose(w, [[2, 2, 2], [18, 18, 2]])


def test_planner_goes_round_a_full_height_wall():
    om = _open_map([{"name": "wall", "min": [8, 0, 0], "max": [12, 15, 10]}])
    w = plan_waypoints(om, 1.0, 1.0)
    assert len(w) >= 3
    seg = np.concatenate([a + np.linspace(0, 1, 500)[:, None] * (b - a) for a, b in zip(w[:-1], w[1:])])
    assert box_distance(seg, np.array([8.0, 0, 0]), np.array([12.0, 15, 10])).min() > 1.0
    beside = (seg[:, 0] >= 8.0) & (seg[:, 0] <= 12.0)
    assert beside.any() and np.all(seg[beside, 1] > 16.0)  # the only way round: y > 15 + 1


def test_planner_result_does_not_depend_much_on_the_grid():
    om = load_obstacle_map(CONFIG_DIR / "urban_obstacles.yaml", 1.5)
    lengths = [np.linalg.norm(np.diff(plan_waypoints(om, 1.5, r), axis=0), axis=1).sum() for r in (1.0, 2.0, 3.0)]
    assert max(lengths) - min(lengths) < 0.5


def test_zero_corner_margin_still_keeps_the_clearance():
    params = {"urban": {"corner_margin_m": 0.0}}
    r = make_route("urban", params, CONFIG_DIR)
    p = np.array([r.sample(float(t)).position_m for t in np.arange(r.takeoff_s, r.duration_s, 0.005)])
    assert r.obstacle_map.distance_m(p).min() >= CFG.clearance_m - 1e-6


def test_unreachable_goal_raises_planning_error():
    om = _open_map([{"name": "wall", "min": [8, 0, 0], "max": [12, 20, 10]}])
    with pytest.raises(PlanningError):
        plan_waypoints(om, 1.0, 1.0)


def test_time_parameterisation_limits_and_corner_stop():
    w = np.array([[0.0, 0, 0], [10.0, 0, 0], [10.0, 10.0, 0], [10.0, 10.0, 5.0]])
    free = time_parameterise(w, 3.0, 1.5)
    # never clear except on the polyline itself: every corner must stop and turn on the spot
    stop = time_parameterise(w, 3.0, 1.5, is_clear=lambda pts: False)
    assert np.all(stop.corner_speeds_mps == 0.0)
    assert np.all(free.corner_speeds_mps[1:-1] > 0.0)
    assert stop.duration_s > free.duration_s
    for path in (free, stop):
        t = np.linspace(0.0, path.duration_s, 4001)
        s = [path.sample(float(x)) for x in t]
        v = np.linalg.norm([x.velocity_mps for x in s], axis=1)
        a = np.linalg.norm([x.acceleration_mps2 for x in s], axis=1)
        assert v.max() <= 3.0 * (1 + 1e-9) and a.max() <= 1.5 * (1 + 1e-9)
        np.testing.assert_allclose(path.final_sample().position_m, w[-1], atol=1e-12)
    # stopping at the corners keeps the route on the polyline (x = 10 or y = 0 at all times)
    p = np.array([stop.sample(float(x)).position_m for x in np.linspace(0, stop.duration_s, 2001)])
    on = (np.abs(p[:, 1]) < 1e-9) | (np.abs(p[:, 0] - 10.0) < 1e-9)
    assert on.all()


def test_short_segments_slow_the_corners_down():
    w = np.array([[0.0, 0, 0], [10.0, 0, 0], [10.3, 0.3, 0], [20.0, 0.3, 0]])
    path = time_parameterise(w, 5.0, 2.0)
    assert path.corner_speeds_mps[1] < 5.0 and path.corner_speeds_mps[2] < 5.0
    t = np.linspace(0.0, path.duration_s, 4001)
    a = np.linalg.norm([path.sample(float(x)).acceleration_mps2 for x in t], axis=1)
    assert a.max() <= 2.0 * (1 + 1e-9)


def test_urban_config_from_params():
    assert CFG == UrbanConfig.from_params({})
    with pytest.raises(ConfigError) as err:
        UrbanConfig.from_params({"urban": {"max_speed_mps": 0.0}})
    assert err.value.key == "urban.max_speed_mps"
    with pytest.raises(ConfigError) as err:
        UrbanConfig.from_params({"urban": {"grid_resolution_m": 0.1}})
    assert err.value.key == "urban.grid_resolution_m"


# --- bad obstacle files -----------------------------------------------------------------------

def _write(tmp_path, data) -> Path:
    path = tmp_path / "obstacles.yaml"
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


def _route_with(tmp_path, data):
    path = _write(tmp_path, data)
    return make_route("urban", {"urban": {"obstacles_file": str(path)}}, CONFIG_DIR)


def _mutated(raw, fn):
    data = yaml.safe_load(yaml.safe_dump(raw))
    fn(data)
    return data


@pytest.mark.parametrize("mutate, key, words", [
    (lambda d: d["obstacles"][3].update(max=[10.0, 28.0, 30.0]), "obstacles[3].max", ["depot", "outside the space"]),
    (lambda d: d["obstacles"][0].update(min=[-1.0, 13.0, 0.0]), "obstacles[0].min", ["mall", "outside the space"]),
    (lambda d: d["obstacles"][1].update(min=[37.0, 31.0, 0.0]), "obstacles[1].max", ["central_tower", "below max"]),
    (lambda d: d["obstacles"][2].update(min=[3.0, 3.0, 0.0], max=[6.0, 6.0, 5.0]), "start", ["office_tower"]),
    (lambda d: d["obstacles"][2].update(min=[58.0, 69.5, 0.0], max=[59.5, 72.0, 25.0]), "goal", ["office_tower"]),
    (lambda d: d.pop("goal"), "goal", ["missing"]),
    (lambda d: d["space"].pop("max"), "space.max", ["missing"]),
    (lambda d: d["obstacles"][5].pop("name"), "obstacles[5].name", ["missing"]),
    (lambda d: d["obstacles"][6].pop("max"), "obstacles[6].max", ["museum", "missing"]),
    (lambda d: d["obstacles"][5].update(name="hotel"), "obstacles[5].name", ["duplicate", "hotel"]),
    (lambda d: d["obstacles"][5].update(heigth=3.0), "obstacles[5].heigth", ["unknown"]),
    (lambda d: d["obstacles"][5].update(min=[18.0, 62.0]), "obstacles[5].min", ["school", "3 finite numbers"]),
    (lambda d: d.update(start=[4.0, 4.0, 30.0]), "start", ["outside the space"]),
    (lambda d: d.update(obstacles={"a": 1}), "obstacles", ["list"]),
    (lambda d: d.update(goal=[4.0, 4.0, 2.0]), "goal", ["must differ from start"]),
    (lambda d: d["space"].update(max=[80.0, 80.0, 0.0]), "space.max", ["must exceed space.min"]),
])
def test_bad_obstacle_files_name_the_culprit(tmp_path, raw_obstacles, mutate, key, words):
    with pytest.raises(ConfigError) as err:
        _route_with(tmp_path, _mutated(raw_obstacles, mutate))
    assert err.value.key == key
    for word in words:
        assert word in str(err.value)
    assert str(tmp_path) in str(err.value)  # and the file


def test_start_within_the_clearance_of_an_obstacle_is_refused(tmp_path, raw_obstacles):
    # outside the box itself, but closer than clearance_m + corner_margin_m
    data = _mutated(raw_obstacles, lambda d: d["obstacles"][3].update(min=[4.0, 5.0, 0.0]))
    with pytest.raises(ConfigError) as err:
        _route_with(tmp_path, data)
    assert err.value.key == "start" and "depot" in str(err.value)


@pytest.mark.parametrize("text", ["space: {min: [0, 0, 0], max: [80, 80, 25]\nstart: [4, 4, 2",
                                  "obstacles:\n  - name: a\n   min: [1, 2, 3]\n", "- just\n- a list\n"])
def test_malformed_yaml_is_a_config_error(tmp_path, text):
    with pytest.raises(ConfigError) as err:
        _route_with(tmp_path, text)
    assert err.value.key == "urban.obstacles_file"
    assert "obstacles.yaml" in str(err.value)


def test_missing_obstacle_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError) as err:
        make_route("urban", {"urban": {"obstacles_file": "no_such_file.yaml"}}, tmp_path)
    assert err.value.key == "urban.obstacles_file" and "no_such_file.yaml" in str(err.value)


def test_an_enclosed_goal_raises_planning_error(tmp_path, raw_obstacles):
    # a full-height wall across the whole space between start and goal
    data = _mutated(raw_obstacles, lambda d: d["obstacles"].append(
        {"name": "city_wall", "min": [0.0, 30.0, 0.0], "max": [80.0, 31.0, 25.0]}))
    with pytest.raises(PlanningError):
        _route_with(tmp_path, data)


def test_urban_route_class_is_what_make_route_returns(route):
    assert isinstance(route, UrbanRoute)
    assert route.takeoff_s == PARAMS["takeoff_s"]
    assert math.isclose(route.duration_s, route.takeoff_s + route.path.duration_s)


@settings(max_examples=30, deadline=None)
@given(points=st.lists(st.tuples(*[st.floats(-20.0, 20.0, allow_nan=False)] * 3), min_size=2, max_size=6),
       vmax=st.floats(0.2, 10.0), amax=st.floats(0.2, 10.0), jmax=st.floats(0.5, 50.0))
def test_time_parameterisation_keeps_its_limits_on_any_polyline(points, vmax, amax, jmax):
    w = np.array(points)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(w, axis=0), axis=1) > 1e-3])
    w = w[keep]
    if len(w) < 2:
        return
    path = time_parameterise(w, vmax, amax, jmax)
    t = np.linspace(0.0, path.duration_s, 801)
    s = [path.sample(float(x)) for x in t]
    v = np.linalg.norm([x.velocity_mps for x in s], axis=1)
    a = np.array([x.acceleration_mps2 for x in s])
    assert v.max() <= vmax * (1 + 1e-9)
    assert np.linalg.norm(a, axis=1).max() <= amax * (1 + 1e-9)
    assert (np.linalg.norm(np.diff(a, axis=0), axis=1) / (t[1] - t[0])).max() <= jmax * (1 + 1e-6)
    np.testing.assert_allclose(s[0].position_m, w[0], atol=1e-12)
    np.testing.assert_allclose(s[-1].position_m, w[-1], atol=1e-9)
    # the path stays in the convex hull of the waypoints: at least inside their bounding box
    p = np.array([x.position_m for x in s])
    assert np.all(p >= w.min(axis=0) - 1e-9) and np.all(p <= w.max(axis=0) + 1e-9)
    for tb in path.breakpoints_s()[1:-1]:  # continuity where the phases meet
        lo, hi = path.sample(tb * (1 - 1e-12) if tb > 0 else 0.0), path.sample(tb)
        np.testing.assert_allclose(lo.position_m, hi.position_m, atol=1e-6)
        np.testing.assert_allclose(lo.velocity_mps, hi.velocity_mps, atol=1e-6)
        np.testing.assert_allclose(lo.acceleration_mps2, hi.acceleration_mps2, atol=1e-5)
