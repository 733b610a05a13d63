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

**One source for one vehicle or N.** :class:`BatchOdometrySensor` holds N vehicles, one row each;
the noise application and the latency rings are one compiled kernel over rows
(:func:`odometry_rows`), and :class:`OdometrySensor`, the one-vehicle API of the plant node and
the headless loop, is a :class:`BatchOdometrySensor` of one row. The normals are drawn outside the
kernel, from each vehicle's numpy Generator in chunks (``standard_normal`` gives the same stream
whatever the chunk size), 12 per tick, grounded or not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from numba import njit

from rfpid_common.parameter_spec import ParamSpec, parse_section
from rfpid_common.row_index import check_index
from rfpid_common.seed_streams import SENSOR_NOISE, stream_seed
from rfpid_common.state_estimate import StateEstimate
from rfpid_sim.wind import compact_generator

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


# Columns of one measurement row: position (3), quaternion w x y z (4), body velocity (3), rates (3).
_P, _Q, _V, _W = slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 13)
MEASUREMENT_COLUMNS = 13
# Columns of a noisy vehicle's integer row: its row in N, the start of its latency ring, its latency.
_ROW, _RING, _LATENCY = 0, 1, 2
# Ticks of noise drawn per vehicle at a time (96 bytes per tick of chunk and noisy vehicle, 3 KiB;
# one Generator call per vehicle and refill, ~2 µs of call overhead).
NOISE_CHUNK_TICKS = 32


# ====================================================================== kernels
@njit("UniTuple(float64, 4)(float64, float64, float64, float64, float64, float64, float64)", cache=True)
def _perturb_row(aw, ax, ay, az, dx, dy, dz):
    """q ⊗ exp(½ δθ), renormalised, for one quaternion q = (aw, ax, ay, az) and body rotation δθ."""
    angle = math.sqrt(dx * dx + dy * dy + dz * dz)
    if angle == 0.0:
        return aw, ax, ay, az
    s = math.sin(0.5 * angle) / angle
    bw, bx, by, bz = math.cos(0.5 * angle), dx * s, dy * s, dz * s
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return w / n, x / n, y / n, z / n


@njit(cache=True)
def _perturb_columns(q, dtheta, out):
    """Kernel over columns: ``out[:, i]`` = q[:, i] ⊗ exp(½ δθ[:, i]) for (4, M) q and (3, M) δθ."""
    for i in range(q.shape[1]):
        out[0, i], out[1, i], out[2, i], out[3, i] = _perturb_row(q[0, i], q[1, i], q[2, i], q[3, i],
                                                                  dtheta[0, i], dtheta[1, i], dtheta[2, i])


@njit(cache=True)
def odometry_rows(state, grounded, ints, sigma, noise, k, ring, call):
    """Kernel over rows: the odometry of this tick, written over the true state ``state`` (N, 13).

    For noisy vehicle j (row ``r = ints[j, 0]``) with the normals n = ``noise[j, k:k + 12]`` and
    σ = ``sigma[j]`` (position, velocity, attitude, rate): unless ``grounded[r]`` (the truth then),
    position + σ_p n₀₋₂ with z ≥ ``AIRBORNE_MIN_Z_M``, body velocity + σ_v n₃₋₅,
    attitude ⊗ exp(½ σ_θ n₆₋₈), rates + σ_ω n₉₋₁₁; then, with a latency L = ``ints[j, 2]`` > 0, the
    measurement goes into slot ``call % (L + 1)`` of its ring (``ring`` rows from ``ints[j, 1]``) and
    the one of tick ``max(call − L, 0)`` comes out. Rows of ideal vehicles are not listed and pass
    through."""
    for j in range(ints.shape[0]):
        r = ints[j, _ROW]
        if not grounded[r]:
            sp, sv, sq, sw = sigma[j, 0], sigma[j, 1], sigma[j, 2], sigma[j, 3]
            state[r, 0] = state[r, 0] + sp * noise[j, k]
            state[r, 1] = state[r, 1] + sp * noise[j, k + 1]
            z = state[r, 2] + sp * noise[j, k + 2]
            state[r, 2] = AIRBORNE_MIN_Z_M if AIRBORNE_MIN_Z_M > z else z      # max(z, AIRBORNE_MIN_Z_M)
            for c in range(3):
                state[r, 7 + c] = state[r, 7 + c] + sv * noise[j, k + 3 + c]
            state[r, 3], state[r, 4], state[r, 5], state[r, 6] = _perturb_row(
                state[r, 3], state[r, 4], state[r, 5], state[r, 6],
                sq * noise[j, k + 6], sq * noise[j, k + 7], sq * noise[j, k + 8])
            for c in range(3):
                state[r, 10 + c] = state[r, 10 + c] + sw * noise[j, k + 9 + c]
        lat = ints[j, _LATENCY]
        if lat > 0:
            start = ints[j, _RING]
            slot, old = start + call % (lat + 1), start + max(call - lat, 0) % (lat + 1)
            for c in range(MEASUREMENT_COLUMNS):
                ring[slot, c] = state[r, c]
            for c in range(MEASUREMENT_COLUMNS):
                state[r, c] = ring[old, c]


def perturb_quaternion(q, dtheta) -> tuple[float, float, float, float]:
    """q ⊗ exp(½ δθ) for a body-frame rotation vector δθ [rad], renormalised (q itself for δθ = 0)."""
    aw, ax, ay, az = q
    dx, dy, dz = dtheta
    return _perturb_row(aw, ax, ay, az, dx, dy, dz)


def perturb_quaternion_rows(q: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """(4, M) q ⊗ exp(½ δθ), renormalised, for (4, M) quaternions and (3, M) body rotation vectors:
    :func:`perturb_quaternion` per column (q itself where δθ = 0). A new array."""
    q = np.asarray(q, dtype=float)
    out = np.empty(q.shape)
    _perturb_columns(q, np.asarray(dtheta, dtype=float), out)
    return out


# ====================================================================== N vehicles
class BatchOdometrySensor:
    """What N vehicles' controllers measure, one ``measure`` per lockstep tick for all of them:
    row i hands out what ``OdometrySensor(configs[i], seeds[i])`` hands out.

    ``seeds[i]`` is what ``OdometrySensor`` takes, ``stream_seed(flight_seed, SENSOR_NOISE)`` as
    ``Disturbances.sensor_model`` derives it (:meth:`for_flights` does the derivation). Each noisy
    vehicle draws ``chunk_ticks * 12`` normals of its stream at a time.
    """

    def __init__(self, configs: Sequence[SensorConfig], seeds: Sequence[int], chunk_ticks: int = NOISE_CHUNK_TICKS):
        configs = list(configs)
        seeds = [int(s) for s in seeds]
        if len(seeds) != len(configs):
            raise ValueError(f"BatchOdometrySensor: {len(configs)} configs but {len(seeds)} seeds")
        self.n = len(configs)
        noisy = [i for i, c in enumerate(configs) if not c.is_ideal]
        m = len(noisy)
        self._chunk = int(chunk_ticks)
        self._sigma = np.array([[configs[i].position_noise_m, configs[i].velocity_noise_mps,
                                 configs[i].attitude_noise_rad, configs[i].rate_noise_radps] for i in noisy],
                               dtype=float).reshape(m, 4)
        latency = [int(configs[i].latency_ticks) for i in noisy]
        starts = np.cumsum([0] + [lat + 1 if lat else 0 for lat in latency])
        self._ints = np.array([[i, s, lat] for i, s, lat in zip(noisy, starts[:-1].tolist(), latency)],
                              dtype=np.int64).reshape(m, 3)
        self._ring = np.zeros((int(starts[-1]), MEASUREMENT_COLUMNS))
        self._gens = [compact_generator(seeds[i]) for i in noisy]
        self._noise = np.empty((m, 12 * self._chunk))   # row j: vehicle j's next normals
        self._noise_next = self._chunk
        self._calls = 0

    @classmethod
    def for_flights(cls, configs: Sequence[SensorConfig], flight_seeds: Sequence[int]) -> BatchOdometrySensor:
        """The sensors of flights with seeds ``flight_seeds`` (``Disturbances.sensor_model``)."""
        return cls(configs, [stream_seed(int(s), SENSOR_NOISE) for s in flight_seeds])

    def _refill(self) -> None:
        noise = self._noise
        for j, rng in enumerate(self._gens):
            rng.standard_normal(out=noise[j])
        self._noise_next = 0

    def measure_rows(self, state: np.ndarray, on_ground: np.ndarray) -> np.ndarray:
        """The odometry of this tick written over ``state`` (N, 13: position, quaternion w x y z, body
        velocity, rates; float64, C-contiguous) for the true states it holds; ``on_ground`` (N,) bool.
        Returns ``state``."""
        call = self._calls
        self._calls += 1
        if self._gens:
            if self._noise_next == self._chunk:
                self._refill()
            k = 12 * self._noise_next
            self._noise_next += 1
            odometry_rows(state, on_ground, self._ints, self._sigma, self._noise, k, self._ring, call)
        return state

    def measure(self, t_s: float, position_m, quaternion_wxyz, velocity_body_mps, angular_velocity_radps, on_ground):
        """The odometry handed out at this tick for the true state given (arrays (N,3), (N,4),
        (N,3), (N,3), on_ground (N,) bool): ``(position, quaternion, velocity_body, rates)``, views
        of one new (N, 13) array. ``t_s`` is the tick's time (the stamp a scalar estimate would
        carry; the numbers do not depend on it)."""
        n = self.n
        state = np.concatenate((np.asarray(position_m, dtype=float).reshape(n, 3),
                                np.asarray(quaternion_wxyz, dtype=float).reshape(n, 4),
                                np.asarray(velocity_body_mps, dtype=float).reshape(n, 3),
                                np.asarray(angular_velocity_radps, dtype=float).reshape(n, 3)), axis=1)
        self.measure_rows(state, np.ascontiguousarray(on_ground, dtype=bool).reshape(n))
        return state[:, _P], state[:, _Q], state[:, _V], state[:, _W]

    def take(self, index) -> None:
        """Keep only the vehicles ``index`` (int array, in that order, each at most once)."""
        index = check_index(index, self.n)
        sub = np.full(self.n, -1, dtype=np.int64)
        sub[self._ints[:, _ROW]] = np.arange(len(self._gens))
        sub = sub[index]
        kept = sub >= 0
        old = sub[kept]
        rows = np.flatnonzero(kept)
        ints = self._ints[old].copy()
        rings, start = [], 0
        for j in range(old.size):
            lat = int(ints[j, _LATENCY])
            if lat:
                first = int(ints[j, _RING])
                rings.append(self._ring[first:first + lat + 1])
            ints[j, _ROW], ints[j, _RING] = rows[j], start
            start += lat + 1 if lat else 0
        self._ints = ints
        self._ring = np.concatenate(rings) if rings else np.zeros((0, MEASUREMENT_COLUMNS))
        self._sigma = self._sigma[old].copy()
        self._noise = self._noise[old].copy()
        self._gens = [self._gens[j] for j in old.tolist()]
        self.n = index.size


# ====================================================================== one vehicle
class OdometrySensor:
    """Turns the plant's true odometry into what is published, one call per lockstep tick: a
    :class:`BatchOdometrySensor` of one row."""

    def __init__(self, config: SensorConfig, seed: int):
        self.config = config
        self.rows = BatchOdometrySensor([config], [seed], chunk_ticks=NOISE_BLOCK)
        self._state = np.empty((1, MEASUREMENT_COLUMNS))
        self._grounded = np.zeros(1, dtype=bool)

    def measure(self, est: StateEstimate, on_ground: bool) -> StateEstimate:
        """The odometry handed out for the tick of ``est`` (the plant's true state at that tick)."""
        if self.config.is_ideal:
            return est
        self._state[0] = est.position_m + est.quaternion_wxyz + est.velocity_body_mps + est.angular_velocity_radps
        self._grounded[0] = on_ground
        m = self.rows.measure_rows(self._state, self._grounded)[0].tolist()
        return StateEstimate(est.t_s, (m[0], m[1], m[2]), (m[3], m[4], m[5], m[6]), (m[7], m[8], m[9]),
                             (m[10], m[11], m[12]))
