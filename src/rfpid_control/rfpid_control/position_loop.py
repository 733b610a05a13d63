"""Outer loop of the cascade: position PID → velocity PID → attitude and thrust setpoint.

Per axis (world ENU, e = desired − actual, see :mod:`rfpid_control.pid_axis`):

    v_sp = [v_ref] + PID_p(e_p),  e_p = p_ref − p,  ė_p = v_ref − v      eq. (10), (13)
    a_sp = [a_ref] + PID_v(e_v),  e_v = v_sp − v,   ė_v = −v̇ (on measurement)  eq. (12), (14)

Eq. (10) and (13) are P controllers; here the position channel is a full PID
whose I and D gains default to zero, because the paper's fuzzy scheduler
(§III, Fig. 3) and RBF compensator (§IV, eq. 26) tune kp, ki and kd of the
position PID. The bracketed feedforward terms are not in the paper and are
off by default (``velocity_feedforward``, ``acceleration_feedforward``).

Desired tilt from eq. (12), rewritten for ENU with Z-Y-X Euler angles: with
small angles a_x = g(θ cosψ + φ sinψ), a_y = g(θ sinψ − φ cosψ), so

    θ_d = (a_x cosψ + a_y sinψ) / g,   φ_d = (a_x sinψ − a_y cosψ) / g

clipped to ``max_tilt_rad``. Thrust from eq. (14), f = m (g + a_z), divided
by cos φ cos θ so the vertical component stays m(g + a_z) when tilted (the
paper's small-angle form drops it, which sags in turns), clipped into
[``thrust_min_fraction``, ``thrust_max_fraction``] of the maximum thrust.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Callable, Mapping

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params
from rfpid_common.state_estimate import StateEstimate, euler_to_quaternion, quaternion_to_euler
from rfpid_control.pid_axis import PidAxis
from rfpid_sim.quadrotor_params import MIN_THRUST_TO_WEIGHT, QuadrotorParams

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("position_kp", (3.0, 3.0, 3.0), "position PID kp per axis x, y, z (eq. 10, 13) [1/s]",
              lo=0.0, hi=100.0, length=3),
    ParamSpec("position_ki", (0.0, 0.0, 0.0), "position PID ki per axis [1/s^2]", lo=0.0, hi=100.0, length=3),
    ParamSpec("position_kd", (0.0, 0.0, 0.0), "position PID kd per axis [-]", lo=0.0, hi=100.0, length=3),
    ParamSpec("position_integral_limit_mps", 1.0, "bound on the position PID's integral term [m/s]", lo=0.0, hi=100.0),
    ParamSpec("max_speed_xy_mps", 5.0, "horizontal velocity setpoint bound [m/s]", lo=0.0, lo_open=True, hi=100.0),
    ParamSpec("max_speed_z_mps", 3.0, "vertical velocity setpoint bound [m/s]", lo=0.0, lo_open=True, hi=100.0),
    ParamSpec("velocity_kp", (8.0, 8.0, 8.0), "velocity PID kp per axis (eq. 12, 14) [1/s]",
              lo=0.0, hi=1000.0, length=3),
    ParamSpec("velocity_ki", (1.0, 1.0, 2.0), "velocity PID ki per axis [1/s^2]", lo=0.0, hi=1000.0, length=3),
    ParamSpec("velocity_kd", (0.05, 0.05, 0.05), "velocity PID kd per axis [-]", lo=0.0, hi=100.0, length=3),
    ParamSpec("velocity_integral_limit_mps2", 3.0, "bound on the velocity PID's integral term [m/s^2]",
              lo=0.0, hi=100.0),
    ParamSpec("max_accel_xy_mps2", 8.0, "horizontal acceleration command bound [m/s^2]",
              lo=0.0, lo_open=True, hi=100.0),
    ParamSpec("max_accel_z_mps2", 8.0, "vertical acceleration command bound [m/s^2]", lo=0.0, lo_open=True, hi=100.0),
    ParamSpec("max_tilt_rad", 0.6, "bound on the roll and pitch setpoints [rad]", lo=0.0, lo_open=True, hi=1.5),
    ParamSpec("thrust_min_fraction", 0.05, "lowest thrust command as a fraction of the maximum thrust", lo=0.0, hi=1.0),
    ParamSpec("thrust_max_fraction", 0.9, "highest thrust command as a fraction of the maximum thrust",
              lo=0.0, lo_open=True, hi=1.0),
    ParamSpec("velocity_feedforward", False, "add the reference velocity to the velocity setpoint (not in the paper)"),
    ParamSpec("acceleration_feedforward", False,
              "add the reference acceleration to the acceleration command (not in the paper)"),
    ParamSpec("yaw_mode", "hold", "hold: keep the initial heading; track: follow the reference yaw",
              choices=("hold", "track")),
    ParamSpec("law", "cascade", "control law: cascade (this module, paper eq. 10-14) or se3 (Lee et al. 2010, "
              "rfpid_control.se3_control; needs controller pid)", choices=("cascade", "se3")),
)


@dataclass(frozen=True)
class PositionLoopConfig:
    position_kp: tuple[float, float, float]
    position_ki: tuple[float, float, float]
    position_kd: tuple[float, float, float]
    position_integral_limit_mps: float
    max_speed_xy_mps: float
    max_speed_z_mps: float
    velocity_kp: tuple[float, float, float]
    velocity_ki: tuple[float, float, float]
    velocity_kd: tuple[float, float, float]
    velocity_integral_limit_mps2: float
    max_accel_xy_mps2: float
    max_accel_z_mps2: float
    max_tilt_rad: float
    thrust_min_fraction: float
    thrust_max_fraction: float
    velocity_feedforward: bool
    acceleration_feedforward: bool
    yaw_mode: str
    law: str

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "PositionLoopConfig":
        """From a ``ros__parameters`` mapping; the thrust bounds are checked against the airframe
        of the same mapping (the ``/**`` section: the controller's model of the vehicle)."""
        config = cls(**parse_params(SPECS, values, allow_unknown=True))
        config.check_thrust_bounds(QuadrotorParams.from_params(values))
        return config

    def check_thrust_bounds(self, airframe: QuadrotorParams) -> None:
        """Refuse thrust bounds between which the vehicle cannot hover: the lower one must lie
        below the weight m g (else the vehicle cannot descend), the upper one at least
        MIN_THRUST_TO_WEIGHT times above it (room to climb and turn), so min < max."""
        lo, hi = self.thrust_min_fraction, self.thrust_max_fraction
        if lo >= hi:
            raise ConfigError("thrust_min_fraction", f"must be below thrust_max_fraction (got {lo:g} >= {hi:g})")
        f_max, weight_n = airframe.max_thrust_n, airframe.mass_kg * airframe.gravity_mps2
        if lo * f_max >= weight_n:
            raise ConfigError("thrust_min_fraction",
                              f"{lo:g} of the maximum thrust {f_max:.2f} N is {lo * f_max:.2f} N, "
                              f"not below the weight of {weight_n:.2f} N: the vehicle could not "
                              f"descend (must be below {weight_n / f_max:.3f})")
        if hi * f_max < MIN_THRUST_TO_WEIGHT * weight_n:
            raise ConfigError("thrust_max_fraction",
                              f"{hi:g} of the maximum thrust {f_max:.2f} N is {hi * f_max:.2f} N, "
                              f"{hi * f_max / weight_n:.2f} times the weight of {weight_n:.2f} N: "
                              f"no room to climb and turn (thrust-to-weight must be at least "
                              f"{MIN_THRUST_TO_WEIGHT:g}: at least "
                              f"{MIN_THRUST_TO_WEIGHT * weight_n / f_max:.3f})")


@dataclass(frozen=True)
class AttitudeSetpoint:
    """Output of the position loop, input of the attitude loop: the desired attitude as a
    quaternion (w, x, y, z) of map ← base_link, and the collective thrust along body z [N]."""

    quaternion_wxyz: tuple[float, float, float, float]
    thrust_n: float

    @cached_property
    def euler_rad(self) -> tuple[float, float, float]:
        """Roll, pitch, yaw of the setpoint (computed once: the attitude loop reads it every tick)."""
        return quaternion_to_euler(*self.quaternion_wxyz)


# A gain schedule maps (axis, e, ė, ∫e, y_out) to a PID's (kp, ki, kd): fixed gains for
# PID, fuzzy for FPID, fuzzy + RBF for RFPID (rfpid_control.gain_schedule).
GainSchedule = Callable[[int, float, float, float, float], tuple[float, float, float]]


class PositionLoop:
    """Position and velocity loops at ``position_rate_hz``; see the module docstring."""

    def __init__(self, config: PositionLoopConfig, airframe: QuadrotorParams, dt_s: float):
        self.airframe = airframe
        self.dt_s = float(dt_s)
        self.position_pid = [PidAxis(0.0, 0.0, 0.0) for _ in range(3)]
        self.velocity_pid = [PidAxis(0.0, 0.0, 0.0) for _ in range(3)]
        self.apply_config(config)
        c = config
        self.gain_schedule: GainSchedule | None = None            # position PID gains (FPID/RFPID)
        self.velocity_gain_schedule: GainSchedule | None = None   # velocity PID gains, if scheduled
        self.gains_in_use = [(c.position_kp[i], c.position_ki[i], c.position_kd[i]) for i in range(3)]
        self._last_velocity: list[float] | None = None
        self._hold_yaw: float | None = None

    def apply_config(self, c: PositionLoopConfig) -> None:
        """Take the gains and limits of ``c`` (at start-up, or changed while flying; integrals kept)."""
        self.config = c
        for i in range(3):
            p, v = self.position_pid[i], self.velocity_pid[i]
            p.kp, p.ki, p.kd = c.position_kp[i], c.position_ki[i], c.position_kd[i]
            v.kp, v.ki, v.kd = c.velocity_kp[i], c.velocity_ki[i], c.velocity_kd[i]
            p.output_limit = c.max_speed_z_mps if i == 2 else c.max_speed_xy_mps
            v.output_limit = c.max_accel_z_mps2 if i == 2 else c.max_accel_xy_mps2
            p.integral_limit, v.integral_limit = c.position_integral_limit_mps, c.velocity_integral_limit_mps2

    def reset(self) -> None:
        for pid in self.position_pid + self.velocity_pid:
            pid.reset()
        self._last_velocity = None

    def update(self, est: StateEstimate, ref) -> AttitudeSetpoint:
        """One position-loop tick on odometry ``est``. ``ref`` is a ReferenceSample-like
        object (``position_m``, ``velocity_mps``, ``acceleration_mps2``, ``yaw_rad``).
        Integrators are frozen while the vehicle rests on the ground (no wind-up before
        take-off)."""
        c, dt = self.config, self.dt_s
        integrate = not est.on_ground
        p = list(est.position_m)
        v = list(est.velocity_world_mps)
        yaw_rad = est.euler_rad[2]
        p_ref, v_ref, a_ref = ref.position_m, ref.velocity_mps, ref.acceleration_mps2
        last_v = self._last_velocity or v
        a_sp = [0.0, 0.0, 0.0]
        v_sp = [0.0, 0.0, 0.0]
        for i in range(3):
            e = float(p_ref[i]) - p[i]
            e_rate = float(v_ref[i]) - v[i]
            pid = self.position_pid[i]
            if self.gain_schedule is not None:
                gains = self.gain_schedule(i, e, e_rate, pid.integral, p[i])
            else:
                gains = (pid.kp, pid.ki, pid.kd)
            self.gains_in_use[i] = gains
            v_sp[i] = pid.update(e, e_rate, dt, integrate, *gains)
            if c.velocity_feedforward:
                v_sp[i] += float(v_ref[i])
            e_v = v_sp[i] - v[i]
            e_v_rate = -(v[i] - last_v[i]) / dt
            vpid = self.velocity_pid[i]
            if self.velocity_gain_schedule is not None:
                a_sp[i] = vpid.update(e_v, e_v_rate, dt, integrate,
                                      *self.velocity_gain_schedule(i, e_v, e_v_rate, vpid.integral, v[i]))
            else:
                a_sp[i] = vpid.update(e_v, e_v_rate, dt, integrate)
            if c.acceleration_feedforward:
                a_sp[i] += float(a_ref[i])
        self._last_velocity = v
        return self._attitude_and_thrust(a_sp, yaw_rad, ref.yaw_rad)

    def _attitude_and_thrust(self, a_sp: list[float], yaw_rad: float, ref_yaw_rad: float) -> AttitudeSetpoint:
        c, af = self.config, self.airframe
        g = af.gravity_mps2
        if c.yaw_mode == "track":
            yaw_sp = float(ref_yaw_rad)
        else:
            if self._hold_yaw is None:
                self._hold_yaw = float(yaw_rad)
            yaw_sp = self._hold_yaw
        cy, sy = math.cos(yaw_sp), math.sin(yaw_sp)
        pitch = (a_sp[0] * cy + a_sp[1] * sy) / g
        roll = (a_sp[0] * sy - a_sp[1] * cy) / g
        tilt = math.hypot(roll, pitch)
        if tilt > c.max_tilt_rad:
            roll, pitch = roll * c.max_tilt_rad / tilt, pitch * c.max_tilt_rad / tilt
        thrust = af.mass_kg * (g + a_sp[2]) / (math.cos(roll) * math.cos(pitch))
        f_max = af.max_thrust_n
        thrust = min(max(thrust, c.thrust_min_fraction * f_max), c.thrust_max_fraction * f_max)
        return AttitudeSetpoint(euler_to_quaternion(roll, pitch, yaw_sp), thrust)
