"""The inner loop for N vehicles at once: :mod:`rfpid_control.attitude_loop` (cascade, eq. 15–16),
:mod:`rfpid_control.se3_control`'s attitude law (Lee et al. 2010, eq. 10–11, 16) and the inverse of
the rotor mixing of eq. (3) (:class:`rfpid_sim.rotor_mixing.RotorMixer.rotor_speeds`), over arrays.

One configuration and airframe per vehicle; each row gets what the scalar law gives it, with its
arithmetic in its order.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from rfpid_common.batch_state_estimate import BatchStateEstimate
from rfpid_control.attitude_loop import AttitudeLoopConfig
from rfpid_control.batch_pid import BatchPid
from rfpid_control.batch_position_loop import BatchAttitudeSetpoint
from rfpid_control.se3_control import Se3AttitudeGains
from rfpid_sim.quadrotor_params import QuadrotorParams
from rfpid_sim.rotor_mixing import RotorMixer


class BatchRotorMixer:
    """RotorMixer.rotor_speeds per row: eq. (3) solved for the squared speeds; where one leaves
    [0, ϖ_max²] the yaw torque is dropped, then the squares are clipped."""

    def __init__(self, airframes: Sequence[QuadrotorParams]):
        mixers = {}
        inverse, top = [], []
        for af in airframes:
            key = (af.arm_length_m, af.thrust_coefficient, af.torque_coefficient, af.rotor_speed_max_radps)
            if key not in mixers:
                mixers[key] = RotorMixer(*key)
            inverse.append(mixers[key].inverse)
            top.append(float(af.rotor_speed_max_radps) ** 2)
        self.inverse = np.array(inverse)     # (N, 4, 4)
        self.max_sq = np.array(top)          # (N,)

    def take(self, index: np.ndarray) -> None:
        self.inverse, self.max_sq = self.inverse[index], self.max_sq[index]

    def rotor_speeds(self, thrust_n: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """(N, 4) rotor speeds [rad/s] for thrust (N,) [N] and body torques (N, 3) [N·m]."""
        r = self.inverse
        tx, ty, tz = torque[:, 0:1], torque[:, 1:2], torque[:, 2:3]
        f = thrust_n[:, None]
        no_yaw = r[:, :, 0] * f + r[:, :, 1] * tx + r[:, :, 2] * ty
        sq = no_yaw + r[:, :, 3] * tz
        top = self.max_sq[:, None]
        saturated = (sq.min(axis=1) < 0.0) | (sq.max(axis=1) > top[:, 0])
        sq = np.where(saturated[:, None], no_yaw, sq)
        return np.sqrt(np.minimum(np.maximum(sq, 0.0), top))


def wrap_angle_array(a: np.ndarray) -> np.ndarray:
    """Angles wrapped into (−π, π] (:func:`rfpid_control.attitude_loop.wrap_angle`)."""
    return a - 2.0 * math.pi * np.floor((a + math.pi) / (2.0 * math.pi))


class BatchAttitudeLoop:
    """:class:`rfpid_control.attitude_loop.AttitudeLoop` for N vehicles (eq. 15–16, then eq. 3 inverted)."""

    def __init__(self, configs: Sequence[AttitudeLoopConfig], airframes: Sequence[QuadrotorParams], dt_s: float):
        self.dt_s = float(dt_s)

        def col(f):
            return np.array([f(c) for c in configs], dtype=float)

        self.inertia = np.array([af.inertia_kgm2 for af in airframes], dtype=float)
        self.angle_kp = col(lambda c: c.angle_kp)
        self.max_rate_radps = col(lambda c: c.max_rate_radps)
        accel = np.repeat(col(lambda c: c.max_angular_accel_radps2)[:, None], 3, axis=1)
        integral = np.repeat(col(lambda c: c.rate_integral_limit_radps2)[:, None], 3, axis=1)
        self.rate_pid = BatchPid(col(lambda c: c.rate_kp), col(lambda c: c.rate_ki), col(lambda c: c.rate_kd),
                                 accel, integral)
        self.mixer = BatchRotorMixer(airframes)
        self._last_rate: np.ndarray | None = None

    def take(self, index: np.ndarray) -> None:
        for name in ("inertia", "angle_kp", "max_rate_radps"):
            setattr(self, name, getattr(self, name)[index])
        self.rate_pid.take(index)
        self.mixer.take(index)
        if self._last_rate is not None:
            self._last_rate = self._last_rate[index]

    def update(self, est: BatchStateEstimate, sp: BatchAttitudeSetpoint) -> np.ndarray:
        """(N, 4) rotor speed commands [rad/s] (AttitudeLoop.update per row)."""
        dt = self.dt_s
        integrate = ~est.on_ground[:, None]
        w = est.angular_velocity_radps
        last = w if self._last_rate is None else self._last_rate
        euler = est.euler_rad
        errors = sp.euler_rad - euler
        errors[:, 2] = wrap_angle_array(errors[:, 2])
        lim = self.max_rate_radps
        w_sp = np.minimum(np.maximum(self.angle_kp * errors, -lim), lim)
        alpha = self.rate_pid.update(w_sp - w, -(w - last) / dt, dt, integrate)
        self._last_rate = w
        return self.mixer.rotor_speeds(sp.thrust_n, self.inertia * alpha)


def quaternion_to_matrix_array(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices (body → world) of quaternions (N, 4), normalised on the way; the zero
    quaternion gives the identity (:func:`rfpid_control.se3_control.quaternion_to_matrix`)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    n2 = w * w + x * x + y * y + z * z
    with np.errstate(divide="ignore"):
        s = np.where(n2 > 0.0, 2.0 / n2, 0.0)
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1.0 - s * (y * y + z * z)
    r[:, 0, 1] = s * (x * y - w * z)
    r[:, 0, 2] = s * (x * z + w * y)
    r[:, 1, 0] = s * (x * y + w * z)
    r[:, 1, 1] = 1.0 - s * (x * x + z * z)
    r[:, 1, 2] = s * (y * z - w * x)
    r[:, 2, 0] = s * (x * z - w * y)
    r[:, 2, 1] = s * (y * z + w * x)
    r[:, 2, 2] = 1.0 - s * (x * x + y * y)
    return r


def attitude_error_array(r_d: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(N, 3) e_R = ½ (R_dᵀR − RᵀR_d)^∨ (Lee eq. 10; :func:`rfpid_control.se3_control.attitude_error`)."""
    def a(i: int, j: int) -> np.ndarray:
        return r_d[:, 0, i] * r[:, 0, j] + r_d[:, 1, i] * r[:, 1, j] + r_d[:, 2, i] * r[:, 2, j]

    return np.stack((0.5 * (a(2, 1) - a(1, 2)), 0.5 * (a(0, 2) - a(2, 0)), 0.5 * (a(1, 0) - a(0, 1))), axis=1)


class BatchSe3AttitudeLaw:
    """:class:`rfpid_control.se3_control.Se3AttitudeLaw` for N vehicles (Lee et al. 2010 eq. 10–11, 16)."""

    def __init__(self, configs: Sequence[AttitudeLoopConfig], gains: Sequence[Se3AttitudeGains],
                 airframes: Sequence[QuadrotorParams], dt_s: float):
        self.dt_s = float(dt_s)
        self.inertia = np.array([af.inertia_kgm2 for af in airframes], dtype=float)
        self.kr = np.array([k.kr_per_s2 for k in gains], dtype=float)
        self.kw = np.array([k.kw_per_s for k in gains], dtype=float)
        self.limit = np.array([[c.max_angular_accel_radps2] for c in configs], dtype=float)
        self.mixer = BatchRotorMixer(airframes)

    def take(self, index: np.ndarray) -> None:
        for name in ("inertia", "kr", "kw", "limit"):
            setattr(self, name, getattr(self, name)[index])
        self.mixer.take(index)

    def torque(self, est: BatchStateEstimate, sp: BatchAttitudeSetpoint) -> np.ndarray:
        """(N, 3) M = J ⊙ clip(−k_R ⊙ e_R − k_Ω ⊙ Ω) + Ω × JΩ [N·m, body FLU]."""
        e_r = attitude_error_array(quaternion_to_matrix_array(sp.quaternion_wxyz),
                                   quaternion_to_matrix_array(est.quaternion_wxyz))
        w = est.angular_velocity_radps
        j = self.inertia
        jw = j * w
        gyro = np.stack((w[:, 1] * jw[:, 2] - w[:, 2] * jw[:, 1], w[:, 2] * jw[:, 0] - w[:, 0] * jw[:, 2],
                         w[:, 0] * jw[:, 1] - w[:, 1] * jw[:, 0]), axis=1)
        lim = self.limit
        return j * np.minimum(np.maximum(-self.kr * e_r - self.kw * w, -lim), lim) + gyro

    def update(self, est: BatchStateEstimate, sp: BatchAttitudeSetpoint) -> np.ndarray:
        """(N, 4) rotor speed commands [rad/s] (Se3AttitudeLaw.update per row)."""
        return self.mixer.rotor_speeds(sp.thrust_n, self.torque(est, sp))
