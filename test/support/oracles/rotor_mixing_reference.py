"""The inverse of the rotor mixing of eq. (3) with its saturation priority, in plain Python: the oracle of
rfpid_common.rotor_mixing's kernel (the pre-kernel RotorMixer.rotor_speeds, arithmetic unchanged).

When a squared speed leaves [0, ϖ_max²] the yaw torque is dropped first, then the squared speeds are clipped.
"""

from __future__ import annotations

import math

import numpy as np


class ReferenceRotorMixer:
    def __init__(self, matrix: np.ndarray, rotor_speed_max_radps: float):
        self.inverse = np.linalg.inv(matrix)
        self._inv_rows = tuple(tuple(float(x) for x in row) for row in self.inverse)
        self._max_sq = float(rotor_speed_max_radps) ** 2
        self.saturated = False

    def rotor_speeds(self, thrust_n: float, tx: float, ty: float, tz: float) -> list[float]:
        rows = self._inv_rows
        sq = [r[0] * thrust_n + r[1] * tx + r[2] * ty + r[3] * tz for r in rows]
        top = self._max_sq
        self.saturated = False
        if min(sq) < 0.0 or max(sq) > top:
            self.saturated = True
            sq = [r[0] * thrust_n + r[1] * tx + r[2] * ty for r in rows]
        return [math.sqrt(min(max(s, 0.0), top)) for s in sq]
