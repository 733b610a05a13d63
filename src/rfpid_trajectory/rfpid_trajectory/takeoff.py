"""The take-off climb that starts every route (paper §V: the vehicle is at rest at the origin).

The paper starts each flight at ^ePos = (0, 0, 0) with zero speed and feeds the
route's first point at once, a step. Here a quintic climb of ``takeoff_s``
seconds joins the rest state at the origin to the route's initial state instead
(``takeoff_s = 0`` restores the paper's step). The quintic is the minimum-jerk
curve between the two boundary states (p, v, a). At the origin v = a = 0; at the
route's end of the climb v and a are the route's own initial velocity and
acceleration: zero for the urban route, but 1.6 m/s for the figure-8, so a climb
that ended at rest would leave a velocity step in the reference at the junction.
The price: to leave the origin at rest and reach the figure-8's start point at
1.6 m/s, the default 2 s climb first backs off by up to 0.56 m in x. The route's
own clock starts when the climb ends.
"""

from __future__ import annotations

import numpy as np

from rfpid_common.parameter_spec import ParamSpec

from .reference import ReferenceSample, Route

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("takeoff_s", 2.0,
              "Duration of the quintic climb from rest at the origin to the route's first point [s]; "
              "0 starts the route with a step, as the paper does", lo=0.0),
)


def quintic_coefficients(p0, v0, a0, p1, v1, a1, duration_s: float) -> np.ndarray:
    """(6, 3) coefficients c_k of p(t) = Σ c_k t^k meeting (p, v, a) at t = 0 and t = duration_s."""
    p0, v0, a0, p1, v1, a1 = (np.asarray(x, dtype=float) for x in (p0, v0, a0, p1, v1, a1))
    T = float(duration_s)
    dp = p1 - p0
    c3 = (20.0 * dp - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T**2) / (2.0 * T**3)
    c4 = (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T**2) / (2.0 * T**4)
    c5 = (12.0 * dp - 6.0 * (v1 + v0) * T - (a0 - a1) * T**2) / (2.0 * T**5)
    return np.array([p0, v0, 0.5 * a0, c3, c4, c5])


class QuinticSegment:
    """The quintic of :func:`quintic_coefficients` and its derivatives: ``segment(t)`` → (p, v, a)."""

    def __init__(self, p0, v0, a0, p1, v1, a1, duration_s: float):
        c = quintic_coefficients(p0, v0, a0, p1, v1, a1, duration_s)
        self._c = c
        self._dc = np.array([c[1], 2.0 * c[2], 3.0 * c[3], 4.0 * c[4], 5.0 * c[5]])
        self._ddc = np.array([2.0 * c[2], 6.0 * c[3], 12.0 * c[4], 20.0 * c[5]])

    def __call__(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c, dc, ddc = self._c, self._dc, self._ddc
        p = ((((c[5] * t_s + c[4]) * t_s + c[3]) * t_s + c[2]) * t_s + c[1]) * t_s + c[0]
        v = (((dc[4] * t_s + dc[3]) * t_s + dc[2]) * t_s + dc[1]) * t_s + dc[0]
        a = ((ddc[3] * t_s + ddc[2]) * t_s + ddc[1]) * t_s + ddc[0]
        return p, v, a


class TakeoffRoute(Route):
    """``route`` preceded by a quintic climb of ``takeoff_s`` from rest at ``origin_m``.

    Yaw is held at the route's initial yaw during the climb (every route here
    flies yaw 0).
    """

    def __init__(self, route: Route, takeoff_s: float, origin_m=(0.0, 0.0, 0.0)):
        if not takeoff_s >= 0.0:
            raise ValueError(f"takeoff_s must be >= 0 (got {takeoff_s!r})")
        self.route = route
        self.takeoff_s = float(takeoff_s)
        self.duration_s = self.takeoff_s + route.duration_s
        first = route.sample(0.0)
        self._yaw0 = first.yaw_rad
        zero = np.zeros(3)
        self._climb = None
        if self.takeoff_s > 0.0:
            self._climb = QuinticSegment(origin_m, zero, zero, first.position_m,
                                         first.velocity_mps, first.acceleration_mps2, self.takeoff_s)

    def breakpoints_s(self) -> tuple[float, ...]:
        inner = tuple(self.takeoff_s + t for t in self.route.breakpoints_s())
        return (0.0,) + inner if self.takeoff_s > 0.0 else inner

    def _evaluate(self, t_s: float) -> ReferenceSample:
        if t_s >= self.takeoff_s:
            return self.route.sample(t_s - self.takeoff_s)
        return ReferenceSample(*self._climb(t_s), self._yaw0, 0.0)
