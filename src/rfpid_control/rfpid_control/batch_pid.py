"""PID channels over arrays: :class:`rfpid_control.pid_axis.PidAxis` for N vehicles × 3 axes at once.

    u = kp·e + ki·∫e dt + kd·ė,   clipped to ±output_limit          (eq. 10, 12, 14, 16)

with the scalar channel's clamping anti-windup (no integration while the output is saturated and
the error drives it further), its bound on ki·∫e on every call, and gains that may change every
call (scheduled gains, stored as ∫e). Every array has the channels' shape (e.g. (N, 3)); the
arithmetic is PidAxis.update's, in its order, so both give the same numbers.
"""

from __future__ import annotations

import numpy as np


class BatchPid:
    """PidAxis over an array of channels; gains and limits are arrays of the channels' shape."""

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
        kp = self.kp if kp is None else kp
        ki = self.ki if ki is None else ki
        kd = self.kd if kd is None else kd
        lim = self.output_limit
        p_d = kp * e + kd * e_rate
        integral = self.integral
        integrating = ki > 0.0
        candidate = integral + e * dt_s
        u = p_d + ki * candidate
        winding_up = (np.abs(u) > lim) & (u * e > 0.0)
        integral = np.where(integrating & integrate & ~winding_up, candidate, integral)
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = self.integral_limit / ki
        integral = np.where(integrating, np.minimum(np.maximum(integral, -bound), bound), integral)
        self.integral = integral
        u = p_d + ki * integral
        return np.minimum(np.maximum(u, -lim), lim)
