"""Wind at the vehicle: steady wind + Dryden turbulence + discrete 1-cosine gusts (no rclpy).

The paper's only disturbance is its air drag (§V). Here the drag of eq. (1) acts on the
air-relative velocity v − v_wind (:mod:`rfpid_sim.quadrotor_plant`), and v_wind(t) [m/s,
ENU ``map``] is the sum of three parts, each off by default:

**Steady wind** ``wind.steady_mps``.

**Dryden turbulence**, the low-altitude form of MIL-F-8785C (§3.7.2.3; MIL-HDBK-1797
gives the same for h < 1000 ft). With h the altitude in feet, clamped to [10, 1000] ft, and
W₆ the wind speed at 6 m (20 ft), ``wind.dryden_wind_at_6m_mps``:

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2                      [ft → m]
    σ_w = 0.1 W₆,   σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4

and the spectra, one-sided in ω [rad/s] (∫₀^∞ Φ dω = σ²), with V the speed at which the frozen
turbulence field passes the vehicle (``wind.dryden_airspeed_mps``; for a multirotor holding
station it is the mean wind speed, not the vehicle's ground speed):

    Φ_u(ω) = σ_u² (2 L_u / πV) / (1 + (L_u ω / V)²)
    Φ_v(ω) = σ_v² (L_v / πV) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)²      (Φ_w likewise)

made by the shaping filters H_u(s) = σ_u √(2L_u/πV) / (1 + T_u s) and
H_v(s) = σ_v √(L_v/πV) (1 + √3 T_v s) / (1 + T_v s)², T = L/V, on white noise of one-sided
PSD 1 (intensity π). The filters are discretised exactly (the sampled process has the
continuous process's covariance; Van Loan's method) at the physics step and
advanced once per step from a seeded generator; each filter starts in its stationary
distribution. u blows along the steady wind's horizontal direction (+x when there is none), v
across it (to its left), w up. The coefficients follow the altitude in 0.5 m bins; on a change of
bin the filter states are mapped from the old stationary distribution onto the new one
(x ← chol(P_new) chol(P_old)⁻¹ x), so the output keeps the intensity of its altitude.

**Discrete gusts**, the 1-cosine pulse of CS-25.341 in time rather than distance (the vehicle
is nearly stationary in the air mass): gust i of amplitude A_i [m/s], horizontal direction
ψ_i [rad, ENU azimuth the gust blows toward], start t_i and length d_i [s] adds

    A_i / 2 · (1 − cos(2π (t − t_i) / d_i)) · (cos ψ_i, sin ψ_i, 0)   for t_i ≤ t ≤ t_i + d_i.

The wind is held over each physics step (its value at the step's start).

**One source for one vehicle or N.** :class:`BatchWindField` holds N vehicles, one row each;
the filter step (:func:`dryden_advance`), the gusts (:func:`gust_sums`) and the total
(:func:`wind_velocity`) are compiled kernels over rows, and :class:`WindField`, the one-vehicle
API the scalar plant and the tests use, is a :class:`BatchWindField` of one row. The per-bin
coefficients (scipy) and the random draws (numpy Generators) stay outside the kernels.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from numba import njit

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_section
from rfpid_common.row_index import check_index

FT_M = 0.3048
ALTITUDE_MIN_FT, ALTITUDE_MAX_FT = 10.0, 1000.0
ALTITUDE_BIN_M = 0.5
NOISE_BLOCK = 4096

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("wind.steady_mps", (0.0, 0.0, 0.0), "steady wind velocity in map (ENU) [m/s]",
              lo=-50.0, hi=50.0, length=3),
    ParamSpec("wind.dryden_wind_at_6m_mps", 0.0, "Dryden turbulence (MIL-F-8785C low altitude): wind speed at 6 m "
              "(20 ft) setting the intensities (light 7.7, moderate 15.4, severe 23.2) (0: no turbulence) [m/s]",
              lo=0.0, hi=50.0),
    ParamSpec("wind.dryden_airspeed_mps", 5.0, "speed at which the frozen turbulence passes the vehicle (the mean "
              "wind speed for a vehicle holding station) [m/s]", lo=0.5, hi=100.0),
    ParamSpec("wind.gust_start_s", (0.0,), "1-cosine gusts: start of each gust [s]", lo=0.0, hi=1.0e6),
    ParamSpec("wind.gust_length_s", (1.0,), "length of each gust (rise and fall) [s]", lo=0.0, lo_open=True, hi=1.0e4),
    ParamSpec("wind.gust_amplitude_mps", (0.0,), "peak speed of each gust (0: none) [m/s]", lo=0.0, hi=50.0),
    ParamSpec("wind.gust_azimuth_rad", (0.0,), "direction each gust blows toward, ENU azimuth from +x [rad]",
              lo=-10.0, hi=10.0),
)

_GUST_KEYS = ("gust_start_s", "gust_length_s", "gust_amplitude_mps", "gust_azimuth_rad")


@dataclass(frozen=True)
class WindConfig:
    """The wind parameters (``wind.*``); the default is calm."""

    steady_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dryden_wind_at_6m_mps: float = 0.0
    dryden_airspeed_mps: float = 5.0
    gust_start_s: tuple[float, ...] = (0.0,)
    gust_length_s: tuple[float, ...] = (1.0,)
    gust_amplitude_mps: tuple[float, ...] = (0.0,)
    gust_azimuth_rad: tuple[float, ...] = (0.0,)

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> "WindConfig":
        p = parse_section(SPECS, values, "wind")
        lengths = {len(p[k]) for k in _GUST_KEYS}
        if len(lengths) != 1:
            raise ConfigError("wind.gust_amplitude_mps", "the four wind.gust_* lists must have the same length (got "
                              + ", ".join(f"{k} {len(p[k])}" for k in _GUST_KEYS) + ")")
        return cls(**p)

    @property
    def is_calm(self) -> bool:
        return (not any(self.steady_mps) and self.dryden_wind_at_6m_mps == 0.0
                and not any(self.gust_amplitude_mps))


def dryden_scales(altitude_m: float,
                  wind_at_6m_mps: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """MIL-F-8785C low-altitude length scales (L_u, L_v, L_w) [m] and intensities (σ_u, σ_v, σ_w)
    [m/s] at ``altitude_m`` (clamped to 10–1000 ft)."""
    h = min(max(altitude_m / FT_M, ALTITUDE_MIN_FT), ALTITUDE_MAX_FT)
    d = 0.177 + 0.000823 * h
    l_uv = h / d ** 1.2 * FT_M
    sigma_w = 0.1 * wind_at_6m_mps
    sigma_uv = sigma_w / d ** 0.4
    return (l_uv, l_uv, h * FT_M), (sigma_uv, sigma_uv, sigma_w)


def dryden_psd(component: int, omega_radps, length_m: float, sigma_mps: float, airspeed_mps: float):
    """The analytic one-sided Dryden spectrum Φ(ω) [(m/s)²/(rad/s)] of component 0 (u) or 1, 2 (v, w)."""
    x = np.asarray(omega_radps, dtype=float) * length_m / airspeed_mps
    if component == 0:
        return sigma_mps ** 2 * 2.0 * length_m / (math.pi * airspeed_mps) / (1.0 + x * x)
    return sigma_mps ** 2 * length_m / (math.pi * airspeed_mps) * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2


def _expm(m: np.ndarray) -> np.ndarray:
    from scipy.linalg import expm
    return expm(m)


def _first_order(length_m: float, sigma: float, airspeed: float, dt: float):
    """Exact discrete Gauss–Markov step of H_u: u' = a u + σ √(1 − a²) n."""
    a = math.exp(-airspeed * dt / length_m)
    return a, sigma * math.sqrt(max(0.0, 1.0 - a * a))


def _second_order(length_m: float, sigma: float, airspeed: float, dt: float):
    """Exact discretisation of H_v = K (1 + √3 T s)/(1 + T s)² in the realisation
    x₁' = x₂, x₂' = (n − x₁ − 2T x₂)/T², y = K (x₁ + √3 T x₂), n of intensity π.
    Returns (Φ_d, chol(Q_d), chol(P_stationary), output row c)."""
    from scipy.linalg import solve_discrete_lyapunov
    t = length_m / airspeed
    a = np.array([[0.0, 1.0], [-1.0 / t ** 2, -2.0 / t]])
    b = np.array([[0.0], [1.0 / t ** 2]])
    qc = math.pi * (b @ b.T)
    m = np.zeros((4, 4))
    m[:2, :2], m[:2, 2:], m[2:, 2:] = -a, qc, a.T
    e = _expm(m * dt)
    phi = e[2:, 2:].T
    qd = phi @ e[:2, 2:]
    qd = 0.5 * (qd + qd.T)
    p = solve_discrete_lyapunov(phi, qd)
    k = sigma * math.sqrt(length_m / (math.pi * airspeed))
    c = (k, k * math.sqrt(3.0) * t)
    return phi, np.linalg.cholesky(qd + 1e-300 * np.eye(2)), np.linalg.cholesky(0.5 * (p + p.T)), c


# ====================================================================== kernels over rows
# Columns of a turbulent vehicle's coefficient row: its altitude bin [lo, hi), the first-order
# step (a_u, b_u), the v and w filters (Φ_d row-major, chol(Q_d) lower (l00, l10, l11), output
# row (c0, c1)), and the horizontal direction (ex, ey) u blows along.
_LO, _HI, _AU, _BU, _VC, _WC, _EX, _EY = 0, 1, 2, 3, 4, 13, 22, 23
COEF_COLUMNS = 24
# Columns of a turbulent vehicle's filter state: u, then (x₁, x₂) of v and of w.
STATE_COLUMNS = 5
# Columns of a gust row: start t_i, length d_i, amplitude A_i, cos ψ_i, sin ψ_i.
GUST_COLUMNS = 5


@njit(cache=True)
def _output_row(coef, state, j, turb, r):
    """Turbulence (N, 3) row ``r`` from filter row ``j``: u along (ex, ey), v to its left, w up."""
    v = coef[j, _VC + 7] * state[j, 1] + coef[j, _VC + 8] * state[j, 2]
    w = coef[j, _WC + 7] * state[j, 3] + coef[j, _WC + 8] * state[j, 4]
    u, ex, ey = state[j, 0], coef[j, _EX], coef[j, _EY]
    turb[r, 0] = u * ex - v * ey
    turb[r, 1] = u * ey + v * ex
    turb[r, 2] = w


@njit(cache=True)
def dryden_output(coef, rows, state, turb):
    """Kernel over rows: the turbulence (N, 3) of the filter states as they stand (rows[j] is filter
    row j's vehicle)."""
    for j in range(rows.shape[0]):
        _output_row(coef, state, j, turb, rows[j])


@njit(cache=True)
def dryden_advance(coef, altitude, rows, state, noise, k, turb):
    """Kernel over rows: one physics step of every turbulent vehicle's Dryden filters,

        u ← a_u u + b_u n₀,   x ← Φ_d x + chol(Q_d) (n₁, n₂)   (v; w likewise with n₃, n₄),

    with the normals ``noise[j, k:k + 5]``, then the turbulence rows ``turb[rows[j]]``. ``altitude``
    (N,) is every vehicle's; if one with a finite altitude has left its bin [lo, hi), nothing is
    stepped and 1 is returned (the caller changes its coefficients and calls again); else 0. A
    non-finite altitude keeps the bin."""
    m = rows.shape[0]
    for j in range(m):
        a = altitude[rows[j]]
        if not (coef[j, _LO] <= a < coef[j, _HI]) and math.isfinite(a):
            return 1
    for j in range(m):
        n0, n1, n2, n3, n4 = noise[j, k], noise[j, k + 1], noise[j, k + 2], noise[j, k + 3], noise[j, k + 4]
        u = coef[j, _AU] * state[j, 0] + coef[j, _BU] * n0
        state[j, 0] = u
        p00, p01, p10, p11 = coef[j, _VC], coef[j, _VC + 1], coef[j, _VC + 2], coef[j, _VC + 3]
        l00, l10, l11, c0, c1 = coef[j, _VC + 4], coef[j, _VC + 5], coef[j, _VC + 6], coef[j, _VC + 7], coef[j, _VC + 8]
        x0, x1 = state[j, 1], state[j, 2]
        x0, x1 = p00 * x0 + p01 * x1 + l00 * n1, p10 * x0 + p11 * x1 + l10 * n1 + l11 * n2
        state[j, 1], state[j, 2] = x0, x1
        v = c0 * x0 + c1 * x1
        p00, p01, p10, p11 = coef[j, _WC], coef[j, _WC + 1], coef[j, _WC + 2], coef[j, _WC + 3]
        l00, l10, l11, c0, c1 = coef[j, _WC + 4], coef[j, _WC + 5], coef[j, _WC + 6], coef[j, _WC + 7], coef[j, _WC + 8]
        y0, y1 = state[j, 3], state[j, 4]
        y0, y1 = p00 * y0 + p01 * y1 + l00 * n3, p10 * y0 + p11 * y1 + l10 * n3 + l11 * n4
        state[j, 3], state[j, 4] = y0, y1
        ex, ey = coef[j, _EX], coef[j, _EY]
        r = rows[j]
        turb[r, 0] = u * ex - v * ey
        turb[r, 1] = u * ey + v * ex
        turb[r, 2] = c0 * y0 + c1 * y1
    return 0


@njit(cache=True)
def gust_sums(t_s, gust_set, gusts, sums):
    """Kernel over gust rows: ``sums[c]`` = (gx, gy) of gust set c at ``t_s``, the 1-cosine pulses
    A_i/2 (1 − cos(2π (t − t_i)/d_i)) (cos ψ_i, sin ψ_i) of its gusts with t_i ≤ t ≤ t_i + d_i,
    summed in the set's order (``gusts`` (G, 5), ``gust_set`` (G,) each gust's set)."""
    sums[:, :] = 0.0
    for g in range(gust_set.shape[0]):
        t0, d = gusts[g, 0], gusts[g, 1]
        if t0 <= t_s <= t0 + d:
            s = 0.5 * gusts[g, 2] * (1.0 - math.cos(2.0 * math.pi * (t_s - t0) / d))
            c = gust_set[g]
            sums[c, 0] += s * gusts[g, 3]
            sums[c, 1] += s * gusts[g, 4]


@njit(cache=True)
def wind_velocity(t_s, steady, turb, gust_of, gust_set, gusts, sums, out):
    """Kernel over rows: v_wind (N, 3) at ``t_s`` = steady + turbulence + the gusts of each row's set
    (``gust_of[i]``, −1: no gusts), added in that order."""
    gust_sums(t_s, gust_set, gusts, sums)
    for i in range(out.shape[0]):
        x = steady[i, 0] + turb[i, 0]
        y = steady[i, 1] + turb[i, 1]
        z = steady[i, 2] + turb[i, 2]
        c = gust_of[i]
        if c >= 0:
            x += sums[c, 0]
            y += sums[c, 1]
            z += 0.0
        out[i, 0], out[i, 1], out[i, 2] = x, y, z


# ====================================================================== N vehicles
# Normals drawn per vehicle at a time: 5 per physics step for this many steps (memory per
# turbulent vehicle: 40 bytes per step of chunk, 5 KiB). Each refill is one Generator call per
# vehicle (~2 µs of call overhead): at 32 steps the refills cost twice the draws themselves.
NOISE_CHUNK_STEPS = 128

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


class _BinTable:
    """The Dryden filter coefficients per (intensity W₆, airspeed, 0.5 m bin), computed once each."""

    def __init__(self, dt_s: float):
        self.dt_s = dt_s
        self._bins: dict[tuple[float, float, int], tuple] = {}

    def get(self, wind_at_6m: float, airspeed: float, index: int) -> tuple:
        """(σ_u, a_u, b_u, v coefficients (9), w coefficients (9), chol(P_v), chol(P_w)) of the bin."""
        key = (wind_at_6m, airspeed, index)
        entry = self._bins.get(key)
        if entry is None:
            h = (index + 0.5) * ALTITUDE_BIN_M
            (lu, lv, lw), (su, sv, sw) = dryden_scales(h, wind_at_6m)
            v, dt = airspeed, self.dt_s
            a_u, b_u = _first_order(lu, su, v, dt)
            phi_v, lq_v, lp_v, c_v = _second_order(lv, sv, v, dt)
            phi_w, lq_w, lp_w, c_w = _second_order(lw, sw, v, dt)
            flat_v = tuple(float(x) for x in (phi_v[0, 0], phi_v[0, 1], phi_v[1, 0], phi_v[1, 1],
                                              lq_v[0, 0], lq_v[1, 0], lq_v[1, 1], c_v[0], c_v[1]))
            flat_w = tuple(float(x) for x in (phi_w[0, 0], phi_w[0, 1], phi_w[1, 0], phi_w[1, 1],
                                              lq_w[0, 0], lq_w[1, 0], lq_w[1, 1], c_w[0], c_w[1]))
            entry = (su, a_u, b_u, flat_v, flat_w, lp_v, lp_w)
            self._bins[key] = entry
        return entry


def _gust_rows(config: WindConfig) -> tuple[tuple[float, float, float, float, float], ...]:
    """(t_i, d_i, A_i, cos ψ_i, sin ψ_i) of the config's gusts of non-zero amplitude, in its order."""
    return tuple((float(t0), float(d), float(a), math.cos(psi), math.sin(psi)) for t0, d, a, psi in
                 zip(config.gust_start_s, config.gust_length_s, config.gust_amplitude_mps, config.gust_azimuth_rad)
                 if a > 0.0)


class BatchWindField:
    """v_wind(t) at N vehicles, one row each (row i = ``WindField(configs[i], dt_s, seeds[i],
    altitudes_m[i])``; see the module docstring for the equations).

    ``velocity_mps(t_s)`` (N, 3) is the wind over the physics step starting at ``t_s`` (calm
    vehicles 0); ``advance(altitudes_m)`` then steps every vehicle's turbulence filters to the
    next physics step (:func:`dryden_advance`); ``take(index)`` keeps the vehicles ``index``.

    ``seeds[i]`` is the turbulence stream a ``WindField`` takes (the plant derives it,
    ``stream_seed(flight_seed, DISTURBANCE, DRYDEN_STREAM_KEY)``). Each turbulent vehicle's normals
    come from its own generator, ``chunk_steps * 5`` at a time (numpy's ``standard_normal`` gives the
    same sequence whatever the chunk size). Arithmetic outside the kernels: the per-bin
    coefficients (scipy, once per intensity, airspeed and bin), the stationary start and the state
    map x ← chol(P_new) chol(P_old)⁻¹ x of a vehicle that changes bin (numpy, rare). A non-finite
    altitude keeps the vehicle's bin (its state is non-finite already), so one bad flight does not
    stop a batch.
    """

    def __init__(self, configs: Sequence[WindConfig], dt_s: float, seeds: Sequence[int], altitudes_m,
                 chunk_steps: int = NOISE_CHUNK_STEPS):
        configs = list(configs)
        n = len(configs)
        seeds = [int(s) for s in seeds]
        altitudes = np.broadcast_to(np.asarray(altitudes_m, dtype=float), (n,))
        if len(seeds) != n:
            raise ValueError(f"BatchWindField: {n} configs but {len(seeds)} seeds")
        self.n = n
        self.dt_s = float(dt_s)
        self._chunk = int(chunk_steps)
        self._table = _BinTable(self.dt_s)
        self._steady = np.array([[float(c) for c in cfg.steady_mps] for cfg in configs], dtype=float).reshape(n, 3)
        self._turb = np.zeros((n, 3))
        # Gusts: they depend on the time only, so each distinct set is evaluated once per call.
        sets: dict[tuple, int] = {}
        gust_of, gust_set, gusts = [], [], []
        for cfg in configs:
            rows = _gust_rows(cfg)
            if rows and rows not in sets:
                sets[rows] = len(sets)
                gusts.extend(rows)
                gust_set.extend([sets[rows]] * len(rows))
            gust_of.append(sets[rows] if rows else -1)
        self._gust_of = np.array(gust_of, dtype=np.int64).reshape(n)
        self._gust_set = np.array(gust_set, dtype=np.int64)
        self._gusts = np.array(gusts, dtype=float).reshape(-1, GUST_COLUMNS)
        self._gust_sums = np.zeros((len(sets), 2))
        # Dryden turbulence: the turbulent vehicles' rows.
        turb = [i for i, cfg in enumerate(configs) if cfg.dryden_wind_at_6m_mps > 0.0]
        m = len(turb)
        self._turb_idx = np.array(turb, dtype=np.int64)
        self._w6 = np.array([float(configs[i].dryden_wind_at_6m_mps) for i in turb])
        self._airspeed = np.array([float(configs[i].dryden_airspeed_mps) for i in turb])
        self._bin = np.zeros(m, dtype=np.int64)
        self._coef = np.zeros((m, COEF_COLUMNS))
        self._state = np.zeros((m, STATE_COLUMNS))
        self._gens: list[np.random.Generator] = []
        for j, i in enumerate(turb):
            sx, sy = float(configs[i].steady_mps[0]), float(configs[i].steady_mps[1])
            norm = math.hypot(sx, sy)
            self._coef[j, _EX], self._coef[j, _EY] = (sx / norm, sy / norm) if norm > 0.0 else (1.0, 0.0)
            entry = self._set_bin(j, float(altitudes[i]))
            rng = compact_generator(seeds[i])
            self._gens.append(rng)
            # Stationary start: u ~ N(0, σ_u²), each second-order state ~ N(0, P).
            noise = rng.standard_normal(5)
            self._state[j, 0] = entry[0] * float(noise[0])
            self._state[j, 1:3] = [float(v) for v in entry[5] @ noise[1:3]]
            self._state[j, 3:5] = [float(v) for v in entry[6] @ noise[3:5]]
        self._noise = np.empty((m, 5 * self._chunk))     # row j: vehicle j's next normals
        self._noise_next = self._chunk                   # chunk exhausted: refill at the first advance
        if m:
            dryden_output(self._coef, self._turb_idx, self._state, self._turb)

    # ------------------------------------------------------------------ turbulence
    def _set_bin(self, j: int, altitude_m: float) -> tuple:
        """Turbulent vehicle j takes the coefficients of ``altitude_m``'s 0.5 m bin (no state map)."""
        index = int(max(altitude_m, 0.0) // ALTITUDE_BIN_M)
        self._bin[j] = index
        row = self._coef[j]
        row[_LO] = -math.inf if altitude_m < 0.0 else index * ALTITUDE_BIN_M
        row[_HI] = (index + 1) * ALTITUDE_BIN_M
        entry = self._table.get(float(self._w6[j]), float(self._airspeed[j]), index)
        row[_AU], row[_BU] = entry[1], entry[2]
        row[_VC:_VC + 9] = entry[3]
        row[_WC:_WC + 9] = entry[4]
        return entry

    def _rebin(self, j: int, altitude_m: float) -> None:
        """A change of bin in flight: each state keeps its place in its stationary distribution."""
        old = self._table.get(float(self._w6[j]), float(self._airspeed[j]), int(self._bin[j]))
        old_sigma_u, old_v, old_w = old[0], old[5], old[6]
        new = self._set_bin(j, altitude_m)
        sigma_u, lp_v, lp_w = new[0], new[5], new[6]
        x = self._state[j]
        u = float(x[0])
        u *= sigma_u / old_sigma_u if old_sigma_u > 0.0 else 0.0
        x[0] = u
        xv = (float(x[1]), float(x[2]))
        xw = (float(x[3]), float(x[4]))
        x[1:3] = [float(v) for v in lp_v @ np.linalg.solve(old_v, np.asarray(xv))]
        x[3:5] = [float(v) for v in lp_w @ np.linalg.solve(old_w, np.asarray(xw))]

    def _refill(self) -> None:
        noise = self._noise
        for j, rng in enumerate(self._gens):
            rng.standard_normal(out=noise[j])
        self._noise_next = 0

    def advance(self, altitudes_m) -> None:
        """Step every vehicle's Dryden filters over one physics step at ``altitudes_m`` (N,)."""
        if not self._gens:
            return
        alt = np.asarray(altitudes_m, dtype=float)
        if self._noise_next == self._chunk:
            self._refill()
        k = 5 * self._noise_next
        if dryden_advance(self._coef, alt, self._turb_idx, self._state, self._noise, k, self._turb):
            a = alt[self._turb_idx]
            moved = ~((self._coef[:, _LO] <= a) & (a < self._coef[:, _HI])) & np.isfinite(a)
            for j in np.flatnonzero(moved).tolist():
                self._rebin(j, float(a[j]))
            dryden_advance(self._coef, alt, self._turb_idx, self._state, self._noise, k, self._turb)
        self._noise_next += 1

    @property
    def turbulence_mps(self) -> np.ndarray:
        """(N, 3) the Dryden part of the wind (0 for a vehicle without turbulence)."""
        return self._turb.copy()

    # ------------------------------------------------------------------ gusts and total
    def gust_mps(self, t_s: float) -> np.ndarray:
        """(N, 3) the sum of each vehicle's 1-cosine gusts at ``t_s`` [m/s, ENU]."""
        out = np.zeros((self.n, 3))
        if self._gust_set.size:
            gust_sums(float(t_s), self._gust_set, self._gusts, self._gust_sums)
            has = self._gust_of >= 0
            out[has, :2] = self._gust_sums[self._gust_of[has]]
        return out

    def velocity_into(self, t_s: float, out: np.ndarray) -> np.ndarray:
        """v_wind at ``t_s`` written into ``out`` (N, 3, C-contiguous) and returned (:func:`wind_velocity`)."""
        wind_velocity(float(t_s), self._steady, self._turb, self._gust_of, self._gust_set, self._gusts,
                      self._gust_sums, out)
        return out

    def velocity_mps(self, t_s: float) -> np.ndarray:
        """(N, 3) v_wind at ``t_s`` [m/s, ENU]: steady + turbulence (current state) + gusts (a new array)."""
        return self.velocity_into(t_s, np.empty((self.n, 3)))

    def take(self, index) -> None:
        """Keep only the vehicles ``index`` (int array, in that order, each at most once)."""
        index = check_index(index, self.n)
        self._steady = self._steady[index].copy()
        self._turb = self._turb[index].copy()
        self._gust_of = self._gust_of[index].copy()
        # Turbulence: the kept turbulent vehicles, in the new order.
        sub = np.full(self.n, -1, dtype=np.int64)
        sub[self._turb_idx] = np.arange(self._turb_idx.size)
        sub = sub[index]
        kept = sub >= 0
        old = sub[kept]
        self._turb_idx = np.flatnonzero(kept).astype(np.int64)
        for name in ("_w6", "_airspeed", "_bin", "_coef", "_state", "_noise"):
            setattr(self, name, getattr(self, name)[old].copy())
        self._gens = [self._gens[j] for j in old.tolist()]
        self.n = index.size


# ====================================================================== one vehicle
class WindField:
    """v_wind(t) at the vehicle for one flight (see the module docstring): a
    :class:`BatchWindField` of one row.

    ``velocity_mps(t_s)`` is the wind in force over the physics step starting at ``t_s``;
    ``advance(altitude_m)`` then steps the turbulence filters to the next physics step.
    """

    def __init__(self, config: WindConfig, dt_s: float, seed: int, altitude_m: float = 0.0):
        self.config = config
        self.dt_s = float(dt_s)
        self.steady = tuple(float(c) for c in config.steady_mps)
        self.turbulent = config.dryden_wind_at_6m_mps > 0.0
        self.gusts = list(_gust_rows(config))
        self.rows = BatchWindField([config], dt_s, [seed], [altitude_m], chunk_steps=NOISE_BLOCK)
        self._altitude = np.zeros(1)
        self._out = np.empty((1, 3))
        if self.turbulent:
            self.u_dir = (float(self.rows._coef[0, _EX]), float(self.rows._coef[0, _EY]))

    @property
    def turbulence_mps(self) -> tuple[float, float, float]:
        return tuple(self.rows._turb[0].tolist())

    def advance(self, altitude_m: float) -> None:
        """Step the Dryden filters over one physics step at ``altitude_m``."""
        if self.turbulent:
            self._altitude[0] = altitude_m
            self.rows.advance(self._altitude)

    def gust_mps(self, t_s: float) -> tuple[float, float, float]:
        """The sum of the 1-cosine gusts at ``t_s`` [m/s, ENU]."""
        return tuple(self.rows.gust_mps(t_s)[0].tolist())

    def velocity_mps(self, t_s: float) -> tuple[float, float, float]:
        """v_wind at ``t_s`` [m/s, ENU]: steady + turbulence (current filter state) + gusts."""
        return tuple(self.rows.velocity_into(t_s, self._out)[0].tolist())
