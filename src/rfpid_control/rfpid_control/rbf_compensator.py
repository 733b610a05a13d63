"""RBF neural-network online PID gain compensator (paper §IV, eq. 19–27, Fig. 7).

One instance per axis of the position loop, called once per position-loop tick.
The fuzzy scheduler gives (kp0, ki0, kd0); this module adds (kp1, ki1, kd1) and
returns the gains used, k0 + k1 (end of §IV).

What the identifier models
--------------------------
An RBF network with ``m`` Gaussian hidden nodes (eq. 19, 20)

    h_j = exp(−‖x − c_j‖² / (2 b_j²)),    y_m = Σ_j w_j h_j

is trained online to predict the plant's response on this axis one tick
ahead. Its input is the five signals of eq. (26), each divided by a scale
parameter and clipped to ±``input_clip``:

    x = (p, i, d, e, y_out),   p = kp·e,  i = ki·∫e,  d = kd·ė

taken at tick k−1; the target is the measured position y_out at tick k. The
control of the position loop is the velocity setpoint u = p + i + d.

Three departures from the letter of the paper, each for a reason:

* The pair is (x(k−1), y_out(k)), not (x(k), y_out(k)): with y_out(k) among its
  own inputs the network would learn the identity and its derivative with
  respect to u would carry no information about the plant.
* The network predicts the mean axis velocity over the tick, and the position
  prediction is ŷ(k) = y_out(k−1) + T·y_m (T = tick period). The index is
  still eq. (21), Υ = ½(y_out − ŷ)² = ½T²(v̄ − y_m)², v̄ = (y_out(k) − y_out(k−1))/T;
  eight Gaussians cannot represent the identity map y(k) ≈ y(k−1) over an
  80-m route, but they can represent the small, bounded velocity response.
  ``identification_error`` is y_out − ŷ (m).
* p, i, d are formed with the gains actually applied (k0 + k1, clipped), not
  with k0 as eq. (26) writes: the plant responds to the applied command. While
  k1 = 0 the two coincide.

Identifier update (corrected eq. 22–24)
---------------------------------------
Gradient descent on Υ with err = v̄ − y_m (the constant T² is absorbed in μ):
Δθ = −μ ∂Υ/∂θ = μ·err·∂y_m/∂θ, with

    ∂y_m/∂w_j  = h_j                                            (22)
    ∂y_m/∂b_j  = w_j h_j ‖x − c_j‖² / b_j³                        (23)
    ∂y_m/∂c_ji = w_j h_j (x_i − c_ji) / b_j²                      (24)

and momentum θ(t) = θ(t−1) + Δθ + α(θ(t−1) − θ(t−2)). Eq. (22) and (23) have
the right sign in the paper; eq. (24) lacks the factor h_j and writes x_j for
x_i. Guards:

* Stability (normalised step): the a-posteriori error of one step is
  err·(1 − μ‖g‖²), g = ∂y_m/∂θ over all of w, b, c, which diverges when
  μ‖g‖² ≥ 2 (for w alone, μΣh_j² ≥ 2). The step uses μ_k = min(μ, s/‖g‖²)
  with s = ``max_effective_step`` < 2, so μ_k‖g‖² ≤ s < 2 every tick (with
  momentum α ≥ 0 the heavy-ball bound 2(1 + α) is only looser). The
  learning error is also clipped to the divergence threshold, so one outlier
  moves the parameters by a bounded amount. In practice ‖g‖² is large once the
  weights have grown, so s sets the learning speed: s near 1 re-fits every
  sample (noisy, forgetful), a small s learns slowly; 0.5 gave the lowest
  identification error on the maps of the tests.
* Widths are kept ≥ ``min_width``; centres stay in the input box.
* Symmetry: the weights start at zero (y_m = 0, hence no compensation until
  something has been learned) and the centres on a seeded Latin hypercube
  over the box ±``centre_spread``, so every centre differs from every other
  in every coordinate (identical centres get identical updates forever).

Jacobian (corrected eq. 25)
---------------------------
Differentiating eq. (20) with respect to input i:

    ∂y_m/∂x_i = Σ_j w_j h_j (c_ji − x_i) / b_j²

(eq. 25 writes Δu for x_i). The network has one output, y_m, so the Jacobian
is a scalar; "5-8-3" of the paper can only mean that the three outputs of the
*compensator* are kp1, ki1, kd1, computed from this one scalar by eq. (27).
The sensitivity wanted is ∂y/∂u. The plant sees only u = p + i + d, so for
the true map ∂y/∂p = ∂y/∂i = ∂y/∂d = ∂y/∂u, and a change δu split equally
over the three terms gives dy_m = Σ_{i≤3} ∂y_m/∂x_i · δu/3; we take

    ξ = (1/3) Σ_{i=1..3} ∂y_m/∂x_i      (chain rule through the input scale)

evaluated at the current input x(k). y_m is a velocity, so ξ = ∂v̄/∂u is
dimensionless and rate-independent; the paper's position Jacobian
∂y(k+1)/∂u(k) is T·ξ. An identifier can report a tiny or wrong-signed ξ: ξ
is bounded to |ξ| ≤ ``jacobian_max``, and with ``jacobian_sign_prior`` (the
default) to [``jacobian_min``, ``jacobian_max``], because the position of an
axis increases with its velocity command (∂y/∂u ≥ 0); a wrong sign would
turn the gain descent into ascent. ``rbf_jacobian`` reports the bounded ξ.

What ξ can be, and what it cannot: the network sees no velocity state, and in
closed loop u is correlated with the velocity it produces, so ξ mixes the
one-tick response with the quasi-static gain v ≈ u. On an open-loop static map
it follows the true slope closely (correlation 0.95 in the tests); in closed
loop treat it as a bounded, positive, data-driven scale of the gain step, not
as an exact derivative.

With ``jacobian_source: constant`` the identifier is bypassed (not trained, not evaluated)
and ξ = ``constant_jacobian``: the ablation that asks whether the learned Jacobian matters.

Gain compensation (eq. 27)
--------------------------
With e = r − y (desired − actual, as in :mod:`pid_axis`), E = ½e² and
∂e/∂k = −∂y/∂u · ∂u/∂k, gradient descent gives

    Δk = −η' ∂E/∂k = η' e (∂y/∂u) ∂u/∂k,   ∂u/∂(kp, ki, kd) = (e, ∫e, ė).

Eq. (27) uses x_in instead of ∂u/∂k, i.e. x_in(1) = kp·e in place of e: the same
descent direction (gains are ≥ 0) with a per-gain learning rate η'_p = η_p·kp,
a relative step that keeps one η meaningful for gains of different sizes. We
keep that form with the position Jacobian T·ξ:

    Δk1 = (η_p, η_i, η_d) · T·e·ξ · (p, i, d)

k1 *accumulates* (incremental, as the canonical RBF-PID of Liu Jinkun):
eq. (27) is a gradient step, and recomputing k1 = Δk1 every tick would make it a
memoryless cubic function of the error that vanishes at every zero crossing.
Because e·p = kp·e² ≥ 0, kp1 can only grow under any persistent error; a leak
k1 ← k1·exp(−σT) (σ = ``k1_leak_per_s``, σ-modification of adaptive control)
lets the compensation decay back to the fuzzy gains once the disturbance is
gone. k1 is clipped into [``k1_min``, ``k1_max``] (which contain 0) and does
not integrate further into gain saturation; the gains used are
clip(k0 + k1, 0, ``gain_max``).

The tick period T is an argument of :meth:`RbfGainCompensator.step` (``dt_s``,
as in ``PidAxis.update``), so the position-loop rate set in one place is the
only source of T; T·ξ makes the per-tick step of k1 proportional to T, i.e.
the adaptation speed per second does not depend on the loop rate.

Divergence and bad inputs
-------------------------
Inputs are clipped after normalisation, so any finite input (also ±1e300)
gives finite outputs. The identifier is reset to its initial state, with
k1 = 0 (the gains fall back to the fuzzy k0), and ``resets`` is incremented,
when a parameter or intermediate value is non-finite, when
|identification_error| > ``divergence_error_m`` for ``divergence_ticks``
consecutive ticks, or when an input (e, ∫e, ė, y_out) is inf or NaN — a
sensor fault must not stop the loop, and no NaN is ever returned. k0 and
dt_s come from our own scheduler and clock: a non-finite k0, or a dt_s that
is not finite and positive, raises ValueError naming it. identification_error
is 0.0 on ticks with no prediction (first tick, non-finite input).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_section, renamed_section

N_INPUTS = 5  # eq. (26): p, i, d, e, y_out

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("rbf.hidden_nodes", 8, "Gaussian hidden nodes m (paper: 8)", lo=1),
    ParamSpec("rbf.learning_rate", 0.3, "identifier learning rate mu, eq. (22)-(24)", lo=0.0),
    ParamSpec("rbf.momentum", 0.05, "momentum factor alpha, eq. (22)-(24)", lo=0.0, hi=1.0, hi_open=True),
    ParamSpec("rbf.max_effective_step", 0.5,
              "bound s on mu_k*|grad|^2 per step (normalised step, must be < 2)",
              lo=0.0, hi=2.0, lo_open=True, hi_open=True),
    ParamSpec("rbf.eta_p", 20.0, "kp gain learning rate eta_p, eq. (27) [1/(m^2 s)]", lo=0.0),
    ParamSpec("rbf.eta_i", 5.0, "ki gain learning rate eta_i, eq. (27) [1/(m^2 s^2)]", lo=0.0),
    ParamSpec("rbf.eta_d", 5.0, "kd gain learning rate eta_d, eq. (27) [1/m^2]", lo=0.0),
    ParamSpec("rbf.error_scale_m", 1.0, "scale dividing e before the network", lo=0.0, lo_open=True),
    ParamSpec("rbf.command_scale_mps", 2.0, "scale dividing each PID term (p, i, d) before the network",
              lo=0.0, lo_open=True),
    ParamSpec("rbf.position_scale_m", 20.0, "scale dividing y_out before the network", lo=0.0, lo_open=True),
    ParamSpec("rbf.input_clip", 3.0, "normalised inputs are clipped to +-input_clip", lo=0.0, lo_open=True),
    ParamSpec("rbf.centre_spread", 0.7, "initial centres span +-centre_spread (normalised units)",
              lo=0.0, lo_open=True),
    ParamSpec("rbf.initial_width", 0.7, "initial Gaussian width b_j (normalised units)", lo=0.0, lo_open=True),
    ParamSpec("rbf.min_width", 0.2, "lower bound on every width b_j", lo=0.0, lo_open=True),
    ParamSpec("rbf.jacobian_max", 1.0, "bound on |xi| = |d vbar / d u| (dimensionless)", lo=0.0, lo_open=True),
    ParamSpec("rbf.jacobian_min", 0.0, "lower bound on xi when the sign prior is on", lo=0.0),
    ParamSpec("rbf.jacobian_sign_prior", True, "clip xi to [jacobian_min, jacobian_max] (dy/du >= 0)"),
    ParamSpec("rbf.jacobian_source", "identifier",
              "where xi comes from: the RBF identifier (eq. 25), or constant_jacobian (an ablation)",
              choices=("identifier", "constant")),
    ParamSpec("rbf.constant_jacobian", 0.1, "xi when jacobian_source is constant (dimensionless)", lo=0.0, hi=10.0),
    ParamSpec("rbf.k1_min", (-1.0, -0.5, -0.5), "lower bounds of (kp1, ki1, kd1)", hi=0.0, length=3),
    ParamSpec("rbf.k1_max", (1.0, 0.5, 0.5), "upper bounds of (kp1, ki1, kd1)", lo=0.0, length=3),
    ParamSpec("rbf.gain_max", (5.0, 2.0, 2.0), "maxima of the gains used (kp, ki, kd)",
              lo=0.0, lo_open=True, length=3),
    ParamSpec("rbf.k1_leak_per_s", 0.5, "leak rate sigma of k1 toward 0 [1/s]", lo=0.0),
    ParamSpec("rbf.divergence_error_m", 0.5, "|identification_error| above this counts toward a reset [m]",
              lo=0.0, lo_open=True),
    ParamSpec("rbf.divergence_ticks", 10, "consecutive ticks above the threshold before a reset", lo=1),
    ParamSpec("rbf.seed", 0, "seed of the initial centres", lo=0),
)


@dataclass(frozen=True)
class RbfConfig:
    """Parameters of :class:`RbfGainCompensator` (keys ``rbf.<field>``, see ``SPECS``)."""

    hidden_nodes: int = 8
    learning_rate: float = 0.3
    momentum: float = 0.05
    max_effective_step: float = 0.5
    eta_p: float = 20.0
    eta_i: float = 5.0
    eta_d: float = 5.0
    error_scale_m: float = 1.0
    command_scale_mps: float = 2.0
    position_scale_m: float = 20.0
    input_clip: float = 3.0
    centre_spread: float = 0.7
    initial_width: float = 0.7
    min_width: float = 0.2
    jacobian_max: float = 1.0
    jacobian_min: float = 0.0
    jacobian_sign_prior: bool = True
    jacobian_source: str = "identifier"
    constant_jacobian: float = 0.1
    k1_min: tuple[float, float, float] = (-1.0, -0.5, -0.5)
    k1_max: tuple[float, float, float] = (1.0, 0.5, 0.5)
    gain_max: tuple[float, float, float] = (5.0, 2.0, 2.0)
    k1_leak_per_s: float = 0.5
    divergence_error_m: float = 0.5
    divergence_ticks: int = 10
    seed: int = 0

    @classmethod
    def from_params(cls, mapping: Mapping[str, Any] | None, section: str = "rbf") -> "RbfConfig":
        """Validate ``{"rbf": {...}}`` (nested or dotted ``rbf.<key>``); raise ConfigError naming the key.
        ``section`` reads a second instance under another name (e.g. ``velocity_rbf``)."""
        specs = SPECS if section == "rbf" else renamed_section(SPECS, "rbf", section)
        cfg = cls(**parse_section(specs, mapping, section))
        if cfg.min_width > cfg.initial_width:
            raise ConfigError(f"{section}.min_width", f"must be <= {section}.initial_width ({cfg.initial_width:g})")
        if cfg.jacobian_min > cfg.jacobian_max:
            raise ConfigError(f"{section}.jacobian_min", f"must be <= {section}.jacobian_max ({cfg.jacobian_max:g})")
        if cfg.centre_spread > cfg.input_clip:
            raise ConfigError(f"{section}.centre_spread", f"must be <= {section}.input_clip ({cfg.input_clip:g})")
        return cfg


@dataclass(frozen=True, slots=True)
class RbfStep:
    """Result of one tick: compensation, gains used and identifier telemetry."""

    k1: tuple[float, float, float]
    gains: tuple[float, float, float]
    rbf_jacobian: float
    identification_error: float
    resets: int


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


class RbfGainCompensator:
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
        self._sum3 = np.array((1.0, 1.0, 1.0, 0.0, 0.0))  # picks the three PID terms of x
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
            h = np.exp(-0.5 * d2 * inv_b2)
            y_m = float(w @ h)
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
            norm2 = float(g @ g)
            mu = cfg.learning_rate
            if mu * norm2 > cfg.max_effective_step:
                mu = cfg.max_effective_step / norm2
            self.last_effective_step = mu * norm2
            thr_v = thr / dt
            old = theta.copy()
            theta += (mu * _clip(err_v, -thr_v, thr_v)) * g + cfg.momentum * self._dtheta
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
            whb = w * np.exp(-0.5 * d2 * inv_b2) * inv_b2
            xi = float(whb @ (c @ self._sum3)) - float(whb.sum()) * (x[0] + x[1] + x[2])
            xi /= 3.0 * su
            if not math.isfinite(xi):
                return self._diverged(fallback, id_err, None)
            jmax = cfg.jacobian_max
            xi = _clip(xi, cfg.jacobian_min if cfg.jacobian_sign_prior else -jmax, jmax)

        # 3. Gain compensation, eq. (27): k1 accumulates, leaks, stays bounded; the PID terms
        #    are the applied ones, clipped like the network input.
        common = dt * (e_n * se) * xi * su
        leak = math.exp(-cfg.k1_leak_per_s * dt)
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
