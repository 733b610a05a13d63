"""Training routes (train_steps, train_circle, train_lissajous, train_corners): shapes, envelope, config,
a PID flight.

The controllers are tuned on these routes and compared on the test routes (figure8, saddle,
urban), so the training set must cover the test routes' speeds and accelerations without being
one of them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from repo_paths import CONFIG_DIR
from scipy.optimize import brentq

from rfpid_common.config_files import load_parameter_file
from rfpid_common.parameter_spec import ConfigError, flatten
from rfpid_trajectory import training
from rfpid_trajectory.routes import CASES, SPECS, TEST_CASES, TRAINING_CASES, USER_CASES, make_route

PARAMS = load_parameter_file(CONFIG_DIR / "routes.yaml")["trajectory"]
TAKEOFF_S = PARAMS["takeoff_s"]
STOP_S = PARAMS["stop_s"]
# The shapes as designed, without the smooth stop that brings a moving route to rest (test_routes.py
# checks the stop): only the Lissajous ends moving.
SHAPES = {**PARAMS, "stop_s": 0.0}
RATE_HZ = 250.0
VOLUME_MIN_M = np.array([-20.0, -20.0, 0.0])  # the plant's default flight volume (flight_envelope)
VOLUME_MAX_M = np.array([100.0, 100.0, 40.0])
MARGIN_M = 5.0

# The envelope designed in config/routes.yaml, after the take-off climb: peak and RMS speed [m/s],
# peak and RMS acceleration [m/s^2], peak jerk [m/s^3], peak vertical speed [m/s].
DESIGN = {
    # limits 5 m/s, 2.5 m/s^2, 5 m/s^3; the 8 m move peaks at sqrt(8 / 0.75) = 3.27 m/s, the 6 m
    # climb at sqrt(6 / 0.75) = 2.83 m/s
    "train_steps": dict(speed_pk=3.27, speed_rms=1.54, accel_pk=2.50, accel_rms=1.40, jerk_pk=5.0, vz_pk=2.83),
    # 5 m/s on a 10 m circle: 2.5 m/s^2 centripetal; cruise jerk v^3/R^2 = 1.25, ramps 3.2 m/s^3
    "train_circle": dict(speed_pk=5.00, speed_rms=4.35, accel_pk=2.50, accel_rms=2.32, jerk_pk=3.2, vz_pk=0.0),
    # 1.5 m at 3 and 2 cycles per 16 s, z 1 m at 1 cycle
    "train_lissajous": dict(speed_pk=2.16, speed_rms=1.53, accel_pk=2.24, accel_rms=1.61, jerk_pk=2.56,
                            vz_pk=0.39),
    # limits 5 m/s, 2.5 m/s^2, 5 m/s^3 (the urban route's): 5 m/s on the first and last legs (the
    # corners are flown at 4 m/s, test_corners_duration_is_its_parts), 1.875 · 5 / 3.75 = 2.5 m/s^2
    # starting from rest, the last leg descends 8 m over 25.3 m at 5 m/s: v_z = 5 · 8 / 25.3 = 1.58;
    # the step moves the reference's position only (its velocity and acceleration stay 0)
    "train_corners": dict(speed_pk=5.00, speed_rms=3.41, accel_pk=2.50, accel_rms=1.38, jerk_pk=5.0, vz_pk=1.58),
}
# Route time after the take-off climb [s]. train_corners: 35.82 s of polyline (derived by hand in
# test_corners_duration_is_its_parts) + hold_s 1 s + step_hold_s 4 s.
DURATION_S = {"train_steps": 24.8, "train_circle": 20.0, "train_lissajous": 16.0, "train_corners": 40.82}
# As long as a test route (15 - 25 s), but train_corners: longer by design (135 m of polyline at up to
# 5 m/s, then the hold and the step).
DURATION_RANGE_S = {"train_steps": (15.0, 25.0), "train_circle": (15.0, 25.0), "train_lissajous": (15.0, 25.0),
                    "train_corners": (35.0, 45.0)}


@pytest.fixture(scope="module")
def routes():
    return {case: make_route(case, SHAPES, CONFIG_DIR) for case in CASES}


def _samples(route, t0: float = 0.0):
    t = np.arange(t0, route.duration_s, 1.0 / RATE_HZ)
    s = [route.sample(float(x)) for x in t]
    p = np.array([x.position_m for x in s])
    v = np.array([x.velocity_mps for x in s])
    a = np.array([x.acceleration_mps2 for x in s])
    return t, p, v, a


def envelope(route) -> dict:
    """Peaks and RMS from 250 Hz samples after the take-off climb."""
    _, _, v, a = _samples(route, route.takeoff_s)
    speed, acc = np.linalg.norm(v, axis=1), np.linalg.norm(a, axis=1)
    jerk = np.linalg.norm(np.diff(a, axis=0), axis=1) * RATE_HZ
    return dict(speed_pk=speed.max(), speed_rms=math.sqrt(np.mean(speed ** 2)), accel_pk=acc.max(),
                accel_rms=math.sqrt(np.mean(acc ** 2)), jerk_pk=jerk.max(), vz_pk=np.abs(v[:, 2]).max())


# ------------------------------------------------------------------ registration and config

def test_cases_are_test_routes_then_training_routes():
    assert TEST_CASES == ("figure8", "saddle", "urban")
    assert TRAINING_CASES == ("train_steps", "train_circle", "train_lissajous", "train_corners")
    assert CASES == TEST_CASES + TRAINING_CASES + USER_CASES and USER_CASES == ("waypoints",)
    assert not set(TEST_CASES) & set(TRAINING_CASES)


def test_yaml_states_every_training_default():
    flat = flatten(PARAMS)
    for spec in training.SPECS:
        assert spec.name in flat, spec.name
        assert flat[spec.name] == spec.default, spec.name
    assert {s.name for s in training.SPECS} <= {s.name for s in SPECS}


def test_training_specs_name_their_units():
    for spec in training.SPECS:
        assert spec.name.split(".")[0] in TRAINING_CASES
        if spec.kind == "int":
            assert spec.name.endswith("_cycles")
        else:
            assert spec.name.endswith(("_m", "_s", "_mps", "_mps2", "_mps3")), spec.name
            assert "[" in spec.description, spec.name


@pytest.mark.parametrize("case, params, key", [
    ("train_steps", {"train_steps": {"hover_points_m": [0.0, 0.0, 2.0, 1.0, 1.0]}}, "train_steps.hover_points_m"),
    ("train_steps", {"train_steps": {"hover_points_m": [0.0, 0.0, 2.0]}}, "train_steps.hover_points_m"),
    ("train_steps", {"train_steps": {"hover_points_m": [0.0, 0.0, 2.0, 4.0, 0.0, 0.2]}},
     "train_steps.hover_points_m"),                                          # below 0.5 m
    ("train_steps", {"train_steps": {"hover_points_m": [0.0, 0.0, 2.0, 0.0, 0.0, 2.0]}},
     "train_steps.hover_points_m"),                                          # no move
    ("train_steps", {"train_steps": {"hover_points_m": [0.0, 0.0, 2, 4.0, 0.0, 2.0]}},
     "train_steps.hover_points_m[2]"),                                       # integer for a double
    ("train_steps", {"train_steps": {"hold_s": -1.0}}, "train_steps.hold_s"),
    ("train_steps", {"train_steps": {"max_accel_mps2": 0.0}}, "train_steps.max_accel_mps2"),
    ("train_circle", {"train_circle": {"radius_m": 0.0}}, "train_circle.radius_m"),
    ("train_circle", {"train_circle": {"speed_mps": 5}}, "train_circle.speed_mps"),     # integer for a double
    ("train_circle", {"train_circle": {"altitude_m": 0.3}}, "train_circle.altitude_m"),
    ("train_circle", {"train_circle": {"ramp_s": 11.0}}, "train_circle.ramp_s"),       # > duration / 2
    ("train_circle", {"train_circle": {"radius": 5.0}}, "train_circle.radius"),        # typo: unknown key
    ("train_lissajous", {"train_lissajous": {"x_cycles": 4}}, "train_lissajous.x_cycles"),   # 4:2, eq. (28)
    ("train_lissajous", {"train_lissajous": {"x_cycles": 1}}, "train_lissajous.x_cycles"),   # 1:2
    ("train_lissajous", {"train_lissajous": {"y_cycles": 0}}, "train_lissajous.y_cycles"),
    ("train_lissajous", {"train_lissajous": {"z_cycles": 1.0}}, "train_lissajous.z_cycles"),  # double for an int
    ("train_lissajous", {"train_lissajous": {"altitude_m": 1.2}}, "train_lissajous.altitude_m"),  # 1.2 - 1 < 0.5
    ("train_lissajous", {"train_lissajous": {"period_s": -16.0}}, "train_lissajous.period_s"),
    ("train_corners", {"train_corners": {"waypoints_m": [4.0, 4.0, 2.0, 28.0, 4.0]}},
     "train_corners.waypoints_m"),                                           # not a multiple of 3
    ("train_corners", {"train_corners": {"waypoints_m": [4.0, 4.0, 2.0]}}, "train_corners.waypoints_m"),  # one point
    ("train_corners", {"train_corners": {"waypoints_m": [4.0, 4.0, 2.0, 28.0, 4.0, 0.4]}},
     "train_corners.waypoints_m"),                                           # below 0.5 m
    ("train_corners", {"train_corners": {"waypoints_m": [4.0, 4.0, 2.0, 28.0, 4.0, 2.0, 28.0, 4.0, 2.0]}},
     "train_corners.waypoints_m"),                                           # points 1 and 2 coincide
    ("train_corners", {"train_corners": {"step_m": [4.0, 0.0, -3.6]}}, "train_corners.step_m"),  # 4 - 3.6 < 0.5 m
    ("train_corners", {"train_corners": {"step_m": [4.0, 0.0]}}, "train_corners.step_m"),        # not x, y, z
    ("train_corners", {"train_corners": {"step_hold_s": 0.0}}, "train_corners.step_hold_s"),
    ("train_corners", {"train_corners": {"max_speed_mps": 0.0}}, "train_corners.max_speed_mps"),
])
def test_bad_parameters_raise_config_error_naming_the_key(case, params, key):
    with pytest.raises(ConfigError) as err:
        make_route(case, params, CONFIG_DIR)
    assert err.value.key == key
    assert key in str(err.value)


def test_a_bad_training_value_does_not_stop_a_test_route_from_other_checks():
    # Cross-parameter checks belong to the route flown; a ramp longer than half the circle's
    # duration only matters for train_circle.
    route = make_route("figure8", {"stop_s": 0.0, "train_circle": {"ramp_s": 11.0}}, CONFIG_DIR)
    assert route.duration_s == pytest.approx(TAKEOFF_S + 20.0)


def test_other_values_build_other_routes():
    r = make_route("train_lissajous", {"stop_s": 0.0, "train_lissajous": {"x_cycles": 5, "y_cycles": 3,
                                                                           "duration_s": 20.0}}, CONFIG_DIR)
    assert r.duration_s == pytest.approx(TAKEOFF_S + 20.0)
    c = make_route("train_circle", {"train_circle": {"radius_m": 5.0, "speed_mps": 2.0}}, CONFIG_DIR)
    p = c.sample(TAKEOFF_S + 10.0).position_m
    assert math.hypot(p[0], p[1] - 5.0) == pytest.approx(5.0)


# ------------------------------------------------------------------ shape and smoothness

@pytest.mark.parametrize("case", TRAINING_CASES)
def test_duration_after_the_takeoff(case, routes):
    route = routes[case]
    assert route.takeoff_s == TAKEOFF_S
    assert route.route.duration_s == pytest.approx(DURATION_S[case], abs=0.05)
    lo, hi = DURATION_RANGE_S[case]
    assert lo <= route.route.duration_s <= hi


def _blend_s(dv: float, amax: float, jmax: float) -> float:
    """By hand (time_parameterisation's docstring): a smootherstep change of the velocity by |ΔV|
    peaks at 1.875 |ΔV| / T in acceleration and 5.7735 |ΔV| / T² in jerk, so it takes
    T = max(1.875 |ΔV| / a_max, sqrt(5.7735 |ΔV| / j_max)) and covers T (V_a + V_b) / 2."""
    return max(1.875 * dv / amax, math.sqrt(10.0 / math.sqrt(3.0) * dv / jmax))


def _polyline_duration_s(points: np.ndarray, corner_speeds, vmax: float, amax: float, jmax: float) -> float:
    """The time of the polyline flown rest to rest with the given corner speeds, by hand.

    A corner at speed w turning by |u_out − u_in| = k takes T(w k) and covers w T / 2 on each side
    of its point. A leg of length L between corner speeds w_a and w_b: the room L − half_a − half_b
    holds a change w_a → c, a cruise at c and a change c → w_b; c = vmax if that fits, else the c at
    which the two changes fill the room (no cruise), found here by Brent's method."""
    seg = np.diff(points, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    u = seg / lengths[:, None]
    w = np.asarray(corner_speeds, dtype=float)
    kink = np.r_[0.0, np.linalg.norm(u[1:] - u[:-1], axis=1), 0.0]
    corner = np.array([_blend_s(x * k, amax, jmax) for x, k in zip(w, kink)])
    half = 0.5 * w * corner

    def change(v1, v2):
        return 0.5 * (v1 + v2) * _blend_s(abs(v2 - v1), amax, jmax)

    total = 0.0
    for j, length in enumerate(lengths):
        room = length - half[j] - half[j + 1]

        def fill(c):
            return change(w[j], c) + change(c, w[j + 1]) - room
        c = vmax if fill(vmax) <= 0.0 else brentq(fill, max(w[j], w[j + 1]), vmax, xtol=1e-14)
        cruise_m = room - change(w[j], c) - change(c, w[j + 1])
        total += _blend_s(c - w[j], amax, jmax) + cruise_m / c + _blend_s(c - w[j + 1], amax, jmax)
    return total + float(corner[1:-1].sum())


def test_corners_duration_is_its_parts(routes):
    """The polyline's time by hand, plus the hold before the step and the hold after it.

    Every corner of the default polyline is a right angle (|u_out − u_in| = √2). At 5 m/s a corner
    takes T = 1.875 · 5√2 / 2.5 = 5.30 s over 13.26 m on each side of its point: two of them (26.5 m)
    exceed every inner leg (20 - 24 m), so time_parameterise cuts them once by 0.8, to 4 m/s:
    T = 4.24 s, 8.49 m on each side, 16.97 m <= 20 m (the first and last legs: 6 m from or to rest
    + 8.49 m <= 24 m)."""
    cfg = routes["train_corners"].route.config
    corners = routes["train_corners"].route
    points = np.reshape(PARAMS["train_corners"]["waypoints_m"], (-1, 3))
    legs = np.linalg.norm(np.diff(points, axis=0), axis=1)
    u = np.diff(points, axis=0) / legs[:, None]
    np.testing.assert_allclose(np.linalg.norm(u[1:] - u[:-1], axis=1), math.sqrt(2.0), atol=1e-12)

    def half_corner_m(w):
        return 0.5 * w * _blend_s(w * math.sqrt(2.0), cfg.max_accel_mps2, cfg.max_jerk_mps3)
    assert 2.0 * half_corner_m(5.0) > legs[1:-1].max() and 2.0 * half_corner_m(4.0) <= legs[1:-1].min()
    speeds = [0.0, 4.0, 4.0, 4.0, 4.0, 4.0, 0.0]
    np.testing.assert_allclose(corners.path.corner_speeds_mps, speeds, atol=1e-12)
    polyline_s = _polyline_duration_s(points, speeds, cfg.max_speed_mps, cfg.max_accel_mps2, cfg.max_jerk_mps3)
    assert polyline_s == pytest.approx(35.822, abs=1e-3)
    assert corners.path.duration_s == pytest.approx(polyline_s, abs=1e-9)
    assert (cfg.hold_s, cfg.step_hold_s) == (1.0, 4.0)
    assert corners.step_at_s == pytest.approx(polyline_s + cfg.hold_s, abs=1e-9)
    assert corners.duration_s == pytest.approx(polyline_s + cfg.hold_s + cfg.step_hold_s, abs=1e-9)
    assert corners.duration_s == pytest.approx(DURATION_S["train_corners"], abs=0.005)
    # no faster than the speed limit allows: the rounded path (shorter than the 134.6 m polyline)
    # at 5 m/s
    assert corners.path.reference_length_m() < legs.sum()
    assert polyline_s > corners.path.reference_length_m() / cfg.max_speed_mps


def test_corners_climb_is_the_urban_climb(routes):
    """6 m in 2 s from the origin to (4, 4, 2), rest to rest, as the urban route starts: the quintic
    peaks at 1.875 · 6 / 2 = 5.625 m/s and 5.7735 · 6 / 4 = 8.66 m/s^2, beyond the limits that bind
    the planned part (5 m/s, 2.5 m/s^2)."""
    peaks = {}
    for case in ("train_corners", "urban"):
        route = routes[case]
        t = np.arange(0.0, route.takeoff_s, 1.0 / RATE_HZ)
        s = [route.sample(float(x)) for x in t]
        peaks[case] = (max(np.linalg.norm(x.velocity_mps) for x in s),
                       max(np.linalg.norm(x.acceleration_mps2) for x in s))
        np.testing.assert_allclose(route.sample(route.takeoff_s).position_m, (4.0, 4.0, 2.0), atol=1e-12)
    assert peaks["train_corners"][0] == pytest.approx(1.875 * 6.0 / 2.0, abs=1e-3)
    assert peaks["train_corners"][1] == pytest.approx(10.0 / math.sqrt(3.0) * 6.0 / 4.0, abs=1e-2)
    cfg = routes["train_corners"].route.config
    assert peaks["train_corners"][0] > cfg.max_speed_mps and peaks["train_corners"][1] > cfg.max_accel_mps2
    np.testing.assert_allclose(peaks["train_corners"], peaks["urban"], atol=1e-9)


def test_corners_holds_then_steps_by_step_m(routes):
    route = routes["train_corners"]
    corners = route.route
    points = np.reshape(PARAMS["train_corners"]["waypoints_m"], (-1, 3))
    step = np.array(PARAMS["train_corners"]["step_m"])
    path_end_s = TAKEOFF_S + corners.path.duration_s
    step_s = TAKEOFF_S + corners.step_at_s
    for t in np.linspace(path_end_s, step_s, 9)[:-1]:          # the hold at the last point
        s = route.sample(float(t))
        np.testing.assert_allclose(s.position_m, points[-1], atol=1e-9)
        np.testing.assert_allclose(s.velocity_mps, 0.0, atol=1e-12)
    for t in np.linspace(step_s, route.duration_s, 9):         # the step, held to the end
        s = route.sample(float(t))
        np.testing.assert_allclose(s.position_m, points[-1] + step, atol=1e-9)
        np.testing.assert_allclose(s.velocity_mps, 0.0, atol=1e-12)
        np.testing.assert_allclose(s.acceleration_mps2, 0.0, atol=1e-12)
    np.testing.assert_allclose(route.final_sample().position_m, points[-1] + step, atol=1e-12)
    assert np.linalg.norm(step) == pytest.approx(math.sqrt(20.0))   # [4, 0, 2]: 4.47 m at once


@pytest.mark.parametrize("case", TRAINING_CASES)
def test_velocity_and_acceleration_are_derivatives(case, routes):
    route = routes[case]
    h = 1e-5
    cuts = np.array(route.breakpoints_s())
    for t in np.linspace(0.05, route.duration_s - 0.05, 157):
        if np.min(np.abs(cuts - t)) < 10 * h:
            continue
        lo, mid, hi = (route.sample(t + d) for d in (-h, 0.0, h))
        np.testing.assert_allclose(mid.velocity_mps, (hi.position_m - lo.position_m) / (2 * h), atol=1e-6,
                                   err_msg=f"{case} t={t}")
        np.testing.assert_allclose(mid.acceleration_mps2, (hi.velocity_mps - lo.velocity_mps) / (2 * h),
                                   atol=1e-5, err_msg=f"{case} t={t}")


@pytest.mark.parametrize("case", TRAINING_CASES)
def test_continuous_at_every_breakpoint(case, routes):
    # Position, velocity and acceleration join at every piece boundary: the take-off climb's
    # end, the steps' move and hold phases, the circle's ramps, the corners' legs and corners.
    # Except exactly one: train_corners' deliberate step, where the position jumps by step_m (at
    # rest: velocity and acceleration still join).
    route = routes[case]
    cuts = sorted({b for b in route.breakpoints_s() if 0.0 < b < route.duration_s})
    assert TAKEOFF_S in cuts
    # climb's end; steps: 5 moves x (speed-up, slow-down) + 5 holds; circle: 2 ramps; corners:
    # 5 corners x (entry, exit), the hold, the step
    assert len(cuts) >= {"train_steps": 15, "train_circle": 3, "train_lissajous": 1, "train_corners": 13}[case]
    step_s = TAKEOFF_S + route.route.step_at_s if case == "train_corners" else None
    if step_s is not None:
        assert step_s in cuts
    eps = 1e-9
    for b in cuts:
        before, after = route.sample(b - eps), route.sample(b)
        if b == step_s:
            np.testing.assert_allclose(after.position_m - before.position_m, PARAMS["train_corners"]["step_m"],
                                       atol=1e-7, err_msg=f"{case} t={b}")
        else:
            np.testing.assert_allclose(before.position_m, after.position_m, atol=1e-7, err_msg=f"{case} t={b}")
        np.testing.assert_allclose(before.velocity_mps, after.velocity_mps, atol=1e-6, err_msg=f"{case} t={b}")
        np.testing.assert_allclose(before.acceleration_mps2, after.acceleration_mps2, atol=1e-5,
                                   err_msg=f"{case} t={b}")


@pytest.mark.parametrize("case", TRAINING_CASES)
def test_starts_at_rest_at_the_origin(case, routes):
    s0 = routes[case].sample(0.0)
    for x in (s0.position_m, s0.velocity_mps, s0.acceleration_mps2):
        np.testing.assert_allclose(x, 0.0, atol=1e-12)


@pytest.mark.parametrize("case", ["train_steps", "train_circle", "train_corners"])
def test_ends_at_rest_so_the_hold_joins(case, routes):
    route = routes[case]
    end = route.sample(route.duration_s - 1e-9)
    np.testing.assert_allclose(end.velocity_mps, 0.0, atol=1e-6)
    np.testing.assert_allclose(end.acceleration_mps2, 0.0, atol=1e-5)
    np.testing.assert_allclose(end.position_m, route.final_sample().position_m, atol=1e-7)


def test_steps_hold_each_hover_point(routes):
    route = routes["train_steps"]
    steps = route.route
    points = np.reshape(PARAMS["train_steps"]["hover_points_m"], (-1, 3))
    np.testing.assert_allclose(route.sample(TAKEOFF_S).position_m, points[0], atol=1e-12)
    assert len(steps.move_times_s) == len(points) - 1
    for (start, end), goal in zip(steps.move_times_s, points[1:]):
        for t in np.linspace(end, end + PARAMS["train_steps"]["hold_s"], 7)[:-1]:
            s = steps.sample(float(t))
            np.testing.assert_allclose(s.position_m, goal, atol=1e-6)
            np.testing.assert_allclose(s.velocity_mps, 0.0, atol=1e-9)
    # moves on x, y and z alone, and one on all three
    moves = np.diff(points, axis=0)
    for axis in range(3):
        assert any(abs(m[axis]) >= 2.0 and np.count_nonzero(m) == 1 for m in moves), axis
    assert any(np.count_nonzero(m) == 3 for m in moves)
    lengths = np.linalg.norm(moves, axis=1)
    assert lengths.min() == pytest.approx(2.0) and lengths.max() == pytest.approx(8.0)


def test_circle_stays_on_its_circle_at_its_height(routes):
    route = routes["train_circle"]
    cfg = route.route.config
    t, p, v, _ = _samples(route, TAKEOFF_S)
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1] - cfg.radius_m), cfg.radius_m, atol=1e-9)
    np.testing.assert_allclose(p[:, 2], cfg.altitude_m, atol=1e-12)
    cruise = (t > TAKEOFF_S + cfg.ramp_s) & (t < route.duration_s - cfg.ramp_s)
    np.testing.assert_allclose(np.linalg.norm(v[cruise], axis=1), cfg.speed_mps, atol=1e-9)
    # flown counter-clockwise: the path length is the arc length
    assert route.route.reference_length_m() == pytest.approx(cfg.speed_mps * (cfg.duration_s - cfg.ramp_s))
    # the climb is vertical: the circle starts straight above the origin, at rest
    np.testing.assert_allclose(route.sample(TAKEOFF_S / 2).position_m[:2], 0.0, atol=1e-12)


def test_lissajous_closes_after_one_period_and_starts_moving(routes):
    route = routes["train_lissajous"].route
    start, end = route._evaluate(0.0), route._evaluate(route.duration_s)
    np.testing.assert_allclose(end.position_m, start.position_m, atol=1e-12)
    np.testing.assert_allclose(end.velocity_mps, start.velocity_mps, atol=1e-12)
    assert np.linalg.norm(start.velocity_mps) > 1.5  # the climb joins a moving state, as figure8's does


@pytest.mark.parametrize("case", TRAINING_CASES)
def test_inside_the_flight_volume_with_margin_and_above_half_a_metre(case, routes):
    route = routes[case]
    t, p, _, _ = _samples(route)
    assert np.all(p[:, :2] >= VOLUME_MIN_M[:2] + MARGIN_M) and np.all(p <= VOLUME_MAX_M - MARGIN_M)
    assert np.all(p[:, 2] >= -1e-9)  # the climb never dips under the ground
    assert p[t >= TAKEOFF_S, 2].min() >= training.MIN_HEIGHT_M
    assert route.final_sample().position_m[2] >= training.MIN_HEIGHT_M


# ------------------------------------------------------------------ envelope

@pytest.mark.parametrize("case", TRAINING_CASES)
def test_envelope_is_the_designed_one(case, routes):
    got, want = envelope(routes[case]), DESIGN[case]
    for key in ("speed_pk", "speed_rms", "accel_pk", "accel_rms", "vz_pk"):
        assert got[key] == pytest.approx(want[key], abs=0.01), (key, got)
    assert got["jerk_pk"] <= want["jerk_pk"] * 1.01, got


@pytest.mark.parametrize("case", ["train_steps", "train_circle", "train_corners"])
def test_urban_regime_routes_keep_the_urban_limits(case, routes):
    # 5 m/s, 2.5 m/s^2, 5 m/s^3: config/routes.yaml, urban
    got, lim = envelope(routes[case]), PARAMS["urban"]
    assert got["speed_pk"] <= lim["max_speed_mps"] + 1e-9
    assert got["accel_pk"] <= lim["max_accel_mps2"] + 1e-6
    assert got["jerk_pk"] <= lim["max_jerk_mps3"] * 1.01


def test_training_set_spans_the_test_routes(routes):
    test = {c: envelope(routes[c]) for c in TEST_CASES}
    train = {c: envelope(routes[c]) for c in TRAINING_CASES}
    # Every test route's peak speed, acceleration and vertical speed is reached in training.
    for key in ("speed_pk", "accel_pk", "vz_pk"):
        assert max(e[key] for e in train.values()) >= max(e[key] for e in test.values()) - 1e-6, key
    # Slow periodic regime: a curved training route at about the figure-8's and saddle's speeds
    # (within 1.5x) that also reaches their accelerations.
    slow = train["train_lissajous"]
    for c in ("figure8", "saddle"):
        assert test[c]["speed_pk"] <= slow["speed_pk"] <= 1.5 * test[c]["speed_pk"]
        assert slow["accel_pk"] >= test[c]["accel_pk"]
        assert slow["speed_rms"] >= test[c]["speed_rms"] and slow["accel_rms"] >= test[c]["accel_rms"]
    # Fast urban regime: urban's top speed held with its acceleration, and its climb speed.
    fast = train["train_circle"]
    assert fast["speed_pk"] >= test["urban"]["speed_pk"] - 1e-9
    assert fast["speed_rms"] >= 0.95 * test["urban"]["speed_rms"]
    assert fast["accel_pk"] >= test["urban"]["accel_pk"] - 1e-6
    assert train["train_steps"]["vz_pk"] >= test["urban"]["vz_pk"]


# ------------------------------------------------------------------ not a test route

@pytest.mark.parametrize("case", TRAINING_CASES)
@pytest.mark.parametrize("test_case", TEST_CASES)
def test_no_training_route_is_a_test_route(case, test_case, routes):
    a, b = routes[case], routes[test_case]
    t = np.arange(0.0, min(a.duration_s, b.duration_s), 0.05)
    pa = np.array([a.sample(float(x)).position_m for x in t])
    pb = np.array([b.sample(float(x)).position_m for x in t])
    # at the same times, more than a metre apart somewhere
    assert np.linalg.norm(pa - pb, axis=1).max() > 1.0
    # and not the same shape moved elsewhere: the paths, each centred on its mean, are more than
    # half a metre apart (Hausdorff distance) after the take-off
    qa = a.path_points(801)[int(801 * a.takeoff_s / a.duration_s):]
    qb = b.path_points(801)[int(801 * b.takeoff_s / b.duration_s):]
    qa, qb = qa - qa.mean(0), qb - qb.mean(0)
    d = np.linalg.norm(qa[:, None, :] - qb[None, :, :], axis=2)
    assert max(d.min(1).max(), d.min(0).max()) > 0.5


def _sign_changes(x: np.ndarray) -> int:
    return int(np.count_nonzero(np.diff(np.sign(x - x.mean())) != 0))


def test_lissajous_is_not_a_figure8_at_any_scale(routes):
    # Eq. (28) and the x:y of eq. (29) run x at twice the frequency of y; the Lissajous at 3:2.
    ratio = {}
    for case in ("figure8", "saddle", "train_lissajous"):
        r = routes[case].route
        t = np.arange(0.0, 400.0, 1.0 / 20.0) + 1e-3  # tens of periods, straight from the shape
        p = np.array([r._evaluate(float(x)).position_m for x in t])
        ratio[case] = _sign_changes(p[:, 0]) / _sign_changes(p[:, 1])
    assert ratio["figure8"] == pytest.approx(2.0, rel=0.05)
    assert ratio["saddle"] == pytest.approx(2.0, rel=0.05)
    assert ratio["train_lissajous"] == pytest.approx(1.5, rel=0.05)


def test_no_training_route_uses_the_urban_obstacles(routes):
    for case in TRAINING_CASES:
        assert getattr(routes[case], "obstacle_map", None) is None


# ------------------------------------------------------------------ a PID flight

@pytest.mark.parametrize("case", TRAINING_CASES)
def test_pid_flies_each_training_route_ok(case, config_dir):
    from rfpid_experiments.headless_run import run_flight

    result = run_flight(config_dir, case, "pid", seed=0)
    summary = result.summary()
    assert summary["status"] == "ok", summary["status"]
    # the P position loop (kp = 3 1/s) lags by about v / kp: <= 2 m at the circle's 5 m/s
    assert summary["rmse_m"] < 2.0, summary
    if case == "train_corners":   # its RMSE includes the step: 4.47 m of error at once
        assert summary["max_error_m"] >= math.sqrt(20.0) - 0.1, summary
    stop_s = STOP_S if case == "train_lissajous" else 0.0   # the only one that ends moving
    assert summary["sim_duration_s"] == pytest.approx(TAKEOFF_S + DURATION_S[case] + stop_s, abs=0.05)
