"""The SE(3) geometric laws of Lee, Leok and McClamroch (2010) in plain Python: the oracle of
rfpid_control.se3_position_law's and se3_attitude_law's kernels (the pre-kernel se3_control, arithmetic
unchanged). See rfpid_control.se3_control for the equations and the bounds.
"""

from __future__ import annotations

import math

from oracles.rotor_mixing_reference import ReferenceRotorMixer

MIN_VERTICAL_FRACTION = 0.05


def quaternion_to_matrix(q):
    w, x, y, z = (float(c) for c in q)
    n2 = w * w + x * x + y * y + z * z
    s = 2.0 / n2 if n2 > 0.0 else 0.0
    return ((1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)),
            (s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x)),
            (s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y)))


def matrix_to_quaternion(r):
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s)
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        q = ((r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s)
    elif r11 >= r22:
        s = 2.0 * math.sqrt(max(1.0 + r11 - r00 - r22, 0.0))
        q = ((r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s)
    else:
        s = 2.0 * math.sqrt(max(1.0 + r22 - r00 - r11, 0.0))
        q = ((r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s)
    # Python 3.11's sum() adds left to right from the int 0 (3.12 compensates: written out here).
    n = math.sqrt(0 + q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    sign = -1.0 if q[0] < 0.0 else 1.0
    return tuple(sign * c / n for c in q)


def attitude_error(r_d, r):
    def a(i, j):
        return r_d[0][i] * r[0][j] + r_d[1][i] * r[1][j] + r_d[2][i] * r[2][j]

    return (0.5 * (a(2, 1) - a(1, 2)), 0.5 * (a(0, 2) - a(2, 0)), 0.5 * (a(1, 0) - a(0, 1)))


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _unit(u):
    n = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    return (u[0] / n, u[1] / n, u[2] / n)


class ReferenceSe3PositionLaw:
    """``update(est, ref)`` reads est (position_m, velocity_world_mps, quaternion_wxyz, euler_rad);
    returns (quaternion, thrust)."""

    def __init__(self, config, gains, airframe):
        self.config, self.gains, self.airframe = config, gains, airframe
        self._hold_yaw = None

    def commanded_acceleration(self, est, ref):
        c, k, g = self.config, self.gains, self.airframe.gravity_mps2
        p, v = est.position_m, est.velocity_world_mps
        p_ref, v_ref, a_ref = ref.position_m, ref.velocity_mps, ref.acceleration_mps2
        a = [k.kx_per_s2[i] * (float(p_ref[i]) - p[i]) + k.kv_per_s[i] * (float(v_ref[i]) - v[i]) + float(a_ref[i])
             for i in range(3)]
        az = min(max(a[2], -c.max_accel_z_mps2), c.max_accel_z_mps2)
        az = max(az, (MIN_VERTICAL_FRACTION - 1.0) * g)
        h = math.hypot(a[0], a[1])
        h_max = min(c.max_accel_xy_mps2, (g + az) * math.tan(c.max_tilt_rad))
        scale = h_max / h if h > h_max else 1.0
        return (a[0] * scale, a[1] * scale, az)

    def update(self, est, ref):
        c, af = self.config, self.airframe
        m, g = af.mass_kg, af.gravity_mps2
        a = self.commanded_acceleration(est, ref)
        f_d = (m * a[0], m * a[1], m * (g + a[2]))
        w, x, y, z = est.quaternion_wxyz
        n2 = w * w + x * x + y * y + z * z
        s = 2.0 / n2 if n2 > 0.0 else 0.0
        b3 = (s * (x * z + w * y), s * (y * z - w * x), 1.0 - s * (x * x + y * y))
        thrust = f_d[0] * b3[0] + f_d[1] * b3[1] + f_d[2] * b3[2]
        f_max = af.max_thrust_n
        thrust = min(max(thrust, c.thrust_min_fraction * f_max), c.thrust_max_fraction * f_max)
        if c.yaw_mode == "track":
            yaw_sp = float(ref.yaw_rad)
        else:
            if self._hold_yaw is None:
                self._hold_yaw = float(est.euler_rad[2])
            yaw_sp = self._hold_yaw
        b3d = _unit(f_d)
        b2d = _unit(_cross(b3d, (math.cos(yaw_sp), math.sin(yaw_sp), 0.0)))
        b1d = _cross(b2d, b3d)
        r_d = ((b1d[0], b2d[0], b3d[0]), (b1d[1], b2d[1], b3d[1]), (b1d[2], b2d[2], b3d[2]))
        return matrix_to_quaternion(r_d), thrust


class ReferenceSe3AttitudeLaw:
    def __init__(self, config, gains, airframe, matrix):
        self.config, self.gains = config, gains
        self.inertia = tuple(float(j) for j in airframe.inertia_kgm2)
        self.mixer = ReferenceRotorMixer(matrix, airframe.rotor_speed_max_radps)

    def torque(self, est, sp_quaternion):
        k, lim = self.gains, self.config.max_angular_accel_radps2
        e_r = attitude_error(quaternion_to_matrix(sp_quaternion), quaternion_to_matrix(est.quaternion_wxyz))
        w = est.angular_velocity_radps
        j = self.inertia
        jw = (j[0] * w[0], j[1] * w[1], j[2] * w[2])
        gyro = _cross(w, jw)
        return tuple(j[i] * min(max(-k.kr_per_s2[i] * e_r[i] - k.kw_per_s[i] * w[i], -lim), lim) + gyro[i]
                     for i in range(3))

    def update(self, est, sp_quaternion, thrust_n):
        tx, ty, tz = self.torque(est, sp_quaternion)
        return self.mixer.rotor_speeds(thrust_n, tx, ty, tz)
