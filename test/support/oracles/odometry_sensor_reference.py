"""The odometry sensor in plain Python: the oracle of rfpid_sim.odometry_sensor's kernel.

The pre-kernel scalar ``OdometrySensor``, arithmetic and draws unchanged: per lockstep tick 12
normals of ``np.random.default_rng(seed)`` (drawn in blocks of ``NOISE_BLOCK * 12``, every tick,
grounded or not); unless the vehicle rests on the ground (the truth then), position + σ_p n clamped
to z ≥ ``AIRBORNE_MIN_Z_M``, body velocity + σ_v n, attitude ⊗ exp(½ σ_θ n), body rates + σ_ω n;
then a latency of ``latency_ticks`` (the measurement of tick k − n, the first one before tick n,
with tick k's stamp). An ideal sensor hands out its input.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from rfpid_common.state_estimate import StateEstimate
from rfpid_sim.odometry_sensor import AIRBORNE_MIN_Z_M, NOISE_BLOCK, SensorConfig


def perturb_quaternion(q, dtheta) -> tuple[float, float, float, float]:
    """q ⊗ exp(½ δθ) for a body-frame rotation vector δθ [rad], renormalised."""
    dx, dy, dz = dtheta
    angle = math.sqrt(dx * dx + dy * dy + dz * dz)
    if angle == 0.0:
        return tuple(q)
    s = math.sin(0.5 * angle) / angle
    bw, bx, by, bz = math.cos(0.5 * angle), dx * s, dy * s, dz * s
    aw, ax, ay, az = q
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return w / n, x / n, y / n, z / n


class ReferenceOdometrySensor:
    """Turns the plant's true odometry into what is published, one call per lockstep tick (the pre-kernel
    OdometrySensor, arithmetic and draws unchanged)."""

    def __init__(self, config: SensorConfig, seed: int):
        self.config = config
        self._rng = np.random.default_rng(seed)
        self._noise: list[float] = []
        self._next = 0
        self._delayed: deque[StateEstimate] = deque(maxlen=config.latency_ticks + 1)

    def _normals(self, n: int) -> list[float]:
        if self._next + n > len(self._noise):
            self._noise = self._rng.standard_normal(NOISE_BLOCK * 12).tolist()
            self._next = 0
        out = self._noise[self._next:self._next + n]
        self._next += n
        return out

    def _noisy(self, est: StateEstimate, on_ground: bool) -> StateEstimate:
        c = self.config
        n = self._normals(12)   # drawn every tick, grounded or not, so the stream never shifts
        if on_ground:
            return est
        p = tuple(x + c.position_noise_m * e for x, e in zip(est.position_m, n[0:3]))
        p = (p[0], p[1], max(p[2], AIRBORNE_MIN_Z_M))
        v = tuple(x + c.velocity_noise_mps * e for x, e in zip(est.velocity_body_mps, n[3:6]))
        q = perturb_quaternion(est.quaternion_wxyz, [c.attitude_noise_rad * e for e in n[6:9]])
        w = tuple(x + c.rate_noise_radps * e for x, e in zip(est.angular_velocity_radps, n[9:12]))
        return StateEstimate(est.t_s, p, q, v, w)

    def measure(self, est: StateEstimate, on_ground: bool) -> StateEstimate:
        """The odometry handed out for the tick of ``est`` (the plant's true state at that tick)."""
        if self.config.is_ideal:
            return est
        self._delayed.append(self._noisy(est, on_ground))
        old = self._delayed[0]
        if old.t_s == est.t_s:
            return old
        return StateEstimate(est.t_s, old.position_m, old.quaternion_wxyz, old.velocity_body_mps,
                             old.angular_velocity_radps)
