"""Inner loop of the cascade: angle P → body-rate PID → rotor mixing.

    ω_sp = K_Θ ⊙ (Θ_d − Θ)                          eq. (15), yaw error wrapped to (−π, π]
    τ    = J ⊙ PID_ω(e_ω),  e_ω = ω_sp − ω,  ė_ω = −ω̇ (on measurement)   eq. (16)
    ϖ    = inverse of eq. (3) for (f, τ)            :class:`rfpid_common.rotor_mixing.RotorMixer`

Eq. (15) feeds Euler-angle errors straight to body rates, which is exact only
near level flight; kept as in the paper, with the rate setpoint bounded by
``max_rate_radps``. Eq. (16) writes K_ωd for all three gains (a typo); here
they are kp, ki, kd per axis.

The law is one kernel over rows (numba; one row per vehicle): :func:`attitude_loop_rows` (angle P,
rate PID through :func:`rfpid_control.pid_axis.pid_channel_update`, torque, and the mixer's inverse
:func:`rfpid_common.rotor_mixing.rotor_speeds_row`). :class:`BatchAttitudeLoop` runs N vehicles;
:class:`AttitudeLoop` is its one-vehicle user (the node, the headless loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from numba import njit

from rfpid_common.float_semantics import py_max, py_min
from rfpid_common.parameter_spec import ParamSpec, parse_params
from rfpid_common.quadrotor_params import QuadrotorParams
from rfpid_common.rotor_mixing import BatchRotorMixer, rotor_speeds_row
from rfpid_common.state_estimate import BatchStateEstimate, StateEstimate
from rfpid_control.pid_axis import BatchPid, pid_channel_update
from rfpid_control.position_loop import AttitudeSetpoint, BatchAttitudeSetpoint, PidChannelView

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
    ParamSpec("law", "cascade", "control law: an installed controller plug-in (`rfpid controllers`): cascade "
              "(this module, paper eq. 15-16), se3 (Lee et al. 2010), or another's"),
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


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """Angle wrapped into (−π, π]."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


# Columns of the per-row parameters (``params``, (N, 9)): K_Θ, the rate bound, the inertia, per axis.
ANGLE_KP, MAX_RATE, INERTIA = 0, 3, 6


@njit(cache=True)
def rate_setpoint_row(euler_sp, euler, params, i, j) -> float:
    """Eq. (15) for axis j of row i: ω_sp = clip(K_Θ (Θ_d − Θ), ±max_rate) [rad/s], the yaw error wrapped."""
    if j == 2:
        error = wrap_angle(euler_sp[i, 2] - euler[i, 2])
    else:
        error = euler_sp[i, j] - euler[i, j]
    lim = params[i, MAX_RATE + j]
    return py_min(py_max(params[i, ANGLE_KP + j] * error, -lim), lim)


@njit(cache=True)
def attitude_loop_rows(euler_sp, thrust_n, euler, w, last_w, on_ground, dt_s, kp, ki, kd, limit, integral_limit,
                       integral, params, inverse, max_sq, out, saturated) -> None:
    """Kernel over rows, eq. (15)-(16) then eq. (3) inverted: ω_sp = clip(K_Θ ⊙ (Θ_d − Θ), ±max_rate)
    (yaw error wrapped), α = PID_ω(ω_sp − ω, −(ω − ω_last)/dt) (gains kp, ki, kd (N, 3), ∫e updated
    in place, frozen where ``on_ground``), τ = J ⊙ α, and the rotor speeds ``out`` (N, 4) [rad/s] of
    :func:`rfpid_common.rotor_mixing.rotor_speeds_row` for (thrust, τ) (``saturated`` (N,) per row)."""
    for i in range(euler.shape[0]):
        integrate = not on_ground[i]
        t0 = t1 = t2 = 0.0
        for j in range(3):
            w_sp = rate_setpoint_row(euler_sp, euler, params, i, j)
            alpha, integral[i, j] = pid_channel_update(w_sp - w[i, j], -(w[i, j] - last_w[i, j]) / dt_s, dt_s,
                                                       integrate, kp[i, j], ki[i, j], kd[i, j], limit[i, j],
                                                       integral_limit[i, j], integral[i, j])
            torque = params[i, INERTIA + j] * alpha
            if j == 0:
                t0 = torque
            elif j == 1:
                t1 = torque
            else:
                t2 = torque
        saturated[i] = rotor_speeds_row(inverse[i], max_sq[i], thrust_n[i], t0, t1, t2, out[i])


class BatchAttitudeLoop:
    """The cascade's inner loop (eq. 15–16, then eq. 3 inverted) for N vehicles, one configuration and
    airframe per row; its arithmetic is :func:`attitude_loop_rows`."""

    def __init__(self, configs: Sequence[AttitudeLoopConfig], airframes: Sequence[QuadrotorParams], dt_s: float):
        n = len(configs)
        self.dt_s = float(dt_s)
        zeros = np.zeros((n, 3))
        self.rate_pid = BatchPid(zeros, zeros, zeros, zeros, zeros)
        self.params = np.zeros((n, 9))
        for i, (config, airframe) in enumerate(zip(configs, airframes)):
            self.configure(i, config, airframe)
        self.mixer = BatchRotorMixer(airframes)
        self._last_rate: np.ndarray | None = None

    def configure(self, i: int, c: AttitudeLoopConfig, airframe: QuadrotorParams) -> None:
        """Row ``i`` takes the gains and limits of ``c`` and the airframe's inertia (integrals kept)."""
        pid = self.rate_pid
        pid.kp[i], pid.ki[i], pid.kd[i] = c.rate_kp, c.rate_ki, c.rate_kd
        pid.output_limit[i], pid.integral_limit[i] = c.max_angular_accel_radps2, c.rate_integral_limit_radps2
        self.params[i] = [float(x) for x in (*c.angle_kp, *c.max_rate_radps, *airframe.inertia_kgm2)]

    def take(self, index: np.ndarray) -> None:
        self.params = self.params[index]
        self.rate_pid.take(index)
        self.mixer.take(index)
        if self._last_rate is not None:
            self._last_rate = self._last_rate[index]

    def reset(self) -> None:
        """Rate integrals and the previous rate cleared."""
        self.rate_pid.integral = np.zeros(self.rate_pid.integral.shape)
        self._last_rate = None

    def update(self, est: BatchStateEstimate, sp: BatchAttitudeSetpoint) -> np.ndarray:
        """(N, 4) rotor speed commands [rad/s]; integrators frozen on the ground."""
        return self.step(sp.euler_rad, sp.thrust_n, est.euler_rad, est.angular_velocity_radps, est.on_ground)

    def step(self, euler_sp, thrust_n, euler, w, on_ground) -> np.ndarray:
        """The tick on arrays: setpoint angles (N, 3) [rad] and thrust (N,) [N], the vehicle's angles
        and body rates (N, 3), ``on_ground`` (N,); returns (N, 4) rotor speeds [rad/s]."""
        euler_sp, thrust_n, euler, w = (np.ascontiguousarray(x, dtype=np.float64)
                                        for x in (euler_sp, thrust_n, euler, w))
        last = w if self._last_rate is None else self._last_rate
        pid, mixer = self.rate_pid, self.mixer
        out = np.empty((len(self.params), 4))
        attitude_loop_rows(euler_sp, thrust_n, euler, w, last, np.ascontiguousarray(on_ground, dtype=np.bool_),
                           self.dt_s, pid.kp, pid.ki, pid.kd, pid.output_limit, pid.integral_limit, pid.integral,
                           self.params, mixer.inverse, mixer.max_sq, out, mixer.saturated)
        self._last_rate = w.copy()
        return out


class AttitudeLoop:
    """Attitude and body-rate loops at ``attitude_rate_hz`` for one vehicle (a one-row
    :class:`BatchAttitudeLoop`); see the module docstring."""

    def __init__(self, config: AttitudeLoopConfig, airframe: QuadrotorParams, dt_s: float):
        self.dt_s = float(dt_s)
        self.airframe = airframe
        self.inertia = tuple(airframe.inertia_kgm2)
        self.rows = BatchAttitudeLoop([config], [airframe], dt_s)
        self.config = config
        self.rate_pid = [PidChannelView(self.rows.rate_pid, (0, i)) for i in range(3)]
        self._inputs = np.zeros((3, 1, 3))     # setpoint angles, angles, body rates
        self._thrust = np.zeros(1)
        self._on_ground = np.zeros(1, dtype=np.bool_)

    def apply_config(self, c: AttitudeLoopConfig) -> None:
        """Take the gains and limits of ``c`` (at start-up, or changed while flying; integrals kept)."""
        self.config = c
        self.rows.configure(0, c, self.airframe)

    def apply_params(self, context) -> None:
        """The controller-plug-in form of :meth:`apply_config` (rfpid_control.controller_plugins)."""
        self.apply_config(context.config)

    def reset(self) -> None:
        self.rows.reset()

    def update(self, est: StateEstimate, sp: AttitudeSetpoint) -> list[float]:
        """Rotor speed commands [rad/s] for odometry ``est`` and attitude setpoint ``sp``.
        Integrators are frozen while the vehicle rests on the ground."""
        x = self._inputs
        x[0, 0], x[1, 0], x[2, 0] = sp.euler_rad, est.euler_rad, est.angular_velocity_radps
        self._thrust[0] = sp.thrust_n
        self._on_ground[0] = est.on_ground
        out = self.rows.step(x[0], self._thrust, x[1], x[2], self._on_ground)
        return out[0].tolist()

    @property
    def saturated(self) -> bool:
        """Whether the last command hit a rotor's speed bound (the mixer's saturation priority acted)."""
        return bool(self.rows.mixer.saturated[0])
