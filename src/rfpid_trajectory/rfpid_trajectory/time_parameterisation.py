"""Waypoints → a smooth time-parameterised reference under speed, acceleration and jerk limits.

The velocity is piecewise constant, and changes between two constant values
V_a → V_b by a quintic "smootherstep" blend over a phase of duration T:

    v(τ) = V_a + (V_b − V_a) g(τ),   g(τ) = 10τ³ − 15τ⁴ + 6τ⁵,   τ = (t − t₀)/T

g(0) = 0, g(1) = 1 and g', g'' vanish at both ends, so position, velocity,
acceleration (and jerk) are continuous everywhere. |a| peaks at
|ΔV|·max g'/T = 1.875 |ΔV|/T and |jerk| at |ΔV|·max g''/T² = 5.77 |ΔV|/T², so
T = max(1.875 |ΔV| / max_accel, sqrt(5.77 |ΔV| / max_jerk)) meets both limits
(the jerk limit keeps small velocity changes from becoming acceleration spikes
shorter than a control period). |v| is a convex combination of |V_a| and
|V_b|, so it never exceeds the larger. Three kinds of phase:

- speed change along a segment (V_a ∥ V_b): stays on the segment;
- cruise (V_a = V_b);
- corner at waypoint W between segment directions u_in and u_out at corner
  speed w: V_a = w·u_in → V_b = w·u_out. It starts d = wT/2 before W and ends d
  after W, and stays in the triangle (W − d·u_in, W, W + d·u_out): the corner
  is rounded, passing 0.156·d·|u_out − u_in| from W.

Corner speeds start at ``max_speed`` and are cut (×0.8) until (a) each
segment is long enough for its two half-corners and the speed change between
them, and (b) every rounded corner passes ``is_clear`` (the caller's clearance
test). A corner speed below 1 mm/s becomes 0: the vehicle stops at W and turns
on the spot, exactly on the polyline. Each segment cruises at the highest speed
≤ ``max_speed`` that fits between its corners.
"""

from __future__ import annotations

import bisect
import math
from typing import Callable

import numpy as np

from .reference import ReferenceSample, Route

PEAK_G1 = 1.875  # max of g'(τ) = 30 τ²(1 − τ)², at τ = 1/2
PEAK_G2 = 10.0 / math.sqrt(3.0)  # max of |g''(τ)| = |60τ − 180τ² + 120τ³|, at τ = (3 ∓ √3)/6
_MIN_CORNER_SPEED = 1e-3
_CUT = 0.8
_CORNER_CHECK_POINTS = 33


def smootherstep(tau: float) -> float:
    """The quintic blend g(τ) = 10τ³ − 15τ⁴ + 6τ⁵: g(0) = 0, g(1) = 1, g' and g'' vanish at both ends."""
    return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))


def smootherstep_rate(tau: float) -> float:
    """g'(τ) = 30 τ² (1 − τ)²."""
    return 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau)


def smootherstep_integral(tau):
    """G(τ) = ∫₀^τ g = τ⁴ (2.5 − 3τ + τ²); G(1) = 1/2 (τ a float or an array)."""
    return tau ** 4 * (2.5 + tau * (-3.0 + tau))


def blend_duration_s(dv_mps: float, max_accel_mps2: float, max_jerk_mps3: float = math.inf) -> float:
    """Shortest phase that changes the velocity by |ΔV| = ``dv_mps`` within both limits."""
    return max(PEAK_G1 * dv_mps / max_accel_mps2, math.sqrt(PEAK_G2 * dv_mps / max_jerk_mps3))


def corner_points(waypoint, u_in, u_out, speed_mps: float, max_accel_mps2: float,
                  max_jerk_mps3: float = math.inf, n: int = _CORNER_CHECK_POINTS) -> np.ndarray:
    """(n, 3) points of the rounded corner at ``waypoint`` flown at ``speed_mps``."""
    dv = speed_mps * (np.asarray(u_out) - np.asarray(u_in))
    T = blend_duration_s(float(np.linalg.norm(dv)), max_accel_mps2, max_jerk_mps3)
    d = 0.5 * speed_mps * T
    q = np.asarray(waypoint) - d * np.asarray(u_in)
    taus = np.linspace(0.0, 1.0, n)
    return q + T * (speed_mps * np.outer(taus, u_in) + np.outer(smootherstep_integral(taus), dv))


def _phases_end_m(phases, start_m) -> np.ndarray:
    """Where the phases (t0, T, start, v_a, v_b) end: a blend from v_a to v_b covers T (v_a + v_b) / 2."""
    if not phases:
        return np.array(start_m, dtype=float)
    _, T, start, v_a, v_b = phases[-1]
    return start + T * 0.5 * (np.asarray(v_a) + np.asarray(v_b))


class TimedPath(Route):
    """A reference along ``waypoints_m`` (from rest to rest), built by ``time_parameterise``.

    ``phases`` is a list of (t0_s, duration_s, start_m, v_a_mps, v_b_mps); ``end_m``, where the
    vehicle rests after the last phase, defaults to where the phases end.
    """

    def __init__(self, waypoints_m: np.ndarray, phases, corner_speeds_mps: np.ndarray, yaw_rad: float = 0.0,
                 end_m=None):
        self.waypoints_m = np.asarray(waypoints_m, dtype=float)
        self.corner_speeds_mps = np.asarray(corner_speeds_mps, dtype=float)
        self.phases = phases
        self.yaw_rad = float(yaw_rad)
        self._t0 = [p[0] for p in phases]
        self.duration_s = phases[-1][0] + phases[-1][1] if phases else 0.0
        self._end = _phases_end_m(phases, self.waypoints_m[0]) if end_m is None else np.array(end_m, dtype=float)

    def breakpoints_s(self) -> tuple[float, ...]:
        return tuple(self._t0) + (self.duration_s,)

    def _evaluate(self, t_s: float) -> ReferenceSample:
        if not self.phases or t_s >= self.duration_s:
            z = np.zeros(3)
            return ReferenceSample(self._end.copy(), z, z.copy(), self.yaw_rad, 0.0)
        k = max(0, bisect.bisect_right(self._t0, t_s) - 1)
        t0, T, q, va, vb = self.phases[k]
        tau = (t_s - t0) / T
        dv = vb - va
        p = q + T * (va * tau + dv * smootherstep_integral(tau))
        v = va + dv * smootherstep(tau)
        a = dv * (smootherstep_rate(tau) / T)
        return ReferenceSample(p, v, a, self.yaw_rad, 0.0)


def time_parameterise(waypoints_m, max_speed_mps: float, max_accel_mps2: float,
                      max_jerk_mps3: float = math.inf,
                      is_clear: Callable[[np.ndarray], bool] | None = None) -> TimedPath:
    """Fly the polyline ``waypoints_m`` (k ≥ 2 points) from rest to rest within the limits.

    ``is_clear(points)`` says whether an (n, 3) array of points of a rounded
    corner keeps the required clearance; None accepts every corner.
    """
    W = np.asarray(waypoints_m, dtype=float)
    if W.ndim != 2 or W.shape[1] != 3 or len(W) < 2:
        raise ValueError("waypoints_m must be an array of shape (k >= 2, 3)")
    if not (max_speed_mps > 0.0 and max_accel_mps2 > 0.0 and max_jerk_mps3 > 0.0):
        raise ValueError("max_speed_mps, max_accel_mps2 and max_jerk_mps3 must be > 0")
    seg = np.diff(W, axis=0)
    L = np.linalg.norm(seg, axis=1)
    if np.any(L <= 1e-9):
        raise ValueError("consecutive waypoints must differ")
    u = seg / L[:, None]
    N = len(L)
    vmax, amax, jmax = float(max_speed_mps), float(max_accel_mps2), float(max_jerk_mps3)
    kink = np.zeros(N + 1)  # |u_out − u_in| at each waypoint (0 at both ends)
    kink[1:N] = np.linalg.norm(u[1:] - u[:-1], axis=1)
    w = np.full(N + 1, vmax)  # speed at each waypoint; rest at both ends
    w[0] = w[N] = 0.0

    def dur(dv: float) -> float:
        return blend_duration_s(dv, amax, jmax)

    def half(j: int) -> float:  # distance of the corner blend on each side of waypoint j
        return 0.5 * w[j] * dur(w[j] * kink[j])

    def change(v1: float, v2: float) -> float:  # distance of a speed change v1 → v2
        return 0.5 * (v1 + v2) * dur(abs(v2 - v1))

    while True:
        changed = False
        # (a) every segment holds its half-corners and the speed change between them
        fixed = False
        while not fixed:
            fixed = True
            for j in range(N):
                if half(j) + half(j + 1) + change(w[j], w[j + 1]) > L[j] * (1.0 - 1e-12):
                    k = j if (j + 1 == N or (j > 0 and w[j] >= w[j + 1])) else j + 1
                    w[k] = 0.0 if w[k] * _CUT < _MIN_CORNER_SPEED else w[k] * _CUT
                    fixed = False
                    changed = True
        # (b) every rounded corner keeps the clearance
        if is_clear is not None:
            for j in range(1, N):
                while w[j] > 0.0 and kink[j] > 1e-12 and not is_clear(
                        corner_points(W[j], u[j - 1], u[j], w[j], amax, jmax)):
                    w[j] = 0.0 if w[j] * _CUT < _MIN_CORNER_SPEED else w[j] * _CUT
                    changed = True
        if not changed:
            break

    phases = []
    t = 0.0
    q = W[0].copy()

    def add(duration: float, va: np.ndarray, vb: np.ndarray) -> None:
        nonlocal t, q
        if duration <= 0.0:
            return
        phases.append((t, duration, q.copy(), va.copy(), vb.copy()))
        q = q + duration * 0.5 * (va + vb)
        t += duration

    for j in range(N):
        room = L[j] - half(j) - half(j + 1)
        # Cruise speed: the highest c in [max(w_j, w_j+1), vmax] whose speed changes fit
        # (their length grows with c), by bisection.
        lo = max(w[j], w[j + 1])
        if change(w[j], vmax) + change(vmax, w[j + 1]) <= room:
            c = vmax
        else:
            hi = vmax
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if change(w[j], mid) + change(mid, w[j + 1]) <= room else (lo, mid)
            c = lo
        cruise = room - change(w[j], c) - change(c, w[j + 1])
        add(dur(abs(c - w[j])), w[j] * u[j], c * u[j])
        add(max(cruise, 0.0) / c if c > 0.0 else 0.0, c * u[j], c * u[j])
        add(dur(abs(c - w[j + 1])), c * u[j], w[j + 1] * u[j])
        if j + 1 < N and w[j + 1] > 0.0 and kink[j + 1] > 1e-12:
            add(dur(w[j + 1] * kink[j + 1]), w[j + 1] * u[j], w[j + 1] * u[j + 1])
        # Re-anchor on the polyline to stop rounding drift: the next segment's
        # speed change starts half(j + 1) past its waypoint.
        q = W[j + 1] + half(j + 1) * u[j + 1] if j + 1 < N else q
    miss_m = float(np.linalg.norm(_phases_end_m(phases, W[0]) - W[-1]))
    if miss_m > 1e-6:
        raise AssertionError(f"time parameterisation missed the last waypoint by {miss_m} m")
    return TimedPath(W, phases, w, end_m=W[-1])
