"""A user's route without code: ``--case waypoints`` flies the 3-D waypoints of a YAML file.

The file (plain YAML, not ``ros__parameters``; metres, ENU ``map`` frame, z up) is named by
``waypoints.file`` (relative paths are taken from the configuration folder; ``rfpid run
--waypoints FILE`` names any file; example: ``config/waypoints.yaml``)::

    waypoints:             # at least 2 points [x, y, z]; consecutive points at least 1 mm apart
      - [0.0, 0.0, 2.0]
      - [6.0, 0.0, 2.0]
    max_speed_mps: 1.5     # limits of the timed route, in [0.01, 100]
    max_accel_mps2: 2.0    # in [0.01, 100]
    max_jerk_mps3: 5.0     # in [0.01, 1000]; optional, default 5.0 (the urban route's)

Why a file: ROS 2 parameters cannot hold a list of lists, and a flat array of 3k numbers is easy
to get wrong by one; the file also keeps the route's own limits with its points. Every key is
checked (an unknown key is refused, not ignored); anything wrong is one ``ConfigError`` naming
``waypoints.file``, the file and the key in it (``waypoints[2]``, ``max_speed_mps``).

The route: the take-off climb from rest at the origin to rest at the first waypoint (the
quintic of ``takeoff``, as every route's), then the polyline smoothed and timed exactly as the
urban route's planned polyline (``time_parameterisation``: smootherstep velocity blends under the
file's speed, acceleration and jerk limits, rounded corners, rest to rest), then hover at the
last waypoint. The climb lasts ``takeoff_s``, or longer when the file's limits need it
(:func:`climb_duration_s`): the shipped routes' climbs are fixed by their design (and exempt from
the vehicle limits in ``route_validation``, being the paper's step smoothed), but a user's first
point may be anywhere, and 20 m in 2 s would peak at 19 m/s.
A rounded corner at speed w passes within 0.156 · d · |u_out − u_in| of its waypoint, d = wT/2
(``time_parameterisation``); the first and last waypoints are reached exactly.

Obstacles are optional: with ``waypoints.obstacles_file`` (an obstacle file in the urban
format, e.g. ``urban_obstacles.yaml``; its start and goal are not used) the rounded corners are
slowed until they keep ``waypoints.clearance_m``, as the urban route's are, and the whole route
is checked against the boxes before the flight (``route_validation``). Checked, not planned
around: the user chose the points, so a segment through a box is refused, naming the box,
instead of being silently re-planned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from rfpid_common.config_files import ConfigFileError, read_yaml
from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_section

from .obstacles import ObstacleMap, load_obstacle_map
from .takeoff import TakeoffRoute
from .time_parameterisation import TimedPath, time_parameterise
from .urban import clearance_test

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("waypoints.file", "waypoints.yaml",
              "YAML file of the waypoints case: waypoints [[x, y, z], ...] [m] and max_speed_mps, max_accel_mps2, "
              "max_jerk_mps3 (optional); relative paths are taken from the configuration folder"),
    ParamSpec("waypoints.obstacles_file", "",
              "Obstacle file (the urban format) the waypoint route is checked against, not planned around; "
              "empty: no obstacles; relative paths are taken from the configuration folder"),
    ParamSpec("waypoints.clearance_m", 1.0, "Minimum distance from the waypoint route to every obstacle [m]",
              lo=0.0, hi=100.0),
)

KEY = "waypoints.file"           # every error of the file names this parameter
MIN_POINTS = 2
MIN_SEPARATION_M = 1e-3          # consecutive waypoints closer than this are a typo, not a route
COORDINATE_LIMIT_M = 1.0e6       # as envelope.volume_min_m / volume_max_m
DEFAULT_JERK_MPS3 = 5.0          # the urban route's jerk limit (config/routes.yaml, urban.max_jerk_mps3)
LIMIT_KEYS = {                   # key: (lowest, highest, required)
    "max_speed_mps": (0.01, 100.0, True),
    "max_accel_mps2": (0.01, 100.0, True),
    "max_jerk_mps3": (0.01, 1000.0, False),
}
FILE_KEYS = ("waypoints",) + tuple(LIMIT_KEYS)


@dataclass(frozen=True)
class WaypointConfig:
    file: str
    obstacles_file: str
    clearance_m: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> WaypointConfig:
        """From a ``ros__parameters`` mapping (keys outside ``waypoints.`` are ignored)."""
        return cls(**parse_section(SPECS, values, "waypoints"))


@dataclass(frozen=True, eq=False)
class WaypointFile:
    """A parsed waypoint file: ``points_m`` (k ≥ 2, 3) and the route's limits."""

    points_m: np.ndarray
    max_speed_mps: float
    max_accel_mps2: float
    max_jerk_mps3: float
    source: str


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _refuse(source: str, where: str, reason: str) -> ConfigError:
    return ConfigError(KEY, f"{source}: {where}: {reason}")


def parse_waypoint_file(data: Any, source: str = "<mapping>") -> WaypointFile:
    """Validate the parsed YAML ``data`` of a waypoint file (module docstring)."""
    if not isinstance(data, dict):
        raise ConfigError(KEY, f"{source}: must be a mapping with keys {', '.join(FILE_KEYS)} (got {data!r:.80})")
    for key in data:
        if key not in FILE_KEYS:
            raise _refuse(source, str(key), f"unknown key (expected {', '.join(FILE_KEYS)})")
    if "waypoints" not in data:
        raise _refuse(source, "waypoints", "missing key: a list of at least 2 points [x, y, z] in metres")
    raw = data["waypoints"]
    if not isinstance(raw, list):
        raise _refuse(source, "waypoints", f"must be a list of points [x, y, z] (got {raw!r:.80})")
    if len(raw) < MIN_POINTS:
        raise _refuse(source, "waypoints", f"needs at least {MIN_POINTS} points (got {len(raw)})")
    points = []
    for i, point in enumerate(raw):
        ok = (isinstance(point, (list, tuple)) and len(point) == 3
              and all(_is_number(c) and abs(c) <= COORDINATE_LIMIT_M  # NaN, inf, 10**400 fail the bound
                      for c in point))
        if not ok:
            raise _refuse(source, f"waypoints[{i}]", f"must be a list of 3 finite numbers [x, y, z] in metres, each "
                                                    f"within +-{COORDINATE_LIMIT_M:g} (got {point!r:.80})")
        points.append([float(c) for c in point])
        if i > 0 and math.dist(points[i], points[i - 1]) < MIN_SEPARATION_M:
            raise _refuse(source, f"waypoints[{i}]", f"must differ from waypoints[{i - 1}] by at least "
                                                    f"{MIN_SEPARATION_M * 1e3:g} mm (got {point!r:.80})")
    limits = {}
    for key, (low, high, required) in LIMIT_KEYS.items():
        if key not in data:
            if required:
                raise _refuse(source, key, f"missing key: a number in [{low:g}, {high:g}]")
            limits[key] = DEFAULT_JERK_MPS3
            continue
        value = data[key]
        if not (_is_number(value) and low <= value <= high):  # NaN, inf and huge integers fail the bounds
            raise _refuse(source, key, f"must be a number in [{low:g}, {high:g}] (got {value!r:.80})")
        limits[key] = float(value)
    return WaypointFile(np.array(points), limits["max_speed_mps"], limits["max_accel_mps2"],
                        limits["max_jerk_mps3"], source)


def load_waypoint_file(path: str | Path) -> WaypointFile:
    """Read and validate a waypoint file; every error is a ConfigError naming ``waypoints.file``."""
    path = Path(path)
    try:
        data = read_yaml(path)
    except ConfigFileError as err:
        raise ConfigError(KEY, str(err)) from None
    return parse_waypoint_file(data, str(path))


def _resolve(name: str, config_dir: str | Path) -> Path:
    file = Path(name)
    return file if file.is_absolute() else Path(config_dir) / file


def climb_duration_s(distance_m: float, takeoff_s: float, max_speed_mps: float, max_accel_mps2: float,
                     max_jerk_mps3: float) -> float:
    """``takeoff_s``, or the shortest rest-to-rest quintic climb over ``distance_m`` within the
    limits when that is longer: s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ over D in T peaks at 1.875 D/T (speed, τ =
    1/2), 10/√3 D/T² (acceleration) and 60 D/T³ (jerk, at both ends). 0 stays 0 (the paper's step)."""
    if takeoff_s <= 0.0 or distance_m <= 0.0:
        return takeoff_s
    return max(takeoff_s, 1.875 * distance_m / max_speed_mps,
               math.sqrt(10.0 / math.sqrt(3.0) * distance_m / max_accel_mps2),
               (60.0 * distance_m / max_jerk_mps3) ** (1.0 / 3.0))


class WaypointRoute(TakeoffRoute):
    """Climb to the first waypoint, the timed polyline, hold at the last. Build with
    :func:`make_waypoint_route`. Keeps ``waypoints_m``, ``path`` (the timed polyline after the
    climb), ``obstacle_map`` (None without obstacles) and ``clearance_m`` for route_validation
    and the trajectory node's ``obstacles`` topic."""

    def __init__(self, path: TimedPath, takeoff_s: float, obstacle_map: ObstacleMap | None, clearance_m: float,
                 source: str):
        super().__init__(path, takeoff_s)
        self.path = path
        self.waypoints_m = path.waypoints_m
        self.obstacle_map = obstacle_map
        self.clearance_m = clearance_m
        self.source = source


def make_waypoint_route(values: Mapping[str, Any] | None, config_dir: str | Path, takeoff_s: float) -> WaypointRoute:
    """The waypoints case from a ``ros__parameters`` mapping. Raises ConfigError."""
    config = WaypointConfig.from_params(values)
    file = _resolve(config.file, config_dir)
    spec = load_waypoint_file(file)
    obstacle_map = None
    if config.obstacles_file:
        try:
            obstacle_map = load_obstacle_map(_resolve(config.obstacles_file, config_dir))
        except ConfigError as err:  # name our parameter, not urban.obstacles_file
            reason = err.reason if err.key == "urban.obstacles_file" else f"{err.key}: {err.reason}"
            raise ConfigError("waypoints.obstacles_file", reason) from None
    is_clear = clearance_test(obstacle_map, config.clearance_m) if obstacle_map is not None else None
    try:
        path = time_parameterise(spec.points_m, spec.max_speed_mps, spec.max_accel_mps2, spec.max_jerk_mps3, is_clear)
    except (ValueError, ArithmeticError, AssertionError) as err:
        raise ConfigError(KEY, f"{file}: the waypoints cannot be timed: {err}") from None
    climb_s = climb_duration_s(float(np.linalg.norm(spec.points_m[0])), takeoff_s, spec.max_speed_mps,
                               spec.max_accel_mps2, spec.max_jerk_mps3)
    return WaypointRoute(path, climb_s, obstacle_map, config.clearance_m, str(file))
