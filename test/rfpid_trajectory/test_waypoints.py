"""The waypoints case (rfpid_trajectory.waypoints, issue #12): a user's route without code.

The file parser on any input (bad files are one line naming the file and the key), the smoothed
and timed route through the example's points (tolerances by hand from the corner geometry of
``time_parameterisation``), obstacles checked not planned around, the CLI, a headless flight
that tracks its points, and the launched graph equal to headless.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from repo_paths import CONFIG_DIR

from rfpid_bringup.cli import main
from rfpid_common.config_files import ConfigFileError, ParameterSet
from rfpid_common.parameter_spec import ConfigError, select
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop, run_flight
from rfpid_trajectory import routes, waypoints
from rfpid_trajectory.waypoints import KEY, load_waypoint_file, parse_waypoint_file

EXAMPLE = yaml.safe_load((CONFIG_DIR / "waypoints.yaml").read_text())
POINTS = np.array(EXAMPLE["waypoints"], dtype=float)
VMAX, AMAX, JMAX = EXAMPLE["max_speed_mps"], EXAMPLE["max_accel_mps2"], EXAMPLE["max_jerk_mps3"]


def trajectory_params(**waypoint_values) -> dict:
    values = select(ParameterSet(CONFIG_DIR).node("trajectory"), routes.SPECS)
    values.update({f"waypoints.{k}": v for k, v in waypoint_values.items()})
    return values


def write(tmp_path: Path, data, name="route.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


def corner_miss_bound_m(w_in, w, w_out) -> float:
    """By hand, from time_parameterisation's corner: a blend of duration T from v·u_in to v·u_out
    starting d = vT/2 before W passes, at its middle, W + 0.15625 · d · (u_out − u_in)
    (G(1/2) = 5/64, times 2d). The corner speed v is at most max_speed, and d grows with v, so
    the bound takes v = max_speed and T = max(1.875 |Δv| / a_max, sqrt(5.7735 |Δv| / j_max))."""
    u_in = (w - w_in) / np.linalg.norm(w - w_in)
    u_out = (w_out - w) / np.linalg.norm(w_out - w)
    kink = float(np.linalg.norm(u_out - u_in))
    dv = VMAX * kink
    T = max(1.875 * dv / AMAX, math.sqrt(10.0 / math.sqrt(3.0) * dv / JMAX))
    return 0.15625 * (VMAX * T / 2.0) * kink


@pytest.fixture(scope="module")
def example_route():
    return routes.make_route("waypoints", trajectory_params(), CONFIG_DIR)


# ------------------------------------------------------------------ the file

def test_example_file_parses_to_its_points_and_limits():
    spec = load_waypoint_file(CONFIG_DIR / "waypoints.yaml")
    assert np.array_equal(spec.points_m, POINTS) and len(POINTS) == 5
    assert (spec.max_speed_mps, spec.max_accel_mps2, spec.max_jerk_mps3) == (1.5, 2.0, 5.0)


def test_jerk_is_optional_and_integers_are_fine():
    spec = parse_waypoint_file({"waypoints": [[0, 0, 1], [1, 0, 1]], "max_speed_mps": 1, "max_accel_mps2": 2})
    assert spec.max_jerk_mps3 == waypoints.DEFAULT_JERK_MPS3 == 5.0 and spec.points_m.dtype == float


BAD_FILES = [
    ("not: [valid", "malformed YAML"),
    ("- [0.0, 0.0, 1.0]\n- [1.0, 0.0, 1.0]\n", "must be a mapping"),
    ({"waypoints": [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], "max_speed_mps": 1.0, "max_accel_mps2": 1.0, "speed": 2.0},
     "speed: unknown key"),
    ({"max_speed_mps": 1.0, "max_accel_mps2": 1.0}, "waypoints: missing key"),
    ({"waypoints": [[0.0, 0.0, 1.0]], "max_speed_mps": 1.0, "max_accel_mps2": 1.0},
     "waypoints: needs at least 2 points"),
    ({"waypoints": "0 0 1, 1 0 1", "max_speed_mps": 1.0, "max_accel_mps2": 1.0}, "waypoints: must be a list"),
    ({"waypoints": [[0.0, 0.0, 1.0], [1.0, 0.0]], "max_speed_mps": 1.0, "max_accel_mps2": 1.0},
     "waypoints[1]: must be"),
    ({"waypoints": [[0.0, 0.0, 1.0], [1.0, "a", 1.0]], "max_speed_mps": 1.0, "max_accel_mps2": 1.0},
     "waypoints[1]: must be"),
    ("waypoints: [[0.0, 0.0, 1.0], [.nan, 0.0, 1.0]]\nmax_speed_mps: 1.0\nmax_accel_mps2: 1.0\n",
     "waypoints[1]: must be"),
    ("waypoints: [[0.0, 0.0, 1.0], [.inf, 0.0, 1.0]]\nmax_speed_mps: 1.0\nmax_accel_mps2: 1.0\n",
     "waypoints[1]: must be"),
    ({"waypoints": [[0.0, 0.0, 1.0], [True, 0.0, 1.0]], "max_speed_mps": 1.0, "max_accel_mps2": 1.0},
     "waypoints[1]: must be"),
    ({"waypoints": [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]], "max_speed_mps": 1.0, "max_accel_mps2": 1.0},
     "waypoints[1]: must differ from waypoints[0]"),
    ({"waypoints": [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], "max_accel_mps2": 1.0}, "max_speed_mps: missing key"),
    ({"waypoints": [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], "max_speed_mps": 0.0, "max_accel_mps2": 1.0},
     "max_speed_mps: must be"),
    ({"waypoints": [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], "max_speed_mps": "fast", "max_accel_mps2": 1.0},
     "max_speed_mps: must be"),
    ({"waypoints": [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], "max_speed_mps": 1.0, "max_accel_mps2": 1.0,
      "max_jerk_mps3": 1e9},
     "max_jerk_mps3: must be"),
]


@pytest.mark.parametrize("data, expected", BAD_FILES)
def test_bad_files_name_the_file_and_the_key(tmp_path, data, expected):
    path = write(tmp_path, data)
    with pytest.raises(ConfigError) as err:
        load_waypoint_file(path)
    assert err.value.key == KEY and str(path) in str(err.value) and expected in str(err.value), str(err.value)


def test_a_missing_file_names_it(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_waypoint_file(tmp_path / "nowhere.yaml")
    assert err.value.key == KEY and "nowhere.yaml" in str(err.value)


# Numbers from outside: anything YAML can hold where a number is expected.
OUTSIDE = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(min_value=-10**400, max_value=10**400),
                    st.booleans(), st.none(), st.text(max_size=4), st.floats(min_value=-50.0, max_value=50.0))
POINT = st.one_of(st.lists(OUTSIDE, min_size=3, max_size=3), st.lists(OUTSIDE, max_size=5), OUTSIDE)
DOCUMENT = st.fixed_dictionaries(
    {"waypoints": st.one_of(st.lists(POINT, max_size=6), OUTSIDE)},
    optional={"max_speed_mps": OUTSIDE, "max_accel_mps2": OUTSIDE, "max_jerk_mps3": OUTSIDE,
              "extra": OUTSIDE})


@settings(max_examples=400, deadline=None)
@given(data=DOCUMENT)
def test_parser_on_outside_numbers_accepts_only_sane_files_and_names_the_key(data):
    """Either a file every later stage can use (≥ 2 finite points within ±1e6 m, consecutive ones
    ≥ 1 mm apart, limits in their ranges), or one ConfigError naming waypoints.file and the file."""
    try:
        spec = parse_waypoint_file(data, "prop.yaml")
    except ConfigError as err:
        assert err.key == KEY and str(err).startswith("waypoints.file: prop.yaml: ") and "\n" not in str(err)
        return
    p = spec.points_m
    assert p.ndim == 2 and p.shape[1] == 3 and len(p) >= 2 and np.all(np.isfinite(p)) and np.all(np.abs(p) <= 1e6)
    assert np.all(np.linalg.norm(np.diff(p, axis=0), axis=1) >= 1e-3)
    assert 0.01 <= spec.max_speed_mps <= 100.0 and 0.01 <= spec.max_accel_mps2 <= 100.0
    assert 0.01 <= spec.max_jerk_mps3 <= 1000.0


SANE = st.floats(min_value=-30.0, max_value=30.0, allow_nan=False)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(points=st.lists(st.tuples(SANE, SANE, st.floats(min_value=0.5, max_value=20.0)), min_size=2, max_size=5),
       speed=st.floats(min_value=0.01, max_value=100.0), accel=st.floats(min_value=0.01, max_value=100.0),
       jerk=st.floats(min_value=0.01, max_value=1000.0))
def test_any_accepted_file_becomes_a_finite_route_from_the_first_to_the_last_point(tmp_path, points, speed, accel,
                                                                                   jerk):
    path = write(tmp_path, {"waypoints": [list(p) for p in points], "max_speed_mps": speed, "max_accel_mps2": accel,
                            "max_jerk_mps3": jerk})
    try:
        route = routes.make_route("waypoints", trajectory_params(file=str(path)), CONFIG_DIR)
    except ConfigError as err:
        assert err.key == KEY and str(path) in str(err)
        return
    climb = route.takeoff_s
    assert np.allclose(route.sample(climb).position_m, points[0], atol=1e-9)
    assert np.allclose(route.final_sample().position_m, points[-1], atol=1e-6)
    for t in np.linspace(0.0, min(route.duration_s, 3600.0), 7):
        s = route.sample(float(t))
        assert all(np.all(np.isfinite(x)) for x in (s.position_m, s.velocity_mps, s.acceleration_mps2))


# ------------------------------------------------------------------ the route

CLIMB_S = (60.0 * 2.0 / JMAX) ** (1.0 / 3.0)   # 2 m up within 5 m/s^3: 2.884 s, longer than takeoff_s (2 s)


def test_route_climbs_to_the_first_point_and_passes_each_waypoint_within_the_corner_bound(example_route):
    route = example_route
    assert route.takeoff_s == pytest.approx(CLIMB_S, rel=1e-12) and np.array_equal(route.sample(0.0).position_m,
                                                                                   np.zeros(3))
    assert np.allclose(route.sample(route.takeoff_s).position_m, POINTS[0], atol=1e-12)   # climb ends on it
    assert np.allclose(route.final_sample().position_m, POINTS[-1], atol=1e-9)
    t = np.arange(0.0, route.duration_s, 0.001)
    path = np.array([route.sample(float(x)).position_m for x in t])
    for i in range(1, len(POINTS) - 1):
        bound = corner_miss_bound_m(POINTS[i - 1], POINTS[i], POINTS[i + 1])
        # Every corner of the example is 90 degrees: |Δu| = √2, T = 1.875 · 1.5√2 / 2 = 1.989 s,
        # d = 1.492 m, bound 0.330 m.
        assert bound == pytest.approx(0.15625 * (1.5 * 1.875 * 1.5 * math.sqrt(2) / 2.0 / 2.0) * math.sqrt(2))
        assert np.linalg.norm(path - POINTS[i], axis=1).min() <= bound + 1.5e-3   # + the 1 ms sampling gap


def test_route_keeps_the_files_limits_climb_included(example_route):
    """The file's 1.5 m/s and 2 m/s² bind the timed part. The climb, 2 m straight up, would peak
    at 1.875 · 2 / 2 = 1.875 m/s and 2.887 m/s² in takeoff_s = 2 s, with a jerk of 60 · 2 / 2³ = 15
    m/s³ over the file's 5: it lasts (60 · 2 / 5)^(1/3) = 2.884 s, and peaks at 1.875 · 2 / 2.884 =
    1.300 m/s and 5.7735 · 2 / 2.884² = 1.388 m/s²."""
    t = np.arange(0.0, example_route.duration_s, 0.004)
    s = [example_route.sample(float(x)) for x in t]
    v = np.array([x.velocity_mps for x in s])
    a = np.array([x.acceleration_mps2 for x in s])
    after = t >= CLIMB_S
    assert np.linalg.norm(v[after], axis=1).max() <= VMAX * (1 + 1e-9)
    assert np.linalg.norm(a[after], axis=1).max() <= AMAX * (1 + 1e-9)
    assert np.abs(v[~after, 2]).max() == pytest.approx(1.875 * 2.0 / CLIMB_S, abs=1e-4)
    assert np.abs(a[~after, 2]).max() == pytest.approx(10.0 / math.sqrt(3.0) * 2.0 / CLIMB_S ** 2, abs=1e-3)
    assert example_route.obstacle_map is None


def test_a_far_first_point_stretches_the_climb_to_the_files_limits(tmp_path):
    """20.5 m from the origin to (20, 2, 4) at 2 m/s: 1.875 · 20.5 / 2 = 19.2 s (in 2 s it would
    peak at 19 m/s); a first point at the origin keeps takeoff_s (the vehicle waits on the ground)."""
    path = write(tmp_path, {"waypoints": [[20.0, 2.0, 4.0], [40.0, 2.0, 4.0]], "max_speed_mps": 2.0,
                            "max_accel_mps2": 2.0})
    route = routes.make_route("waypoints", trajectory_params(file=str(path)), CONFIG_DIR)
    assert route.takeoff_s == pytest.approx(1.875 * math.sqrt(20.0 ** 2 + 2.0 ** 2 + 4.0 ** 2) / 2.0)
    assert waypoints.climb_duration_s(0.0, 2.0, 1.0, 1.0, 1.0) == 2.0
    assert waypoints.climb_duration_s(5.0, 0.0, 1.0, 1.0, 1.0) == 0.0        # takeoff_s 0: the paper's step


def test_obstacles_are_checked_not_planned_around(tmp_path):
    """Through the urban map: a straight line from (20, 2, 4) to (20, 30, 4) crosses the mall
    (x 12..22, y 13..24, z 0..8); the route is refused naming it, not bent around it."""
    path = write(tmp_path, {"waypoints": [[20.0, 2.0, 4.0], [20.0, 30.0, 4.0]], "max_speed_mps": 2.0,
                            "max_accel_mps2": 2.0})
    params = {"trajectory.waypoints.file": str(path), "trajectory.waypoints.obstacles_file": "urban_obstacles.yaml"}
    route = routes.make_route("waypoints", trajectory_params(file=str(path), obstacles_file="urban_obstacles.yaml"),
                              CONFIG_DIR)
    assert np.array_equal(route.waypoints_m, [[20.0, 2.0, 4.0], [20.0, 30.0, 4.0]])   # not re-planned
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "waypoints", "pid", overrides=params)
    assert "route waypoints: " in str(err.value) and "obstacle 'mall'" in str(err.value)
    # Clear of the boxes (y = 2 stays 11 m from the mall; the bank starts at x = 50): accepted,
    # and the flight reports its closest approach.
    clear = write(tmp_path, {"waypoints": [[20.0, 2.0, 4.0], [40.0, 2.0, 4.0]], "max_speed_mps": 2.0,
                             "max_accel_mps2": 2.0}, "clear.yaml")
    params["trajectory.waypoints.file"] = str(clear)
    result = ClosedLoop(load_run_setup(CONFIG_DIR, "waypoints", "pid", overrides=params)).run()
    assert result.status == "ok" and result.summary()["min_obstacle_distance_m"] > 1.0


def test_a_bad_obstacles_file_names_the_waypoints_parameter(tmp_path):
    with pytest.raises(ConfigError) as err:
        routes.make_route("waypoints", trajectory_params(obstacles_file=str(tmp_path / "none.yaml")), CONFIG_DIR)
    assert err.value.key == "waypoints.obstacles_file" and "none.yaml" in str(err.value)


def test_a_route_beyond_the_vehicle_is_refused_like_any_other(tmp_path):
    """6 m/s along x is over max_speed_xy_mps (given as 5 m/s): refused before the flight, naming it.
    (The 60 m leg reaches 6 m/s: each 0 <-> 6 m/s change takes 1.875 · 6 / 2 = 5.625 s over 16.9 m.)"""
    path = write(tmp_path, {"waypoints": [[0.0, 0.0, 2.0], [60.0, 0.0, 2.0]], "max_speed_mps": 6.0,
                            "max_accel_mps2": 2.0})
    file = {"trajectory.waypoints.file": str(path)}
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "waypoints", "pid", overrides={**file, "position_loop.max_speed_xy_mps": 5.0})
    assert "route waypoints: velocity v_x" in str(err.value) and "max_speed_xy_mps 5 m/s" in str(err.value)
    load_run_setup(CONFIG_DIR, "waypoints", "pid", overrides=file)   # within the shipped 8 m/s


# ------------------------------------------------------------------ the command and flights

def test_rfpid_run_flies_a_users_file(tmp_path, capsys):
    import json

    path = write(tmp_path, {"waypoints": [[0.0, 0.0, 1.5], [3.0, 0.0, 1.5]], "max_speed_mps": 1.0,
                            "max_accel_mps2": 1.0})
    assert main(["run", "--case", "waypoints", "--waypoints", str(path), "--config-dir", str(CONFIG_DIR),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    # By hand: 3 m at ≤ 1 m/s, rest to rest: at least 3 s after the 2 s climb of 1.5 m.
    assert summary["status"] == "ok" and summary["case"] == "waypoints" and summary["sim_duration_s"] > 5.0
    assert summary["reference_length_m"] == pytest.approx(4.5, abs=1e-6)


@pytest.mark.parametrize("argv_tail, expected", [
    (["--waypoints", "{bad}"], "max_speed_mps: must be"),
    (["--waypoints", "{missing}"], "file not found"),
])
def test_rfpid_run_refuses_a_bad_file_in_one_line(tmp_path, capsys, argv_tail, expected):
    bad = write(tmp_path, {"waypoints": [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], "max_speed_mps": -1.0,
                           "max_accel_mps2": 1.0}, "bad.yaml")
    tail = [a.format(bad=bad, missing=tmp_path / "missing.yaml") for a in argv_tail]
    assert main(["run", "--case", "waypoints", "--config-dir", str(CONFIG_DIR), *tail]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "waypoints.file" in lines[0] and expected in lines[0], lines
    assert str(tmp_path) in lines[0]


def test_waypoints_option_needs_the_waypoints_case(capsys):
    assert main(["run", "--case", "figure8", "--waypoints", "x.yaml", "--config-dir", str(CONFIG_DIR)]) == 2
    assert "--case waypoints" in capsys.readouterr().err


def test_headless_waypoints_flight_tracks_its_points(untuned_config_dir):
    """controller.yaml's PID (a P position loop, kp = 3 1/s, no feed-forward) lags a reference at
    speed v by about v / kp = 0.5 m along it; at a corner it cuts inside the rounded reference. So
    the flown path passes each waypoint within the corner bound (0.33 m) plus that lag, and ends,
    at rest, on the last one."""
    result = run_flight(untuned_config_dir, "waypoints", "pid", seed=1)
    assert result.status == "ok"
    flown = result.samples.position_m
    for i, w in enumerate(POINTS):
        bound = 0.0 if i in (0, len(POINTS) - 1) else corner_miss_bound_m(POINTS[i - 1], w, POINTS[i + 1])
        assert np.linalg.norm(flown - w, axis=1).min() <= bound + VMAX / 3.0, i
    assert np.linalg.norm(flown[-1] - POINTS[-1]) < 0.1
    assert result.summary()["min_obstacle_distance_m"] is None


def test_compare_takes_the_waypoints_case(tmp_path, capsys):
    assert main(["compare", "--cases", "waypoints", "--controllers", "pid", "--seeds", "2", "--duration", "3",
                 "--workers", "1", "--out", str(tmp_path / "out"), "--config-dir", str(CONFIG_DIR), "--json"]) == 0
    import json

    document = json.loads(capsys.readouterr().out)
    assert [r["case"] for r in document["results"]] == ["waypoints", "waypoints"]
    assert all(r["status"] == "ok" for r in document["results"])


@pytest.mark.slow
@pytest.mark.graph
def test_launched_waypoints_flight_equals_headless(tmp_path):
    """`rfpid launch --case waypoints` in lockstep: the trajectory node reads the same file (config_dir)
    and validates the same route; the flight equals the headless one to 1e-9 (as test_graph)."""
    from rfpid_bringup.launcher import launch_flight

    args = dict(case="waypoints", controller="pid", seed=2, duration_s=10.0)
    graph = launch_flight(CONFIG_DIR, args["case"], args["controller"], args["seed"], args["duration_s"],
                          progress=False, log_dir=tmp_path, composed=True).vehicles[0]
    headless = ClosedLoop(load_run_setup(CONFIG_DIR, args["case"], args["controller"], args["seed"],
                                         args["duration_s"])).run()
    assert graph.status == headless.status == "ok"
    assert graph.samples.position_m.shape == headless.samples.position_m.shape
    assert np.max(np.abs(graph.samples.position_m - headless.samples.position_m)) <= 1e-9
    assert np.max(np.abs(graph.samples.rotor_command_radps - headless.samples.rotor_command_radps)) <= 1e-9
    for key in ("rmse_m", "length_ratio", "max_error_m"):
        assert graph.metrics[key] == pytest.approx(headless.metrics[key], abs=1e-9)
