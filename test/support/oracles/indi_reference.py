"""Readable references of the INDI and L1 laws, written from the papers' equations (never imported by src/).

- :func:`indi_torque`: Smeur, Chu, de Croon 2016 eq. (9)-(14) with the cascade's eq. (15) rate setpoint;
- :func:`indi_unexplained_acceleration`: Tal and Karaman 2021 eq. (28) rewritten as R (s - c_T sum w^2 / m e_3);
- :class:`L1Reference`: the piecewise-constant L1 estimate of Wu et al. 2023 / Hovakimyan and Cao 2010 §3.3.
"""

from __future__ import annotations

import math

import numpy as np


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def rotation(q) -> np.ndarray:
    """Body-to-world rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def indi_torque(euler_sp, euler, rate, rate_dot_f, rotor_speeds_f, angle_kp, max_rate, rate_kp, accel_limit,
                inertia, matrix, on_ground: bool) -> np.ndarray:
    """tau = tau_f + J (nu - Omega_dot_f), nu = clip(rate_kp (omega_sp - Omega)),
    omega_sp = clip(K (Theta_d - Theta))."""
    err = np.array([euler_sp[0] - euler[0], euler_sp[1] - euler[1], _wrap(euler_sp[2] - euler[2])])
    omega_sp = np.clip(np.asarray(angle_kp) * err, -np.asarray(max_rate), np.asarray(max_rate))
    nu = np.clip(np.asarray(rate_kp) * (omega_sp - np.asarray(rate)), -accel_limit, accel_limit)
    J = np.asarray(inertia)
    if on_ground:
        return J * nu
    tau_f = np.asarray(matrix)[1:4] @ (np.asarray(rotor_speeds_f) ** 2)
    return tau_f + J * (nu - np.asarray(rate_dot_f))


def indi_unexplained_acceleration(q, specific_force, rotor_speeds, thrust_coefficient, mass) -> np.ndarray:
    """a_f - tau_f - g_vec = R s - (c_T sum w^2 / m) R e_3 (world ENU), before the filter."""
    R = rotation(q)
    thrust_acc = thrust_coefficient * float(np.sum(np.asarray(rotor_speeds) ** 2)) / mass
    return R @ np.asarray(specific_force) - thrust_acc * R[:, 2]


class L1Reference:
    """The L1 estimate of one vehicle, A_s = -a_s I, sample period T (written with the matrix formulas)."""

    def __init__(self, a_s: float, cutoff: float, period: float, mass: float, g: float, lateral: bool = True):
        self.A = -a_s * np.eye(3)
        self.T, self.m, self.g, self.cutoff, self.lateral = period, mass, g, cutoff, lateral
        expA = np.diag(np.exp(np.diag(self.A) * period))
        phi = np.linalg.inv(self.A) @ (expA - np.eye(3))
        self.adapt = -np.linalg.inv(phi) @ expA
        self.v_hat = self.v_err = self.sigma = self.u = None
        self.last_q = self.last_f = None

    def step(self, v, q, on_ground: bool) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        if self.v_hat is None or on_ground:
            self.v_hat, self.v_err, self.sigma, self.u = v.copy(), np.zeros(3), np.zeros(3), np.zeros(3)
            self.last_q = q
            return np.zeros(3)
        a = self.last_f / self.m * rotation(self.last_q)[:, 2] - np.array([0.0, 0.0, self.g])
        self.v_hat = self.v_hat + self.T * (a + self.sigma + self.A @ self.v_err)
        self.v_err = self.v_hat - v
        self.sigma = self.adapt @ self.v_err
        beta = math.exp(-self.cutoff * self.T)
        self.u = beta * self.u + (1.0 - beta) * self.sigma
        self.last_q = q
        if self.lateral:
            return self.u.copy()
        b3 = rotation(q)[:, 2]
        return float(self.u @ b3) * b3

    def flown(self, thrust: float) -> None:
        self.last_f = thrust
