"""Case 3: the urban route (paper §V, after its reference [32]).

Take-off climb from rest at the origin to the start [4, 4, 2] (``takeoff``),
then a planned, smoothed route to the goal [60, 70, 15] through the obstacles of
``urban.obstacles_file``, then hover at the goal. The paper tracks a route
planned by [32] over obstacles it does not publish; ours are in
``config/urban_obstacles.yaml`` and the route comes from ``planner`` (A* and
shortcuts over the boxes grown by clearance_m + corner_margin_m) and
``time_parameterisation`` (rounded corners that cut into that zone, each
checked against clearance_m alone). The smoothed reference is checked
densely before it is returned: it keeps ``clearance_m`` from every box and stays
in the flight space.

The speed, acceleration and jerk limits bind the planned part; the climb lasts
``takeoff_s`` like every route's (6 m in the default 2 s peaks at 5.6 m/s and
8.7 m/s²: the paper's harsh start, smoothed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from rfpid_common.parameter_spec import ParamSpec, parse_section

from .obstacles import ObstacleMap, load_obstacle_map
from .planner import PlanningError, plan_waypoints
from .takeoff import TakeoffRoute
from .time_parameterisation import TimedPath, time_parameterise

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("urban.obstacles_file", "urban_obstacles.yaml",
              "Obstacle file (space, start, goal, boxes); relative paths are taken from the parameter file's folder"),
    ParamSpec("urban.clearance_m", 1.0, "Minimum distance from the reference to every obstacle [m]", lo=0.0),
    ParamSpec("urban.corner_margin_m", 0.5,
              "Extra growth of the obstacles for the planner, room for the rounded corners to cut into [m]", lo=0.0),
    ParamSpec("urban.max_speed_mps", 5.0, "Speed limit of the planned route [m/s]", lo=0.0, lo_open=True),
    ParamSpec("urban.max_accel_mps2", 2.5, "Acceleration limit of the planned route [m/s^2]",
              lo=0.0, lo_open=True),
    ParamSpec("urban.max_jerk_mps3", 5.0, "Jerk limit of the planned route [m/s^3]", lo=0.0, lo_open=True),
    ParamSpec("urban.grid_resolution_m", 1.0, "Cell size of the planner's A* grid [m]", lo=0.5, hi=10.0),
)

# Dense check of the finished reference: one sample every CHECK_STEP_S.
CHECK_STEP_S = 0.01


@dataclass(frozen=True)
class UrbanConfig:
    obstacles_file: str
    clearance_m: float
    corner_margin_m: float
    max_speed_mps: float
    max_accel_mps2: float
    max_jerk_mps3: float
    grid_resolution_m: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "UrbanConfig":
        """From a ``ros__parameters`` mapping (keys outside ``urban.`` are ignored)."""
        return cls(**parse_section(SPECS, values, "urban"))


def clearance_test(obstacle_map: ObstacleMap, clearance_m: float):
    """is_clear(points) for a densely sampled curve: the distance to the boxes is
    1-Lipschitz, so the sampled minimum minus half the largest gap bounds the curve's."""
    def is_clear(points: np.ndarray) -> bool:
        gap = float(np.max(np.linalg.norm(np.diff(points, axis=0), axis=1))) if len(points) > 1 else 0.0
        return bool(np.all(obstacle_map.distance_m(points) >= clearance_m + 0.5 * gap))
    return is_clear


class UrbanRoute(TakeoffRoute):
    """Climb to the start, the planned route to the goal, hold. Build with ``UrbanRoute.plan``.

    Keeps what a viewer draws: ``obstacle_map``, ``waypoints_m`` (the planned
    polyline) and ``path`` (the smoothed, timed route after the climb).
    """

    def __init__(self, obstacle_map: ObstacleMap, path: TimedPath, takeoff_s: float, clearance_m: float):
        super().__init__(path, takeoff_s)
        self.obstacle_map = obstacle_map
        self.path = path
        self.waypoints_m = path.waypoints_m
        self.clearance_m = clearance_m

    @classmethod
    def plan(cls, config: UrbanConfig, config_dir: str | Path, takeoff_s: float) -> "UrbanRoute":
        """Load the obstacles, plan, smooth and check. Raises ConfigError or PlanningError."""
        file = Path(config.obstacles_file)
        if not file.is_absolute():
            file = Path(config_dir) / file
        grown = config.clearance_m + config.corner_margin_m
        obstacle_map = load_obstacle_map(file, inflation_m=grown)
        waypoints = plan_waypoints(obstacle_map, grown, config.grid_resolution_m)
        is_clear = clearance_test(obstacle_map, config.clearance_m)
        path = time_parameterise(waypoints, config.max_speed_mps, config.max_accel_mps2,
                                 config.max_jerk_mps3, is_clear)
        # Safety net: the corners were checked with a bound between points, the straight
        # parts lie on the planned polyline; check the whole reference at dense samples.
        n = max(2, int(np.ceil(path.duration_s / CHECK_STEP_S)) + 1)
        points = np.array([path.sample(t).position_m for t in np.linspace(0.0, path.duration_s, n)])
        closest = float(obstacle_map.distance_m(points).min())
        if closest < config.clearance_m - 1e-9 or not np.all(obstacle_map.inside_space(points)):
            raise PlanningError(f"the smoothed urban route comes within {closest:.3f} m of an obstacle "
                                f"(clearance_m {config.clearance_m:g}) or leaves the space")
        return cls(obstacle_map, path, takeoff_s, config.clearance_m)
