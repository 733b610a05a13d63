"""Wind at the vehicle in plain Python: the oracle of rfpid_sim.wind's kernels (Dryden filters, gusts, total).

The pre-kernel scalar ``WindField``, arithmetic and draws unchanged: steady wind + Dryden
turbulence (MIL-F-8785C low altitude; the shaping filters H_u, H_v, H_w discretised exactly at the
physics step, u' = a u + b n, x' = Φ_d x + chol(Q_d) n; coefficients per 0.5 m altitude bin, the
state map x ← chol(P_new) chol(P_old)⁻¹ x on a change of bin) + the 1-cosine gusts of CS-25.341,
A_i/2 (1 − cos(2π (t − t_i)/d_i)) (cos ψ_i, sin ψ_i, 0). The coefficients come from the module's
own functions (``dryden_scales``, ``_first_order``, ``_second_order``, checked against the MIL
formulas by hand in test_wind.py); the stream from ``np.random.default_rng(seed)`` in blocks of
``NOISE_BLOCK * 5``. A non-finite altitude raises here (``int(nan)``).
"""

from __future__ import annotations

import math

import numpy as np

from rfpid_sim.wind import ALTITUDE_BIN_M, NOISE_BLOCK, WindConfig, _first_order, _second_order, dryden_scales


class ReferenceWindField:
    """v_wind(t) at the vehicle for one flight (the pre-kernel WindField, arithmetic unchanged).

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
