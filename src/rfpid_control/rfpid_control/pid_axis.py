"""PID channels, the building block of the cascade (eq. 10, 12, 14, 16).

    u = kp·e + ki·∫e dt + kd·ė,   clipped to ±output_limit

Sign convention: e = desired − actual. The paper writes e = actual − desired
(eq. 10) with the sign absorbed in the gains; with e = desired − actual every
gain is non-negative, which the fuzzy scheduler (§III) and the bounded RBF
compensation (§IV) need.

No derivative kick: the caller passes ė itself, computed from the reference's
own rate and the measurement's rate (derivative on measurement), never by
differencing e across a setpoint jump.

Anti-windup: conditional integration (clamping). The integral does not grow
while the output is saturated and the error would drive it further into
saturation; the integral term ki·∫e is also bounded by ``integral_limit``.
Gains may change every call (gain scheduling): the integral is stored as ∫e,
so a new ki rescales it, as in the paper's eq. (26) x_in(2) = k_i0·∫e.

The law is written once, as compiled kernels (numba):

- ``pid_channel_update(e, e_rate, dt_s, integrate, kp, ki, kd, output_limit, integral_limit, integral)
  -> (u, new_integral)``: one channel, scalar arguments (float64; ``integrate`` bool); callable from
  Python and from other kernels (the position and attitude loops);
- ``pid_update_rows``: a kernel over rows (channels), 1-D float64 arrays, the integral updated in place.

:class:`PidAxis` (one channel) and :class:`BatchPid` (an array of channels, e.g. N vehicles × 3 axes)
are thin users of them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def pid_channel_update(e, e_rate, dt_s, integrate, kp, ki, kd, output_limit, integral_limit, integral):
    """One PID step (eq. 10, 12, 14, 16) with clamping anti-windup: returns (u, new ∫e).

    ``integrate`` False freezes ∫e (e.g. on the ground); ∫e is bounded to ±integral_limit / ki on
    every call with ki > 0, also while frozen (a scheduled ki that rises would otherwise carry a
    stored ∫e past the bound). min/max are written as Python's builtins evaluate them.
    """
    p_d = kp * e + kd * e_rate
    if ki > 0.0:
        if integrate:
            candidate = integral + e * dt_s
            u = p_d + ki * candidate
            if not (abs(u) > output_limit and u * e > 0.0):   # not winding up
                integral = candidate
        bound = integral_limit / ki
        if -bound > integral:
            integral = -bound
        if bound < integral:
            integral = bound
    u = p_d + ki * integral
    if u > output_limit:
        u = output_limit
    elif u < -output_limit:
        u = -output_limit
    return u, integral


@njit(cache=True)
def pid_update_rows(e, e_rate, dt_s, integrate, kp, ki, kd, output_limit, integral_limit, integral, u):
    """Kernel over rows: ``pid_channel_update`` for every channel i of the 1-D arrays (all of one
    length; ``integrate`` bool), writing u[i] and updating integral[i] in place."""
    for i in range(e.shape[0]):
        u[i], integral[i] = pid_channel_update(e[i], e_rate[i], dt_s, integrate[i], kp[i], ki[i], kd[i],
                                               output_limit[i], integral_limit[i], integral[i])


class PidAxis:
    """PID on one scalar error with clamping anti-windup (one channel of ``pid_channel_update``)."""

    __slots__ = ("kp", "ki", "kd", "output_limit", "integral_limit", "integral")

    def __init__(self, kp: float, ki: float, kd: float, output_limit: float = math.inf,
                 integral_limit: float = math.inf):
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.output_limit = float(output_limit)
        self.integral_limit = float(integral_limit)
        self.integral = 0.0          # ∫e dt

    def reset(self) -> None:
        self.integral = 0.0

    def update(self, e: float, e_rate: float, dt_s: float, integrate: bool = True,
               kp: float | None = None, ki: float | None = None, kd: float | None = None) -> float:
        """Control output for error ``e`` and its rate ``e_rate`` over a step ``dt_s``.

        ``kp``/``ki``/``kd`` override the stored gains for this call (scheduled
        gains). ``integrate=False`` freezes the integral (e.g. on the ground).
        """
        u, self.integral = pid_channel_update(
            float(e), float(e_rate), float(dt_s), bool(integrate),
            self.kp if kp is None else float(kp), self.ki if ki is None else float(ki),
            self.kd if kd is None else float(kd), self.output_limit, self.integral_limit, float(self.integral))
        return u


class BatchPid:
    """PID channels over an array of channels (e.g. (N, 3)): gains and limits are arrays of the channels'
    shape; every channel is ``pid_channel_update``, through the kernel over rows ``pid_update_rows``."""

    def __init__(self, kp: np.ndarray, ki: np.ndarray, kd: np.ndarray, output_limit: np.ndarray,
                 integral_limit: np.ndarray):
        self.kp, self.ki, self.kd = (np.array(g, dtype=float) for g in (kp, ki, kd))
        self.output_limit = np.array(output_limit, dtype=float)
        self.integral_limit = np.array(integral_limit, dtype=float)
        self.integral = np.zeros(self.kp.shape)    # ∫e dt

    def take(self, index: np.ndarray) -> None:
        """Keep only the vehicles (rows) ``index``."""
        for name in ("kp", "ki", "kd", "output_limit", "integral_limit", "integral"):
            setattr(self, name, getattr(self, name)[index])

    def update(self, e: np.ndarray, e_rate: np.ndarray, dt_s: float, integrate: np.ndarray,
               kp: np.ndarray | None = None, ki: np.ndarray | None = None, kd: np.ndarray | None = None) -> np.ndarray:
        """Outputs for errors ``e`` and rates ``e_rate``; ``integrate`` (broadcastable bool) freezes
        the integral where False; ``kp``/``ki``/``kd`` override the stored gains for this call."""
        shape = self.kp.shape

        def flat(x, dtype=np.float64):
            x = np.asarray(x, dtype=dtype)
            if x.shape != shape:
                x = np.broadcast_to(x, shape)
            return np.ascontiguousarray(x).reshape(-1)

        integral = flat(self.integral).copy()
        u = np.empty(integral.shape)
        pid_update_rows(flat(e), flat(e_rate), float(dt_s), flat(integrate, np.bool_),
                        flat(self.kp if kp is None else kp), flat(self.ki if ki is None else ki),
                        flat(self.kd if kd is None else kd), flat(self.output_limit), flat(self.integral_limit),
                        integral, u)
        self.integral = integral.reshape(shape)
        return u.reshape(shape)
