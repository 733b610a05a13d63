"""What the controllers measure: the state as nav_msgs/Odometry carries it.

Odometry (REP-105) gives the pose in the parent frame (``map``, ENU) and the
twist in the child frame (``base_link``, FLU). The controllers take exactly
these numbers, whether they come over DDS or straight from the plant in a
headless run, and rotate the body velocity back to the world frame
themselves, so both paths do the same arithmetic and give the same flight to
the last bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property


def rotate_to_world(q: tuple[float, float, float, float], v) -> tuple[float, float, float]:
    """R(q) · v for a unit quaternion q = (w, x, y, z), body → world."""
    w, x, y, z = q
    vx, vy, vz = v
    return ((1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz,
            2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz,
            2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz)


def rotate_to_body(q: tuple[float, float, float, float], v) -> tuple[float, float, float]:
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


@dataclass(frozen=True)
class StateEstimate:
    """One odometry sample (SI units; ``map`` ENU pose, ``base_link`` FLU twist)."""

    t_s: float
    position_m: tuple[float, float, float]
    quaternion_wxyz: tuple[float, float, float, float]
    velocity_body_mps: tuple[float, float, float]
    angular_velocity_radps: tuple[float, float, float]

    @cached_property
    def velocity_world_mps(self) -> tuple[float, float, float]:
        return rotate_to_world(self.quaternion_wxyz, self.velocity_body_mps)

    @property
    def is_finite(self) -> bool:
        """Every number of the sample is finite (a node holds its last output otherwise)."""
        return all(math.isfinite(c) for c in self.position_m + self.quaternion_wxyz + self.velocity_body_mps
                   + self.angular_velocity_radps)

    @property
    def on_ground(self) -> bool:
        """Resting on the ground: the plant puts a grounded vehicle at exactly z = 0."""
        return self.position_m[2] <= 0.0

    @cached_property
    def euler_rad(self) -> tuple[float, float, float]:
        return quaternion_to_euler(*self.quaternion_wxyz)
