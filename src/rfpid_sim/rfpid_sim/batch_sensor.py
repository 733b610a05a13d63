"""Odometry of N vehicles at once: :class:`rfpid_sim.odometry_sensor.OdometrySensor` vectorised.

Vehicle i of a :class:`BatchOdometrySensor` hands out, tick for tick, the numbers
``OdometrySensor(configs[i], seeds[i]).measure(est_i, on_ground_i)`` hands out: per lockstep tick
12 normals of the vehicle's own stream (drawn every tick, grounded or not), position + σ_p n in
``map`` clamped to z ≥ ``AIRBORNE_MIN_Z_M``, body velocity + σ_v n, attitude ⊗ exp(½ σ_θ n)
(``perturb_quaternion``), body rates + σ_ω n — the truth while the vehicle rests on the ground —
then a latency of ``latency_ticks`` (the measurement of tick k − n, the first one before tick n).
An ideal sensor passes the truth through. (The paper's controllers see the true state; this
is the sensor model of :mod:`rfpid_sim.odometry_sensor`, outside the paper's equations.)

Arithmetic: the scalar's formulas in its operation order, so the outputs are bitwise the scalar's
(``+ - * / sqrt`` always agree between numpy and Python; ``sin``/``cos`` of
``perturb_quaternion`` may differ by an ulp on a machine where numpy's differ from libm's).

Seeds: ``seeds[i]`` is what ``OdometrySensor`` takes, ``stream_seed(flight_seed, SENSOR_NOISE)``
as ``Disturbances.sensor_model`` derives it (:meth:`BatchOdometrySensor.for_flights` does the
derivation). The scalar draws blocks of ``NOISE_BLOCK * 12`` normals, this class
``NOISE_CHUNK_TICKS * 12`` at a time per vehicle: the same stream (``standard_normal`` does not
depend on the chunk size).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rfpid_common.seed_streams import SENSOR_NOISE, stream_seed
from rfpid_sim.batch_wind import _check_index, compact_generator
from rfpid_sim.odometry_sensor import AIRBORNE_MIN_Z_M, SensorConfig

# Ticks of noise drawn per vehicle at a time (96 bytes per tick of chunk and noisy vehicle).
NOISE_CHUNK_TICKS = 8

# Rows of one stored measurement: position (3), quaternion w x y z (4), body velocity (3), rates (3).
_P, _Q, _V, _W = slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 13)


def perturb_quaternion_rows(q: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """(4, M) q ⊗ exp(½ δθ), renormalised, for (4, M) quaternions and (3, M) body rotation vectors:
    ``odometry_sensor.perturb_quaternion`` per column (q itself where δθ = 0)."""
    dx, dy, dz = dtheta
    angle = np.sqrt(dx * dx + dy * dy + dz * dz)
    zero = angle == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        half = 0.5 * angle
        s = np.sin(half) / angle
        bw, bx, by, bz = np.cos(half), dx * s, dy * s, dz * s
        aw, ax, ay, az = q
        w = aw * bw - ax * bx - ay * by - az * bz
        x = aw * bx + ax * bw + ay * bz - az * by
        y = aw * by - ax * bz + ay * bw + az * bx
        z = aw * bz + ax * by - ay * bx + az * bw
        n = np.sqrt(w * w + x * x + y * y + z * z)
        out = np.stack((w / n, x / n, y / n, z / n))
    if zero.any():
        out[:, zero] = q[:, zero]
    return out


class BatchOdometrySensor:
    """What N vehicles' controllers measure, one ``measure`` per lockstep tick for all of them."""

    def __init__(self, configs: Sequence[SensorConfig], seeds: Sequence[int]):
        configs = list(configs)
        seeds = [int(s) for s in seeds]
        if len(seeds) != len(configs):
            raise ValueError(f"BatchOdometrySensor: {len(configs)} configs but {len(seeds)} seeds")
        self.n = len(configs)
        noisy = [i for i, c in enumerate(configs) if not c.is_ideal]
        m = len(noisy)
        self._idx = np.array(noisy, dtype=np.intp)       # the non-ideal vehicles
        self._sub = np.full(self.n, -1, dtype=np.intp)
        self._sub[self._idx] = np.arange(m)
        self._sigma = np.array([[configs[i].position_noise_m, configs[i].velocity_noise_mps,
                                 configs[i].attitude_noise_rad, configs[i].rate_noise_radps] for i in noisy],
                               dtype=float).reshape(m, 4).T.copy()
        self._latency = np.array([int(configs[i].latency_ticks) for i in noisy], dtype=np.int64)
        self._gens = [compact_generator(seeds[i]) for i in noisy]
        self._noise = np.empty((m, 12 * NOISE_CHUNK_TICKS))   # row j: vehicle j's next normals
        self._noise_tick = np.empty((12, m))
        self._noise_next = NOISE_CHUNK_TICKS
        self._calls = 0
        self._build_groups(np.zeros(m, dtype=np.intp), {})

    @classmethod
    def for_flights(cls, configs: Sequence[SensorConfig], flight_seeds: Sequence[int]) -> BatchOdometrySensor:
        """The sensors of flights with seeds ``flight_seeds`` (``Disturbances.sensor_model``)."""
        return cls(configs, [stream_seed(int(s), SENSOR_NOISE) for s in flight_seeds])

    def _build_groups(self, old_cols: np.ndarray, old_rings: dict[int, np.ndarray]) -> None:
        """Latency groups: for each latency L > 0 a ring of L + 1 measurements (L+1, 13, M_L).
        ``old_cols[j]`` is vehicle j's column in ``old_rings[L]`` (kept across ``take``)."""
        self._groups: list[tuple[int, np.ndarray, np.ndarray]] = []   # (L, members, ring)
        self._col = np.zeros(self._latency.size, dtype=np.intp)
        for lat in sorted(set(self._latency.tolist())):
            if lat == 0:
                continue
            members = np.flatnonzero(self._latency == lat)
            ring = (old_rings[lat][:, :, old_cols[members]].copy() if lat in old_rings
                    else np.zeros((lat + 1, 13, members.size)))
            self._col[members] = np.arange(members.size)
            self._groups.append((lat, members, ring))

    def _refill(self) -> None:
        noise = self._noise
        for j, rng in enumerate(self._gens):
            rng.standard_normal(out=noise[j])
        self._noise_next = 0

    def measure(self, t_s: float, position_m, quaternion_wxyz, velocity_body_mps, angular_velocity_radps, on_ground):
        """The odometry handed out at this tick for the true state given (arrays (N,3), (N,4),
        (N,3), (N,3), on_ground (N,) bool): ``(position, quaternion, velocity_body, rates)``, new
        arrays (views of one new component-major array), row i = ``OdometrySensor.measure`` of
        vehicle i. ``t_s`` is the tick's time (the stamp a scalar estimate would carry; the numbers
        do not depend on it)."""
        n = self.n
        out = np.empty((13, n))
        out[_P] = np.asarray(position_m, dtype=float).reshape(n, 3).T
        out[_Q] = np.asarray(quaternion_wxyz, dtype=float).reshape(n, 4).T
        out[_V] = np.asarray(velocity_body_mps, dtype=float).reshape(n, 3).T
        out[_W] = np.asarray(angular_velocity_radps, dtype=float).reshape(n, 3).T
        idx = self._idx
        call = self._calls
        self._calls += 1
        if idx.size:
            every = idx.size == n
            truth = out if every else out[:, idx]
            if self._noise_next == NOISE_CHUNK_TICKS:
                self._refill()
            k = 12 * self._noise_next
            noise = self._noise_tick
            np.copyto(noise, self._noise[:, k:k + 12].T)
            self._noise_next += 1
            sp, sv, sq, sw = self._sigma
            meas = np.empty_like(truth)
            np.add(truth[_P], sp * noise[0:3], out=meas[_P])
            meas[2] = np.where(AIRBORNE_MIN_Z_M > meas[2], AIRBORNE_MIN_Z_M, meas[2])    # max(z, AIRBORNE_MIN_Z_M)
            np.add(truth[_V], sv * noise[3:6], out=meas[_V])
            meas[_Q] = perturb_quaternion_rows(truth[_Q], sq * noise[6:9])
            np.add(truth[_W], sw * noise[9:12], out=meas[_W])
            grounded = np.asarray(on_ground, dtype=bool).reshape(n)
            if not every:
                grounded = grounded[idx]
            if grounded.any():     # resting on the ground: the truth (the noise was drawn all the same)
                meas[:, grounded] = truth[:, grounded]
            for lat, members, ring in self._groups:
                slot, old = call % (lat + 1), max(call - lat, 0) % (lat + 1)
                if members.size == idx.size:
                    ring[slot] = meas
                    meas[...] = ring[old]
                else:
                    ring[slot] = meas[:, members]
                    meas[:, members] = ring[old]
            if every:
                out = meas
            else:
                out[:, idx] = meas
        return out[_P].T, out[_Q].T, out[_V].T, out[_W].T

    def take(self, index) -> None:
        """Keep only the vehicles ``index`` (int array, in that order, each at most once)."""
        index = _check_index(index, self.n)
        sub = self._sub[index]
        kept = sub >= 0
        old = sub[kept]
        old_cols = self._col[old]
        old_rings = {lat: ring for lat, _, ring in self._groups}
        self.n = index.size
        self._idx = np.flatnonzero(kept)
        self._sub = np.full(self.n, -1, dtype=np.intp)
        self._sub[self._idx] = np.arange(old.size)
        self._sigma = self._sigma[:, old].copy()
        self._latency = self._latency[old].copy()
        self._gens = [self._gens[j] for j in old.tolist()]
        self._noise = self._noise[old].copy()
        self._noise_tick = self._noise_tick[:, old].copy()
        self._build_groups(old_cols, old_rings)
