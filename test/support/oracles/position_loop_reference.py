"""The cascade's outer loop, eq. (10)-(14), in plain Python: the oracle of rfpid_control.position_loop's
kernels (the pre-kernel PositionLoop, arithmetic unchanged; configuration from a PositionLoopConfig).

    v_sp = [v_ref] + PID_p(p_ref − p, v_ref − v),  a_sp = [a_ref] + PID_v(v_sp − v, −(v − v_last)/dt)
    θ_d = (a_x cosψ + a_y sinψ)/g,  φ_d = (a_x sinψ − a_y cosψ)/g, tilt clipped to max_tilt_rad
    f = m (g + a_z)/(cos φ cos θ), clipped into [thrust_min_fraction, thrust_max_fraction]·f_max
"""

from __future__ import annotations

import math

from oracles.pid_axis_reference import ReferencePidAxis
from oracles.state_estimate_reference import euler_to_quaternion


class ReferencePositionLoop:
    """Reads ``est`` (position_m, velocity_world_mps, euler_rad, on_ground) and ``ref`` as PositionLoop
    did; returns (quaternion, thrust)."""

    def __init__(self, config, airframe, dt_s: float):
        self.airframe, self.dt_s, self.config = airframe, float(dt_s), config
        c = config
        self.position_pid = [ReferencePidAxis(c.position_kp[i], c.position_ki[i], c.position_kd[i],
                                              c.max_speed_z_mps if i == 2 else c.max_speed_xy_mps,
                                              c.position_integral_limit_mps) for i in range(3)]
        self.velocity_pid = [ReferencePidAxis(c.velocity_kp[i], c.velocity_ki[i], c.velocity_kd[i],
                                              c.max_accel_z_mps2 if i == 2 else c.max_accel_xy_mps2,
                                              c.velocity_integral_limit_mps2) for i in range(3)]
        self.gain_schedule = None
        self.velocity_gain_schedule = None
        self.gains_in_use = [(c.position_kp[i], c.position_ki[i], c.position_kd[i]) for i in range(3)]
        self._last_velocity = None
        self._hold_yaw = None

    def update(self, est, ref):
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

    def _attitude_and_thrust(self, a_sp, yaw_rad, ref_yaw_rad):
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
        return euler_to_quaternion(roll, pitch, yaw_sp), thrust
