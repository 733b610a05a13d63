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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_section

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


class WindField:
    """v_wind(t) at the vehicle for one flight (see the module docstring).

    ``velocity_mps(t_s)`` is the wind in force over the physics step starting at ``t_s``;
    ``advance(altitude_m)`` then steps the turbulence filters to the next physics step.
    """

    def __init__(self, config: WindConfig, dt_s: float, seed: int, altitude_m: float = 0.0):
        self.config = config
        self.dt_s = float(dt_s)
        self.steady = tuple(float(c) for c in config.steady_mps)
        self.turbulent = config.dryden_wind_at_6m_mps > 0.0
        self.gusts = [(t0, d, a, math.cos(psi), math.sin(psi)) for t0, d, a, psi in
                      zip(config.gust_start_s, config.gust_length_s, config.gust_amplitude_mps, config.gust_azimuth_rad)
                      if a > 0.0]
        self.turbulence_mps = (0.0, 0.0, 0.0)
        if not self.turbulent:
            return
        self._rng = np.random.default_rng(seed)
        self._noise: list[float] = []
        self._next = 0
        sx, sy = self.steady[0], self.steady[1]
        norm = math.hypot(sx, sy)
        self.u_dir = (sx / norm, sy / norm) if norm > 0.0 else (1.0, 0.0)
        self._bins: dict[int, tuple] = {}
        self._bin_lo_m = self._bin_hi_m = 0.0
        self._set_altitude(altitude_m)
        # Stationary start: u ~ N(0, σ_u²), each second-order state ~ N(0, P).
        n = self._rng.standard_normal(5)
        self._u = self._sigma_u * float(n[0])
        self._xv = [float(v) for v in self._p_chol[0] @ n[1:3]]
        self._xw = [float(v) for v in self._p_chol[1] @ n[3:5]]
        self._update_output()

    # ------------------------------------------------------------------ turbulence
    def _set_altitude(self, altitude_m: float) -> None:
        """Take the filter coefficients of ``altitude_m``'s 0.5 m bin (computed once per bin)."""
        index = int(max(altitude_m, 0.0) // ALTITUDE_BIN_M)
        self._bin_lo_m, self._bin_hi_m = index * ALTITUDE_BIN_M, (index + 1) * ALTITUDE_BIN_M
        if altitude_m < 0.0:
            self._bin_lo_m = -math.inf
        coeffs = self._bins.get(index)
        if coeffs is None:
            h = (index + 0.5) * ALTITUDE_BIN_M
            (lu, lv, lw), (su, sv, sw) = dryden_scales(h, self.config.dryden_wind_at_6m_mps)
            v, dt = self.config.dryden_airspeed_mps, self.dt_s
            coeffs = (su, _first_order(lu, su, v, dt), _second_order(lv, sv, v, dt), _second_order(lw, sw, v, dt))
            self._bins[index] = coeffs
        sigma_u, (a_u, b_u), (phi_v, lq_v, lp_v, c_v), (phi_w, lq_w, lp_w, c_w) = coeffs
        if hasattr(self, "_u"):   # a change of bin in flight: keep each state's place in its distribution
            self._u *= sigma_u / self._sigma_u if self._sigma_u > 0.0 else 0.0
            old_v, old_w = self._p_chol
            self._xv = tuple(float(x) for x in lp_v @ np.linalg.solve(old_v, np.asarray(self._xv)))
            self._xw = tuple(float(x) for x in lp_w @ np.linalg.solve(old_w, np.asarray(self._xw)))
        # Plain floats: this runs at the physics rate (numpy scalar indexing costs ~0.1 µs each).
        self._sigma_u, self._a_u, self._b_u = sigma_u, a_u, b_u
        self._v_coeffs = tuple(float(x) for x in (phi_v[0, 0], phi_v[0, 1], phi_v[1, 0], phi_v[1, 1],
                                                  lq_v[0, 0], lq_v[1, 0], lq_v[1, 1], c_v[0], c_v[1]))
        self._w_coeffs = tuple(float(x) for x in (phi_w[0, 0], phi_w[0, 1], phi_w[1, 0], phi_w[1, 1],
                                                  lq_w[0, 0], lq_w[1, 0], lq_w[1, 1], c_w[0], c_w[1]))
        self._p_chol = (lp_v, lp_w)

    def _update_output(self) -> None:
        v = self._v_coeffs[7] * self._xv[0] + self._v_coeffs[8] * self._xv[1]
        w = self._w_coeffs[7] * self._xw[0] + self._w_coeffs[8] * self._xw[1]
        u = self._u
        ex, ey = self.u_dir
        self.turbulence_mps = (u * ex - v * ey, u * ey + v * ex, w)

    def advance(self, altitude_m: float) -> None:
        """Step the Dryden filters over one physics step at ``altitude_m``."""
        if not self.turbulent:
            return
        if not (self._bin_lo_m <= altitude_m < self._bin_hi_m):
            self._set_altitude(altitude_m)
        i = self._next
        if i + 5 > len(self._noise):
            self._noise = self._rng.standard_normal(NOISE_BLOCK * 5).tolist()
            i = 0
        noise = self._noise
        self._next = i + 5
        self._u = self._a_u * self._u + self._b_u * noise[i]
        p00, p01, p10, p11, l00, l10, l11, c0, c1 = self._v_coeffs
        x0, x1 = self._xv
        n1, n2 = noise[i + 1], noise[i + 2]
        x0, x1 = p00 * x0 + p01 * x1 + l00 * n1, p10 * x0 + p11 * x1 + l10 * n1 + l11 * n2
        self._xv = (x0, x1)
        v = c0 * x0 + c1 * x1
        p00, p01, p10, p11, l00, l10, l11, c0, c1 = self._w_coeffs
        y0, y1 = self._xw
        n3, n4 = noise[i + 3], noise[i + 4]
        y0, y1 = p00 * y0 + p01 * y1 + l00 * n3, p10 * y0 + p11 * y1 + l10 * n3 + l11 * n4
        self._xw = (y0, y1)
        u = self._u
        ex, ey = self.u_dir
        self.turbulence_mps = (u * ex - v * ey, u * ey + v * ex, c0 * y0 + c1 * y1)

    # ------------------------------------------------------------------ total
    def gust_mps(self, t_s: float) -> tuple[float, float, float]:
        """The sum of the 1-cosine gusts at ``t_s`` [m/s, ENU]."""
        gx = gy = 0.0
        for t0, d, a, cx, cy in self.gusts:
            if t0 <= t_s <= t0 + d:
                s = 0.5 * a * (1.0 - math.cos(2.0 * math.pi * (t_s - t0) / d))
                gx += s * cx
                gy += s * cy
        return gx, gy, 0.0

    def velocity_mps(self, t_s: float) -> tuple[float, float, float]:
        """v_wind at ``t_s`` [m/s, ENU]: steady + turbulence (current filter state) + gusts."""
        sx, sy, sz = self.steady
        tx, ty, tz = self.turbulence_mps
        if self.gusts:
            gx, gy, gz = self.gust_mps(t_s)
            return sx + tx + gx, sy + ty + gy, sz + tz + gz
        return sx + tx, sy + ty, sz + tz
