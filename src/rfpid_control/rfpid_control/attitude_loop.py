"""Inner loop of the cascade: angle P → body-rate PID → rotor mixing.

    ω_sp = K_Θ ⊙ (Θ_d − Θ)                          eq. (15), yaw error wrapped to (−π, π]
    τ    = J ⊙ PID_ω(e_ω),  e_ω = ω_sp − ω,  ė_ω = −ω̇ (on measurement)   eq. (16)
    ϖ    = inverse of eq. (3) for (f, τ)            :class:`rfpid_sim.rotor_mixing.RotorMixer`

Eq. (15) feeds Euler-angle errors straight to body rates, which is exact only
near level flight; kept as in the paper, with the rate setpoint bounded by
``max_rate_radps``. Eq. (16) writes K_ωd for all three gains (a typo); here
they are kp, ki, kd per axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from rfpid_common.parameter_spec import ParamSpec, parse_params
from rfpid_common.state_estimate import StateEstimate
from rfpid_control.pid_axis import PidAxis
from rfpid_control.position_loop import AttitudeSetpoint
from rfpid_sim.quadrotor_params import QuadrotorParams
from rfpid_sim.rotor_mixing import RotorMixer

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("angle_kp", (10.0, 10.0, 3.0), "angle P gain K_Theta for roll, pitch, yaw (eq. 15) [1/s]",
              lo=0.0, hi=1000.0, length=3),
    ParamSpec("max_rate_radps", (3.5, 3.5, 2.0), "bound on the body-rate setpoint about x, y, z [rad/s]",
              lo=0.0, lo_open=True, hi=100.0, length=3),
    ParamSpec("rate_kp", (30.0, 30.0, 8.0), "body-rate PID kp about x, y, z (eq. 16) [1/s]",
              lo=0.0, hi=10000.0, length=3),
    ParamSpec("rate_ki", (5.0, 5.0, 2.0), "body-rate PID ki [1/s^2]", lo=0.0, hi=10000.0, length=3),
    ParamSpec("rate_kd", (0.3, 0.3, 0.0), "body-rate PID kd [-]", lo=0.0, hi=1000.0, length=3),
    ParamSpec("rate_integral_limit_radps2", 20.0, "bound on the rate PID's integral term [rad/s^2]", lo=0.0, hi=1.0e4),
    ParamSpec("max_angular_accel_radps2", 200.0, "bound on the rate PID output (angular acceleration) [rad/s^2]",
              lo=0.0, lo_open=True, hi=1.0e5),
    ParamSpec("law", "cascade", "control law: cascade (this module, paper eq. 15-16) or se3 (Lee et al. 2010, "
              "rfpid_control.se3_control)", choices=("cascade", "se3")),
)


@dataclass(frozen=True)
class AttitudeLoopConfig:
    angle_kp: tuple[float, float, float]
    max_rate_radps: tuple[float, float, float]
    rate_kp: tuple[float, float, float]
    rate_ki: tuple[float, float, float]
    rate_kd: tuple[float, float, float]
    rate_integral_limit_radps2: float
    max_angular_accel_radps2: float
    law: str

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "AttitudeLoopConfig":
        return cls(**parse_params(SPECS, values, allow_unknown=True))


def wrap_angle(a: float) -> float:
    """Angle wrapped into (−π, π]."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


class AttitudeLoop:
    """Attitude and body-rate loops at ``attitude_rate_hz``; see the module docstring."""

    def __init__(self, config: AttitudeLoopConfig, airframe: QuadrotorParams, dt_s: float):
        self.dt_s = float(dt_s)
        self.inertia = tuple(airframe.inertia_kgm2)
        self.mixer = RotorMixer(airframe.arm_length_m, airframe.thrust_coefficient,
                                airframe.torque_coefficient, airframe.rotor_speed_max_radps)
        self.rate_pid = [PidAxis(0.0, 0.0, 0.0) for _ in range(3)]
        self.apply_config(config)
        self._last_rate: list[float] | None = None

    def apply_config(self, c: AttitudeLoopConfig) -> None:
        """Take the gains and limits of ``c`` (at start-up, or changed while flying; integrals kept)."""
        self.config = c
        for i, pid in enumerate(self.rate_pid):
            pid.kp, pid.ki, pid.kd = c.rate_kp[i], c.rate_ki[i], c.rate_kd[i]
            pid.output_limit, pid.integral_limit = c.max_angular_accel_radps2, c.rate_integral_limit_radps2

    def reset(self) -> None:
        for pid in self.rate_pid:
            pid.reset()
        self._last_rate = None

    def update(self, est: StateEstimate, sp: AttitudeSetpoint) -> list[float]:
        """Rotor speed commands [rad/s] for odometry ``est`` and attitude setpoint ``sp``.
        Integrators are frozen while the vehicle rests on the ground."""
        c, dt = self.config, self.dt_s
        integrate = not est.on_ground
        w = list(est.angular_velocity_radps)
        last = self._last_rate or w
        euler = est.euler_rad
        roll_sp, pitch_sp, yaw_sp = sp.euler_rad
        errors = (roll_sp - euler[0], pitch_sp - euler[1], wrap_angle(yaw_sp - euler[2]))
        torque = [0.0, 0.0, 0.0]
        for i in range(3):
            lim = c.max_rate_radps[i]
            w_sp = min(max(c.angle_kp[i] * errors[i], -lim), lim)
            alpha = self.rate_pid[i].update(w_sp - w[i], -(w[i] - last[i]) / dt, dt, integrate)
            torque[i] = self.inertia[i] * alpha
        self._last_rate = w
        return self.mixer.rotor_speeds(sp.thrust_n, torque[0], torque[1], torque[2])
