"""Case 3's flight space: axis-aligned box obstacles, start and goal, read from YAML.

The paper (§V, case 3, after its reference [32]) gives an 80 × 80 × 25 m space,
12 obstacles, start [4, 4, 2] and goal [60, 70, 15], but not the obstacles;
ours are in ``config/urban_obstacles.yaml``. File layout (plain YAML, metres,
ENU ``map`` frame)::

    space: {min: [x, y, z], max: [x, y, z]}
    start: [x, y, z]
    goal: [x, y, z]
    obstacles:
      - {name: tower_a, min: [x, y, z], max: [x, y, z]}

Every key is checked; anything wrong raises ``ConfigError`` naming the key
(e.g. ``obstacles[3].max``), the obstacle's name and the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rfpid_common.config_files import ConfigFileError, read_yaml
from rfpid_common.parameter_spec import ConfigError


@dataclass(frozen=True, eq=False)
class Box:
    """A closed axis-aligned box [min_m, max_m] (arrays of shape (3,))."""

    name: str
    min_m: np.ndarray
    max_m: np.ndarray


def distance_to_boxes_m(points, lows, highs) -> np.ndarray:
    """Euclidean distance from each of the (n, 3) points to the nearest of the axis-aligned boxes
    with (k, 3) corners ``lows``, ``highs`` (0 inside one; inf when there is no box)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    lows = np.asarray(lows, dtype=float).reshape(-1, 3)
    highs = np.asarray(highs, dtype=float).reshape(-1, 3)
    if len(lows) == 0:
        return np.full(len(p), math.inf)
    gap = np.maximum(np.maximum(lows[None] - p[:, None], p[:, None] - highs[None]), 0.0)
    return np.sqrt((gap * gap).sum(axis=2)).min(axis=1)


@dataclass(frozen=True, eq=False)
class ObstacleMap:
    space_min_m: np.ndarray
    space_max_m: np.ndarray
    start_m: np.ndarray
    goal_m: np.ndarray
    boxes: tuple[Box, ...]
    source: str = "<mapping>"
    lows: np.ndarray = field(init=False, repr=False)   # (k, 3) lower corners of the boxes
    highs: np.ndarray = field(init=False, repr=False)  # (k, 3) upper corners

    def __post_init__(self):
        object.__setattr__(self, "lows", np.array([b.min_m for b in self.boxes], dtype=float).reshape(-1, 3))
        object.__setattr__(self, "highs", np.array([b.max_m for b in self.boxes], dtype=float).reshape(-1, 3))

    def distance_m(self, points) -> np.ndarray:
        """Euclidean distance from each of the (n, 3) points to the nearest box (0 inside one)."""
        return distance_to_boxes_m(points, self.lows, self.highs)

    def box_containing(self, point, inflation_m: float = 0.0) -> Box | None:
        """The first box that, grown by ``inflation_m`` on every side, contains ``point``."""
        p = np.asarray(point, dtype=float)
        for b in self.boxes:
            if np.all(p >= b.min_m - inflation_m) and np.all(p <= b.max_m + inflation_m):
                return b
        return None

    def segment_is_free(self, a, b, inflation_m: float = 0.0) -> bool:
        """True if the segment a→b misses every box grown by ``inflation_m`` (slab test).

        Missing the grown box implies a Euclidean distance > ``inflation_m`` from
        the box, so the test is conservative for a clearance requirement.
        """
        if not self.boxes:
            return True
        a = np.asarray(a, dtype=float)
        d = np.asarray(b, dtype=float) - a
        lo = self.lows - inflation_m - a
        hi = self.highs + inflation_m - a
        t_in = np.zeros(len(self.boxes))
        t_out = np.ones(len(self.boxes))
        for k in range(3):
            if abs(d[k]) < 1e-12:
                outside = (lo[:, k] > 0.0) | (hi[:, k] < 0.0)
                t_out = np.where(outside, -1.0, t_out)
                continue
            t1, t2 = lo[:, k] / d[k], hi[:, k] / d[k]
            t_in = np.maximum(t_in, np.minimum(t1, t2))
            t_out = np.minimum(t_out, np.maximum(t1, t2))
        return bool(np.all(t_in > t_out))

    def inside_space(self, points) -> np.ndarray:
        """For each of the (n, 3) points: inside the closed flight space?"""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.all((p >= self.space_min_m) & (p <= self.space_max_m), axis=1)


def load_obstacle_map(path: str | Path, inflation_m: float = 0.0) -> ObstacleMap:
    """Read and validate an obstacle file; start and goal must lie outside every
    obstacle grown by ``inflation_m`` (the planner's clearance)."""
    path = Path(path)
    try:
        data = read_yaml(path)
    except ConfigFileError as err:
        raise ConfigError("urban.obstacles_file", str(err)) from None
    return parse_obstacle_map(data, str(path), inflation_m)


def _vec3(value: Any, key: str, source: str, what: str = "") -> np.ndarray:
    ok = (isinstance(value, (list, tuple)) and len(value) == 3
          and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value))
    if not ok:
        what = f"{what}: " if what else ""
        raise ConfigError(key, f"{what}must be a list of 3 finite numbers [x, y, z] in metres "
                               f"(got {value!r}; in {source})")
    return np.array(value, dtype=float)


def _mapping(value: Any, key: str, source: str, required: tuple[str, ...], what: str = "") -> dict:
    """``value`` as a mapping with exactly the ``required`` keys; ``what`` names it in errors."""
    what = f"{what}: " if what else ""
    if not isinstance(value, dict):
        raise ConfigError(key or "urban.obstacles_file",
                          f"{what}must be a mapping with keys {', '.join(required)} (got {value!r}; in {source})")
    prefix = f"{key}." if key else ""
    for name in value:
        if name not in required:
            raise ConfigError(f"{prefix}{name}",
                              f"{what}unknown key (expected {', '.join(required)}; in {source})")
    for name in required:
        if name not in value:
            raise ConfigError(f"{prefix}{name}", f"{what}missing key (in {source})")
    return value


def parse_obstacle_map(data: Any, source: str = "<mapping>", inflation_m: float = 0.0) -> ObstacleMap:
    """Validate the parsed YAML ``data`` (see the module docstring) into an ``ObstacleMap``."""
    top = _mapping(data, "", source, ("space", "start", "goal", "obstacles"))
    space = _mapping(top["space"], "space", source, ("min", "max"))
    smin = _vec3(space["min"], "space.min", source)
    smax = _vec3(space["max"], "space.max", source)
    if not np.all(smin < smax):
        raise ConfigError("space.max", f"must exceed space.min on every axis "
                                       f"(got min {smin.tolist()}, max {smax.tolist()}; in {source})")
    points = {}
    for key in ("start", "goal"):
        p = _vec3(top[key], key, source)
        if not (np.all(p >= smin) and np.all(p <= smax)):
            raise ConfigError(key, f"{p.tolist()} lies outside the space "
                                   f"{smin.tolist()}..{smax.tolist()} (in {source})")
        points[key] = p
    if np.array_equal(points["start"], points["goal"]):
        raise ConfigError("goal", f"must differ from start {points['start'].tolist()} (in {source})")
    if not isinstance(top["obstacles"], list):
        raise ConfigError("obstacles", f"must be a list of {{name, min, max}} boxes (in {source})")
    boxes: list[Box] = []
    names: set[str] = set()
    for i, item in enumerate(top["obstacles"]):
        key = f"obstacles[{i}]"
        label = f"obstacle {item['name']!r}" if isinstance(item, dict) and "name" in item else ""
        item = _mapping(item, key, source, ("name", "min", "max"), label)
        name = item["name"]
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{key}.name", f"must be a non-empty string (got {name!r}; in {source})")
        if name in names:
            raise ConfigError(f"{key}.name", f"duplicate obstacle name {name!r} (in {source})")
        names.add(name)
        lo = _vec3(item["min"], f"{key}.min", source, label)
        hi = _vec3(item["max"], f"{key}.max", source, label)
        if not np.all(lo < hi):
            k = int(np.argmax(lo >= hi))
            raise ConfigError(f"{key}.max", f"{label}: min must be below max on every axis "
                                            f"({'xyz'[k]}: min {lo[k]:g} >= max {hi[k]:g}; in {source})")
        if np.any(lo < smin):
            raise ConfigError(f"{key}.min", f"{label} extends outside the space: min {lo.tolist()} "
                                            f"below space.min {smin.tolist()} (in {source})")
        if np.any(hi > smax):
            raise ConfigError(f"{key}.max", f"{label} extends outside the space: max {hi.tolist()} "
                                            f"above space.max {smax.tolist()} (in {source})")
        boxes.append(Box(name, lo, hi))
    obstacle_map = ObstacleMap(smin, smax, points["start"], points["goal"], tuple(boxes), source)
    for key in ("start", "goal"):
        hit = obstacle_map.box_containing(points[key], inflation_m)
        if hit is not None:
            raise ConfigError(key, f"{points[key].tolist()} is inside obstacle {hit.name!r} grown by the "
                                   f"planner's margin {inflation_m:g} m (clearance_m + corner_margin_m; in {source})")
    return obstacle_map
