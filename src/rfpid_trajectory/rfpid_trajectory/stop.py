"""The smooth stop that ends a route still moving at its end (figure-8, saddle, Lissajous).

A route holds its final point at rest from ``duration_s`` on (reference.Route). A route that is
still moving there would leave a step in the reference velocity (1.6 m/s to 0 on the
figure-8): the controller answers with a tilt spike of the last samples (34 deg of pitch
setpoint on FPID) that is no part of tracking the route, yet sets the reported attitude error
range. ``StopRoute`` appends a quintic of ``stop_s`` from the route's end state (p, v, a) to rest
at p + v·stop_s/2, the point a constant deceleration would reach, so position, velocity and
acceleration stay continuous; a route that already ends at rest is left as it is.
"""

from __future__ import annotations

import numpy as np

from rfpid_common.parameter_spec import ParamSpec

from .reference import ReferenceSample, Route
from .takeoff import QuinticSegment

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("stop_s", 2.0,
              "Duration of the quintic stop that brings a route still moving at its end to rest [s]; "
              "0 ends it with a velocity step, as the paper does", lo=0.0, hi=60.0),
)


def with_stop(route: Route, stop_s: float) -> Route:
    """``route`` itself if it ends at rest or ``stop_s`` is 0, else ``StopRoute(route, stop_s)``."""
    if not stop_s >= 0.0:
        raise ValueError(f"stop_s must be >= 0 (got {stop_s!r})")
    end = route._evaluate(route.duration_s)
    moving = bool(np.any(end.velocity_mps != 0.0) or np.any(end.acceleration_mps2 != 0.0))
    return StopRoute(route, stop_s) if moving and stop_s > 0.0 else route


class StopRoute(Route):
    """``route`` followed by a quintic stop of ``stop_s`` > 0 (build with :func:`with_stop`)."""

    def __init__(self, route: Route, stop_s: float):
        self.route = route
        self.stop_s = float(stop_s)
        self.duration_s = route.duration_s + self.stop_s
        end = route._evaluate(route.duration_s)
        self._yaw = end.yaw_rad
        rest = end.position_m + 0.5 * self.stop_s * end.velocity_mps
        self._stop = QuinticSegment(end.position_m, end.velocity_mps, end.acceleration_mps2, rest,
                                    np.zeros(3), np.zeros(3), self.stop_s)

    def breakpoints_s(self) -> tuple[float, ...]:
        return self.route.breakpoints_s() + (self.duration_s,)

    def _evaluate(self, t_s: float) -> ReferenceSample:
        if t_s <= self.route.duration_s:
            return self.route._evaluate(t_s)
        return ReferenceSample(*self._stop(t_s - self.route.duration_s), self._yaw, 0.0)
