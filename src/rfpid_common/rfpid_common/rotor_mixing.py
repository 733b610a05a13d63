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

The inverse with its saturation priority is one kernel over rows (:func:`rotor_speeds_rows`, its
row body :func:`rotor_speeds_row` also called from the attitude laws' kernels): the N-vehicle
:class:`BatchRotorMixer` and the one-vehicle :meth:`RotorMixer.rotor_speeds` both call it.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numba import njit

from rfpid_common.float_semantics import py_max, py_min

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


@njit(cache=True)
def rotor_speeds_row(inverse, max_sq, thrust_n, tx, ty, tz, out) -> bool:
    """One row of the inverse of eq. (3): ``out`` (4,) gets the rotor speeds [rad/s] realising
    (thrust, torque) with ``inverse`` (4, 4) = M⁻¹ and the bound ``max_sq`` = ϖ_max²; returns
    whether it saturated. When a squared speed leaves [0, ϖ_max²] the yaw torque is dropped first
    (it is the weakest and least urgent axis), then the remaining squared speeds are clipped."""
    for k in range(4):
        out[k] = inverse[k, 0] * thrust_n + inverse[k, 1] * tx + inverse[k, 2] * ty + inverse[k, 3] * tz
    lo, hi = out[0], out[0]
    for k in range(1, 4):
        lo = py_min(lo, out[k])
        hi = py_max(hi, out[k])
    saturated = lo < 0.0 or hi > max_sq
    if saturated:
        for k in range(4):
            out[k] = inverse[k, 0] * thrust_n + inverse[k, 1] * tx + inverse[k, 2] * ty
    for k in range(4):
        out[k] = math.sqrt(py_min(py_max(out[k], 0.0), max_sq))
    return saturated


@njit(cache=True)
def rotor_speeds_rows(inverse, max_sq, thrust_n, torque, out, saturated) -> None:
    """Kernel over rows: :func:`rotor_speeds_row` for inverse (N, 4, 4), max_sq (N,), thrust (N,) [N],
    torque (N, 3) [N·m]; writes out (N, 4) [rad/s] and saturated (N,) bool."""
    for i in range(out.shape[0]):
        saturated[i] = rotor_speeds_row(inverse[i], max_sq[i], thrust_n[i], torque[i, 0], torque[i, 1],
                                        torque[i, 2], out[i])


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
        self.rotor_speed_max_radps = float(rotor_speed_max_radps)
        self.max_sq = self.rotor_speed_max_radps ** 2          # ϖ_max² [rad²/s²]
        self.saturated = False
        # One-row arguments of the kernel, allocated once (this runs at the attitude-loop rate).
        self._inverse_rows = np.ascontiguousarray(self.inverse.reshape(1, 4, 4))
        self._max_sq_rows = np.array([self.max_sq])
        self._thrust = np.zeros(1)
        self._torque = np.zeros((1, 3))
        self._out = np.zeros((1, 4))
        self._saturated = np.zeros(1, dtype=bool)

    def wrench(self, rotor_speeds_radps) -> np.ndarray:
        """[f (N), τ_x, τ_y, τ_z (N·m)] produced by the given rotor speeds."""
        w = np.asarray(rotor_speeds_radps, dtype=float)
        return self.matrix @ (w * w)

    def rotor_speeds(self, thrust_n: float, tx: float, ty: float, tz: float) -> list[float]:
        """Rotor speeds [rad/s] realising (thrust, torque) as closely as the bounds allow
        (:func:`rotor_speeds_row`: yaw dropped first, then the squared speeds clipped)."""
        self._thrust[0] = thrust_n
        torque = self._torque
        torque[0, 0], torque[0, 1], torque[0, 2] = tx, ty, tz
        rotor_speeds_rows(self._inverse_rows, self._max_sq_rows, self._thrust, torque, self._out, self._saturated)
        self.saturated = bool(self._saturated[0])
        return self._out[0].tolist()


class BatchRotorMixer:
    """:meth:`RotorMixer.rotor_speeds` for N vehicles (one airframe each), one kernel call."""

    def __init__(self, airframes: Sequence):
        mixers = {}
        inverse, top = [], []
        for af in airframes:
            key = (af.arm_length_m, af.thrust_coefficient, af.torque_coefficient, af.rotor_speed_max_radps)
            if key not in mixers:
                mixers[key] = RotorMixer(*key)
            inverse.append(mixers[key].inverse)
            top.append(mixers[key].max_sq)
        self.inverse = np.ascontiguousarray(np.array(inverse, dtype=float).reshape(len(top), 4, 4))   # (N, 4, 4)
        self.max_sq = np.array(top, dtype=float)                                                      # (N,)
        self.saturated = np.zeros(len(top), dtype=bool)        # (N,) whether the last inverse had to clip

    def take(self, index: np.ndarray) -> None:
        self.inverse, self.max_sq = self.inverse[index], self.max_sq[index]
        self.saturated = self.saturated[index]

    def rotor_speeds(self, thrust_n: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """(N, 4) rotor speeds [rad/s] for thrust (N,) [N] and body torques (N, 3) [N·m]."""
        out = np.empty((len(self.max_sq), 4))
        rotor_speeds_rows(self.inverse, self.max_sq, np.ascontiguousarray(thrust_n, dtype=float),
                          np.ascontiguousarray(torque, dtype=float), out, self.saturated)
        return out
