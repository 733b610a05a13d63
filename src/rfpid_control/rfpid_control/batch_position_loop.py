"""The outer loop for N vehicles at once: :mod:`rfpid_control.position_loop` (cascade, eq. 10–14)
and :mod:`rfpid_control.se3_control`'s position law (Lee et al. 2010, eq. 12–15) over arrays.

Each class takes one configuration per vehicle (gains, limits, feed-forward flags, yaw mode and
airframe may differ from row to row) and computes what the scalar law computes for each row, with
its arithmetic in its order (the batch engine's flights equal the scalar engine's). The cascade's
scheduled gains come from a :class:`rfpid_control.batch_gain_schedule.BatchGainSchedule` (FPID,
RFPID) or are the configured ones (PID).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from rfpid_common.batch_state_estimate import BatchStateEstimate, euler_to_quaternion_array, quaternion_to_euler_array
from rfpid_control.batch_pid import BatchPid
from rfpid_control.position_loop import PositionLoopConfig
from rfpid_control.se3_control import MIN_VERTICAL_FRACTION, Se3PositionGains
from rfpid_sim.quadrotor_params import QuadrotorParams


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
    """N attitude setpoints (:class:`rfpid_control.position_loop.AttitudeSetpoint`): quaternion
    (w, x, y, z) of map ← base_link, collective thrust [N], and the Euler angles of the quaternion."""

    quaternion_wxyz: np.ndarray   # (N, 4)
    thrust_n: np.ndarray          # (N,)
    euler_rad: np.ndarray         # (N, 3), quaternion_to_euler of the quaternion (what the attitude loop reads)

    def take(self, index: np.ndarray) -> "BatchAttitudeSetpoint":
        return BatchAttitudeSetpoint(self.quaternion_wxyz[index], self.thrust_n[index], self.euler_rad[index])


def _column(values) -> np.ndarray:
    return np.array(values, dtype=float)


class _Airframes:
    """The controllers' model of each vehicle (the nominal airframe), as columns."""

    def __init__(self, airframes: Sequence[QuadrotorParams]):
        self.mass_kg = _column([a.mass_kg for a in airframes])
        self.gravity_mps2 = _column([a.gravity_mps2 for a in airframes])
        self.max_thrust_n = _column([a.max_thrust_n for a in airframes])

    def take(self, index: np.ndarray) -> None:
        for name in ("mass_kg", "gravity_mps2", "max_thrust_n"):
            setattr(self, name, getattr(self, name)[index])


class _HeldYaw:
    """The yaw setpoint: the reference's (``yaw_mode`` track) or the heading at the first update (hold)."""

    def __init__(self, configs: Sequence[PositionLoopConfig]):
        self.track = np.array([c.yaw_mode == "track" for c in configs])
        self.hold_yaw: np.ndarray | None = None

    def take(self, index: np.ndarray) -> None:
        self.track = self.track[index]
        if self.hold_yaw is not None:
            self.hold_yaw = self.hold_yaw[index]

    def __call__(self, yaw_rad: np.ndarray, ref_yaw_rad: np.ndarray) -> np.ndarray:
        if self.hold_yaw is None:
            self.hold_yaw = yaw_rad.copy()
        return np.where(self.track, ref_yaw_rad, self.hold_yaw)


def _scheduled_update(pid: BatchPid, schedule, e, e_rate, y_out, dt: float, integrate) -> np.ndarray:
    """``pid.update`` with the gains of ``schedule(e, ė, ∫e, y_out)`` (FPID/RFPID), or its own (None)."""
    gains = () if schedule is None else schedule(e, e_rate, pid.integral, y_out)
    return pid.update(e, e_rate, dt, integrate, *gains)


class BatchPositionLoop:
    """:class:`rfpid_control.position_loop.PositionLoop` for N vehicles (eq. 10–14)."""

    def __init__(self, configs: Sequence[PositionLoopConfig], airframes: Sequence[QuadrotorParams], dt_s: float,
                 gain_schedule=None, velocity_gain_schedule=None):
        self.dt_s = float(dt_s)
        self.airframe = _Airframes(airframes)

        def xyz(xy, z):
            return [[xy, xy, z]]

        def rows(f):
            return _column([f(c) for c in configs])

        limit_p = np.concatenate([xyz(c.max_speed_xy_mps, c.max_speed_z_mps) for c in configs]).astype(float)
        limit_v = np.concatenate([xyz(c.max_accel_xy_mps2, c.max_accel_z_mps2) for c in configs]).astype(float)
        self.position_pid = BatchPid(rows(lambda c: c.position_kp), rows(lambda c: c.position_ki),
                                     rows(lambda c: c.position_kd), limit_p,
                                     np.repeat(rows(lambda c: c.position_integral_limit_mps)[:, None], 3, axis=1))
        self.velocity_pid = BatchPid(rows(lambda c: c.velocity_kp), rows(lambda c: c.velocity_ki),
                                     rows(lambda c: c.velocity_kd), limit_v,
                                     np.repeat(rows(lambda c: c.velocity_integral_limit_mps2)[:, None], 3, axis=1))
        self.velocity_feedforward = np.array([[c.velocity_feedforward] for c in configs])
        self.acceleration_feedforward = np.array([[c.acceleration_feedforward] for c in configs])
        self.max_tilt_rad = rows(lambda c: c.max_tilt_rad)
        self.thrust_min_fraction = rows(lambda c: c.thrust_min_fraction)
        self.thrust_max_fraction = rows(lambda c: c.thrust_max_fraction)
        self.yaw = _HeldYaw(configs)
        self.gain_schedule = gain_schedule
        self.velocity_gain_schedule = velocity_gain_schedule
        self._last_velocity: np.ndarray | None = None

    def take(self, index: np.ndarray) -> None:
        """Keep only the vehicles ``index``."""
        for part in (self.position_pid, self.velocity_pid, self.airframe, self.yaw):
            part.take(index)
        for name in ("velocity_feedforward", "acceleration_feedforward", "max_tilt_rad", "thrust_min_fraction",
                     "thrust_max_fraction"):
            setattr(self, name, getattr(self, name)[index])
        if self._last_velocity is not None:
            self._last_velocity = self._last_velocity[index]
        for schedule in (self.gain_schedule, self.velocity_gain_schedule):
            if schedule is not None:
                schedule.take(index)

    def update(self, est: BatchStateEstimate, ref: BatchReference) -> BatchAttitudeSetpoint:
        """One position-loop tick (PositionLoop.update per row); integrators frozen on the ground."""
        dt = self.dt_s
        integrate = ~est.on_ground[:, None]
        p = est.position_m
        v = est.velocity_world_mps
        last_v = v if self._last_velocity is None else self._last_velocity
        e = ref.position_m - p
        e_rate = ref.velocity_mps - v
        v_sp = _scheduled_update(self.position_pid, self.gain_schedule, e, e_rate, p, dt, integrate)
        v_sp = np.where(self.velocity_feedforward, v_sp + ref.velocity_mps, v_sp)
        e_v = v_sp - v
        e_v_rate = -(v - last_v) / dt
        a_sp = _scheduled_update(self.velocity_pid, self.velocity_gain_schedule, e_v, e_v_rate, v, dt, integrate)
        a_sp = np.where(self.acceleration_feedforward, a_sp + ref.acceleration_mps2, a_sp)
        self._last_velocity = v
        return self._attitude_and_thrust(a_sp, est.euler_rad[:, 2], ref.yaw_rad)

    def _attitude_and_thrust(self, a_sp: np.ndarray, yaw_rad: np.ndarray,
                             ref_yaw_rad: np.ndarray) -> BatchAttitudeSetpoint:
        af = self.airframe
        g = af.gravity_mps2
        yaw_sp = self.yaw(yaw_rad, ref_yaw_rad)
        cy, sy = np.cos(yaw_sp), np.sin(yaw_sp)
        pitch = (a_sp[:, 0] * cy + a_sp[:, 1] * sy) / g
        roll = (a_sp[:, 0] * sy - a_sp[:, 1] * cy) / g
        tilt = np.hypot(roll, pitch)
        over = tilt > self.max_tilt_rad
        with np.errstate(divide="ignore", invalid="ignore"):
            roll = np.where(over, roll * self.max_tilt_rad / tilt, roll)
            pitch = np.where(over, pitch * self.max_tilt_rad / tilt, pitch)
        thrust = af.mass_kg * (g + a_sp[:, 2]) / (np.cos(roll) * np.cos(pitch))
        f_max = af.max_thrust_n
        thrust = np.minimum(np.maximum(thrust, self.thrust_min_fraction * f_max), self.thrust_max_fraction * f_max)
        q = euler_to_quaternion_array(roll, pitch, yaw_sp)
        return BatchAttitudeSetpoint(q, thrust, quaternion_to_euler_array(q))


def _unit(u: np.ndarray) -> np.ndarray:
    n = np.sqrt(u[:, 0] * u[:, 0] + u[:, 1] * u[:, 1] + u[:, 2] * u[:, 2])
    return u / n[:, None]


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.empty_like(u)
    out[:, 0] = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    out[:, 1] = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    out[:, 2] = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    return out


def matrix_to_quaternion_array(r: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions, w ≥ 0, of rotation matrices (N, 3, 3) by Shepperd's method
    (:func:`rfpid_control.se3_control.matrix_to_quaternion`: the same branch per row)."""
    r00, r01, r02 = r[:, 0, 0], r[:, 0, 1], r[:, 0, 2]
    r10, r11, r12 = r[:, 1, 0], r[:, 1, 1], r[:, 1, 2]
    r20, r21, r22 = r[:, 2, 0], r[:, 2, 1], r[:, 2, 2]
    tr = r00 + r11 + r22
    q = np.empty((len(r), 4))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = 2.0 * np.sqrt(1.0 + tr)
        branch_w = np.stack((0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s), axis=1)
        s = 2.0 * np.sqrt(np.maximum(1.0 + r00 - r11 - r22, 0.0))
        branch_x = np.stack(((r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s), axis=1)
        s = 2.0 * np.sqrt(np.maximum(1.0 + r11 - r00 - r22, 0.0))
        branch_y = np.stack(((r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s), axis=1)
        s = 2.0 * np.sqrt(np.maximum(1.0 + r22 - r00 - r11, 0.0))
        branch_z = np.stack(((r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s), axis=1)
    use_w = tr > 0.0
    use_x = ~use_w & (r00 >= r11) & (r00 >= r22)
    use_y = ~use_w & ~use_x & (r11 >= r22)
    q = np.where(use_w[:, None], branch_w,
                 np.where(use_x[:, None], branch_x, np.where(use_y[:, None], branch_y, branch_z)))
    # sum(c * c for c in q) adds from 0: 0 + a² + b² + c² + d², left to right.
    n = np.sqrt(0 + q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2] + q[:, 3] * q[:, 3])
    sign = np.where(q[:, 0] < 0.0, -1.0, 1.0)
    return sign[:, None] * q / n[:, None]


class BatchSe3PositionLaw:
    """:class:`rfpid_control.se3_control.Se3PositionLaw` for N vehicles (Lee et al. 2010 eq. 12–15)."""

    def __init__(self, configs: Sequence[PositionLoopConfig], gains: Sequence[Se3PositionGains],
                 airframes: Sequence[QuadrotorParams], dt_s: float):
        self.dt_s = float(dt_s)
        self.airframe = _Airframes(airframes)

        def rows(f):
            return _column([f(c) for c in configs])

        self.kx = _column([k.kx_per_s2 for k in gains])
        self.kv = _column([k.kv_per_s for k in gains])
        self.max_accel_xy_mps2 = rows(lambda c: c.max_accel_xy_mps2)
        self.max_accel_z_mps2 = rows(lambda c: c.max_accel_z_mps2)
        self.tan_max_tilt = np.tan(rows(lambda c: c.max_tilt_rad))
        self.thrust_min_fraction = rows(lambda c: c.thrust_min_fraction)
        self.thrust_max_fraction = rows(lambda c: c.thrust_max_fraction)
        self.yaw = _HeldYaw(configs)

    def take(self, index: np.ndarray) -> None:
        self.airframe.take(index)
        self.yaw.take(index)
        for name in ("kx", "kv", "max_accel_xy_mps2", "max_accel_z_mps2", "tan_max_tilt", "thrust_min_fraction",
                     "thrust_max_fraction"):
            setattr(self, name, getattr(self, name)[index])

    def commanded_acceleration(self, est: BatchStateEstimate, ref: BatchReference) -> np.ndarray:
        """a = k_x ⊙ e_x + k_v ⊙ e_v + a_ref, bounded as Se3PositionLaw bounds it [m/s²], (N, 3)."""
        g = self.airframe.gravity_mps2
        a = self.kx * (ref.position_m - est.position_m) + self.kv * (ref.velocity_mps - est.velocity_world_mps) \
            + ref.acceleration_mps2
        az = np.minimum(np.maximum(a[:, 2], -self.max_accel_z_mps2), self.max_accel_z_mps2)
        az = np.maximum(az, (MIN_VERTICAL_FRACTION - 1.0) * g)
        h = np.hypot(a[:, 0], a[:, 1])
        h_max = np.minimum(self.max_accel_xy_mps2, (g + az) * self.tan_max_tilt)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(h > h_max, h_max / h, 1.0)
        return np.stack((a[:, 0] * scale, a[:, 1] * scale, az), axis=1)

    def update(self, est: BatchStateEstimate, ref: BatchReference) -> BatchAttitudeSetpoint:
        """One position tick (Se3PositionLaw.update per row)."""
        af = self.airframe
        m, g = af.mass_kg, af.gravity_mps2
        a = self.commanded_acceleration(est, ref)
        f_d = np.stack((m * a[:, 0], m * a[:, 1], m * (g + a[:, 2])), axis=1)
        q = est.quaternion_wxyz
        w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        n2 = w * w + x * x + y * y + z * z
        with np.errstate(divide="ignore"):
            s = np.where(n2 > 0.0, 2.0 / n2, 0.0)
        b3 = (s * (x * z + w * y), s * (y * z - w * x), 1.0 - s * (x * x + y * y))
        thrust = f_d[:, 0] * b3[0] + f_d[:, 1] * b3[1] + f_d[:, 2] * b3[2]    # eq. (15)
        f_max = af.max_thrust_n
        thrust = np.minimum(np.maximum(thrust, self.thrust_min_fraction * f_max), self.thrust_max_fraction * f_max)
        yaw_sp = self.yaw(est.euler_rad[:, 2], ref.yaw_rad)
        b3d = _unit(f_d)
        heading = np.stack((np.cos(yaw_sp), np.sin(yaw_sp), np.zeros_like(yaw_sp)), axis=1)
        b2d = _unit(_cross(b3d, heading))
        b1d = _cross(b2d, b3d)
        r_d = np.stack((b1d, b2d, b3d), axis=2)   # columns b1d, b2d, b3d
        quaternion = matrix_to_quaternion_array(r_d)
        return BatchAttitudeSetpoint(quaternion, thrust, quaternion_to_euler_array(quaternion))
