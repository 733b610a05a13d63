"""The wind at N vehicles at once: :class:`rfpid_sim.wind.WindField` vectorised (no rclpy).

Vehicle i of a :class:`BatchWindField` gives the numbers ``WindField(configs[i], dt_s, seeds[i],
altitudes_m[i])`` gives, step for step: steady wind + Dryden turbulence (MIL-F-8785C low
altitude, the shaping filters H_u, H_v, H_w discretised exactly at the physics step, their
coefficients following the altitude in 0.5 m bins with the state map x ← chol(P_new) chol(P_old)⁻¹ x
on a change of bin) + the 1-cosine gusts of CS-25.341 in time,
A_i/2 · (1 − cos(2π (t − t_i)/d_i)) · (cos ψ_i, sin ψ_i, 0) (see :mod:`rfpid_sim.wind`'s docstring
for the equations). The paper has no wind (its only disturbance is the air drag of §V, eq. (1)).

Arithmetic: the turbulence filters are the scalar's formulas in its operation order (``+ - *``
only, so bitwise the scalar's); the per-bin coefficients and the rare state maps are computed by
the scalar module's own functions and numpy calls, once per (intensity, airspeed, bin) and per
vehicle that changes bin. The gusts depend on the time only: one scalar ``WindField`` per
distinct set of gusts evaluates them (``WindField.gust_mps``), and each vehicle takes its set's.

Seeds: ``seeds[i]`` is what ``WindField`` takes, i.e. the already derived turbulence stream of a
flight, ``stream_seed(flight_seed, DISTURBANCE, DRYDEN_STREAM_KEY)`` as
:class:`rfpid_sim.quadrotor_plant.QuadrotorPlant` passes it (:class:`BatchQuadrotorPlant` does
that derivation itself). The turbulence noise is each vehicle's own generator's
``standard_normal`` stream — the scalar draws blocks of ``NOISE_BLOCK * 5``, this class
``NOISE_CHUNK_STEPS * 5`` at a time; numpy's ``Generator.standard_normal`` gives the same sequence
whatever the chunk size (``test/rfpid_sim/test_batch_plant.py`` checks it), and every vehicle consumes 5
normals per ``advance``, so all buffers are refilled at the same step.

One difference from the scalar, where the scalar fails: a non-finite altitude makes
``WindField.advance`` raise (``int(nan)``); here such a vehicle keeps its bin (its state is
non-finite already, and ``BatchQuadrotorPlant.violations`` reports it diverged), so one bad flight
does not stop a batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from rfpid_sim.wind import (
    ALTITUDE_BIN_M,
    WindConfig,
    WindField,
    _first_order,
    _second_order,
    dryden_scales,
)

# Normals drawn per vehicle at a time: 5 per physics step for this many steps (memory per
# turbulent vehicle: 40 bytes per step of chunk).
NOISE_CHUNK_STEPS = 32

# A seed-free SeedSequence the compact generators are built on (their state is then overwritten
# with the flight's): a Generator made by default_rng(seed) keeps its own SeedSequence (~300 B).
_SHARED_SEED_SEQUENCE = np.random.SeedSequence(0)


def compact_generator(seed: int) -> np.random.Generator:
    """A Generator in the state of ``np.random.default_rng(seed)`` (the same stream) that does not
    keep a SeedSequence of its own (about 550 instead of 860 bytes)."""
    source = np.random.default_rng(seed)
    g = np.random.Generator(np.random.PCG64(_SHARED_SEED_SEQUENCE))
    g.bit_generator.state = source.bit_generator.state
    return g


def _check_index(index, n: int) -> np.ndarray:
    index = np.asarray(index, dtype=np.intp).reshape(-1)
    if index.size and (index.min() < -n or index.max() >= n):
        raise IndexError(f"take: index out of range for {n} vehicles")
    index = np.where(index < 0, index + n, index)
    if np.unique(index).size != index.size:
        raise ValueError("take: an index may keep each vehicle once")
    return index


class _BinTable:
    """The Dryden filter coefficients per (intensity W₆, airspeed, bin), computed once each with
    :mod:`rfpid_sim.wind`'s own functions (what ``WindField._set_altitude`` computes)."""

    def __init__(self, dt_s: float):
        self.dt_s = dt_s
        self._bins: dict[tuple[float, float, int], tuple] = {}

    def get(self, wind_at_6m: float, airspeed: float, index: int) -> tuple:
        key = (wind_at_6m, airspeed, index)
        entry = self._bins.get(key)
        if entry is None:
            h = (index + 0.5) * ALTITUDE_BIN_M
            (lu, lv, lw), (su, sv, sw) = dryden_scales(h, wind_at_6m)
            v, dt = airspeed, self.dt_s
            coeffs = (su, _first_order(lu, su, v, dt), _second_order(lv, sv, v, dt), _second_order(lw, sw, v, dt))
            sigma_u, (a_u, b_u), (phi_v, lq_v, lp_v, c_v), (phi_w, lq_w, lp_w, c_w) = coeffs
            flat_v = tuple(float(x) for x in (phi_v[0, 0], phi_v[0, 1], phi_v[1, 0], phi_v[1, 1],
                                              lq_v[0, 0], lq_v[1, 0], lq_v[1, 1], c_v[0], c_v[1]))
            flat_w = tuple(float(x) for x in (phi_w[0, 0], phi_w[0, 1], phi_w[1, 0], phi_w[1, 1],
                                              lq_w[0, 0], lq_w[1, 0], lq_w[1, 1], c_w[0], c_w[1]))
            entry = (sigma_u, a_u, b_u, flat_v, flat_w, lp_v, lp_w)
            self._bins[key] = entry
        return entry


class BatchWindField:
    """v_wind(t) at N vehicles (row i = ``WindField(configs[i], dt_s, seeds[i], altitudes_m[i])``).

    ``velocity_mps(t_s)`` (N, 3) is the wind over the physics step starting at ``t_s`` (calm
    vehicles 0); ``advance(altitudes_m)`` then steps every vehicle's turbulence filters to the
    next physics step; ``take(index)`` keeps the vehicles ``index``.
    """

    def __init__(self, configs: Sequence[WindConfig], dt_s: float, seeds: Sequence[int], altitudes_m):
        configs = list(configs)
        n = len(configs)
        seeds = [int(s) for s in seeds]
        altitudes = np.broadcast_to(np.asarray(altitudes_m, dtype=float), (n,))
        if len(seeds) != n:
            raise ValueError(f"BatchWindField: {n} configs but {len(seeds)} seeds")
        self.n = n
        self.dt_s = float(dt_s)
        self._table = _BinTable(self.dt_s)
        self._steady = np.array([[float(c) for c in cfg.steady_mps] for cfg in configs],
                                dtype=float).reshape(n, 3).T.copy()
        self._steady.flags.writeable = False
        self._turb = np.zeros((3, n))
        # Gusts: they depend on the time only, so one scalar WindField (without turbulence) per
        # distinct set of gusts evaluates them with the scalar's own gust_mps; vehicles index it.
        self._gust_fields: list[WindField] = []
        sets: dict[tuple, int] = {}
        gust_of = []
        for cfg in configs:
            key = (cfg.gust_start_s, cfg.gust_length_s, cfg.gust_amplitude_mps, cfg.gust_azimuth_rad)
            if key not in sets:
                field = WindField(WindConfig(gust_start_s=key[0], gust_length_s=key[1], gust_amplitude_mps=key[2],
                                             gust_azimuth_rad=key[3]), self.dt_s, 0)
                sets[key] = -1
                if field.gusts:
                    sets[key] = len(self._gust_fields)
                    self._gust_fields.append(field)
            gust_of.append(sets[key])
        self._gust_of = np.array(gust_of, dtype=np.intp).reshape(n)
        # Each set's gust windows [t0, t0 + d], to pick the sets acting at t without a loop over all.
        windows = [(c, t0, t0 + d) for c, f in enumerate(self._gust_fields) for t0, d, *_ in f.gusts]
        self._window_set = np.array([w[0] for w in windows], dtype=np.intp)
        self._window_from = np.array([w[1] for w in windows], dtype=float)
        self._window_to = np.array([w[2] for w in windows], dtype=float)
        # Dryden turbulence: the turbulent vehicles' states and coefficients, one column each.
        turb = [i for i, cfg in enumerate(configs) if cfg.dryden_wind_at_6m_mps > 0.0]
        m = len(turb)
        self._turb_idx = np.array(turb, dtype=np.intp)
        self._sub = np.full(n, -1, dtype=np.intp)
        self._sub[self._turb_idx] = np.arange(m)
        self._all_turbulent = m == n
        self._w6 = np.array([float(configs[i].dryden_wind_at_6m_mps) for i in turb])
        self._airspeed = np.array([float(configs[i].dryden_airspeed_mps) for i in turb])
        self._bin = np.zeros(m, dtype=np.int64)
        self._lo = np.zeros(m)
        self._hi = np.zeros(m)
        self._sigma_u = np.zeros(m)
        self._a_u = np.zeros(m)
        self._b_u = np.zeros(m)
        self._vc = np.zeros((9, m))
        self._wc = np.zeros((9, m))
        self._ex = np.zeros(m)
        self._ey = np.zeros(m)
        self._u = np.zeros(m)
        self._xv = np.zeros((2, m))
        self._xw = np.zeros((2, m))
        self._gens: list[np.random.Generator] = []
        for j, i in enumerate(turb):
            sx, sy = float(configs[i].steady_mps[0]), float(configs[i].steady_mps[1])
            norm = math.hypot(sx, sy)
            self._ex[j], self._ey[j] = (sx / norm, sy / norm) if norm > 0.0 else (1.0, 0.0)
            alt = float(altitudes[i])
            entry = self._set_bin(j, alt)
            rng = compact_generator(seeds[i])
            self._gens.append(rng)
            # Stationary start, as WindField.__init__ draws it.
            noise = rng.standard_normal(5)
            self._u[j] = entry[0] * float(noise[0])
            self._xv[:, j] = [float(v) for v in entry[5] @ noise[1:3]]
            self._xw[:, j] = [float(v) for v in entry[6] @ noise[3:5]]
        self._noise = np.empty((m, 5 * NOISE_CHUNK_STEPS))   # row j: vehicle j's next normals
        self._noise_step = np.empty((5, m))
        self._noise_next = NOISE_CHUNK_STEPS      # chunk exhausted: refill at the first advance
        if m:
            self._update_output(np.arange(m))

    # ------------------------------------------------------------------ turbulence
    def _set_bin(self, j: int, altitude_m: float) -> tuple:
        """WindField._set_altitude's bin bookkeeping for turbulent vehicle j (no state map)."""
        index = int(max(altitude_m, 0.0) // ALTITUDE_BIN_M)
        self._bin[j] = index
        self._lo[j] = -math.inf if altitude_m < 0.0 else index * ALTITUDE_BIN_M
        self._hi[j] = (index + 1) * ALTITUDE_BIN_M
        entry = self._table.get(float(self._w6[j]), float(self._airspeed[j]), index)
        sigma_u, a_u, b_u, flat_v, flat_w = entry[:5]
        self._sigma_u[j], self._a_u[j], self._b_u[j] = sigma_u, a_u, b_u
        self._vc[:, j] = flat_v
        self._wc[:, j] = flat_w
        return entry

    def _rebin(self, j: int, altitude_m: float) -> None:
        """A change of bin in flight: WindField._set_altitude's state map, same arithmetic."""
        old = self._table.get(float(self._w6[j]), float(self._airspeed[j]), int(self._bin[j]))
        old_sigma_u, old_v, old_w = old[0], old[5], old[6]
        new = self._set_bin(j, altitude_m)
        sigma_u, lp_v, lp_w = new[0], new[5], new[6]
        u = float(self._u[j])
        u *= sigma_u / old_sigma_u if old_sigma_u > 0.0 else 0.0
        self._u[j] = u
        xv = (float(self._xv[0, j]), float(self._xv[1, j]))
        xw = (float(self._xw[0, j]), float(self._xw[1, j]))
        self._xv[:, j] = [float(x) for x in lp_v @ np.linalg.solve(old_v, np.asarray(xv))]
        self._xw[:, j] = [float(x) for x in lp_w @ np.linalg.solve(old_w, np.asarray(xw))]

    def _update_output(self, cols: np.ndarray) -> None:
        vc, wc = self._vc[:, cols], self._wc[:, cols]
        v = vc[7] * self._xv[0, cols] + vc[8] * self._xv[1, cols]
        w = wc[7] * self._xw[0, cols] + wc[8] * self._xw[1, cols]
        u, ex, ey = self._u[cols], self._ex[cols], self._ey[cols]
        rows = self._turb_idx[cols]
        self._turb[0, rows] = u * ex - v * ey
        self._turb[1, rows] = u * ey + v * ex
        self._turb[2, rows] = w

    def _refill(self) -> None:
        noise = self._noise
        for j, rng in enumerate(self._gens):
            rng.standard_normal(out=noise[j])
        self._noise_next = 0

    def advance(self, altitudes_m) -> None:
        """Step every vehicle's Dryden filters over one physics step at ``altitudes_m`` (N,)
        (= ``WindField.advance`` per vehicle)."""
        m = self._turb_idx.size
        if m == 0:
            return
        alt = np.asarray(altitudes_m, dtype=float)
        if not self._all_turbulent:
            alt = alt[self._turb_idx]
        moved = ~((self._lo <= alt) & (alt < self._hi))
        if moved.any():
            for j in np.flatnonzero(moved & np.isfinite(alt)).tolist():
                self._rebin(j, float(alt[j]))
        if self._noise_next == NOISE_CHUNK_STEPS:
            self._refill()
        k = 5 * self._noise_next
        np.copyto(self._noise_step, self._noise[:, k:k + 5].T)
        n0, n1, n2, n3, n4 = self._noise_step
        self._noise_next += 1
        u = self._a_u * self._u + self._b_u * n0
        self._u = u
        p00, p01, p10, p11, l00, l10, l11, c0, c1 = self._vc
        x0, x1 = self._xv
        x0, x1 = p00 * x0 + p01 * x1 + l00 * n1, p10 * x0 + p11 * x1 + l10 * n1 + l11 * n2
        self._xv = np.stack((x0, x1))
        v = c0 * x0 + c1 * x1
        p00, p01, p10, p11, l00, l10, l11, c0, c1 = self._wc
        y0, y1 = self._xw
        y0, y1 = p00 * y0 + p01 * y1 + l00 * n3, p10 * y0 + p11 * y1 + l10 * n3 + l11 * n4
        self._xw = np.stack((y0, y1))
        ex, ey = self._ex, self._ey
        tx, ty, tz = u * ex - v * ey, u * ey + v * ex, c0 * y0 + c1 * y1
        if self._all_turbulent:
            self._turb[0], self._turb[1], self._turb[2] = tx, ty, tz
        else:
            rows = self._turb_idx
            self._turb[0, rows], self._turb[1, rows], self._turb[2, rows] = tx, ty, tz

    @property
    def turbulence_mps(self) -> np.ndarray:
        """(N, 3) the Dryden part of the wind (WindField.turbulence_mps per vehicle)."""
        return self._turb.T.copy()

    # ------------------------------------------------------------------ gusts
    def _gust_rows(self, t_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(gx, gy) (N,) of the gusts at t_s (WindField.gust_mps per vehicle), None if none acts."""
        if not self._gust_fields:
            return None
        sets = self._window_set[(self._window_from <= t_s) & (t_s <= self._window_to)]
        if sets.size == 0:
            return None
        table = np.zeros((2, len(self._gust_fields) + 1))     # last column: the vehicles without gusts
        for c in np.unique(sets).tolist():
            table[0, c], table[1, c], _ = self._gust_fields[c].gust_mps(t_s)
        return table[0][self._gust_of], table[1][self._gust_of]

    # ------------------------------------------------------------------ total
    def velocity_rows(self, t_s: float) -> np.ndarray:
        """(3, N) v_wind at ``t_s`` [m/s, ENU], component-major (read-only: may be internal)."""
        base = self._steady + self._turb if self._turb_idx.size else self._steady
        gust = self._gust_rows(float(t_s))
        if gust is not None:
            if base is self._steady:
                base = base.copy()
            base[0] += gust[0]
            base[1] += gust[1]
        return base

    def velocity_mps(self, t_s: float) -> np.ndarray:
        """(N, 3) v_wind at ``t_s`` [m/s, ENU]: steady + turbulence (current state) + gusts, row i
        = ``WindField.velocity_mps`` of vehicle i (0 for a calm vehicle)."""
        return self.velocity_rows(t_s).T.copy()

    def take(self, index) -> None:
        """Keep only the vehicles ``index`` (int array, in that order, each at most once)."""
        index = _check_index(index, self.n)
        new_n = index.size
        self._steady = self._steady[:, index].copy()
        self._steady.flags.writeable = False
        self._turb = self._turb[:, index].copy()
        self._gust_of = self._gust_of[index].copy()
        # Turbulence: the kept turbulent vehicles, in the new order.
        sub = self._sub[index]
        kept = sub >= 0
        old = sub[kept]
        self._turb_idx = np.flatnonzero(kept)
        self._sub = np.full(new_n, -1, dtype=np.intp)
        self._sub[self._turb_idx] = np.arange(old.size)
        self._all_turbulent = old.size == new_n
        for name in ("_w6", "_airspeed", "_bin", "_lo", "_hi", "_sigma_u", "_a_u", "_b_u", "_ex", "_ey", "_u"):
            setattr(self, name, getattr(self, name)[old].copy())
        for name in ("_vc", "_wc", "_xv", "_xw", "_noise_step"):
            setattr(self, name, getattr(self, name)[:, old].copy())
        self._noise = self._noise[old].copy()
        self._gens = [self._gens[j] for j in old.tolist()]
        self.n = new_n
