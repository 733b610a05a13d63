"""One PID channel, the building block of the cascade (eq. 10, 12, 14, 16).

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
"""

from __future__ import annotations

import math


class PidAxis:
    """PID on one scalar error with clamping anti-windup."""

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
            # Bounded on every call, also while frozen: a scheduled ki that rises would otherwise
            # carry a stored ∫e past integral_limit / ki.
            bound = self.integral_limit / ki
            integral = min(max(integral, -bound), bound)
        self.integral = integral
        u = p_d + ki * integral
        lim = self.output_limit
        return lim if u > lim else -lim if u < -lim else u
