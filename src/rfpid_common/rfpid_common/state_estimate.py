"""What the controllers measure: the state as nav_msgs/Odometry carries it, for one vehicle or N.

Odometry (REP-105) gives the pose in the parent frame (``map``, ENU) and the
twist in the child frame (``base_link``, FLU). The controllers take exactly
these numbers, whether they come over DDS or straight from the plant in a
headless run, and rotate the body velocity back to the world frame
themselves, so both paths do the same arithmetic and give the same flight to
the last bit.

The conversions are written once, as compiled per-row functions (``rotate_row``,
``_euler_row``, ``_quaternion_row``): the scalar functions (``rotate_to_world``,
``quaternion_to_euler``, ...) call them with one row's numbers, the ``*_array`` kernels over rows
call them for each of N rows, so the batch engine's :class:`BatchStateEstimate` and the nodes'
:class:`StateEstimate` give the same numbers bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit

# One row's functions have fixed float signatures: called from Python with ints or numpy scalars,
# they convert them to float64 instead of compiling a variant per argument type.
_F3 = "UniTuple(float64, 3)"


@njit(_F3 + "(float64, float64, float64, float64, float64, float64, float64)", cache=True)
def rotate_row(w, x, y, z, vx, vy, vz):
    """R(q) · v for one unit quaternion q = (w, x, y, z) and vector v."""
    return ((1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz,
            2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz,
            2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz)


@njit(_F3 + "(float64, float64, float64, float64)", cache=True)
def body_z_axis_row(w, x, y, z):
    """R(q) e_3, the body z axis in the world frame, of quaternion q = (w, x, y, z) normalised on the
    way (the zero quaternion gives (0, 0, 1), as ``quaternion_to_euler`` reads it as level)."""
    n2 = w * w + x * x + y * y + z * z
    s = 2.0 / n2 if n2 > 0.0 else 0.0
    return s * (x * z + w * y), s * (y * z - w * x), 1.0 - s * (x * x + y * y)


@njit(_F3 + "(float64, float64, float64, float64)", cache=True)
def _euler_row(qw, qx, qy, qz):
    """Z-Y-X Euler angles (roll φ, pitch θ, yaw ψ) [rad] of one unit quaternion (asin's argument clipped
    to [-1, 1])."""
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = 2.0 * (qw * qy - qz * qx)
    pitch = math.asin(1.0 if s > 1.0 else -1.0 if s < -1.0 else s)
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


@njit("UniTuple(float64, 4)(float64, float64, float64)", cache=True)
def _quaternion_row(roll, pitch, yaw):
    """Unit quaternion (w, x, y, z) of one set of Z-Y-X Euler angles [rad]."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


# ------------------------------------------------------------------ one vehicle
def rotate_to_world(q: tuple[float, float, float, float], v) -> tuple[float, float, float]:
    """R(q) · v for a unit quaternion q = (w, x, y, z), body → world."""
    w, x, y, z = q
    vx, vy, vz = v
    return rotate_row(w, x, y, z, vx, vy, vz)


def rotate_to_body(q: tuple[float, float, float, float], v) -> tuple[float, float, float]:
    """R(q)ᵀ · v for a unit quaternion q = (w, x, y, z), world → body."""
    w, x, y, z = q
    vx, vy, vz = v
    return rotate_row(w, -x, -y, -z, vx, vy, vz)


def quaternion_to_euler(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (roll φ, pitch θ, yaw ψ) [rad] of a unit quaternion."""
    return _euler_row(qw, qx, qy, qz)


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of Z-Y-X Euler angles [rad]."""
    return _quaternion_row(roll, pitch, yaw)


# ------------------------------------------------------------------ N vehicles: kernels over rows
@njit(cache=True)
def rotate_to_world_array(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q) · v per row for unit quaternions q (N, 4) (w, x, y, z) and vectors v (N, 3), body → world
    (kernel over rows; row i = :func:`rotate_to_world` of row i). A new (N, 3) array."""
    n = q.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        out[i, 0], out[i, 1], out[i, 2] = rotate_row(q[i, 0], q[i, 1], q[i, 2], q[i, 3], v[i, 0], v[i, 1], v[i, 2])
    return out


@njit(cache=True)
def rotate_to_body_array(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q)ᵀ · v per row, world → body (kernel over rows; row i = :func:`rotate_to_body` of row i)."""
    n = q.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        out[i, 0], out[i, 1], out[i, 2] = rotate_row(q[i, 0], -q[i, 1], -q[i, 2], -q[i, 3],
                                                      v[i, 0], v[i, 1], v[i, 2])
    return out


@njit(cache=True)
def quaternion_to_euler_array(q: np.ndarray) -> np.ndarray:
    """(N, 3) Z-Y-X Euler angles (roll, pitch, yaw) [rad] of unit quaternions (N, 4) (kernel over
    rows; row i = :func:`quaternion_to_euler` of row i)."""
    n = q.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        out[i, 0], out[i, 1], out[i, 2] = _euler_row(q[i, 0], q[i, 1], q[i, 2], q[i, 3])
    return out


@njit(cache=True)
def euler_to_quaternion_array(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) of Z-Y-X Euler angles, three (N,) arrays (kernel over
    rows; row i = :func:`euler_to_quaternion` of row i)."""
    n = roll.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = _quaternion_row(roll[i], pitch[i], yaw[i])
    return out


# ------------------------------------------------------------------ the samples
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


@dataclass
class BatchStateEstimate:
    """N odometry samples (SI units; ``map`` ENU pose, ``base_link`` FLU twist), one per row: row i
    carries what a :class:`StateEstimate` carries and derives the same values (the same kernels)."""

    position_m: np.ndarray              # (N, 3)
    quaternion_wxyz: np.ndarray         # (N, 4)
    velocity_body_mps: np.ndarray       # (N, 3)
    angular_velocity_radps: np.ndarray  # (N, 3)

    @cached_property
    def velocity_world_mps(self) -> np.ndarray:
        return rotate_to_world_array(self.quaternion_wxyz, self.velocity_body_mps)

    @cached_property
    def euler_rad(self) -> np.ndarray:
        return quaternion_to_euler_array(self.quaternion_wxyz)

    @cached_property
    def on_ground(self) -> np.ndarray:
        """(N,) resting on the ground: the plant puts a grounded vehicle at exactly z = 0."""
        return self.position_m[:, 2] <= 0.0
