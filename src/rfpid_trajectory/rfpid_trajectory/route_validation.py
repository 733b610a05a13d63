"""Route validation before the flight: is the whole reference flyable, before anything flies?

A route (``reference.Route``) is a function of time, and nothing used to look at all of it
before the flight: a box under the take-off climb, an obstacle map larger than the plant's
flight volume, a user's route yielding NaN, a figure-8 four times too fast were all flown (and
failed late, or "succeeded" 5 m off the route). :func:`validate_route` samples the whole route
first and refuses it with one line — the route, the first violation, its time and value, and
the parameter it breaks (:class:`RouteRefused`, a ``ConfigError``: ``rfpid`` exits 2, the
trajectory node exits 2 with ``StartupError``).

**Samples.** At every lockstep tick t_k = k · tick_s (4 ms; the same products ``k * tick_s``
the closed loop forms) from 0 to ``duration_s``, and at ``duration_s`` itself, whose sample is
the held end state: every reference the position loop (50 Hz) and the trajectory node (every
tick) will ever be given, the take-off climb included. Between two samples the distance to a
box or a face can dip below the nearer sample's by at most |v| · tick_s / 2 (1 cm at 5 m/s):
what the geometric checks can miss. The
vehicle starts at rest at the origin (``quadrotor_plant``): a route whose first point is
elsewhere (``takeoff_s: 0``, the paper's step, or a user's route) makes it fly there first, so
the straight line from the origin to that point (every 1 cm) is checked for the geometry too.

**Checks**, in this order at each sample (the earliest violation in time is reported; a tie
goes to the first check):

1. *finite*: position, velocity, acceleration, yaw and yaw rate; a route that raises while
   sampled is refused with its exception;
2. *flight volume*: inside the plant's ``envelope.volume_min_m`` .. ``volume_max_m``
   (``rfpid_sim.flight_envelope``; leaving it fails the flight) shrunk by
   ``validation.volume_margin_m`` (1 m) on every face but the floor, room for tracking errors
   of the order of the urban route's lag. The floor is the ground (every flight starts on it at
   z = 0, held up by the plant's ground contact), so it takes no margin;
3. *obstacles* (routes with an ``obstacle_map``: urban, waypoints with an obstacle file): at
   least the route's ``clearance_m`` (``urban.clearance_m``, ``waypoints.clearance_m``: the
   planner's clearance, 1 m) from every box, and inside the map's space (closed): the boxes of
   the map are all that is known there;
4. *vehicle limits*, after the take-off climb (``takeoff_s``; see below), the limits of the
   position loop (``rfpid_control.position_loop``, whose parameter names these are; the SE(3)
   law keeps its acceleration, tilt and thrust limits and, having no velocity setpoint, is held
   to the speed limits as the cascade it is compared with):

   - velocity per axis ≤ ``max_speed_xy_mps`` (x, y), ``max_speed_z_mps`` (z): the bounds of the
     velocity setpoint of eq. (10), (13), per axis as the loop clips them. Without velocity
     feed-forward (the paper's structure) the vehicle moves at v_ref only with a setpoint of
     v_ref, so a faster route leaves it behind for good;
   - acceleration per axis ≤ ``max_accel_xy_mps2``, ``max_accel_z_mps2``: the bounds of the
     acceleration command of eq. (12), (14);
   - implied tilt θ = atan2(|a_xy|, g + a_z) ≤ ``max_tilt_rad``: the angle between body z and
     world z that points the thrust along a + g ẑ, eq. (12) inverted exactly (the cascade's
     small-angle form |a_xy|/g differs at second order; SE(3) clips this very angle);
   - implied thrust m |a + g ẑ| within [``thrust_min_fraction``, ``thrust_max_fraction``] of the
     maximum thrust 4 c_T ϖ_max² (eq. (2), (14); ``quadrotor_params.max_thrust_n``), with the
     nominal airframe (the controllers' model; a scenario's mismatch is unknown to them too).

   A limit holds with a relative tolerance of 1e-9 (``train_circle`` cruises at exactly the
   5 m/s of ``max_speed_xy_mps``).

**Why the climb is exempt from the vehicle limits** (it is checked for 1–3). The take-off climb
is the paper's step from rest at the origin, smoothed (``takeoff``); ``takeoff_s: 0`` restores
the step itself, which asks an infinite acceleration and is an accepted configuration. The
position loop answers a step, or a climb steeper than its limits, saturated for a moment and
then catches up; what it cannot do is follow a route that keeps asking more than its limits.
The shipped urban climb (6 m in 2 s) asks a tilt of 0.87 rad against the 0.6 rad of
``max_tilt_rad`` at its end (``config/routes.yaml`` says its limits bind the planned part only),
and flies ok; checking the climb would refuse the paper's own start. The report keeps the
climb's peaks (:attr:`RouteReport.climb_peaks`) so that they are visible. The price: a first
point far from the origin makes a climb no vehicle follows in ``takeoff_s`` (20 m in 2 s peaks
at 19 m/s), which this check lets through and the flight then fails (lost track); the waypoints
case, whose first point is the user's, stretches its climb to its file's limits for that reason
(``waypoints.climb_duration_s``).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from rfpid_common.config_files import PARAMETER_FILES, ParameterSet
from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_sim.flight_envelope import FlightEnvelope

from .obstacles import distance_to_boxes_m

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("validation.volume_margin_m", 1.0,
              "Distance the route keeps from the faces of the plant's flight volume (envelope.volume_min_m, "
              "volume_max_m; not from the floor, where every flight starts) [m]", lo=0.0, hi=1.0e3),
)

# The position loop's limits, as rfpid_control.position_loop.SPECS declares them (trajectory may not
# import control: docs/architecture.md, "Packages"; test_route_validation keeps the two equal).
LIMIT_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("max_speed_xy_mps", 5.0, "horizontal velocity setpoint bound [m/s]", lo=0.0, lo_open=True, hi=100.0),
    ParamSpec("max_speed_z_mps", 3.0, "vertical velocity setpoint bound [m/s]", lo=0.0, lo_open=True, hi=100.0),
    ParamSpec("max_accel_xy_mps2", 8.0, "horizontal acceleration command bound [m/s^2]",
              lo=0.0, lo_open=True, hi=100.0),
    ParamSpec("max_accel_z_mps2", 8.0, "vertical acceleration command bound [m/s^2]", lo=0.0, lo_open=True, hi=100.0),
    ParamSpec("max_tilt_rad", 0.6, "bound on the roll and pitch setpoints [rad]", lo=0.0, lo_open=True, hi=1.5),
    ParamSpec("thrust_min_fraction", 0.05, "lowest thrust command as a fraction of the maximum thrust", lo=0.0, hi=1.0),
    ParamSpec("thrust_max_fraction", 0.9, "highest thrust command as a fraction of the maximum thrust",
              lo=0.0, lo_open=True, hi=1.0),
)

REL_TOL = 1e-9             # a limit holds up to this relative excess (float rounding of exact limits)
STEP_PATH_SPACING_M = 0.01  # samples of the straight take-off step from the origin to the first point
MAX_DURATION_S = 3600.0     # longer routes are refused before sampling (an hour: 900 000 ticks)


class RouteRefused(ConfigError):
    """The route breaks a check before the flight; ``str()`` is one line (``route NAME: ...``)."""


@dataclass(frozen=True)
class VehicleLimits:
    """What a route must stay within: the flight volume and the position loop's limits."""

    volume_min_m: tuple[float, float, float]
    volume_max_m: tuple[float, float, float]
    volume_margin_m: float
    max_speed_xy_mps: float
    max_speed_z_mps: float
    max_accel_xy_mps2: float
    max_accel_z_mps2: float
    max_tilt_rad: float
    thrust_min_fraction: float
    thrust_max_fraction: float
    max_thrust_n: float           # 4 c_T ϖ_max² of the nominal airframe
    mass_kg: float
    gravity_mps2: float

    @property
    def thrust_min_n(self) -> float:
        return self.thrust_min_fraction * self.max_thrust_n

    @property
    def thrust_max_n(self) -> float:
        return self.thrust_max_fraction * self.max_thrust_n


def vehicle_limits(plant: Mapping[str, Any] | None, position_loop: Mapping[str, Any] | None,
                   trajectory: Mapping[str, Any] | None = None) -> VehicleLimits:
    """The limits from the flattened parameters of the plant (``envelope.*``), the position loop
    (its limits and the ``/**`` airframe) and the trajectory node (``validation.*``); other keys
    are ignored. Raises ConfigError naming a refused value."""
    envelope = FlightEnvelope.from_params(plant)
    airframe = QuadrotorParams.from_params(position_loop)
    loop = parse_params(LIMIT_SPECS, position_loop, allow_unknown=True)
    margin = parse_params(SPECS, trajectory, allow_unknown=True)["validation.volume_margin_m"]
    return VehicleLimits(tuple(envelope.volume_min_m), tuple(envelope.volume_max_m), margin,
                         **{s.name: loop[s.name] for s in LIMIT_SPECS},
                         max_thrust_n=airframe.max_thrust_n, mass_kg=airframe.mass_kg,
                         gravity_mps2=airframe.gravity_mps2)


def vehicle_limits_from_config(config_dir: str | Path, trajectory: Mapping[str, Any] | None = None) -> VehicleLimits:
    """The limits of the vehicle that the parameter files of ``config_dir`` describe (their
    ``plant`` and ``position_loop`` sections; a missing file leaves its defaults): what the
    trajectory node started alone validates against. Raises ConfigFileError or ConfigError."""
    folder = Path(config_dir)
    files = tuple(name for name in PARAMETER_FILES if (folder / name).is_file())
    params = ParameterSet(folder, files)
    return vehicle_limits(params.node("plant"), params.node("position_loop"), trajectory)


@dataclass(frozen=True)
class RouteReport:
    """What :func:`validate_route` measured on an accepted route.

    ``peaks`` (after the take-off climb) and ``climb_peaks`` (during it, not checked against the
    limits): ``speed_xy_mps``, ``speed_z_mps`` (largest |v| of an axis), ``accel_xy_mps2``,
    ``accel_z_mps2``, ``tilt_rad``, ``thrust_min_n``, ``thrust_max_n``.
    """

    name: str
    samples: int
    duration_s: float
    climb_s: float
    peaks: dict
    climb_peaks: dict
    volume_margin_min_m: float          # closest approach to a face of the flight volume (floor excluded)
    obstacle_distance_min_m: float | None
    limits: VehicleLimits = field(repr=False)

    def margins(self) -> dict:
        """Limit minus peak for each vehicle limit (positive: inside), after the climb."""
        lim, p = self.limits, self.peaks
        return {"speed_xy_mps": lim.max_speed_xy_mps - p["speed_xy_mps"],
                "speed_z_mps": lim.max_speed_z_mps - p["speed_z_mps"],
                "accel_xy_mps2": lim.max_accel_xy_mps2 - p["accel_xy_mps2"],
                "accel_z_mps2": lim.max_accel_z_mps2 - p["accel_z_mps2"],
                "tilt_rad": lim.max_tilt_rad - p["tilt_rad"],
                "thrust_max_n": lim.thrust_max_n - p["thrust_max_n"],
                "thrust_min_n": p["thrust_min_n"] - lim.thrust_min_n}


_FIELDS = ("position", "velocity", "acceleration", "yaw", "yaw rate")


def non_finite_field(sample) -> str | None:
    """The first non-finite field of a reference sample (``position``, ``velocity``,
    ``acceleration``, ``yaw``, ``yaw rate``), or None when every value is finite. Cheap enough
    for every tick of a flight."""
    p, v, a = sample.position_m, sample.velocity_mps, sample.acceleration_mps2
    total = (p[0] + p[1] + p[2] + v[0] + v[1] + v[2] + a[0] + a[1] + a[2]
             + sample.yaw_rad + sample.yaw_rate_radps)
    if math.isfinite(total):
        return None
    for name, values in zip(_FIELDS, (p, v, a, (sample.yaw_rad,), (sample.yaw_rate_radps,))):
        if not all(math.isfinite(float(x)) for x in values):
            return name
    return None  # finite values whose sum overflowed


def _sample_times(duration_s: float, tick_s: float) -> np.ndarray:
    n = int(math.floor(duration_s / tick_s + 1e-9))
    times = [k * tick_s for k in range(n + 1)]
    if times[-1] < duration_s:
        times.append(duration_s)
    return np.array(times)


def _peaks(v: np.ndarray, a: np.ndarray, g: float, m: float) -> dict:
    if len(v) == 0:
        return {}
    horizontal = np.hypot(a[:, 0], a[:, 1])
    lift = np.linalg.norm(a + np.array([0.0, 0.0, g]), axis=1)
    return {"speed_xy_mps": float(np.abs(v[:, :2]).max()), "speed_z_mps": float(np.abs(v[:, 2]).max()),
            "accel_xy_mps2": float(np.abs(a[:, :2]).max()), "accel_z_mps2": float(np.abs(a[:, 2]).max()),
            "tilt_rad": float(np.arctan2(horizontal, g + a[:, 2]).max()),
            "thrust_min_n": float(m * lift.min()), "thrust_max_n": float(m * lift.max())}


def _first(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if len(hits) else None


def _over(x: np.ndarray, limit: float) -> np.ndarray:
    return x > limit * (1.0 + REL_TOL)


def validate_route(route, limits: VehicleLimits, *, name: str, tick_s: float) -> RouteReport:
    """Check ``route`` against ``limits`` (see the module docstring); raise :class:`RouteRefused`
    naming ``name`` and the first violation, else return what was measured."""
    def refuse(reason: str) -> RouteRefused:
        return RouteRefused(f"route {name}", f"{reason}; refused before the flight")

    duration = getattr(route, "duration_s", None)
    if isinstance(duration, bool) or not (isinstance(duration, numbers.Real) and 0.0 <= duration <= MAX_DURATION_S):
        raise refuse(f"duration_s must be a number in [0, {MAX_DURATION_S:g}] s (got {duration!r})")
    if not (tick_s > 0.0 and math.isfinite(tick_s)):
        raise ValueError(f"tick_s must be a positive number (got {tick_s!r})")
    times = _sample_times(float(duration), tick_s)
    P, V, A = _sampled(route, times, refuse)
    # Geometry: the samples, after the take-off step from the origin when the route starts elsewhere.
    start = P[0]
    gap = float(np.linalg.norm(start))
    steps = int(math.ceil(gap / STEP_PATH_SPACING_M)) if gap > 1e-9 else 0
    step_points = np.outer(np.linspace(0.0, 1.0, steps + 1)[:-1], start) if steps else np.empty((0, 3))
    points = np.vstack([step_points, P])
    found = _Violations(times, offset=len(step_points))
    volume_margin_min = _check_volume(points, limits, found)
    closest = _check_obstacles(route, points, found)
    climb_s = float(getattr(route, "takeoff_s", 0.0) or 0.0)
    flown = times >= climb_s
    _check_vehicle_limits(V, A, flown, limits, found)
    first = found.first()
    if first is not None:
        raise refuse(first)
    g, m = limits.gravity_mps2, limits.mass_kg
    return RouteReport(name=name, samples=len(times), duration_s=float(duration), climb_s=climb_s,
                       peaks=_peaks(V[flown], A[flown], g, m), climb_peaks=_peaks(V[~flown], A[~flown], g, m),
                       volume_margin_min_m=volume_margin_min, obstacle_distance_min_m=closest, limits=limits)


def _sampled(route, times: np.ndarray, refuse) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions, velocities, accelerations) of ``route`` at ``times``, each (n, 3); a sample that
    raises or is not finite is refused (``refuse(reason)`` makes the exception)."""
    n = len(times)
    P, V, A = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    Y = np.empty((n, 2))  # yaw, yaw rate
    for i, t in enumerate(times):
        try:
            s = route.sample(float(t))
            P[i], V[i], A[i] = s.position_m, s.velocity_mps, s.acceleration_mps2
            Y[i] = s.yaw_rad, s.yaw_rate_radps
        except Exception as err:  # a user's route: whatever it raises is a refusal, not a traceback
            raise refuse(f"sampling the route raised {type(err).__name__}: {err} at t={t:.3f} s") from None
    fields = (P, V, A, Y[:, :1], Y[:, 1:])
    bad = _first(~np.all(np.isfinite(np.hstack(fields)), axis=1))
    if bad is not None:
        field_name, values = next((f, x[bad]) for f, x in zip(_FIELDS, fields) if not np.all(np.isfinite(x[bad])))
        shown = values.tolist() if len(values) == 3 else float(values[0])
        raise refuse(f"non-finite {field_name} {shown} at t={times[bad]:.3f} s")
    return P, V, A


class _Violations:
    """The violations found on a route's points: the take-off step from the origin (the first
    ``offset`` points), then one point per sample time of ``times``."""

    def __init__(self, times: np.ndarray, offset: int):
        self.times, self.offset = times, offset
        self.found: list[tuple[int, int, str, str]] = []  # (index into points, check order, what is broken, reason)

    def add(self, i: int | None, order: int, what: str, reason) -> None:
        """Record a violation at points[i] (none when i is None); ``reason(i)`` words it."""
        if i is not None:
            at = (" on the take-off step from the origin to the route's first point" if i < self.offset
                  else f" at t={self.times[i - self.offset]:.3f} s")
            self.found.append((i, order, what, reason(i) + at))

    def first(self) -> str | None:
        """The earliest violation's words (the check order breaks ties), naming the other kinds found later."""
        if not self.found:
            return None
        found = sorted(self.found, key=lambda item: (item[0], item[1]))
        later = list(dict.fromkeys(item[2] for item in found[1:] if item[2] != found[0][2]))
        return found[0][3] + (f" (later also: {', '.join(later)})" if later else "")


def _check_volume(points: np.ndarray, limits: VehicleLimits, found: _Violations) -> float:
    """Every point inside the flight volume less its margin; the smallest distance to its walls [m]."""
    lo = np.array(limits.volume_min_m, dtype=float)
    hi = np.array(limits.volume_max_m, dtype=float)
    margin = limits.volume_margin_m
    low, high = lo + np.array([margin, margin, 0.0]), hi - margin
    for k, axis in enumerate("xyz"):
        i = _first(points[:, k] < low[k] - 1e-9)
        why = ("the floor, envelope.volume_min_m" if k == 2
               else f"envelope.volume_min_m {lo[k]:g} m plus validation.volume_margin_m {margin:g} m")
        found.add(i, 1, "flight volume", lambda i: f"position {axis}={points[i, k]:.3f} m is below {low[k]:g} m, "
                                                   f"outside the flight volume ({why})")
        i = _first(points[:, k] > high[k] + 1e-9)
        found.add(i, 1, "flight volume", lambda i: f"position {axis}={points[i, k]:.3f} m is above {high[k]:g} m, "
                                                   f"outside the flight volume (envelope.volume_max_m {hi[k]:g} m "
                                                   f"less validation.volume_margin_m {margin:g} m)")
    return float(np.concatenate([points[:, :2] - lo[:2], hi - points], axis=1).min())


def _check_obstacles(route, points: np.ndarray, found: _Violations) -> float | None:
    """Every point clear of the route's obstacles and inside its map (a route with an
    ``obstacle_map``); the closest approach [m], None without obstacles."""
    obstacle_map = getattr(route, "obstacle_map", None)
    if obstacle_map is None:
        return None
    clearance = float(getattr(route, "clearance_m", 0.0))
    dist = obstacle_map.distance_m(points)
    i = _first(dist < clearance - 1e-9)
    if i is not None:
        per_box = [float(distance_to_boxes_m(points[i], b.min_m, b.max_m)[0]) for b in obstacle_map.boxes]
        box = obstacle_map.boxes[int(np.argmin(per_box))]
        where = "inside" if dist[i] == 0.0 else f"{dist[i]:.3f} m from"
        found.add(i, 2, "clearance", lambda i: f"position {np.round(points[i], 3).tolist()} is {where} obstacle "
                                               f"{box.name!r}, closer than the clearance {clearance:g} m "
                                               f"({obstacle_map.source})")
    i = _first(~obstacle_map.inside_space(points))
    found.add(i, 2, "obstacle map space", lambda i: (
        f"position {np.round(points[i], 3).tolist()} leaves the obstacle map's space "
        f"{obstacle_map.space_min_m.tolist()}..{obstacle_map.space_max_m.tolist()} ({obstacle_map.source})"))
    return float(dist.min())


def _check_vehicle_limits(V: np.ndarray, A: np.ndarray, flown: np.ndarray, limits: VehicleLimits,
                          found: _Violations) -> None:
    """The samples after the climb (``flown``: the test of TakeoffRoute._evaluate, t >= takeoff_s)
    inside the position loop's speed, acceleration, tilt and thrust limits."""
    idx = np.flatnonzero(flown)
    v, a = V[idx], A[idx]
    g, m = limits.gravity_mps2, limits.mass_kg

    def add_limit(j: int | None, what: str, reason) -> None:
        """Record a violation of a vehicle limit at v[j], a[j]; ``reason(j)`` words it."""
        if j is not None:
            found.add(found.offset + int(idx[j]), 3, what, lambda _: reason(j))

    for k, axis in enumerate("xyz"):
        key = "xy" if k < 2 else "z"
        speed = limits.max_speed_z_mps if k == 2 else limits.max_speed_xy_mps
        accel = limits.max_accel_z_mps2 if k == 2 else limits.max_accel_xy_mps2
        j = _first(_over(np.abs(v[:, k]), speed))
        add_limit(j, f"max_speed_{key}_mps", lambda j: (
            f"velocity v_{axis} {v[j, k]:+.3f} m/s exceeds position_loop max_speed_{key}_mps {speed:g} m/s"))
        j = _first(_over(np.abs(a[:, k]), accel))
        add_limit(j, f"max_accel_{key}_mps2", lambda j: (
            f"acceleration a_{axis} {a[j, k]:+.3f} m/s^2 exceeds position_loop max_accel_{key}_mps2 {accel:g} m/s^2"))
    tilt = np.arctan2(np.hypot(a[:, 0], a[:, 1]), g + a[:, 2])
    j = _first(_over(tilt, limits.max_tilt_rad))
    add_limit(j, "max_tilt_rad", lambda j: (
        f"implied tilt {tilt[j]:.3f} rad ({math.degrees(tilt[j]):.1f} deg, acceleration {np.round(a[j], 3).tolist()} "
        f"m/s^2) exceeds position_loop max_tilt_rad {limits.max_tilt_rad:g} rad"))
    thrust = m * np.linalg.norm(a + np.array([0.0, 0.0, g]), axis=1)
    of_max = f"of the maximum thrust {limits.max_thrust_n:.2f} N"
    j = _first(_over(thrust, limits.thrust_max_n))
    add_limit(j, "thrust_max_fraction", lambda j: (
        f"implied thrust {thrust[j]:.2f} N exceeds position_loop thrust_max_fraction {limits.thrust_max_fraction:g} "
        f"{of_max} = {limits.thrust_max_n:.2f} N"))
    j = _first(thrust < limits.thrust_min_n * (1.0 - REL_TOL))
    add_limit(j, "thrust_min_fraction", lambda j: (
        f"implied thrust {thrust[j]:.2f} N is below position_loop thrust_min_fraction {limits.thrust_min_fraction:g} "
        f"{of_max} = {limits.thrust_min_n:.2f} N"))
