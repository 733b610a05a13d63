"""The cascade's inner loop, eq. (15)-(16) and eq. (3) inverted, in plain Python: the oracle of
rfpid_control.attitude_loop's kernel (the pre-kernel AttitudeLoop, arithmetic unchanged).

    ω_sp = clip(K_Θ ⊙ (Θ_d − Θ), ±max_rate) (yaw error wrapped to (−π, π]),  τ = J ⊙ PID_ω(ω_sp − ω, −ω̇)
"""

from __future__ import annotations

import math

from oracles.pid_axis_reference import ReferencePidAxis
from oracles.rotor_mixing_reference import ReferenceRotorMixer


def wrap_angle(a: float) -> float:
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


class ReferenceAttitudeLoop:
    """``update(est, sp_euler, thrust)`` reads est (angular_velocity_radps, euler_rad, on_ground)."""

    def __init__(self, config, airframe, matrix, dt_s: float):
        self.config, self.dt_s = config, float(dt_s)
        self.inertia = tuple(airframe.inertia_kgm2)
        self.mixer = ReferenceRotorMixer(matrix, airframe.rotor_speed_max_radps)
        c = config
        self.rate_pid = [ReferencePidAxis(c.rate_kp[i], c.rate_ki[i], c.rate_kd[i], c.max_angular_accel_radps2,
                                          c.rate_integral_limit_radps2) for i in range(3)]
        self._last_rate = None

    def update(self, est, sp_euler, thrust_n):
        c, dt = self.config, self.dt_s
        integrate = not est.on_ground
        w = list(est.angular_velocity_radps)
        last = self._last_rate or w
        euler = est.euler_rad
        roll_sp, pitch_sp, yaw_sp = sp_euler
        errors = (roll_sp - euler[0], pitch_sp - euler[1], wrap_angle(yaw_sp - euler[2]))
        torque = [0.0, 0.0, 0.0]
        for i in range(3):
            lim = c.max_rate_radps[i]
            w_sp = min(max(c.angle_kp[i] * errors[i], -lim), lim)
            alpha = self.rate_pid[i].update(w_sp - w[i], -(w[i] - last[i]) / dt, dt, integrate)
            torque[i] = self.inertia[i] * alpha
        self._last_rate = w
        return self.mixer.rotor_speeds(thrust_n, torque[0], torque[1], torque[2])
