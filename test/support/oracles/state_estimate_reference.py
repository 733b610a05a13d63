"""The state-estimate conversions in plain Python: the oracle of rfpid_common.state_estimate's kernels.

The pre-kernel scalar functions, arithmetic unchanged: R(q) · v and R(q)ᵀ · v for a unit quaternion
q = (w, x, y, z) (body ↔ world), and the Z-Y-X Euler angles of a quaternion and back.
"""

from __future__ import annotations

import math


def rotate_to_world(q, v) -> tuple[float, float, float]:
    """R(q) · v for a unit quaternion q = (w, x, y, z), body → world."""
    w, x, y, z = q
    vx, vy, vz = v
    return ((1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz,
            2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz,
            2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz)


def rotate_to_body(q, v) -> tuple[float, float, float]:
    """R(q)ᵀ · v for a unit quaternion q = (w, x, y, z), world → body."""
    w, x, y, z = q
    return rotate_to_world((w, -x, -y, -z), v)


def quaternion_to_euler(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (roll φ, pitch θ, yaw ψ) [rad] of a unit quaternion."""
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = 2.0 * (qw * qy - qz * qx)
    pitch = math.asin(1.0 if s > 1.0 else -1.0 if s < -1.0 else s)
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of Z-Y-X Euler angles [rad]."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
