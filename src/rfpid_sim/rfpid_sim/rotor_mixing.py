"""X-quadrotor rotor mixing, paper eq. (3), and its inverse.

Frames — the one place the paper's z-down convention is converted. The paper
writes eq. (1)–(16) with the earth frame z down and the body frame
forward-right-down (FRD). This project works in REP-103 frames everywhere:
world ENU (``map``), body FLU (``base_link``). Every other core module is
written directly in ENU/FLU (gravity is −g·e_z, thrust is +f·b_z); the
paper's equations are mapped here once: body x is shared, body y and z flip
sign, so the paper's τ_y and τ_z rows change sign.

Rotor numbering follows eq. (3) and Fig. 1: from the signs of τ_x and τ_y in
eq. (3), rotor 1 is front-left, 2 front-right, 3 rear-right, 4 rear-left, each
on an arm of length r at 45°. Assume 5: rotors 1 and 3 spin counter-clockwise
seen from above (angular momentum +z in FLU, reaction torque −c_M·ϖ² about z),
rotors 2 and 4 clockwise. In FLU:

    f   = c_T (ϖ1² + ϖ2² + ϖ3² + ϖ4²)
    τ_x = (√2/2) r c_T ( ϖ1² − ϖ2² − ϖ3² + ϖ4²)
    τ_y = (√2/2) r c_T (−ϖ1² − ϖ2² + ϖ3² + ϖ4²)
    τ_z = c_M (−ϖ1² + ϖ2² − ϖ3² + ϖ4²)

(The paper's "α = U_i/ϖ_i" is a typo for U_i/ϖ_i² = c_T; likewise β = c_M.)
"""

from __future__ import annotations

import math

import numpy as np

# Spin direction of each rotor about body +z (FLU): +1 counter-clockwise seen
# from above (rotors 1, 3), −1 clockwise (rotors 2, 4). Assume 5.
ROTOR_SPIN = (1.0, -1.0, 1.0, -1.0)


def mixing_matrix(arm_length_m: float, thrust_coefficient: float, torque_coefficient: float) -> np.ndarray:
    """4×4 matrix M with [f, τ_x, τ_y, τ_z]ᵀ = M · ϖ² (FLU body frame), eq. (3)."""
    k = math.sqrt(2.0) / 2.0 * arm_length_m * thrust_coefficient
    c_t, c_m = thrust_coefficient, torque_coefficient
    return np.array([
        [c_t, c_t, c_t, c_t],
        [k, -k, -k, k],
        [-k, -k, k, k],
        [-c_m * s for s in ROTOR_SPIN],
    ])


class RotorMixer:
    """Eq. (3) and its inverse for one airframe.

    ``wrench(speeds)`` gives thrust and body torques from rotor speeds;
    ``rotor_speeds(thrust, torque)`` solves eq. (3) for the squared speeds,
    clips them into [0, ϖ_max²] and returns the speeds — the last stage of the
    cascade. ``saturated`` tells whether the last inverse had to clip.
    """

    def __init__(self, arm_length_m: float, thrust_coefficient: float, torque_coefficient: float,
                 rotor_speed_max_radps: float):
        self.matrix = mixing_matrix(arm_length_m, thrust_coefficient, torque_coefficient)
        self.inverse = np.linalg.inv(self.matrix)
        self._inv_rows = tuple(tuple(float(x) for x in row) for row in self.inverse)
        self.rotor_speed_max_radps = float(rotor_speed_max_radps)
        self._max_sq = self.rotor_speed_max_radps ** 2
        self.saturated = False

    def wrench(self, rotor_speeds_radps) -> np.ndarray:
        """[f (N), τ_x, τ_y, τ_z (N·m)] produced by the given rotor speeds."""
        w = np.asarray(rotor_speeds_radps, dtype=float)
        return self.matrix @ (w * w)

    def rotor_speeds(self, thrust_n: float, tx: float, ty: float, tz: float) -> list[float]:
        """Rotor speeds [rad/s] realising (thrust, torque) as closely as the bounds allow.

        When a squared speed leaves [0, ϖ_max²] the yaw torque is dropped first
        (it is the weakest and least urgent axis), then the remaining squared
        speeds are clipped. Plain floats: this runs at the attitude-loop rate.
        """
        rows = self._inv_rows
        sq = [r[0] * thrust_n + r[1] * tx + r[2] * ty + r[3] * tz for r in rows]
        top = self._max_sq
        self.saturated = False
        if min(sq) < 0.0 or max(sq) > top:
            self.saturated = True
            sq = [r[0] * thrust_n + r[1] * tx + r[2] * ty for r in rows]
        return [math.sqrt(min(max(s, 0.0), top)) for s in sq]
