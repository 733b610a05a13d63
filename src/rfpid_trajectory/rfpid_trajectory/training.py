"""Training routes: what the controllers are tuned on, never the three test routes of §V.

Gains tuned on the figure-8 (eq. 28), the saddle (eq. 29) or the urban route
would be judged on the data they were fitted to. These three routes span the
same operating range with other shapes (the figures are those of the defaults
in ``config/routes.yaml``; after the take-off climb):

==================  =====================  =====================  ====================
route               peak / RMS speed       peak / RMS accel.      what it exercises
==================  =====================  =====================  ====================
figure8 (test)      1.60 / 1.13 m/s        2.07 / 1.48 m/s²       slow, periodic
saddle (test)       1.55 / 1.09 m/s        1.89 / 1.37 m/s²       slow, periodic, 3-D
urban (test)        5.00 / 4.45 m/s        2.50 / 1.12 m/s²       fast corners, climbs
train_steps         3.27 / 1.54 m/s        2.50 / 1.40 m/s²       rest-to-rest moves in
                                                                  x, y, z, holds
train_circle        5.00 / 4.35 m/s        2.50 / 2.32 m/s²       urban speed, constant
                                                                  centripetal load
train_lissajous     2.16 / 1.53 m/s        2.24 / 1.61 m/s²       slow, changing
                                                                  curvature, 3-D
train_corners       5.00 m/s cruise        2.50 m/s² (planned)    the urban regime: a
                    + a step                                      6 m climb in 2 s into
                                                                  the limits, 5 m/s with
                                                                  corners and climbs, a
                                                                  step into saturation
==================  =====================  =====================  ====================

- ``train_steps``: hover points joined by straight rest-to-rest moves, each
  time-parameterised like the urban route (``time_parameterisation``, same
  speed, acceleration and jerk limits), with a hold of ``hold_s`` after each
  move: step responses and settling in x, y and z, a climb and a descent.
- ``train_circle``: a horizontal circle flown counter-clockwise from above the
  origin (centre (0, radius, altitude), first heading +x). The tangential speed
  ramps 0 → speed in ``ramp_s`` and back to 0 at the end by the quintic
  "smootherstep" blend, so the route starts and ends at rest with zero
  acceleration: the take-off climb is a vertical rest-to-rest climb.
- ``train_corners``: the urban route's regime without its map: the take-off climbs 6 m in
  2 s to the first corner point (as the urban climb does, beyond the vehicle's limits), then
  the polyline ``waypoints_m`` is flown like the urban route (``time_parameterise``, 5 m/s,
  2.5 m/s², 5 m/s³: cruises, rounded corners, climbs and descents); after a hold the reference
  steps by ``step_m`` at once, a step into the position loop's speed and tilt limits, and holds
  there for ``step_hold_s``. A tuned controller must be stable out of its clips, not only inside
  them; this is where the tuning sees them bind.
- ``train_lissajous``: a 3-D Lissajous curve, x:y:z = 3:2:1 cycles per period
  by default. Eq. (28) (and the x:y of eq. (29)) is 2:1, which is refused. It
  starts at (0, 0, altitude) already moving, as the figure-8 does, so its climb
  joins a moving state like the test routes' climbs.

Every route flies yaw 0 and keeps z ≥ ``MIN_HEIGHT_M`` after the climb (checked
from the parameters; a value that would break it is refused naming the key).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_section

from .reference import ReferenceSample, Route
from .time_parameterisation import (
    TimedPath,
    smootherstep,
    smootherstep_integral,
    smootherstep_rate,
    time_parameterise,
)

# Lowest height a training route may fly after its climb [m]: two rotor diameters of the
# F450, out of the worst of the ground effect.
MIN_HEIGHT_M = 0.5

STEPS_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("train_steps.hover_points_m",
              # a list, as a YAML file reads it (test_routes compares the file with these defaults)
              [0.0, 0.0, 2.0, 8.0, 0.0, 2.0, 8.0, 5.0, 2.0, 8.0, 5.0, 8.0, 4.0, 2.0, 5.0, 2.0, 2.0, 5.0],
              "Hover points x0, y0, z0, x1, y1, z1, ... in map (ENU) [m], at least two; the take-off "
              "climb ends at the first, each later one is reached by a straight rest-to-rest move"),
    ParamSpec("train_steps.hold_s", 1.0, "Hover time after each move [s]", lo=0.0),
    ParamSpec("train_steps.max_speed_mps", 5.0, "Speed limit of the moves [m/s]", lo=0.0, lo_open=True),
    ParamSpec("train_steps.max_accel_mps2", 2.5, "Acceleration limit of the moves [m/s^2]", lo=0.0, lo_open=True),
    ParamSpec("train_steps.max_jerk_mps3", 5.0, "Jerk limit of the moves [m/s^3]", lo=0.0, lo_open=True),
)

CIRCLE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("train_circle.radius_m", 10.0,
              "Radius of the horizontal circle [m]; centre (0, radius, altitude), first point above the origin",
              lo=0.0, lo_open=True),
    ParamSpec("train_circle.speed_mps", 5.0, "Tangential cruise speed [m/s]", lo=0.0, lo_open=True),
    ParamSpec("train_circle.altitude_m", 2.0, "Flight height, ENU z [m]", lo=MIN_HEIGHT_M),
    ParamSpec("train_circle.ramp_s", 4.0,
              "Duration of the smooth speed ramp from rest at the start, and back to rest at the end [s]; "
              "at most half of duration_s", lo=0.0, lo_open=True),
    ParamSpec("train_circle.duration_s", 20.0, "Route time after the take-off climb [s]", lo=0.0, lo_open=True),
)

LISSAJOUS_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("train_lissajous.period_s", 16.0,
              "Period of the whole curve [s]: each axis makes its number of cycles in it", lo=0.0, lo_open=True),
    ParamSpec("train_lissajous.x_cycles", 3, "Cycles of x per period; x_cycles:y_cycles = 2:1 or 1:2 "
              "(the figure-8 of eq. 28) is refused", lo=1, hi=100),
    ParamSpec("train_lissajous.y_cycles", 2, "Cycles of y per period", lo=1, hi=100),
    ParamSpec("train_lissajous.z_cycles", 1, "Cycles of z per period", lo=1, hi=100),
    ParamSpec("train_lissajous.x_amplitude_m", 1.5, "Amplitude of x [m]", lo=0.0, lo_open=True),
    ParamSpec("train_lissajous.y_amplitude_m", 1.5, "Amplitude of y [m]", lo=0.0, lo_open=True),
    ParamSpec("train_lissajous.z_amplitude_m", 1.0, "Amplitude of z about altitude_m [m]", lo=0.0),
    ParamSpec("train_lissajous.altitude_m", 2.0,
              f"Height of the curve's centre, ENU z [m]; at least z_amplitude_m + {MIN_HEIGHT_M} m",
              lo=0.0, lo_open=True),
    ParamSpec("train_lissajous.duration_s", 16.0, "Route time after the take-off climb [s]",
              lo=0.0, lo_open=True),
)

CORNERS_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("train_corners.waypoints_m",
              [4.0, 4.0, 2.0, 28.0, 4.0, 2.0, 28.0, 24.0, 6.0, 8.0, 24.0, 6.0, 8.0, 44.0, 12.0, 32.0, 44.0, 12.0,
               32.0, 20.0, 4.0],
              "Corner points x0, y0, z0, x1, y1, z1, ... in map (ENU) [m], at least two; the take-off climb ends "
              "at the first, the rest is one polyline flown with rounded corners"),
    ParamSpec("train_corners.max_speed_mps", 5.0, "Cruise speed limit [m/s] (the urban route's)", lo=0.0,
              lo_open=True),
    ParamSpec("train_corners.max_accel_mps2", 2.5, "Acceleration limit [m/s^2]", lo=0.0, lo_open=True),
    ParamSpec("train_corners.max_jerk_mps3", 5.0, "Jerk limit [m/s^3]", lo=0.0, lo_open=True),
    ParamSpec("train_corners.hold_s", 1.0, "Hover at the last point before the step [s]", lo=0.0),
    ParamSpec("train_corners.step_m", [4.0, 0.0, 2.0],
              "The reference's step after the hold, x, y, z [m] (a step into saturation)", length=3),
    ParamSpec("train_corners.step_hold_s", 4.0, "Time held after the step [s]", lo=0.0, lo_open=True),
)

SPECS: tuple[ParamSpec, ...] = STEPS_SPECS + CIRCLE_SPECS + LISSAJOUS_SPECS + CORNERS_SPECS


def checked_points(key: str, flat) -> np.ndarray:
    """(k, 3) points of the flat list ``flat`` (x0, y0, z0, x1, ...) of parameter ``key``: at least
    two, none below ``MIN_HEIGHT_M``, no two consecutive ones equal (ConfigError naming ``key``)."""
    if len(flat) % 3 != 0 or len(flat) < 6:
        raise ConfigError(key, f"must hold x, y, z of at least two points: a multiple of 3, >= 6 numbers "
                               f"(got {len(flat)})")
    points = np.reshape(flat, (-1, 3))
    low = np.flatnonzero(points[:, 2] < MIN_HEIGHT_M)
    if low.size:
        raise ConfigError(key, f"point {int(low[0])} is at z = {points[low[0], 2]:g} m, below {MIN_HEIGHT_M} m")
    same = np.flatnonzero(np.linalg.norm(np.diff(points, axis=0), axis=1) <= 1e-6)
    if same.size:
        raise ConfigError(key, f"points {int(same[0])} and {int(same[0]) + 1} coincide")
    return points


# ------------------------------------------------------------------ train_steps

@dataclass(frozen=True)
class StepsConfig:
    hover_points_m: tuple[float, ...]
    hold_s: float
    max_speed_mps: float
    max_accel_mps2: float
    max_jerk_mps3: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "StepsConfig":
        """From a ``ros__parameters`` mapping (keys outside ``train_steps.`` are ignored)."""
        p = parse_section(STEPS_SPECS, values, "train_steps")
        checked_points("train_steps.hover_points_m", p["hover_points_m"])
        return cls(**p)

    @property
    def points_m(self) -> np.ndarray:
        return np.reshape(self.hover_points_m, (-1, 3))


class StepsRoute(TimedPath):
    """Rest-to-rest straight moves between the hover points, a hold after each (yaw 0).

    Each move is ``time_parameterise`` of one segment (speed, acceleration and jerk
    limited, quintic blends); a hold is a phase with zero velocity. ``move_times_s``
    are the (start, end) of each move on the route's clock.
    """

    def __init__(self, config: StepsConfig):
        self.config = config
        points = config.points_m
        phases = []
        moves = []
        t = 0.0
        for a, b in zip(points[:-1], points[1:]):
            move = time_parameterise(np.array([a, b]), config.max_speed_mps, config.max_accel_mps2,
                                     config.max_jerk_mps3)
            phases += [(t + t0, T, q, va, vb) for t0, T, q, va, vb in move.phases]
            moves.append((t, t + move.duration_s))
            t += move.duration_s
            if config.hold_s > 0.0:
                zero = np.zeros(3)
                phases.append((t, config.hold_s, b.copy(), zero, zero.copy()))
                t += config.hold_s
        self.move_times_s = tuple(moves)
        super().__init__(points, phases, np.zeros(len(points)), end_m=points[-1])


# ------------------------------------------------------------------ train_circle

@dataclass(frozen=True)
class CircleConfig:
    radius_m: float
    speed_mps: float
    altitude_m: float
    ramp_s: float
    duration_s: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "CircleConfig":
        """From a ``ros__parameters`` mapping (keys outside ``train_circle.`` are ignored)."""
        p = parse_section(CIRCLE_SPECS, values, "train_circle")
        if 2.0 * p["ramp_s"] > p["duration_s"]:
            raise ConfigError("train_circle.ramp_s", f"must be at most half of train_circle.duration_s "
                                                     f"({p['duration_s']}) (got {p['ramp_s']})")
        return cls(**p)


class CircleRoute(Route):
    """Counter-clockwise horizontal circle from (0, 0, altitude), heading +x first (yaw 0).

    Arc length s(t) with speed V·g(t/T_r) on the ramp up, V cruising, V·(1 − g) on
    the ramp down; position c + R (sin θ, −cos θ, 0), θ = s/R, c = (0, R, h);
    acceleration = tangential ṡ̇ plus centripetal ṡ²/R.
    """

    def __init__(self, config: CircleConfig):
        self.config = config
        self.duration_s = config.duration_s
        self._R, self._V, self._Tr = config.radius_m, config.speed_mps, config.ramp_s
        self._centre = np.array((0.0, config.radius_m, config.altitude_m))
        self._t_down = config.duration_s - config.ramp_s
        self._s_down = self._V * (0.5 * self._Tr + (self._t_down - self._Tr))

    def breakpoints_s(self) -> tuple[float, ...]:
        return tuple(sorted({0.0, self._Tr, self._t_down, self.duration_s}))

    def arc(self, t_s: float) -> tuple[float, float, float]:
        """Arc length [m], speed [m/s] and tangential acceleration [m/s²] at route time t_s."""
        V, Tr = self._V, self._Tr
        if t_s < Tr:
            tau = t_s / Tr
            return V * Tr * smootherstep_integral(tau), V * smootherstep(tau), V * smootherstep_rate(tau) / Tr
        if t_s < self._t_down:
            return V * (0.5 * Tr + (t_s - Tr)), V, 0.0
        tau = min(1.0, (t_s - self._t_down) / Tr)
        return (self._s_down + V * Tr * (tau - smootherstep_integral(tau)), V * (1.0 - smootherstep(tau)),
                -V * smootherstep_rate(tau) / Tr)

    def _evaluate(self, t_s: float) -> ReferenceSample:
        s, v, a_t = self.arc(t_s)
        R = self._R
        th = s / R
        c, sn = math.cos(th), math.sin(th)
        tangent = np.array((c, sn, 0.0))
        normal = np.array((-sn, c, 0.0))  # towards the centre
        p = self._centre + R * np.array((sn, -c, 0.0))
        return ReferenceSample(p, v * tangent, a_t * tangent + (v * v / R) * normal, 0.0, 0.0)


# ------------------------------------------------------------------ train_lissajous

@dataclass(frozen=True)
class LissajousConfig:
    period_s: float
    x_cycles: int
    y_cycles: int
    z_cycles: int
    x_amplitude_m: float
    y_amplitude_m: float
    z_amplitude_m: float
    altitude_m: float
    duration_s: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "LissajousConfig":
        """From a ``ros__parameters`` mapping (keys outside ``train_lissajous.`` are ignored)."""
        p = parse_section(LISSAJOUS_SPECS, values, "train_lissajous")
        nx, ny = p["x_cycles"], p["y_cycles"]
        if nx == 2 * ny or ny == 2 * nx:
            raise ConfigError("train_lissajous.x_cycles",
                              f"x_cycles:y_cycles = {nx}:{ny} is the 2:1 figure-8 of eq. (28), a test route "
                              f"(choose another ratio, e.g. 3:2)")
        if p["altitude_m"] - p["z_amplitude_m"] < MIN_HEIGHT_M:
            raise ConfigError("train_lissajous.altitude_m",
                              f"must be at least train_lissajous.z_amplitude_m ({p['z_amplitude_m']}) + "
                              f"{MIN_HEIGHT_M} m so that the curve stays {MIN_HEIGHT_M} m above the ground "
                              f"(got {p['altitude_m']})")
        return cls(**p)


class LissajousRoute(Route):
    """x = A_x sin(n_x ω t), y = A_y sin(n_y ω t), z = h + A_z sin(n_z ω t), ω = 2π/period (yaw 0)."""

    def __init__(self, config: LissajousConfig):
        self.config = config
        self.duration_s = config.duration_s
        w = 2.0 * math.pi / config.period_s
        self._w = (config.x_cycles * w, config.y_cycles * w, config.z_cycles * w)  # rad/s
        self._amp = (config.x_amplitude_m, config.y_amplitude_m, config.z_amplitude_m)
        self._z0 = config.altitude_m

    def _evaluate(self, t_s: float) -> ReferenceSample:
        w = np.array(self._w)
        A = np.array(self._amp)
        s, c = np.sin(w * t_s), np.cos(w * t_s)
        p = A * s
        p[2] += self._z0
        return ReferenceSample(p, A * w * c, -A * w * w * s, 0.0, 0.0)


# ------------------------------------------------------------------ train_corners

@dataclass(frozen=True)
class CornersConfig:
    waypoints_m: tuple[float, ...]
    max_speed_mps: float
    max_accel_mps2: float
    max_jerk_mps3: float
    hold_s: float
    step_m: tuple[float, float, float]
    step_hold_s: float

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "CornersConfig":
        """From a ``ros__parameters`` mapping (keys outside ``train_corners.`` are ignored)."""
        p = parse_section(CORNERS_SPECS, values, "train_corners")
        points = checked_points("train_corners.waypoints_m", p["waypoints_m"])
        if points[-1, 2] + p["step_m"][2] < MIN_HEIGHT_M:
            raise ConfigError("train_corners.step_m", f"steps the last point to z = "
                                                      f"{points[-1, 2] + p['step_m'][2]:g} m, below {MIN_HEIGHT_M} m")
        return cls(**p)


class CornersRoute(Route):
    """The polyline flown as the urban route is (rounded corners), a hold, then a step (yaw 0)."""

    def __init__(self, config: CornersConfig):
        self.config = config
        self.path = time_parameterise(np.reshape(config.waypoints_m, (-1, 3)), config.max_speed_mps,
                                      config.max_accel_mps2, config.max_jerk_mps3)
        self.step_at_s = self.path.duration_s + config.hold_s
        self.duration_s = self.step_at_s + config.step_hold_s
        self._step = np.array(config.step_m, dtype=float)

    def breakpoints_s(self) -> tuple[float, ...]:
        return self.path.breakpoints_s() + (self.step_at_s, self.duration_s)

    def _evaluate(self, t_s: float) -> ReferenceSample:
        ref = self.path.sample(t_s)
        if t_s < self.step_at_s:
            return ref
        return ReferenceSample(ref.position_m + self._step, ref.velocity_mps, ref.acceleration_mps2, 0.0, 0.0)


def make_training_route(case: str, values: Mapping[str, Any]) -> Route:
    """The route of training ``case`` (without its take-off climb) from parsed parameters."""
    if case == "train_steps":
        return StepsRoute(StepsConfig.from_params(values))
    if case == "train_circle":
        return CircleRoute(CircleConfig.from_params(values))
    if case == "train_lissajous":
        return LissajousRoute(LissajousConfig.from_params(values))
    if case == "train_corners":
        return CornersRoute(CornersConfig.from_params(values))
    raise ConfigError("case", f"not a training case: {case!r}")


__all__ = ["CircleConfig", "CircleRoute", "CornersConfig", "CornersRoute", "LissajousConfig", "LissajousRoute",
           "MIN_HEIGHT_M", "SPECS",
           "StepsConfig", "StepsRoute", "make_training_route"]
