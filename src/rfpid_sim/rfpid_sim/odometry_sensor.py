"""What the controllers measure of the plant: odometry with Gaussian noise and a latency (no rclpy).

The paper's controllers see the true state. A real vehicle's estimator is noisy and late; this
model sits where the graph would see it — between the plant's state and the ``odom`` message the
plant node publishes (and the estimate a headless run hands its controllers, the same numbers) —
so every consumer, recorder included, sees what the controllers see. The true state stays in
the plant (and in ``plant/status``-driven failure checks).

Per lockstep tick, from the stream ``stream_seed(seed, SENSOR_NOISE)``:

- position + N(0, σ_p² I) in ``map`` [m];
- body velocity + N(0, σ_v² I) in ``base_link`` [m/s];
- attitude ⊗ exp(½ δθ), δθ ~ N(0, σ_θ² I) a small body-frame rotation [rad];
- body rates + N(0, σ_ω² I) [rad/s];
- then a latency of ``sensor.latency_ticks``: the estimate handed out at tick k is the one
  measured at tick k − n (before tick n, the first one), carried with tick k's time stamp, as
  a delayed message of a lockstep graph is.

The land detector is taken as perfect: a vehicle resting on the ground reads z = 0 and no
motion, and an airborne one never reads z ≤ 0 (the controllers infer "on the ground" from
z ≤ 0 to freeze their integrators, docs/architecture.md, "Frames and units").
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from rfpid_common.parameter_spec import ParamSpec, parse_section
from rfpid_common.state_estimate import StateEstimate

AIRBORNE_MIN_Z_M = 1e-6
NOISE_BLOCK = 1024

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("sensor.position_noise_m", 0.0, "standard deviation of the odometry position noise per axis [m]",
              lo=0.0, hi=10.0),
    ParamSpec("sensor.velocity_noise_mps", 0.0, "standard deviation of the body-velocity noise per axis [m/s]",
              lo=0.0, hi=10.0),
    ParamSpec("sensor.attitude_noise_rad", 0.0, "standard deviation of the attitude noise per body axis [rad]",
              lo=0.0, hi=1.0),
    ParamSpec("sensor.rate_noise_radps", 0.0, "standard deviation of the body-rate noise per axis [rad/s]",
              lo=0.0, hi=10.0),
    ParamSpec("sensor.latency_ticks", 0, "odometry latency in lockstep ticks (at 250 Hz one tick is 4 ms)",
              lo=0, hi=1000),
)


@dataclass(frozen=True)
class SensorConfig:
    position_noise_m: float = 0.0
    velocity_noise_mps: float = 0.0
    attitude_noise_rad: float = 0.0
    rate_noise_radps: float = 0.0
    latency_ticks: int = 0

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "SensorConfig":
        return cls(**parse_section(SPECS, values, "sensor"))

    @property
    def is_ideal(self) -> bool:
        return self.latency_ticks == 0 and not (self.position_noise_m or self.velocity_noise_mps
                                                or self.attitude_noise_rad or self.rate_noise_radps)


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


class OdometrySensor:
    """Turns the plant's true odometry into what is published, one call per lockstep tick."""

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
