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

The law is written once, as kernels over rows (numba; one row per vehicle, rows independent):
:func:`velocity_setpoint_rows` (position PID, velocity feed-forward, the velocity error and its
rate), :func:`acceleration_setpoint_rows` (velocity PID, acceleration feed-forward, held yaw,
tilt and thrust) and :func:`position_loop_rows` (both, in one call, when the velocity gains are
not scheduled); the PID channel is :func:`rfpid_control.pid_axis.pid_channel_update`. The
scheduled gains (FPID/RFPID) are computed between them. :class:`BatchPositionLoop` runs N
vehicles; :class:`PositionLoop` is its one-vehicle user (the nodes, the headless loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numba import njit

from rfpid_common.float_semantics import py_hypot, py_max, py_min
from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_params
from rfpid_common.quadrotor_params import MIN_THRUST_TO_WEIGHT, QuadrotorParams
from rfpid_common.state_estimate import (
    BatchStateEstimate,
    StateEstimate,
    euler_to_quaternion_array,
    quaternion_to_euler,
    quaternion_to_euler_array,
)
from rfpid_control.pid_axis import BatchPid, pid_channel_update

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
    ParamSpec("law", "cascade", "control law: an installed controller plug-in (`rfpid controllers`): cascade "
              "(this module, paper eq. 10-14), se3 (Lee et al. 2010; needs controller pid), or another's"),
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


@dataclass
class BatchReference:
    """N reference samples (ENU ``map``, SI units), one per row
    (:class:`rfpid_trajectory.reference.ReferenceSample`)."""

    position_m: np.ndarray          # (N, 3)
    velocity_mps: np.ndarray        # (N, 3)
    acceleration_mps2: np.ndarray   # (N, 3)
    yaw_rad: np.ndarray             # (N,)

    def take(self, index: np.ndarray) -> "BatchReference":
        return BatchReference(self.position_m[index], self.velocity_mps[index], self.acceleration_mps2[index],
                              self.yaw_rad[index])


@dataclass
class BatchAttitudeSetpoint:
    """N attitude setpoints (:class:`AttitudeSetpoint`): quaternion (w, x, y, z) of map ← base_link,
    collective thrust [N], and the Euler angles of the quaternion."""

    quaternion_wxyz: np.ndarray   # (N, 4)
    thrust_n: np.ndarray          # (N,)
    euler_rad: np.ndarray         # (N, 3), quaternion_to_euler of the quaternion (what the attitude loop reads)

    def take(self, index: np.ndarray) -> "BatchAttitudeSetpoint":
        return BatchAttitudeSetpoint(self.quaternion_wxyz[index], self.thrust_n[index], self.euler_rad[index])


# A gain schedule maps (axis, e, ė, ∫e, y_out) to a PID's (kp, ki, kd): fixed gains for
# PID, fuzzy for FPID, fuzzy + RBF for RFPID (rfpid_control.gain_schedule). A batch gain
# schedule maps (N, 3) arrays (e, ė, ∫e, y_out) to three (N, 3) arrays (kp, ki, kd).
GainSchedule = Callable[[int, float, float, float, float], tuple[float, float, float]]

# ----------------------------------------------------------------------------- the kernels
# Columns of the per-row parameters (``params``, (N, LAW_COLUMNS)) of the position laws; flags are 0.0 / 1.0.
MAX_TILT, THRUST_MIN_FRACTION, THRUST_MAX_FRACTION, MASS, GRAVITY, MAX_THRUST, VELOCITY_FF, ACCELERATION_FF, \
    TRACK_YAW, MAX_ACCEL_XY, MAX_ACCEL_Z = range(11)
LAW_COLUMNS = 11


def law_parameters(config: PositionLoopConfig, airframe: QuadrotorParams) -> list[float]:
    """One row of ``params``: the limits, flags and airframe figures the position laws read."""
    row = [0.0] * LAW_COLUMNS
    row[MAX_TILT], row[THRUST_MIN_FRACTION] = config.max_tilt_rad, config.thrust_min_fraction
    row[THRUST_MAX_FRACTION] = config.thrust_max_fraction
    row[MASS], row[GRAVITY], row[MAX_THRUST] = airframe.mass_kg, airframe.gravity_mps2, airframe.max_thrust_n
    row[VELOCITY_FF] = float(config.velocity_feedforward)
    row[ACCELERATION_FF] = float(config.acceleration_feedforward)
    row[TRACK_YAW] = float(config.yaw_mode == "track")
    row[MAX_ACCEL_XY], row[MAX_ACCEL_Z] = config.max_accel_xy_mps2, config.max_accel_z_mps2
    return [float(x) for x in row]


@njit(cache=True)
def yaw_setpoint_row(params, yaw_rad, ref_yaw_rad, held) -> float:
    """The yaw setpoint of one row: the reference's (``yaw_mode`` track) or the heading at the first
    update in hold mode, kept in ``held`` (2,) = (1.0 once held, the held heading)."""
    if params[TRACK_YAW] != 0.0:
        return ref_yaw_rad
    if held[0] == 0.0:
        held[0] = 1.0
        held[1] = yaw_rad
    return held[1]


@njit(cache=True)
def position_errors_rows(p, v, p_ref, v_ref, e, e_rate) -> None:
    """Kernel over rows: e = p_ref − p, ė = v_ref − v, (N, 3) each (what the position gain schedule reads)."""
    for i in range(p.shape[0]):
        for j in range(3):
            e[i, j] = p_ref[i, j] - p[i, j]
            e_rate[i, j] = v_ref[i, j] - v[i, j]


@njit(cache=True)
def _velocity_setpoint_row(i, p, v, last_v, p_ref, v_ref, on_ground, dt_s, kp, ki, kd, limit, integral_limit,
                           integral, params, e_v, e_v_rate) -> None:
    integrate = not on_ground[i]
    for j in range(3):
        e = p_ref[i, j] - p[i, j]
        e_rate = v_ref[i, j] - v[i, j]
        v_sp, integral[i, j] = pid_channel_update(e, e_rate, dt_s, integrate, kp[i, j], ki[i, j], kd[i, j],
                                                  limit[i, j], integral_limit[i, j], integral[i, j])
        if params[i, VELOCITY_FF] != 0.0:
            v_sp += v_ref[i, j]
        e_v[i, j] = v_sp - v[i, j]
        e_v_rate[i, j] = -(v[i, j] - last_v[i, j]) / dt_s


@njit(cache=True)
def _acceleration_setpoint_row(i, e_v, e_v_rate, a_ref, euler, ref_yaw, on_ground, dt_s, kp, ki, kd, limit,
                               integral_limit, integral, params, held, roll_out, pitch_out, yaw_out,
                               thrust_out) -> None:
    integrate = not on_ground[i]
    a0 = a1 = a2 = 0.0
    for j in range(3):
        a, integral[i, j] = pid_channel_update(e_v[i, j], e_v_rate[i, j], dt_s, integrate, kp[i, j], ki[i, j],
                                               kd[i, j], limit[i, j], integral_limit[i, j], integral[i, j])
        if params[i, ACCELERATION_FF] != 0.0:
            a += a_ref[i, j]
        if j == 0:
            a0 = a
        elif j == 1:
            a1 = a
        else:
            a2 = a
    g = params[i, GRAVITY]
    yaw_sp = yaw_setpoint_row(params[i], euler[i, 2], ref_yaw[i], held[i])
    cy, sy = math.cos(yaw_sp), math.sin(yaw_sp)
    pitch = (a0 * cy + a1 * sy) / g                                   # eq. (12), ENU
    roll = (a0 * sy - a1 * cy) / g
    tilt = py_hypot(roll, pitch)
    max_tilt = params[i, MAX_TILT]
    if tilt > max_tilt:
        roll, pitch = roll * max_tilt / tilt, pitch * max_tilt / tilt
    thrust = params[i, MASS] * (g + a2) / (math.cos(roll) * math.cos(pitch))    # eq. (14), tilt-compensated
    f_max = params[i, MAX_THRUST]
    thrust = py_min(py_max(thrust, params[i, THRUST_MIN_FRACTION] * f_max), params[i, THRUST_MAX_FRACTION] * f_max)
    roll_out[i], pitch_out[i], yaw_out[i], thrust_out[i] = roll, pitch, yaw_sp, thrust


@njit(cache=True)
def velocity_setpoint_rows(p, v, last_v, p_ref, v_ref, on_ground, dt_s, kp, ki, kd, limit, integral_limit,
                           integral, params, e_v, e_v_rate) -> None:
    """Kernel over rows, eq. (10), (13) and the first half of (12), (14): the position PID (gains kp, ki,
    kd (N, 3), limits, ∫e updated in place; frozen where ``on_ground``) gives v_sp (+ v_ref with
    velocity feed-forward); writes the velocity error e_v = v_sp − v and its rate −(v − v_last)/dt."""
    for i in range(p.shape[0]):
        _velocity_setpoint_row(i, p, v, last_v, p_ref, v_ref, on_ground, dt_s, kp, ki, kd, limit, integral_limit,
                               integral, params, e_v, e_v_rate)


@njit(cache=True)
def acceleration_setpoint_rows(e_v, e_v_rate, a_ref, euler, ref_yaw, on_ground, dt_s, kp, ki, kd, limit,
                               integral_limit, integral, params, held, roll_out, pitch_out, yaw_out,
                               thrust_out) -> None:
    """Kernel over rows, eq. (12), (14): the velocity PID gives a_sp (+ a_ref with acceleration
    feed-forward); the yaw setpoint (held or tracked), roll and pitch from a_sp in the heading of
    the yaw setpoint with the tilt clipped to ``MAX_TILT``, the tilt-compensated thrust clipped into
    its fractions of the maximum thrust; writes roll, pitch, yaw setpoints [rad] and thrust [N]."""
    for i in range(e_v.shape[0]):
        _acceleration_setpoint_row(i, e_v, e_v_rate, a_ref, euler, ref_yaw, on_ground, dt_s, kp, ki, kd, limit,
                                   integral_limit, integral, params, held, roll_out, pitch_out, yaw_out, thrust_out)


@njit(cache=True)
def position_loop_rows(p, v, last_v, p_ref, v_ref, a_ref, euler, ref_yaw, on_ground, dt_s, kp, ki, kd, limit,
                       integral_limit, integral, vkp, vki, vkd, vlimit, vintegral_limit, vintegral, params, held,
                       e_v, e_v_rate, roll_out, pitch_out, yaw_out, thrust_out) -> None:
    """Kernel over rows: :func:`velocity_setpoint_rows` then :func:`acceleration_setpoint_rows` per row
    (the whole of eq. 10-14 when the velocity gains are given before the tick)."""
    for i in range(p.shape[0]):
        _velocity_setpoint_row(i, p, v, last_v, p_ref, v_ref, on_ground, dt_s, kp, ki, kd, limit, integral_limit,
                               integral, params, e_v, e_v_rate)
        _acceleration_setpoint_row(i, e_v, e_v_rate, a_ref, euler, ref_yaw, on_ground, dt_s, vkp, vki, vkd, vlimit,
                                   vintegral_limit, vintegral, params, held, roll_out, pitch_out, yaw_out,
                                   thrust_out)


# ----------------------------------------------------------------------------- N vehicles
def _rows(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


class BatchPositionLoop:
    """The cascade's outer loop (eq. 10–14) for N vehicles, one configuration and airframe per row
    (gains, limits, feed-forward flags, yaw mode may differ); its arithmetic is the kernels'. The
    scheduled gains come from a :class:`rfpid_control.gain_schedule.BatchGainSchedule` (FPID,
    RFPID) or are the configured ones (PID)."""

    def __init__(self, configs: Sequence[PositionLoopConfig], airframes: Sequence[QuadrotorParams], dt_s: float,
                 gain_schedule=None, velocity_gain_schedule=None):
        n = len(configs)
        self.dt_s = float(dt_s)
        zeros = np.zeros((n, 3))
        self.position_pid = BatchPid(zeros, zeros, zeros, zeros, zeros)
        self.velocity_pid = BatchPid(zeros, zeros, zeros, zeros, zeros)
        self.params = np.zeros((n, LAW_COLUMNS))
        self.held_yaw = np.zeros((n, 2))          # (1.0 once held, the held heading) per row
        for i, (config, airframe) in enumerate(zip(configs, airframes)):
            self.configure(i, config, airframe)
        self.gain_schedule = gain_schedule
        self.velocity_gain_schedule = velocity_gain_schedule
        self.gains_in_use = (self.position_pid.kp, self.position_pid.ki, self.position_pid.kd)
        self._last_velocity: np.ndarray | None = None
        self._scratch = np.empty((4, n))

    def configure(self, i: int, c: PositionLoopConfig, airframe: QuadrotorParams) -> None:
        """Row ``i`` takes the gains and limits of ``c`` and the airframe (integrals kept)."""
        for pid, kp, ki, kd, top, integral_limit in (
                (self.position_pid, c.position_kp, c.position_ki, c.position_kd,
                 (c.max_speed_xy_mps, c.max_speed_xy_mps, c.max_speed_z_mps), c.position_integral_limit_mps),
                (self.velocity_pid, c.velocity_kp, c.velocity_ki, c.velocity_kd,
                 (c.max_accel_xy_mps2, c.max_accel_xy_mps2, c.max_accel_z_mps2), c.velocity_integral_limit_mps2)):
            pid.kp[i], pid.ki[i], pid.kd[i], pid.output_limit[i] = kp, ki, kd, top
            pid.integral_limit[i] = integral_limit
        self.params[i] = law_parameters(c, airframe)

    def take(self, index: np.ndarray) -> None:
        """Keep only the vehicles ``index``."""
        self.position_pid.take(index)
        self.velocity_pid.take(index)
        self.params, self.held_yaw = self.params[index], self.held_yaw[index]
        self.gains_in_use = tuple(g[index] for g in self.gains_in_use)
        if self._last_velocity is not None:
            self._last_velocity = self._last_velocity[index]
        self._scratch = np.empty((4, len(self.params)))
        for schedule in (self.gain_schedule, self.velocity_gain_schedule):
            if schedule is not None:
                schedule.take(index)

    def reset(self) -> None:
        """Integrals and the previous velocity cleared (the held heading is kept)."""
        for pid in (self.position_pid, self.velocity_pid):
            pid.integral = np.zeros(pid.integral.shape)
        self._last_velocity = None

    def update(self, est: BatchStateEstimate, ref: BatchReference) -> BatchAttitudeSetpoint:
        """One position-loop tick (eq. 10–14 per row); integrators frozen on the ground."""
        roll, pitch, yaw, thrust = self.step(est.position_m, est.velocity_world_mps, est.euler_rad, est.on_ground,
                                             ref.position_m, ref.velocity_mps, ref.acceleration_mps2, ref.yaw_rad,
                                             self.gain_schedule, self.velocity_gain_schedule)
        q = euler_to_quaternion_array(roll, pitch, yaw)
        return BatchAttitudeSetpoint(q, thrust.copy(), quaternion_to_euler_array(q))

    def step(self, p, v, euler, on_ground, p_ref, v_ref, a_ref, ref_yaw, schedule=None, velocity_schedule=None):
        """The tick on arrays (N, 3) (``euler`` (N, 3) of the vehicle, ``on_ground`` and ``ref_yaw`` (N,)),
        with batch gain schedules (or None: the configured gains); returns roll, pitch, yaw setpoints
        [rad] and thrust [N], (N,) each (views of scratch arrays, valid until the next step)."""
        p, v, euler, p_ref, v_ref, a_ref, ref_yaw = (_rows(x) for x in (p, v, euler, p_ref, v_ref, a_ref, ref_yaw))
        on_ground = np.ascontiguousarray(on_ground, dtype=np.bool_)
        last_v = v if self._last_velocity is None else self._last_velocity
        pp, vp, dt = self.position_pid, self.velocity_pid, self.dt_s
        roll, pitch, yaw, thrust = self._scratch[0], self._scratch[1], self._scratch[2], self._scratch[3]
        e_v, e_v_rate = np.empty_like(v), np.empty_like(v)
        gains = (pp.kp, pp.ki, pp.kd)
        if schedule is not None:
            e, e_rate = np.empty_like(p), np.empty_like(p)
            position_errors_rows(p, v, p_ref, v_ref, e, e_rate)
            gains = tuple(_rows(g) for g in schedule(e, e_rate, pp.integral, p))
        self.gains_in_use = gains
        if velocity_schedule is None:
            position_loop_rows(p, v, last_v, p_ref, v_ref, a_ref, euler, ref_yaw, on_ground, dt, *gains,
                               pp.output_limit, pp.integral_limit, pp.integral, vp.kp, vp.ki, vp.kd,
                               vp.output_limit, vp.integral_limit, vp.integral, self.params, self.held_yaw,
                               e_v, e_v_rate, roll, pitch, yaw, thrust)
        else:
            velocity_setpoint_rows(p, v, last_v, p_ref, v_ref, on_ground, dt, *gains, pp.output_limit,
                                   pp.integral_limit, pp.integral, self.params, e_v, e_v_rate)
            vgains = tuple(_rows(g) for g in velocity_schedule(e_v, e_v_rate, vp.integral, v))
            acceleration_setpoint_rows(e_v, e_v_rate, a_ref, euler, ref_yaw, on_ground, dt, *vgains,
                                       vp.output_limit, vp.integral_limit, vp.integral, self.params, self.held_yaw,
                                       roll, pitch, yaw, thrust)
        self._last_velocity = v.copy()
        return roll, pitch, yaw, thrust


# ----------------------------------------------------------------------------- one vehicle
class PidChannelView:
    """One channel (row, axis) of a :class:`rfpid_control.pid_axis.BatchPid`, read and written as a
    PidAxis is (``kp``, ``ki``, ``kd``, ``output_limit``, ``integral_limit``, ``integral``, ``reset``)."""

    __slots__ = ("pid", "index")

    def __init__(self, pid: BatchPid, index: tuple[int, int]):
        self.pid, self.index = pid, index

    def reset(self) -> None:
        self.integral = 0.0


def _channel_property(name: str) -> property:
    def get(self) -> float:
        return float(getattr(self.pid, name)[self.index])

    def set(self, value: float) -> None:
        getattr(self.pid, name)[self.index] = value

    return property(get, set)


for _name in ("kp", "ki", "kd", "output_limit", "integral_limit", "integral"):
    setattr(PidChannelView, _name, _channel_property(_name))


class _AxisSchedules:
    """A per-axis GainSchedule (``schedule(axis, e, ė, ∫e, y_out)``) called as a batch one on one row."""

    def __init__(self, schedule: GainSchedule):
        self.schedule = schedule

    def __call__(self, e, e_rate, integral, y_out):
        g = [self.schedule(i, float(e[0, i]), float(e_rate[0, i]), float(integral[0, i]), float(y_out[0, i]))
             for i in range(3)]
        return (np.array([[g[0][0], g[1][0], g[2][0]]], dtype=float), np.array([[g[0][1], g[1][1], g[2][1]]],
                                                                                 dtype=float),
                np.array([[g[0][2], g[1][2], g[2][2]]], dtype=float))


class PositionLoop:
    """Position and velocity loops at ``position_rate_hz`` for one vehicle (a one-row
    :class:`BatchPositionLoop`); see the module docstring."""

    def __init__(self, config: PositionLoopConfig, airframe: QuadrotorParams, dt_s: float):
        self.airframe = airframe
        self.dt_s = float(dt_s)
        self.rows = BatchPositionLoop([config], [airframe], dt_s)
        self.config = config
        self.position_pid = [PidChannelView(self.rows.position_pid, (0, i)) for i in range(3)]
        self.velocity_pid = [PidChannelView(self.rows.velocity_pid, (0, i)) for i in range(3)]
        self.gain_schedule: GainSchedule | None = None            # position PID gains (FPID/RFPID)
        self.velocity_gain_schedule: GainSchedule | None = None   # velocity PID gains, if scheduled
        self._inputs = np.zeros((6, 1, 3))     # p, v, euler, p_ref, v_ref, a_ref
        self._ref_yaw = np.zeros(1)
        self._on_ground = np.zeros(1, dtype=np.bool_)

    @property
    def gains_in_use(self) -> list[tuple[float, float, float]]:
        """The (kp, ki, kd) of the position PID at the last tick, per axis."""
        kp, ki, kd = (g[0].tolist() for g in self.rows.gains_in_use)
        return [(kp[i], ki[i], kd[i]) for i in range(3)]

    def apply_config(self, c: PositionLoopConfig) -> None:
        """Take the gains and limits of ``c`` (at start-up, or changed while flying; integrals kept)."""
        self.config = c
        self.rows.configure(0, c, self.airframe)

    def apply_params(self, context) -> None:
        """The controller-plug-in form of :meth:`apply_config` (rfpid_control.controller_plugins)."""
        self.apply_config(context.config)

    def reset(self) -> None:
        self.rows.reset()

    def update(self, est: StateEstimate, ref) -> AttitudeSetpoint:
        """One position-loop tick on odometry ``est``. ``ref`` is a ReferenceSample-like
        object (``position_m``, ``velocity_mps``, ``acceleration_mps2``, ``yaw_rad``).
        Integrators are frozen while the vehicle rests on the ground (no wind-up before
        take-off)."""
        x = self._inputs
        x[0, 0], x[1, 0], x[2, 0] = est.position_m, est.velocity_world_mps, est.euler_rad
        x[3, 0], x[4, 0], x[5, 0] = ref.position_m, ref.velocity_mps, ref.acceleration_mps2
        self._ref_yaw[0] = ref.yaw_rad
        self._on_ground[0] = est.on_ground
        schedule = None if self.gain_schedule is None else _AxisSchedules(self.gain_schedule)
        velocity_schedule = (None if self.velocity_gain_schedule is None
                             else _AxisSchedules(self.velocity_gain_schedule))
        roll, pitch, yaw, thrust = self.rows.step(x[0], x[1], x[2], self._on_ground, x[3], x[4], x[5],
                                                  self._ref_yaw, schedule, velocity_schedule)
        q = euler_to_quaternion_array(roll, pitch, yaw)[0]
        return AttitudeSetpoint((float(q[0]), float(q[1]), float(q[2]), float(q[3])), float(thrust[0]))
