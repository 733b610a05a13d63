"""The PID channel of eq. (10, 12, 14, 16) in plain Python: the oracle of rfpid_control.pid_axis's kernel.

    u = kp·e + ki·∫e dt + kd·ė,   clipped to ±output_limit

e = desired − actual (non-negative gains); ė is the caller's (derivative on measurement). Clamping
anti-windup: the integral does not take the step while the output is saturated and the error drives it
further into saturation; ki·∫e is bounded by ``integral_limit`` on every call (also while frozen). The
integral is stored as ∫e, so a scheduled ki rescales it (eq. 26).
"""

from __future__ import annotations

import math


class ReferencePidAxis:
    """PID on one scalar error with clamping anti-windup (the pre-kernel PidAxis, arithmetic unchanged)."""

    def __init__(self, kp: float, ki: float, kd: float, output_limit: float = math.inf,
                 integral_limit: float = math.inf):
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.output_limit = float(output_limit)
        self.integral_limit = float(integral_limit)
        self.integral = 0.0          # ∫e dt

    def update(self, e: float, e_rate: float, dt_s: float, integrate: bool = True,
               kp: float | None = None, ki: float | None = None, kd: float | None = None) -> float:
        kp = self.kp if kp is None else kp
        ki = self.ki if ki is None else ki
        kd = self.kd if kd is None else kd
        p_d = kp * e + kd * e_rate
        integral = self.integral
        if ki > 0.0:
            if integrate:
                candidate = integral + e * dt_s
                u = p_d + ki * candidate
                if not (abs(u) > self.output_limit and u * e > 0.0):   # not winding up
                    integral = candidate
            bound = self.integral_limit / ki
            integral = min(max(integral, -bound), bound)
        self.integral = integral
        u = p_d + ki * integral
        lim = self.output_limit
        return lim if u > lim else -lim if u < -lim else u
