"""What the controllers measure, for N vehicles at once: :mod:`rfpid_common.state_estimate` over arrays.

The batch engine (:mod:`rfpid_experiments.batch_engine`) hands its controllers a
:class:`BatchStateEstimate`: one row per vehicle, the same numbers the scalar
:class:`~rfpid_common.state_estimate.StateEstimate` carries, and the same derived values
(world velocity, Z-Y-X Euler angles, "on the ground"), computed with the scalar functions'
arithmetic in the same order so that both engines fly the same flight.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


def rotate_to_world_array(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q) · v per row for unit quaternions q (N, 4) (w, x, y, z) and vectors v (N, 3), body → world
    (:func:`rfpid_common.state_estimate.rotate_to_world`)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    vx, vy, vz = v[:, 0], v[:, 1], v[:, 2]
    out = np.empty_like(v)
    out[:, 0] = (1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz
    out[:, 1] = 2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz
    out[:, 2] = 2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz
    return out


def rotate_to_body_array(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q)ᵀ · v per row, world → body (:func:`rfpid_common.state_estimate.rotate_to_body`)."""
    conj = q.copy()
    conj[:, 1:] = -conj[:, 1:]
    return rotate_to_world_array(conj, v)


def quaternion_to_euler_array(q: np.ndarray) -> np.ndarray:
    """(N, 3) Z-Y-X Euler angles (roll, pitch, yaw) [rad] of unit quaternions (N, 4)
    (:func:`rfpid_common.state_estimate.quaternion_to_euler`)."""
    qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    out = np.empty((len(q), 3))
    out[:, 0] = np.arctan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = 2.0 * (qw * qy - qz * qx)
    out[:, 1] = np.arcsin(np.minimum(np.maximum(s, -1.0), 1.0))
    out[:, 2] = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return out


def euler_to_quaternion_array(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) of Z-Y-X Euler angles
    (:func:`rfpid_common.state_estimate.euler_to_quaternion`)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    out = np.empty((len(roll), 4))
    out[:, 0] = cr * cp * cy + sr * sp * sy
    out[:, 1] = sr * cp * cy - cr * sp * sy
    out[:, 2] = cr * sp * cy + sr * cp * sy
    out[:, 3] = cr * cp * sy - sr * sp * cy
    return out


@dataclass
class BatchStateEstimate:
    """N odometry samples (SI units; ``map`` ENU pose, ``base_link`` FLU twist), one per row."""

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
