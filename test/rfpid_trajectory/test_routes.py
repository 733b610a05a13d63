"""Figure-8 (eq. 28) and saddle (eq. 29) routes, the take-off climb, route config."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from repo_paths import CONFIG_DIR

from rfpid_common.config_files import load_parameter_file
from rfpid_common.parameter_spec import ConfigError
from rfpid_trajectory.figure8 import Figure8Config, Figure8Route
from rfpid_trajectory.reference import ReferenceSample
from rfpid_trajectory.routes import CASES, SPECS, TEST_CASES, make_route
from rfpid_trajectory.saddle import SaddleConfig, SaddleRoute
from rfpid_trajectory.takeoff import TakeoffRoute, quintic_coefficients

PARAMS = load_parameter_file(CONFIG_DIR / "routes.yaml")["trajectory"]
TAKEOFF_S = PARAMS["takeoff_s"]
STOP_S = PARAMS["stop_s"]


def eq28(t_route, T=2.0 * math.pi, A=1.0, h=1.0):
    s = t_route / T
    return np.array([A * math.sin(20 * math.pi / 7 * s), A * math.sin(10 * math.pi / 7 * s), h])


def eq29(t_route, T=5.76, h=1.5):
    s = t_route / T
    return np.array([math.sin(5 * math.pi / 2 * s), math.sin(5 * math.pi / 4 * s),
                     h + 0.72 * math.sin(5 * math.pi / 7 * s)])


@pytest.fixture(scope="module")
def figure8():
    return make_route("figure8", PARAMS, CONFIG_DIR)


@pytest.fixture(scope="module")
def saddle():
    return make_route("saddle", PARAMS, CONFIG_DIR)


def test_yaml_defaults_match_the_specs():
    # routes.yaml states every default explicitly; they must equal the code's.
    values = {s.name: s.default for s in SPECS}
    from rfpid_common.parameter_spec import flatten
    assert flatten(PARAMS) == values


@pytest.mark.parametrize("t_route", [0.0, 0.37, 1.0, 4.4, 7.77, 13.0, 19.99])
def test_figure8_positions_follow_eq28(figure8, t_route):
    p = figure8.sample(TAKEOFF_S + t_route).position_m
    np.testing.assert_allclose(p, eq28(t_route), atol=1e-12)


@pytest.mark.parametrize("t_route", [0.0, 0.5, 2.3, 6.1, 11.5, 19.99])
def test_saddle_positions_follow_eq29(saddle, t_route):
    p = saddle.sample(TAKEOFF_S + t_route).position_m
    np.testing.assert_allclose(p, eq29(t_route), atol=1e-12)


@pytest.mark.parametrize("case", ["figure8", "saddle"])
@pytest.mark.parametrize("t", [0.3, 1.2, 2.5, 5.0, 9.9, 17.3, 21.5])
def test_velocity_and_acceleration_are_derivatives(case, t, figure8, saddle):
    route = {"figure8": figure8, "saddle": saddle}[case]
    h = 1e-5
    lo, mid, hi = (route.sample(t + d) for d in (-h, 0.0, h))
    np.testing.assert_allclose(mid.velocity_mps, (hi.position_m - lo.position_m) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(mid.acceleration_mps2, (hi.velocity_mps - lo.velocity_mps) / (2 * h), atol=1e-5)


@pytest.mark.parametrize("case", ["figure8", "saddle"])
def test_takeoff_starts_at_rest_at_origin_and_joins_smoothly(case, figure8, saddle):
    route = {"figure8": figure8, "saddle": saddle}[case]
    s0 = route.sample(0.0)
    for x in (s0.position_m, s0.velocity_mps, s0.acceleration_mps2):
        np.testing.assert_allclose(x, 0.0, atol=1e-12)
    eps = 1e-9
    before, after = route.sample(TAKEOFF_S - eps), route.sample(TAKEOFF_S)
    np.testing.assert_allclose(before.position_m, after.position_m, atol=1e-7)
    np.testing.assert_allclose(before.velocity_mps, after.velocity_mps, atol=1e-6)
    np.testing.assert_allclose(before.acceleration_mps2, after.acceleration_mps2, atol=1e-5)
    # the climb ends at the route's first point with the route's own velocity
    first = route.route.sample(0.0)
    np.testing.assert_allclose(after.position_m, first.position_m, atol=1e-12)
    assert np.linalg.norm(after.velocity_mps) > 1.0  # both periodic routes start moving


def test_quintic_meets_its_boundary_states():
    p0, v0, a0 = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.0, -1.0]), np.array([0.0, 2.0, 1.0])
    p1, v1, a1 = np.array([4.0, 1.0, 3.0]), np.array([-1.0, 0.5, 0.0]), np.array([0.5, 0.0, -2.0])
    T = 1.7
    c = quintic_coefficients(p0, v0, a0, p1, v1, a1, T)
    k = np.arange(6)
    def pos(t):
        return (c * (t ** k)[:, None]).sum(0)

    def vel(t):
        return (c[1:] * (k[1:] * t ** (k[1:] - 1))[:, None]).sum(0)

    def acc(t):
        return (c[2:] * (k[2:] * (k[2:] - 1) * t ** (k[2:] - 2))[:, None]).sum(0)

    for got, want in [(pos(0), p0), (vel(0), v0), (acc(0), a0), (pos(T), p1), (vel(T), v1), (acc(T), a1)]:
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_zero_takeoff_and_stop_are_the_papers_steps():
    route = make_route("figure8", {"takeoff_s": 0.0, "stop_s": 0.0}, CONFIG_DIR)
    np.testing.assert_allclose(route.sample(0.0).position_m, [0.0, 0.0, 1.0], atol=1e-12)
    assert route.duration_s == pytest.approx(20.0)
    assert np.linalg.norm(route.sample(20.0 - 1e-9).velocity_mps) > 1.0   # a step down to rest at 20 s


@pytest.mark.parametrize("case", ["figure8", "saddle"])
def test_the_route_comes_to_rest_smoothly_then_holds(case, figure8, saddle):
    """The quintic stop: continuous position, velocity and acceleration where the route's shape ends
    (t = takeoff + 20 s), rest at the end of stop_s, at the point v·stop_s/2 beyond the shape's end."""
    route = {"figure8": figure8, "saddle": saddle}[case]
    assert route.duration_s == pytest.approx(TAKEOFF_S + 20.0 + STOP_S)
    shape = {"figure8": eq28(20.0), "saddle": eq29(20.0)}[case]
    join = TAKEOFF_S + 20.0
    before, after = route.sample(join - 1e-7), route.sample(join + 1e-7)
    np.testing.assert_allclose(before.position_m, shape, atol=1e-6)
    for field in ("position_m", "velocity_mps", "acceleration_mps2"):
        np.testing.assert_allclose(getattr(after, field), getattr(before, field), atol=1e-5)
    end = shape + 0.5 * STOP_S * before.velocity_mps
    t = np.linspace(join, route.duration_s, 401)
    acc = np.array([np.linalg.norm(route.sample(float(x)).acceleration_mps2) for x in t])
    assert acc.max() < 3.5   # a gentle stop, within the route's own acceleration range plus the climb's
    for t in (route.duration_s, route.duration_s + 1.0, 1e9):
        s = route.sample(t)
        np.testing.assert_allclose(s.position_m, end, atol=1e-6)   # v sampled 1e-7 s early
        np.testing.assert_allclose(s.velocity_mps, 0.0, atol=1e-12)
        np.testing.assert_allclose(s.acceleration_mps2, 0.0)
        assert s.yaw_rad == 0.0 and s.yaw_rate_radps == 0.0


@pytest.mark.parametrize("case", ["figure8", "saddle"])
def test_reference_length_matches_a_dense_polyline(case, figure8, saddle):
    route = {"figure8": figure8, "saddle": saddle}[case]
    pts = route.path_points(40001)
    polyline = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    assert route.reference_length_m() == pytest.approx(polyline, rel=1e-3)


def test_route_only_lengths_against_the_equations():
    # Independent oracle: dense polylines of eq. (28) and (29) themselves, over 20 s.
    t = np.linspace(0.0, 20.0, 200001)
    s8, ss = t / (2 * math.pi), t / 5.76
    p8 = np.stack([np.sin(20 * np.pi / 7 * s8), np.sin(10 * np.pi / 7 * s8)], 1)
    ps = np.stack([np.sin(5 * np.pi / 2 * ss), np.sin(5 * np.pi / 4 * ss), 0.72 * np.sin(5 * np.pi / 7 * ss)], 1)
    L8 = np.linalg.norm(np.diff(p8, axis=0), axis=1).sum()
    Ls = np.linalg.norm(np.diff(ps, axis=0), axis=1).sum()
    assert Figure8Route(Figure8Config.from_params({})).reference_length_m() == pytest.approx(L8, rel=1e-6)
    assert SaddleRoute(SaddleConfig.from_params({})).reference_length_m() == pytest.approx(Ls, rel=1e-6)


def test_path_points_shape_and_ends(figure8):
    pts = figure8.path_points(11)
    assert pts.shape == (11, 3)
    np.testing.assert_allclose(pts[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(pts[-1], figure8.final_sample().position_m)
    with pytest.raises(ValueError):
        figure8.path_points(1)


@pytest.mark.parametrize("bad", [-1e-9, -5.0, math.nan, -math.inf])
def test_negative_or_nan_time_is_refused(figure8, bad):
    with pytest.raises(ValueError):
        figure8.sample(bad)


@settings(max_examples=150, deadline=None)
@given(case=st.sampled_from(["figure8", "saddle"]),
       t=st.one_of(st.floats(min_value=0.0, max_value=30.0), st.floats(min_value=0.0, allow_infinity=True)))
def test_sample_is_finite_for_any_time(figure8, saddle, case, t):
    route = {"figure8": figure8, "saddle": saddle}[case]
    s = route.sample(t)
    assert isinstance(s, ReferenceSample)
    for x in (s.position_m, s.velocity_mps, s.acceleration_mps2):
        assert x.shape == (3,) and np.all(np.isfinite(x))
    assert math.isfinite(s.yaw_rad) and math.isfinite(s.yaw_rate_radps)


def test_unknown_case_names_case():
    with pytest.raises(ConfigError) as err:
        make_route("spiral", PARAMS, CONFIG_DIR)
    assert err.value.key == "case" and "spiral" in str(err.value)
    assert TEST_CASES == ("figure8", "saddle", "urban") and set(TEST_CASES) < set(CASES)


@pytest.mark.parametrize("params, key", [
    ({"figure8": {"time_scale_s": 6}}, "figure8.time_scale_s"),          # integer for a double
    ({"figure8": {"amplitude_m": -1.0}}, "figure8.amplitude_m"),
    ({"figure8": {"altitude_m": 0.0}}, "figure8.altitude_m"),
    ({"figure8": {"time_scale": 6.0}}, "figure8.time_scale"),            # typo: unknown key
    ({"saddle": {"altitude_m": 0.5}}, "saddle.altitude_m"),              # below z amplitude
    ({"saddle": {"duration_s": 0.0}}, "saddle.duration_s"),
    ({"takeoff_s": -1.0}, "takeoff_s"),
    ({"takeof_s": 1.0}, "takeof_s"),
])
def test_bad_parameters_raise_config_error_naming_the_key(params, key):
    case = "saddle" if "saddle" in str(params) else "figure8"
    with pytest.raises(ConfigError) as err:
        make_route(case, params, CONFIG_DIR)
    assert err.value.key == key
    assert key in str(err.value)


def test_from_params_ignores_other_sections():
    cfg = Figure8Config.from_params({"takeoff_s": 1.0, "saddle": {"altitude_m": 2.0},
                                     "figure8": {"altitude_m": 3.0}})
    assert cfg.altitude_m == 3.0 and cfg.time_scale_s == pytest.approx(2 * math.pi)
    assert SaddleConfig.from_params({}).time_scale_s == 5.76


def test_takeoff_wrapper_refuses_negative_duration():
    with pytest.raises(ValueError):
        TakeoffRoute(Figure8Route(Figure8Config.from_params({})), -0.5)
