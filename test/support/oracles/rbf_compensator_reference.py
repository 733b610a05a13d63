"""Reference RBF gain compensator: the scalar implementation of rfpid_control.rbf_compensator before
its kernel (paper §IV, eq. 19-27, with the corrections of that module's docstring), kept as the test
oracle.

The arithmetic is the old module's operation by operation, with one change: the three dot products it
left to BLAS (y_m = w·h, ‖g‖² = g·g and the ξ sum w h / b² · Σ_{i<=3} c_ji, whose rounding depends on
the CPU's OpenBLAS kernel and its fused multiply-adds) are written as sums from left to right, the order
of the kernel, so kernel and oracle agree to 0.0; exp is the C library's, per element (numpy's SIMD exp
may differ by an ulp). numpy's ``sum`` (pairwise) is kept where the old module used it. Never imported
by src/.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from rfpid_control.rbf_compensator import N_INPUTS, RbfConfig, RbfStep


def _exp(a: np.ndarray) -> np.ndarray:
    """exp elementwise with the C library's exp (what the kernel calls; numpy's SIMD exp may differ by an ulp)."""
    return np.array([math.exp(v) for v in a.tolist()])


def _dot(a, b) -> float:
    """Σ a_k b_k from left to right (the kernel's order)."""
    s = 0.0
    for u, v in zip(a.tolist(), b.tolist()):
        s += u * v
    return s


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


class ReferenceRbfGainCompensator:
    """Online RBF identifier + eq. (27) gain compensation for one axis.

    The parameters live in one flat vector θ = (w, b, c) so that the momentum
    step of eq. (22)-(24) is a single vector operation (small-array numpy is
    dominated by per-call overhead).
    """

    def __init__(self, config: RbfConfig, seed: int | None = None):
        self.config = config
        self._seed = config.seed if seed is None else int(seed)
        m, a = config.hidden_nodes, config.centre_spread
        rng = np.random.default_rng(self._seed)
        # Latin hypercube: per input, one point in each of m strata, strata shuffled per input.
        strata = np.stack([rng.permutation(m) for _ in range(N_INPUTS)], axis=1)
        unit = (strata + rng.uniform(0.0, 1.0, size=(m, N_INPUTS))) / m
        self._theta0 = np.concatenate((np.zeros(m), np.full(m, config.initial_width),
                                       (a * (2.0 * unit - 1.0)).ravel()))
        self._g = np.zeros_like(self._theta0)  # d y_m / d theta, same layout
        self._g_w = self._g[:m]
        self._g_b = self._g[m:2 * m]
        self._g_c = self._g[2 * m:].reshape(m, N_INPUTS)
        self.resets = 0
        self.last_effective_step = 0.0  # mu_k * |d y_m / d theta|^2 of the last identifier update
        self._restore()

    # -- state ------------------------------------------------------------
    def _restore(self) -> None:
        m = self.config.hidden_nodes
        self._theta = self._theta0.copy()
        self._w = self._theta[:m]
        self._b = self._theta[m:2 * m]
        self._c = self._theta[2 * m:].reshape(m, N_INPUTS)
        self._dtheta = np.zeros_like(self._theta0)  # theta(t-1) - theta(t-2), for the momentum
        self._k1 = (0.0, 0.0, 0.0)
        self._x_prev: np.ndarray | None = None
        self._y_prev = 0.0
        self._over = 0

    def reset(self) -> None:
        """Back to the initial state (new flight): identifier, k1 = 0, reset count 0."""
        self._restore()
        self.resets = 0
        self.last_effective_step = 0.0

    @property
    def centres(self) -> np.ndarray:
        return self._c.copy()

    @property
    def widths(self) -> np.ndarray:
        return self._b.copy()

    @property
    def weights(self) -> np.ndarray:
        return self._w.copy()

    # -- one tick ---------------------------------------------------------
    def step(self, e: float, e_integral: float, e_rate: float, y_out: float,
             k0: Sequence[float], dt_s: float) -> RbfStep:
        """Compensation for position error ``e`` (m), ``∫e`` (m s), ``ė`` (m/s), measured
        position ``y_out`` (m), fuzzy gains ``k0 = (kp0, ki0, kd0)`` and tick period ``dt_s``."""
        cfg = self.config
        kp0, ki0, kd0 = k0
        kp0, ki0, kd0 = float(kp0), float(ki0), float(kd0)
        if not (math.isfinite(kp0) and math.isfinite(ki0) and math.isfinite(kd0)):
            bad = next(i for i, v in enumerate((kp0, ki0, kd0)) if not math.isfinite(v))
            raise ValueError(f"k0[{bad}] must be finite (got {(kp0, ki0, kd0)[bad]!r})")
        dt = float(dt_s)
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt_s must be finite and positive (got {dt_s!r})")
        gm_p, gm_i, gm_d = cfg.gain_max
        fallback = (_clip(kp0, 0.0, gm_p), _clip(ki0, 0.0, gm_i), _clip(kd0, 0.0, gm_d))
        e, e_integral, e_rate, yv = float(e), float(e_integral), float(e_rate), float(y_out)
        if not (math.isfinite(e) and math.isfinite(e_integral) and math.isfinite(e_rate)
                and math.isfinite(yv)):
            return self._diverged(fallback, 0.0, None)

        lim = cfg.input_clip
        su, se = cfg.command_scale_mps, cfg.error_scale_m
        e_n = _clip(e / se, -lim, lim)
        y_n = _clip(yv / cfg.position_scale_m, -lim, lim)

        # 1. Identifier: learn the pair (x(k-1), y_out(k)), eq. (19)-(24).
        id_err = 0.0
        theta, w, b, c = self._theta, self._w, self._b, self._c
        constant = cfg.jacobian_source == "constant"
        if self._x_prev is not None and not constant:
            diff = self._x_prev - c
            d2 = (diff * diff).sum(axis=1)
            inv_b2 = 1.0 / (b * b)
            h = _exp(-0.5 * d2 * inv_b2)
            y_m = _dot(w, h)
            err_v = (yv - self._y_prev) / dt - y_m
            id_err = dt * err_v
            if not math.isfinite(id_err):
                return self._diverged(fallback, 0.0, None)
            thr = cfg.divergence_error_m
            if abs(id_err) > thr:
                self._over += 1
                if self._over >= cfg.divergence_ticks:
                    return self._diverged(fallback, id_err, self._make_x(fallback, e, e_integral, e_rate, e_n, y_n), yv)
            else:
                self._over = 0
            whb = w * h * inv_b2
            self._g_w[:] = h
            np.multiply(whb * d2, 1.0 / b, out=self._g_b)
            np.multiply(whb[:, None], diff, out=self._g_c)
            g = self._g
            norm2 = _dot(g, g)
            mu = cfg.learning_rate
            if mu * norm2 > cfg.max_effective_step:
                mu = cfg.max_effective_step / norm2
            self.last_effective_step = mu * norm2
            thr_v = thr / dt
            old = theta.copy()
            err_c = _clip(err_v, -thr_v, thr_v)
            # sigma- and e-modification of the weights (Ioannou and Sun 1996 §8.4; Narendra and Annaswamy 1987)
            w *= math.exp(-(cfg.weight_leak_per_s + cfg.weight_emod_per_m * abs(err_c)) * dt)
            theta += (mu * err_c) * g + cfg.momentum * self._dtheta
            np.maximum(b, cfg.min_width, out=b)
            np.minimum(c, lim, out=c)
            np.maximum(c, -lim, out=c)
            if not math.isfinite(float(theta.sum())):
                return self._diverged(fallback, id_err, None)
            np.subtract(theta, old, out=self._dtheta)

        # 2. Jacobian at the current input, formed with the gains of the last tick (eq. 25):
        #    xi = (1/3) sum_{i<=3} sum_j w_j h_j (c_ji - x_i) / b_j^2, chain rule through su.
        k1p, k1i, k1d = self._k1
        g_prev = (_clip(kp0 + k1p, 0.0, gm_p), _clip(ki0 + k1i, 0.0, gm_i), _clip(kd0 + k1d, 0.0, gm_d))
        x = self._make_x(g_prev, e, e_integral, e_rate, e_n, y_n)
        if constant:  # the ablation: the identifier bypassed, xi a fixed number
            xi = cfg.constant_jacobian
        else:
            diff = x - c
            d2 = (diff * diff).sum(axis=1)
            inv_b2 = 1.0 / (b * b)
            whb = w * _exp(-0.5 * d2 * inv_b2) * inv_b2
            csum = (c[:, 0] + c[:, 1]) + c[:, 2]  # c @ (1, 1, 1, 0, 0)
            xi = _dot(whb, csum) - float(whb.sum()) * (x[0] + x[1] + x[2])
            xi /= 3.0 * su
            if not math.isfinite(xi):
                return self._diverged(fallback, id_err, None)
            jmax = cfg.jacobian_max
            xi = _clip(xi, cfg.jacobian_min if cfg.jacobian_sign_prior else -jmax, jmax)

        # 3. Gain compensation, eq. (27): k1 accumulates, leaks, stays bounded; the PID terms
        #    are the applied ones, clipped like the network input.
        common = dt * (e_n * se) * xi * su
        leak = math.exp(-(cfg.k1_leak_per_s + cfg.k1_emod_per_m_s * abs(e_n * se)) * dt)
        lo, hi = cfg.k1_min, cfg.k1_max
        k1 = []
        gains = []
        for n, (k1n, k0n, gp, gmax, eta) in enumerate(zip(
                (k1p, k1i, k1d), (kp0, ki0, kd0), g_prev, cfg.gain_max, (cfg.eta_p, cfg.eta_i, cfg.eta_d))):
            dk = eta * common * x[n]
            if (dk > 0.0 and gp >= gmax) or (dk < 0.0 and gp <= 0.0):
                dk = 0.0  # no integration further into gain saturation
            kn = _clip(k1n * leak + dk, lo[n], hi[n])
            k1.append(kn)
            gains.append(_clip(k0n + kn, 0.0, gmax))
        self._k1 = k1 = tuple(k1)
        gains = tuple(gains)
        self._x_prev = self._make_x(gains, e, e_integral, e_rate, e_n, y_n)
        self._y_prev = yv
        return RbfStep(k1, gains, xi, id_err, self.resets)

    def _make_x(self, gains, e: float, e_integral: float, e_rate: float, e_n: float, y_n: float) -> np.ndarray:
        lim, su = self.config.input_clip, self.config.command_scale_mps
        return np.array((_clip(gains[0] * e / su, -lim, lim), _clip(gains[1] * e_integral / su, -lim, lim),
                         _clip(gains[2] * e_rate / su, -lim, lim), e_n, y_n))

    def _diverged(self, fallback, id_err: float, x_next: np.ndarray | None, y: float = 0.0) -> RbfStep:
        """Reset the identifier, count it, and fall back to the fuzzy gains (k1 = 0)."""
        self._restore()
        self.resets += 1
        if x_next is not None:
            self._x_prev, self._y_prev = x_next, y
        return RbfStep((0.0, 0.0, 0.0), fallback, 0.0, id_err, self.resets)
