"""Route validation before the flight (rfpid_trajectory.route_validation, issue #12).

Each finding of the adversarial probe first (a box under the take-off climb, a map larger than
the flight volume, a user's route yielding NaN, a figure-8 four times too fast), then each check
with expectations computed here by hand, then the shipped routes and their margins.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from repo_paths import CONFIG_DIR

from rfpid_bringup.cli import main
from rfpid_common.config_files import ConfigFileError, ParameterSet
from rfpid_common.parameter_spec import select
from rfpid_control import position_loop
from rfpid_experiments.flight_setup import load_run_setup
from rfpid_experiments.headless_run import ClosedLoop
from rfpid_trajectory import route_validation as rv
from rfpid_trajectory import routes
from rfpid_trajectory.obstacles import parse_obstacle_map
from rfpid_trajectory.reference import ReferenceSample, Route

TICK_S = 0.004
G = 9.81
MASS_KG = 1.4
MAX_THRUST_N = 4 * 1.105e-5 * 1006.6 ** 2   # eq. (2) at the rotor limit: 44.785 N
# The velocity-setpoint bounds the speed checks below are computed by hand against, given here
# explicitly: the position loop's own defaults (position_loop.SPECS). The shipped
# config/controller.yaml raises them to 8 and 6 m/s (room to catch up behind the urban cruise).
SPEED_XY_MPS, SPEED_Z_MPS = 5.0, 3.0
SHIPPED_SPEED_XY_MPS, SHIPPED_SPEED_Z_MPS = 8.0, 6.0


@pytest.fixture(scope="module")
def limits() -> rv.VehicleLimits:
    params = ParameterSet(CONFIG_DIR)
    return rv.vehicle_limits(params.node("plant"), params.node("position_loop"), params.node("trajectory"))


@pytest.fixture(scope="module")
def limits_5_3(limits) -> rv.VehicleLimits:
    """The shipped limits with the velocity-setpoint bounds of the hand computations (5, 3 m/s)."""
    return dataclasses.replace(limits, max_speed_xy_mps=SPEED_XY_MPS, max_speed_z_mps=SPEED_Z_MPS)


def _config_copy(tmp_path: Path, max_speed_xy_mps: float) -> Path:
    """config/ copied to tmp_path with controller.yaml's max_speed_xy_mps set to ``max_speed_xy_mps``."""
    config = tmp_path / "config"
    shutil.copytree(CONFIG_DIR, config)
    controller = config / "controller.yaml"
    text = controller.read_text()
    shipped = f"max_speed_xy_mps: {SHIPPED_SPEED_XY_MPS}"
    assert text.count(shipped) == 1, "controller.yaml's max_speed_xy_mps moved"
    controller.write_text(text.replace(shipped, f"max_speed_xy_mps: {max_speed_xy_mps}"))
    return config


def _figure8_tilt(t: float, speed_up: float) -> float:
    """The implied tilt of the figure-8 (eq. 28, amplitude 1 m) flown ``speed_up`` times faster, at
    flight time t (the route starts after the 2 s climb): a_x = −wx² sin wx s, a_y = −wy² sin wy s,
    wx = speed_up · 10/7, wy = speed_up · 5/7, s = t − 2."""
    wx, wy = speed_up * 10.0 / 7.0, speed_up * 5.0 / 7.0
    s = t - 2.0
    return math.atan2(math.hypot(wx * wx * math.sin(wx * s), wy * wy * math.sin(wy * s)), G) if s >= 0 else 0.0


class Motion(Route):
    """A user's route in closed form: p(t) = p0 + v0 t + a t²/2 for ``duration_s``, no climb."""

    def __init__(self, p0=(0.0, 0.0, 0.0), v0=(0.0, 0.0, 0.0), a=(0.0, 0.0, 0.0), duration_s=1.0, bad_from_s=None,
                 bad_field="position"):
        self.p0, self.v0, self.a = (np.array(x, dtype=float) for x in (p0, v0, a))
        self.duration_s = duration_s
        self.bad_from_s, self.bad_field = bad_from_s, bad_field

    def _evaluate(self, t):
        p, v, a = self.p0 + self.v0 * t + 0.5 * self.a * t * t, self.v0 + self.a * t, self.a.copy()
        yaw = 0.0
        if self.bad_from_s is not None and t >= self.bad_from_s:
            nan = np.array([math.nan, 0.0, 0.0])
            p, v, a = (nan if self.bad_field == name else x for name, x in
                       (("position", p), ("velocity", v), ("acceleration", a)))
            yaw = math.nan if self.bad_field == "yaw" else 0.0
        return ReferenceSample(p, v, a, yaw, 0.0)


def refusal(route, limits, name="user") -> str:
    with pytest.raises(rv.RouteRefused) as err:
        rv.validate_route(route, limits, name=name, tick_s=TICK_S)
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"route {name}: ") and text.endswith("refused before the flight")
    return text


def _quintic_fraction(tau: float) -> float:
    """Fraction of a rest-to-rest quintic climb covered at τ = t / takeoff_s (10τ³ − 15τ⁴ + 6τ⁵)."""
    return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


def _first_tick(condition, t_end: float) -> float:
    """The first lockstep tick k·0.004 s at which ``condition(t)`` holds."""
    k = 0
    while k * TICK_S <= t_end:
        if condition(k * TICK_S):
            return k * TICK_S
        k += 1
    raise AssertionError("never")


def _obstacle_file(tmp_path: Path, name: str, edit) -> Path:
    data = yaml.safe_load((CONFIG_DIR / "urban_obstacles.yaml").read_text())
    edit(data)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


# ------------------------------------------------------------------ the findings

def test_finding_box_under_the_takeoff_climb_is_refused_before_the_flight(tmp_path):
    """The climb from the origin to the urban start [4, 4, 2] runs through a box; the planner never
    saw the climb and the flight used to be "ok" with a closest approach of 0.0 m."""
    kiosk = {"name": "kiosk", "min": [1.0, 1.0, 0.0], "max": [2.2, 2.2, 1.5]}
    path = _obstacle_file(tmp_path, "kiosk.yaml", lambda d: d["obstacles"].append(kiosk))
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "urban", "pid", overrides={"trajectory.urban.obstacles_file": str(path)})
    text = str(err.value)
    # By hand: the climb is at s·(4, 4, 2), s the quintic fraction over 2 s. Below the box top
    # (z = 2s <= 1.5) and short of x = y = 1 the distance to the box is √2 (1 − 4s), under the 1 m
    # clearance once s > (1 − 1/√2) / 4.
    s_min = (1.0 - 1.0 / math.sqrt(2.0)) / 4.0
    t_first = _first_tick(lambda t: _quintic_fraction(t / 2.0) > s_min, 2.0)
    assert "obstacle 'kiosk'" in text and "clearance 1 m" in text and f"t={t_first:.3f} s" in text, text
    assert t_first == pytest.approx(0.44)


def test_finding_box_on_the_takeoff_step_is_refused_too(tmp_path):
    """takeoff_s: 0 (the paper's step): the vehicle still flies from the origin to the start, straight."""
    kiosk = {"name": "kiosk", "min": [1.0, 1.0, 0.0], "max": [2.2, 2.2, 1.5]}
    path = _obstacle_file(tmp_path, "kiosk.yaml", lambda d: d["obstacles"].append(kiosk))
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "urban", "pid", overrides={"trajectory.urban.obstacles_file": str(path),
                                                              "trajectory.takeoff_s": 0.0})
    assert "obstacle 'kiosk'" in str(err.value) and "take-off step from the origin" in str(err.value)


def test_finding_map_larger_than_the_flight_volume_is_refused_before_flying(tmp_path, capsys):
    """The map reaches x = 150 m; the plant's volume ends at 100 m. It used to plan, fly and fail at
    t = 25 s ("left the flight volume"); now nothing flies and the line names the limit."""
    def widen(d):
        d["space"]["max"] = [200.0, 80.0, 25.0]
        d["goal"] = [150.0, 70.0, 15.0]
    path = _obstacle_file(tmp_path, "wide.yaml", widen)
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "urban", "pid", overrides={"trajectory.urban.obstacles_file": str(path)})
    text = str(err.value)
    # 100 m (envelope.volume_max_m) less the 1 m margin.
    assert "position x=" in text and "above 99 m" in text and "envelope.volume_max_m 100 m" in text, text
    t = float(text.split(" at t=")[1].split(" s")[0])
    assert 2.0 < t < 30.0   # on the planned part, before the goal
    config = tmp_path / "config"
    shutil.copytree(CONFIG_DIR, config)
    routes_yaml = config / "routes.yaml"
    routes_yaml.write_text(routes_yaml.read_text().replace("obstacles_file: urban_obstacles.yaml",
                                                           f"obstacles_file: {path}"))
    assert main(["run", "--case", "urban", "--config-dir", str(config)]) == 2
    err_lines = capsys.readouterr().err.strip().splitlines()
    assert len(err_lines) == 1 and "envelope.volume_max_m" in err_lines[0], err_lines


def test_finding_user_route_yielding_nan_is_refused_before_flying(limits):
    text = refusal(Motion(p0=(0.0, 0.0, 1.0), duration_s=5.0, bad_from_s=2.0), limits, "NanRoute")
    assert "non-finite position [nan, 0.0, 0.0] at t=2.000 s" in text


@pytest.mark.parametrize("controller", ["pid", "fpid", "rfpid"])
@pytest.mark.parametrize("field", ["position", "velocity", "acceleration", "yaw"])
def test_finding_nan_injected_at_run_time_is_a_failed_flight_with_a_reason(controller, field):
    """Past validation (the route swapped into the setup), a NaN reference used to raise out of the
    position loop (fuzzy input NaN, PID int(NaN)); now the flight fails, naming the field and time."""
    setup = load_run_setup(CONFIG_DIR, "figure8", controller, seed=1)
    bad = dataclasses.replace(setup, route=Motion(p0=(0.0, 0.0, 1.0), duration_s=4.0, bad_from_s=1.0,
                                                  bad_field=field), duration_s=4.0)
    result = ClosedLoop(bad).run()
    assert result.status == f"reference: non-finite {field} at t=1.000 s"
    assert all(result.summary()[k] is None for k in ("rmse_m", "max_error_m", "length_ratio"))
    assert len(result.samples.t_s) == 250 and result.samples.t_s[-1] == pytest.approx(0.996)
    assert np.all(np.isfinite(result.samples.rotor_command_radps))   # nothing non-finite was ever commanded


def test_nan_at_the_first_tick_fails_with_no_samples():
    setup = load_run_setup(CONFIG_DIR, "figure8", "pid")
    result = ClosedLoop(dataclasses.replace(setup, route=Motion(duration_s=2.0, bad_from_s=0.0),
                                            duration_s=2.0)).run()
    assert result.status == "reference: non-finite position at t=0.000 s"
    assert len(result.samples.t_s) == 0 and result.summary()["sim_duration_s"] == 0.0


def test_finding_figure8_four_times_too_fast_is_refused_naming_the_limit():
    """time_scale_s = 2π/4: it used to fly "ok" with a 1.9 m RMSE on a route of 1 m amplitude. By
    hand (eq. 28): v_x = A (20π/7) / T = 40/7 = 5.714 m/s when the route starts (t = takeoff_s =
    2 s), over max_speed_xy_mps 5 (given here: the shipped controller.yaml has 8); its acceleration
    A (20π/7 / T)² = 32.7 m/s² later breaks the tilt, acceleration and thrust limits too."""
    fast = {"trajectory.figure8.time_scale_s": math.pi / 2.0}
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "figure8", "pid", overrides={**fast, "position_loop.max_speed_xy_mps": SPEED_XY_MPS})
    text = str(err.value)
    assert text.startswith("route figure8: velocity v_x +5.714 m/s exceeds position_loop max_speed_xy_mps 5 m/s "
                           "at t=2.000 s"), text
    assert "max_tilt_rad" in text and "max_accel_xy_mps2" in text and "thrust_max_fraction" in text
    # Under the shipped bound (8 m/s) its 5.714 m/s is within the speed limit, and the route is still
    # refused: its tilt breaks first, as soon as a_xy leaves atan(a_xy / g) <= 0.6 (a_xy <= 6.72 m/s²).
    t_first = _first_tick(lambda t: _figure8_tilt(t, 4.0) > 0.6 * (1 + 1e-9), 10.0)
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "figure8", "pid", overrides=fast)
    text = str(err.value)
    assert text.startswith(f"route figure8: implied tilt {_figure8_tilt(t_first, 4.0):.3f} rad"), text
    assert f"max_tilt_rad 0.6 rad at t={t_first:.3f} s" in text and "max_speed_xy_mps" not in text, text


def test_figure8_twice_as_fast_breaks_the_tilt_first():
    """time_scale_s = π: v_x ≤ 20/7 = 2.86 m/s is fine, but the acceleration (a_x = −(20/7)² sin ωx t,
    a_y = −(10/7)² sin ωy t) asks a tilt atan(|a_xy| / g) above 0.6 rad before a_x reaches 8 m/s²."""
    wx, wy = 20.0 / 7.0, 10.0 / 7.0

    def tilt(t):
        s = t - 2.0
        return math.atan2(math.hypot(wx * wx * math.sin(wx * s), wy * wy * math.sin(wy * s)), G) if s >= 0 else 0.0

    t_first = _first_tick(lambda t: tilt(t) > 0.6 * (1 + 1e-9), 10.0)
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "figure8", "pid", overrides={"trajectory.figure8.time_scale_s": math.pi})
    text = str(err.value)
    assert f"implied tilt {tilt(t_first):.3f} rad" in text and "max_tilt_rad 0.6 rad" in text, text
    assert f"at t={t_first:.3f} s" in text


def test_the_cli_refuses_with_one_line_and_exit_2(tmp_path, capsys):
    config = _config_copy(tmp_path, SPEED_XY_MPS)   # the figure-8 four times too fast breaks 5 m/s first
    routes_yaml = config / "routes.yaml"
    routes_yaml.write_text(routes_yaml.read_text().replace("time_scale_s: 6.283185307179586",
                                                           "time_scale_s: 1.5707963267948966"))
    assert main(["run", "--case", "figure8", "--config-dir", str(config), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert (len(lines) == 1 and lines[0].startswith("rfpid run: error: route figure8: ")
            and "max_speed_xy_mps 5 m/s" in lines[0]), lines


# ------------------------------------------------------------------ each check, by hand

def test_speed_of_a_straight_segment(limits_5_3, limits):
    """Rest at the origin, 3 m/s² along x: v = 3t passes 5 m/s (max_speed_xy_mps given as 5) at
    t = 5/3 s; the first tick after it is k = 417 (t = 1.668 s, v = 5.004 m/s). No climb: a route
    without one is checked from t = 0."""
    text = refusal(Motion(a=(3.0, 0.0, 0.0), duration_s=2.0), limits_5_3)
    assert "velocity v_x +5.004 m/s exceeds position_loop max_speed_xy_mps 5 m/s at t=1.668 s" in text
    # The shipped bound (8 m/s) accepts it: at most 3 · 1.996 = 5.988 m/s.
    rv.validate_route(Motion(a=(3.0, 0.0, 0.0), duration_s=2.0), limits, name="ok", tick_s=TICK_S)
    report = rv.validate_route(Motion(a=(3.0, 0.0, 0.0), duration_s=1.6), limits_5_3, name="ok", tick_s=TICK_S)
    # At t = duration_s (1.6 s) the route holds its end at rest (Route.sample), so the fastest
    # sample is the tick before: 3 · 1.596 = 4.788 m/s.
    assert report.peaks["speed_xy_mps"] == pytest.approx(4.788)
    assert report.peaks["accel_xy_mps2"] == pytest.approx(3.0)
    assert report.peaks["tilt_rad"] == pytest.approx(math.atan(3.0 / G))
    assert report.samples == 401                                     # ticks 0 .. 400 (1.6 s)


def test_vertical_speed_has_its_own_limit(limits_5_3, limits):
    # max_speed_z_mps given as 3 m/s; the 5 m/s of max_speed_xy_mps would pass 3.5 m/s
    text = refusal(Motion(p0=(0.0, 0.0, 1.0), v0=(0.0, 0.0, 3.5), duration_s=1.0), limits_5_3)
    assert "velocity v_z +3.500 m/s exceeds position_loop max_speed_z_mps 3 m/s at t=0.000 s" in text
    rv.validate_route(Motion(p0=(0.0, 0.0, 1.0), v0=(0.0, 0.0, 3.5), duration_s=1.0), limits, name="ok",
                      tick_s=TICK_S)   # the shipped 6 m/s


def test_implied_tilt_is_atan_of_a_over_g(limits):
    """Constant horizontal acceleration a: tilt atan(a / g). 6.5 m/s² → 0.585 rad (accepted);
    7 m/s² (below max_accel_xy 8) → atan(7 / 9.81) = 0.620 rad > 0.6."""
    report = rv.validate_route(Motion(p0=(0.0, 0.0, 2.0), a=(0.0, 6.5, 0.0), duration_s=0.5), limits,
                               name="ok", tick_s=TICK_S)
    assert report.peaks["tilt_rad"] == pytest.approx(math.atan(6.5 / G), abs=1e-12)
    text = refusal(Motion(p0=(0.0, 0.0, 2.0), a=(7.0 / math.sqrt(2), 7.0 / math.sqrt(2), 0.0), duration_s=0.5), limits)
    assert f"implied tilt {math.atan(7.0 / G):.3f} rad ({math.degrees(math.atan(7.0 / G)):.1f} deg" in text
    assert "max_tilt_rad 0.6 rad at t=0.000 s" in text
    # Braking while descending tilts more: atan2(a_xy, g + a_z), a_z = −4 → atan2(4, 5.81) = 0.603.
    text = refusal(Motion(p0=(0.0, 0.0, 5.0), a=(4.0, 0.0, -4.0), duration_s=0.5), limits)
    assert f"implied tilt {math.atan2(4.0, G - 4.0):.3f} rad" in text


def test_acceleration_per_axis(limits):
    text = refusal(Motion(p0=(0.0, 0.0, 5.0), a=(0.0, 0.0, 8.5), duration_s=0.5), limits)
    assert "acceleration a_z +8.500 m/s^2 exceeds position_loop max_accel_z_mps2 8 m/s^2 at t=0.000 s" in text


def test_implied_thrust_within_the_fractions_of_the_maximum(limits):
    """m |a + g ẑ| within [0.05, 0.9] × 4 c_T ϖ_max² = [2.239, 40.307] N (acceleration limits
    lifted so that thrust is the check that binds)."""
    assert limits.max_thrust_n == pytest.approx(MAX_THRUST_N)
    loose = dataclasses.replace(limits, max_accel_z_mps2=100.0, max_speed_z_mps=100.0)
    text = refusal(Motion(p0=(0.0, 0.0, 5.0), a=(0.0, 0.0, 20.0), duration_s=0.2), loose)
    assert f"implied thrust {MASS_KG * (G + 20.0):.2f} N exceeds" in text and f"= {0.9 * MAX_THRUST_N:.2f} N" in text
    text = refusal(Motion(p0=(0.0, 0.0, 30.0), a=(0.0, 0.0, -8.5), duration_s=0.2), loose)
    assert f"implied thrust {MASS_KG * (G - 8.5):.2f} N is below" in text and f"= {0.05 * MAX_THRUST_N:.2f} N" in text
    report = rv.validate_route(Motion(p0=(0.0, 0.0, 30.0), a=(0.0, 0.0, -8.0), duration_s=0.2), loose,
                               name="ok", tick_s=TICK_S)
    assert report.peaks["thrust_min_n"] == pytest.approx(MASS_KG * (G - 8.0))


def test_flight_volume_with_its_margin_and_the_floor(limits):
    # 100 m less 1 m of margin: 99.5 m is out, 98.9 m in (its margin to the face: 1.1 m).
    # (The vehicle gets to the hover on the straight step from the origin, which leaves first.)
    text = refusal(Motion(p0=(99.5, 0.0, 5.0), duration_s=0.1), limits)
    assert "m is above 99 m" in text and "take-off step from the origin" in text
    text = refusal(Motion(p0=(98.0, 0.0, 5.0), v0=(2.0, 0.0, 0.0), duration_s=1.0), limits)
    assert "position x=99.008 m is above 99 m" in text and "at t=0.504 s" in text   # 98 + 2 · 0.504
    report = rv.validate_route(Motion(p0=(98.9, 0.0, 5.0), duration_s=0.1), limits, name="ok", tick_s=TICK_S)
    assert report.volume_margin_min_m == pytest.approx(1.1)
    # The take-off step from the origin is on the ground: the floor takes no margin; below it is out.
    rv.validate_route(Motion(p0=(0.0, 0.0, 0.0), duration_s=0.1), limits, name="ok", tick_s=TICK_S)
    text = refusal(Motion(p0=(0.0, 0.0, 1.0), v0=(0.0, 0.0, -2.0), duration_s=1.0), limits)
    assert "position z=-0.008 m is below 0 m" in text and "floor" in text and "t=0.504 s" in text
    wider = dataclasses.replace(limits, volume_margin_m=0.0)
    rv.validate_route(Motion(p0=(99.5, 0.0, 5.0), duration_s=0.1), wider, name="ok", tick_s=TICK_S)


class Boxed(Motion):
    obstacle_map = parse_obstacle_map({"space": {"min": [0.0, 0.0, 0.0], "max": [20.0, 20.0, 10.0]},
                                       "start": [1.0, 1.0, 1.0], "goal": [19.0, 19.0, 1.0],
                                       "obstacles": [{"name": "shed", "min": [5.0, 5.0, 0.0], "max": [7.0, 7.0, 3.0]},
                                                     {"name": "tower", "min": [10.0, 0.0, 0.0],
                                                      "max": [12.0, 4.0, 9.0]}]},
                                      "test map")
    clearance_m = 1.0


def test_obstacle_clearance_names_the_box(limits):
    # A hover 0.9 m west of the tower (x = 10 − 0.9). The vehicle gets there on the straight step
    # from the origin, sampled every 1 cm (953 points for 9.527 m): the first one under 1 m from
    # the tower, at fraction f = i / 953, is 10 − 9.1 f away.
    n = math.ceil(math.dist((0, 0, 0), (9.1, 2.0, 2.0)) / 0.01)
    first = next(10.0 - 9.1 * i / n for i in range(n) if 10.0 - 9.1 * i / n < 1.0)
    text = refusal(Boxed(p0=(9.1, 2.0, 2.0), duration_s=0.2), limits)
    assert (f"is {first:.3f} m from obstacle 'tower', closer than the clearance 1 m (test map) on the take-off step "
            "from the origin") in text, text
    report = rv.validate_route(Boxed(p0=(8.9, 2.0, 2.0), duration_s=0.2), limits, name="ok", tick_s=TICK_S)
    assert report.obstacle_distance_min_m == pytest.approx(1.1)
    # Flying east at 1 m/s from x = 2, y = 6 at 1 m height: hits the shed's 1 m band at x = 4,
    # t = 2 s (the box starts at x = 5).
    text = refusal(Boxed(p0=(2.0, 6.0, 1.0), v0=(1.0, 0.0, 0.0), duration_s=3.0), limits)
    assert "obstacle 'shed'" in text and "t=2.004 s" in text
    # Leaving the map's space is refused too (only its boxes are known).
    text = refusal(Boxed(p0=(2.0, 19.0, 2.0), v0=(0.0, 1.0, 0.0), duration_s=2.0), limits)
    assert "leaves the obstacle map's space" in text and "t=1.004 s" in text


def test_a_route_that_raises_or_lies_about_its_duration_is_refused(limits):
    class Raising(Motion):
        def _evaluate(self, t):
            if t > 0.5:
                raise ZeroDivisionError("user bug")
            return super()._evaluate(t)

    assert "raised ZeroDivisionError: user bug at t=0.504 s" in refusal(Raising(duration_s=1.0), limits)
    assert "duration_s must be a number" in refusal(Motion(duration_s=math.inf), limits)
    assert "duration_s must be a number" in refusal(Motion(duration_s=float(rv.MAX_DURATION_S + 1)), limits)


def test_the_first_violation_in_time_is_reported():
    """Speed breaks at t = 1.668 s (as above, max_speed_xy_mps given as 5 m/s), the volume only at
    x = 99 m much later (90 + 1.5 t² = 99 at t = 2.449 s)."""
    params = ParameterSet(CONFIG_DIR, overrides=[("the hand computation's bound",
                                                  {"position_loop": {"max_speed_xy_mps": SPEED_XY_MPS}})])
    limits = rv.vehicle_limits(params.node("plant"), params.node("position_loop"), params.node("trajectory"))
    text = refusal(Motion(p0=(90.0, 0.0, 5.0), a=(3.0, 0.0, 0.0), duration_s=3.0), limits)
    assert "max_speed_xy_mps" in text.split(" (later also")[0] and "(later also: flight volume)" in text


# ------------------------------------------------------------------ limits, climb, shipped routes

def test_limit_specs_are_the_position_loops():
    """route_validation mirrors the position loop's limit parameters (it may not import control)."""
    theirs = {s.name: s for s in position_loop.SPECS}
    for spec in rv.LIMIT_SPECS:
        assert theirs[spec.name] == spec, spec.name


def test_limits_follow_the_layers_of_a_flight():
    """A caller's override of a position-loop limit reaches the validation of `rfpid run`."""
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "train_circle", "pid", overrides={"position_loop.max_speed_xy_mps": 4.0})
    assert "max_speed_xy_mps 4 m/s" in str(err.value)
    load_run_setup(CONFIG_DIR, "figure8", "pid", overrides={"trajectory.validation.volume_margin_m": 15.0})
    with pytest.raises(ConfigFileError) as err:
        load_run_setup(CONFIG_DIR, "figure8", "pid", overrides={"trajectory.validation.volume_margin_m": 19.0})
    assert "is below -1 m" in str(err.value) and "validation.volume_margin_m 19 m" in str(err.value)


def test_vehicle_limits_from_config_reads_the_files_and_defaults_without_them(tmp_path, limits):
    assert rv.vehicle_limits_from_config(CONFIG_DIR, {}) == limits
    assert (limits.max_speed_xy_mps, limits.max_speed_z_mps) == (SHIPPED_SPEED_XY_MPS, SHIPPED_SPEED_Z_MPS)
    # No files: the specs' defaults, equal to ours but for the velocity-setpoint bounds, which
    # controller.yaml raises from the position loop's 5 and 3 m/s.
    assert rv.vehicle_limits_from_config(tmp_path, {}) == dataclasses.replace(
        limits, max_speed_xy_mps=SPEED_XY_MPS, max_speed_z_mps=SPEED_Z_MPS)


@pytest.mark.parametrize("case", routes.CASES)
def test_every_shipped_route_passes_with_its_margins(case, limits):
    params = ParameterSet(CONFIG_DIR)
    route = routes.make_route(case, select(params.node("trajectory"), routes.SPECS), CONFIG_DIR)
    report = rv.validate_route(route, limits, name=case, tick_s=TICK_S)
    assert all(margin >= 0.0 for margin in report.margins().values()), report.margins()
    # After the climb the shipped routes stay far from the tilt limit: at most 0.253 rad (urban's
    # 2.5 m/s² at 14.5°) against 0.6.
    assert report.peaks["tilt_rad"] < 0.26
    assert report.volume_margin_min_m >= 10.0 - 1e-9     # train_circle reaches x = −10 (volume −20)
    load_run_setup(CONFIG_DIR, case, "pid")               # the flight path accepts it too


def test_the_urban_climb_asks_more_than_the_tilt_limit_and_is_exempt(limits):
    """By hand: 6 m in 2 s rest to rest peaks at 5.7735 · 6 / 4 = 8.660 m/s² along (4, 4, 2) / 6; at
    the braking peak a_xy = 8.165, a_z = −2.887, tilt atan2(8.165, 9.81 − 2.887) = 0.868 rad > 0.6.
    The climb is the paper's step, smoothed (takeoff_s: 0 is the step itself), so its peaks are
    reported, not refused."""
    params = ParameterSet(CONFIG_DIR)
    route = routes.make_route("urban", select(params.node("trajectory"), routes.SPECS), CONFIG_DIR)
    report = rv.validate_route(route, limits, name="urban", tick_s=TICK_S)
    peak = 10.0 / math.sqrt(3.0) * 6.0 / 4.0
    expected = math.atan2(peak * math.sqrt(32.0) / 6.0, G - peak * 2.0 / 6.0)
    assert report.climb_peaks["tilt_rad"] == pytest.approx(expected, abs=2e-3) and expected > limits.max_tilt_rad
    assert report.climb_s == 2.0


@pytest.mark.graph
def test_trajectory_node_alone_refuses_a_route_with_one_line_and_exit_2(tmp_path):
    from ros_graph import nodes

    # the figure-8 four times too fast, against a vehicle whose max_speed_xy_mps is 5 m/s
    fast = {"figure8": {"time_scale_s": math.pi / 2.0}, "config_dir": str(_config_copy(tmp_path, SPEED_XY_MPS))}
    with nodes(tmp_path, ("trajectory", fast)) as (group, probe):
        exit_ = group.wait_any(timeout_s=30.0)
    assert exit_ is not None and exit_.returncode == 2
    lines = [line for line in exit_.tail if "max_speed_xy_mps" in line]
    assert (len(lines) == 1 and "route figure8" in lines[0] and "error" in lines[0]
            and "max_speed_xy_mps 5 m/s" in lines[0]), exit_.tail
