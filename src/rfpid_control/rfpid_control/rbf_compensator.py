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
gone. The paper's update laws have no leakage; the variants ``rfpid_sigma`` and
``rfpid_emod`` (config/variants.yaml) add the standard remedies of adaptive control
to the weights and to k1 (P. A. Ioannou and J. Sun, "Robust Adaptive Control",
1996, §8.4; K. S. Narendra and A. M. Annaswamy, "A new adaptive law for robust
adaptation without persistent excitation", IEEE TAC 32(2), 1987):

    σ-modification:  w ← w·exp(−σ_w T) + Δw,        k1 ← k1·exp(−σ T) + Δk1
    e-modification:  w ← w·exp(−σ_ew |ε| T) + Δw,   k1 ← k1·exp(−σ_e |e| T) + Δk1

with ε the (clipped) identification error of eq. (21) and e the position error; the
leak shrinks the estimate in proportion to the error that drives it (e-modification),
or always (σ-modification), so no parameter can drift without bound.

k1 is clipped into [``k1_min``, ``k1_max``] (which contain 0) and does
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

Kernel over rows
----------------
The whole tick (identifier update, Jacobian, eq. 27, the resets) is one numba kernel over rows,
:func:`rbf_step_rows`; a row is one (vehicle, axis) channel and rows are independent.
:class:`BatchRbfGainCompensator` runs it on N rows (the batch engine), :class:`RbfGainCompensator`
on one row (the position-loop node, the headless loop): batch row r equals
``RbfGainCompensator(configs[r], seed=seeds[r])`` by construction. Per row the kernel computes in
the order of the readable reference (``test/support/oracles/rbf_compensator_reference.py``):
numpy's pairwise order for its sums (Σ over the five inputs, Σ_j w_j h_j / b_j², the finiteness
test of θ) and left-to-right sums for the three dot products (w·h, ‖g‖², the ξ sum), which a BLAS
would form in a CPU-dependent order. The initial centres (a seeded Latin hypercube) are drawn with
numpy outside the kernel; a reset copies them back from the row's initial parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from numba import njit

from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_section, renamed_section
from rfpid_common.row_index import check_index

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
    ParamSpec("rbf.k1_leak_per_s", 0.5, "leak rate sigma of k1 toward 0 (sigma-modification) [1/s]", lo=0.0),
    ParamSpec("rbf.k1_emod_per_m_s", 0.0,
              "e-modification of k1: an extra leak rate sigma_e |e| toward 0 (Narendra and Annaswamy 1987) [1/(m s)]",
              lo=0.0),
    ParamSpec("rbf.weight_leak_per_s", 0.0, "sigma-modification of the weights w: leak rate toward 0 [1/s]", lo=0.0),
    ParamSpec("rbf.weight_emod_per_m", 0.0,
              "e-modification of the weights w: leak rate sigma_e |v_bar - y_m| toward 0 [1/m]", lo=0.0),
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
    k1_emod_per_m_s: float = 0.0
    weight_leak_per_s: float = 0.0
    weight_emod_per_m: float = 0.0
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



# -- row layout of the kernel's arrays ------------------------------------------------------------
# params (N, N_PARAMS), one row per compensator row:
P_LEARNING_RATE, P_MOMENTUM, P_MAX_STEP = 0, 1, 2
P_ETA = 3                       # 3..5: eta_p, eta_i, eta_d
P_ERROR_SCALE, P_COMMAND_SCALE, P_POSITION_SCALE, P_INPUT_CLIP, P_MIN_WIDTH = 6, 7, 8, 9, 10
P_JACOBIAN_MAX, P_JACOBIAN_LO, P_CONSTANT_JACOBIAN, P_CONSTANT = 11, 12, 13, 14
P_K1_MIN, P_K1_MAX, P_GAIN_MAX = 15, 18, 21   # three each
P_LEAK, P_DIVERGENCE_ERROR, P_DIVERGENCE_TICKS = 24, 25, 26
P_K1_EMOD, P_WEIGHT_LEAK, P_WEIGHT_EMOD = 27, 28, 29
N_PARAMS = 30
# fstate (N, N_FSTATE): k1 (3), x(k-1) (5), y_out(k-1), the last effective step.
S_K1, S_X_PREV, S_Y_PREV, S_EFFECTIVE_STEP = 0, 3, 8, 9
N_FSTATE = 10
# istate (N, 3) int64: a pair (x(k-1), y_out(k-1)) is stored, the divergence counter, the reset count.
I_HAS_PREV, I_OVER, I_RESETS = 0, 1, 2
# inputs (N, 7): e, ∫e, ė, y_out, kp0, ki0, kd0; out (N, 8): gains (3), k1 (3), ξ, identification error.
N_IN, N_OUT = 7, 8
O_GAINS, O_K1, O_XI, O_ID_ERR = 0, 3, 6, 7


def param_row(cfg: RbfConfig) -> np.ndarray:
    """The kernel's parameter row of ``cfg`` (layout ``P_*``). The lower bound of ξ is jacobian_min
    with the sign prior, −jacobian_max without; ``divergence_ticks`` is exact as a float."""
    row = np.empty(N_PARAMS)
    row[P_LEARNING_RATE], row[P_MOMENTUM], row[P_MAX_STEP] = cfg.learning_rate, cfg.momentum, cfg.max_effective_step
    row[P_ETA:P_ETA + 3] = (cfg.eta_p, cfg.eta_i, cfg.eta_d)
    row[P_ERROR_SCALE], row[P_COMMAND_SCALE], row[P_POSITION_SCALE] = (
        cfg.error_scale_m, cfg.command_scale_mps, cfg.position_scale_m)
    row[P_INPUT_CLIP], row[P_MIN_WIDTH] = cfg.input_clip, cfg.min_width
    row[P_JACOBIAN_MAX] = cfg.jacobian_max
    row[P_JACOBIAN_LO] = cfg.jacobian_min if cfg.jacobian_sign_prior else -cfg.jacobian_max
    row[P_CONSTANT_JACOBIAN] = cfg.constant_jacobian
    row[P_CONSTANT] = 1.0 if cfg.jacobian_source == "constant" else 0.0
    row[P_K1_MIN:P_K1_MIN + 3] = cfg.k1_min
    row[P_K1_MAX:P_K1_MAX + 3] = cfg.k1_max
    row[P_GAIN_MAX:P_GAIN_MAX + 3] = cfg.gain_max
    row[P_LEAK], row[P_DIVERGENCE_ERROR] = cfg.k1_leak_per_s, cfg.divergence_error_m
    row[P_DIVERGENCE_TICKS] = cfg.divergence_ticks
    row[P_K1_EMOD], row[P_WEIGHT_LEAK], row[P_WEIGHT_EMOD] = (
        cfg.k1_emod_per_m_s, cfg.weight_leak_per_s, cfg.weight_emod_per_m)
    return row


def initial_centres(seed: int, hidden_nodes: int, centre_spread: float) -> np.ndarray:
    """(m, 5) initial centres: a seeded Latin hypercube over ±centre_spread (per input, one point in
    each of m strata, the strata shuffled per input)."""
    m = hidden_nodes
    rng = np.random.default_rng(seed)
    strata = np.stack([rng.permutation(m) for _ in range(N_INPUTS)], axis=1)
    unit = (strata + rng.uniform(0.0, 1.0, size=(m, N_INPUTS))) / m
    return centre_spread * (2.0 * unit - 1.0)


def initial_theta(cfg: RbfConfig, seed: int) -> np.ndarray:
    """θ0 = (w, b, c): weights 0, widths ``initial_width``, the seeded centres (c_ji at 2m + 5j + i)."""
    m = cfg.hidden_nodes
    return np.concatenate((np.zeros(m), np.full(m, cfg.initial_width),
                           initial_centres(seed, m, cfg.centre_spread).ravel()))


# -- kernels ----------------------------------------------------------------------------------------

@njit(cache=True)
def _clip(v, lo, hi):
    """lo if v < lo, hi if v > hi, else v (NaN stays NaN)."""
    return lo if v < lo else hi if v > hi else v


@njit(cache=True)
def _pairwise_block(a, start, n):
    """numpy's pairwise sum of a[start:start + n] for n <= 128: below 8 terms from left to right,
    else eight running sums combined pairwise, then the rest from left to right."""
    if n < 8:
        s = 0.0
        for i in range(start, start + n):
            s += a[i]
        return s
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    end = n - n % 8
    for i in range(start + 8, start + end, 8):
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
    s = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for i in range(start + end, start + n):
        s += a[i]
    return s


@njit(cache=True)
def pairwise_sum(a, start, n):
    """Σ a[start:start + n] in numpy's order for a contiguous float64 sum: blocks of <= 128 terms
    (:func:`_pairwise_block`); longer runs split in two halves at a multiple of 8, summed as
    (first half) + (second half). The halving is an explicit stack, not a recursive call (numba's
    cache cannot reload recursive functions)."""
    if n <= 128:
        return _pairwise_block(a, start, n)
    f_start = np.empty(64, dtype=np.int64)
    f_n = np.empty(64, dtype=np.int64)
    f_phase = np.zeros(64, dtype=np.int64)
    vals = np.empty(64)
    top, nv = 0, 0
    f_start[0], f_n[0] = start, n
    while top >= 0:
        s, k = f_start[top], f_n[top]
        if k <= 128:
            vals[nv] = _pairwise_block(a, s, k)
            nv += 1
            top -= 1
            continue
        half = k // 2
        half -= half % 8
        if f_phase[top] == 0:
            f_phase[top] = 1
            top += 1
            f_start[top], f_n[top], f_phase[top] = s, half, 0
        elif f_phase[top] == 1:
            f_phase[top] = 2
            top += 1
            f_start[top], f_n[top], f_phase[top] = s + half, k - half, 0
        else:
            vals[nv - 2] = vals[nv - 2] + vals[nv - 1]
            nv -= 1
            top -= 1
    return vals[0]


@njit(cache=True)
def _gaussians(x, x0, th, m, diff, d2, inv_b2, h):
    """Eq. (19) at x = x[x0:x0 + 5]: diff_ji = x_i − c_ji, d2_j = ‖x − c_j‖², 1/b_j², h_j."""
    c0 = 2 * m
    for j in range(m):
        s = 0.0                         # numpy's sum of five terms: left to right
        for i in range(N_INPUTS):
            d = x[x0 + i] - th[c0 + N_INPUTS * j + i]
            diff[N_INPUTS * j + i] = d
            s += d * d
        d2[j] = s
        b = th[m + j]
        inv_b2[j] = 1.0 / (b * b)
        h[j] = math.exp(-0.5 * s * inv_b2[j])


@njit(cache=True)
def _make_x(g0, g1, g2, e, e_integral, e_rate, e_n, y_n, lim, su, dst, d0):
    """Eq. (26) into dst[d0:d0 + 5]: x = (p, i, d, e, y_out) normalised and clipped, p = g0·e / su, ..."""
    dst[d0] = _clip(g0 * e / su, -lim, lim)
    dst[d0 + 1] = _clip(g1 * e_integral / su, -lim, lim)
    dst[d0 + 2] = _clip(g2 * e_rate / su, -lim, lim)
    dst[d0 + 3] = e_n
    dst[d0 + 4] = y_n


@njit(cache=True)
def _diverge(r, id_err, keep, fb0, fb1, fb2, e, ei, ed, e_n, y_n, yv, lim, su,
             theta, dtheta, fstate, istate, theta0, init_row, out):
    """Reset row r to its initial state (θ0, k1 = 0, no pair, counter 0), count it and fall back to
    the fuzzy gains; ``keep``: this tick (x formed with the fallback gains, y_out) is the next pair."""
    theta[r, :] = theta0[init_row[r], :]
    dtheta[r, :] = 0.0
    for k in range(S_EFFECTIVE_STEP):
        fstate[r, k] = 0.0
    istate[r, I_HAS_PREV] = 0
    istate[r, I_OVER] = 0
    istate[r, I_RESETS] += 1
    if keep:
        _make_x(fb0, fb1, fb2, e, ei, ed, e_n, y_n, lim, su, fstate[r], S_X_PREV)
        fstate[r, S_Y_PREV] = yv
        istate[r, I_HAS_PREV] = 1
    out[r, O_GAINS] = fb0
    out[r, O_GAINS + 1] = fb1
    out[r, O_GAINS + 2] = fb2
    out[r, O_K1] = 0.0
    out[r, O_K1 + 1] = 0.0
    out[r, O_K1 + 2] = 0.0
    out[r, O_XI] = 0.0
    out[r, O_ID_ERR] = id_err


# What _identify tells the row loop (the _diverge calls of its three ways out).
IDENTIFIED, DIVERGED, DIVERGED_OVER = 0, 1, 2


@njit(cache=True)
def _identify(p, th, dth, fs, ist, yv, dt, m, g, old, diff, d2, inv_b2, h):
    """Step 1 of a row, the identifier: learn the pair (x(k-1), y_out(k)), eq. (19)-(24), updating
    θ (``th``), its last step (``dth``) and the over-threshold count (``ist``). Returns
    (identification error, IDENTIFIED / DIVERGED / DIVERGED_OVER: the error stayed over the
    divergence threshold for the set number of ticks)."""
    n_theta = th.shape[0]
    c0 = 2 * m
    lim = p[P_INPUT_CLIP]
    _gaussians(fs, S_X_PREV, th, m, diff, d2, inv_b2, h)
    y_m = 0.0
    for j in range(m):
        y_m += th[j] * h[j]
    err_v = (yv - fs[S_Y_PREV]) / dt - y_m
    id_err = dt * err_v
    if not math.isfinite(id_err):
        return 0.0, DIVERGED
    thr = p[P_DIVERGENCE_ERROR]
    if abs(id_err) > thr:
        ist[I_OVER] += 1
        if ist[I_OVER] >= p[P_DIVERGENCE_TICKS]:
            return id_err, DIVERGED_OVER
    else:
        ist[I_OVER] = 0
    # g = (∂y_m/∂w, ∂y_m/∂b, ∂y_m/∂c), eq. (22)-(24)
    for j in range(m):
        whb = th[j] * h[j] * inv_b2[j]
        g[j] = h[j]
        g[m + j] = whb * d2[j] * (1.0 / th[m + j])
        for i in range(N_INPUTS):
            g[c0 + N_INPUTS * j + i] = whb * diff[N_INPUTS * j + i]
    norm2 = 0.0
    for k in range(n_theta):
        norm2 += g[k] * g[k]
    mu = p[P_LEARNING_RATE]
    if mu * norm2 > p[P_MAX_STEP]:
        mu = p[P_MAX_STEP] / norm2           # normalised step: mu_k |g|^2 <= s < 2
    fs[S_EFFECTIVE_STEP] = mu * norm2
    thr_v = thr / dt
    err_c = _clip(err_v, -thr_v, thr_v)
    step = mu * err_c
    alpha = p[P_MOMENTUM]
    # σ- and e-modification of the weights: w decays at σ_w + σ_e |err| (1.0 exactly without leakage)
    keep_w = math.exp(-(p[P_WEIGHT_LEAK] + p[P_WEIGHT_EMOD] * abs(err_c)) * dt)
    for k in range(n_theta):
        old[k] = th[k]
        th[k] = (th[k] * keep_w if k < m else th[k]) + (step * g[k] + alpha * dth[k])
    mw = p[P_MIN_WIDTH]
    for j in range(m, c0):
        if th[j] < mw:
            th[j] = mw
    for k in range(c0, n_theta):
        if th[k] > lim:
            th[k] = lim
        if th[k] < -lim:
            th[k] = -lim
    if not math.isfinite(pairwise_sum(th, 0, n_theta)):
        return id_err, DIVERGED
    for k in range(n_theta):
        dth[k] = th[k] - old[k]
    return id_err, IDENTIFIED


@njit(cache=True)
def _jacobian(th, x, m, su, diff, d2, inv_b2, h):
    """Step 2, the Jacobian at the current input ``x`` (formed with the gains of the last tick),
    eq. (25): ξ = (1/3) Σ_{i≤3} Σ_j w_j h_j (c_ji − x_i) / b_j², chain rule through su; not
    clipped (non-finite: the caller resets the row)."""
    c0 = 2 * m
    _gaussians(x, 0, th, m, diff, d2, inv_b2, h)
    wc = 0.0
    for j in range(m):
        h[j] = th[j] * h[j] * inv_b2[j]      # w_j h_j / b_j^2
        k = c0 + N_INPUTS * j
        wc += h[j] * (th[k] + th[k + 1] + th[k + 2])
    xi = wc - pairwise_sum(h, 0, m) * (x[0] + x[1] + x[2])
    return xi / (3.0 * su)


@njit(cache=True)
def _compensate(p, fs, k0, gp, e_n, xi, x, dt, out_row):
    """Step 3, the gain compensation of eq. (27): k1 accumulates, leaks and stays bounded; ``gp``
    the PID gains applied last tick, ``k0`` the fuzzy gains; writes k1 and the gains used."""
    e = e_n * p[P_ERROR_SCALE]
    common = dt * e * xi * p[P_COMMAND_SCALE]
    leak = math.exp(-(p[P_LEAK] + p[P_K1_EMOD] * abs(e)) * dt)   # σ-modification, plus e-modification
    for n in range(3):
        gmax = p[P_GAIN_MAX + n]
        dk = p[P_ETA + n] * common * x[n]
        if (dk > 0.0 and gp[n] >= gmax) or (dk < 0.0 and gp[n] <= 0.0):
            dk = 0.0  # no integration further into gain saturation
        kn = _clip(fs[S_K1 + n] * leak + dk, p[P_K1_MIN + n], p[P_K1_MAX + n])
        fs[S_K1 + n] = kn
        out_row[O_K1 + n] = kn
        out_row[O_GAINS + n] = _clip(k0[n] + kn, 0.0, gmax)


@njit(cache=True)
def rbf_step_rows(inputs, dt, params, theta, dtheta, fstate, istate, theta0, init_row, out):
    """One tick of every row, kernel over rows (eq. 19-27 as corrected in the module docstring):
    the identifier (:func:`_identify`), the Jacobian (:func:`_jacobian`), the compensation
    (:func:`_compensate`); a row whose numbers diverge is reset (:func:`_diverge`).

    ``inputs`` (N, 7): e, ∫e, ė, y_out, kp0, ki0, kd0 (k0 finite: the caller checks); ``dt`` > 0 the
    tick period; ``params`` (N, N_PARAMS) from :func:`param_row`; state, updated in place: ``theta``
    and ``dtheta`` (N, 7m) θ = (w, b, c) and θ(t−1) − θ(t−2), ``fstate`` (N, N_FSTATE), ``istate``
    (N, 3); ``theta0[init_row[r]]`` the initial θ of row r. Writes ``out`` (N, 8): gains used, k1,
    ξ, identification error.
    """
    n_theta = theta.shape[1]
    m = n_theta // 7
    work = np.empty(2 * n_theta + 8 * m + N_INPUTS)
    g = work[:n_theta]                              # ∂y_m/∂θ, the layout of θ
    old = work[n_theta:2 * n_theta]                 # θ before the update
    diff = work[2 * n_theta:2 * n_theta + 5 * m]
    d2 = work[2 * n_theta + 5 * m:2 * n_theta + 6 * m]
    inv_b2 = work[2 * n_theta + 6 * m:2 * n_theta + 7 * m]
    h = work[2 * n_theta + 7 * m:2 * n_theta + 8 * m]
    x = work[2 * n_theta + 8 * m:]
    gp = np.empty(3)
    for r in range(inputs.shape[0]):
        p = params[r]
        th = theta[r]
        fs = fstate[r]
        e, ei, ed, yv = inputs[r, 0], inputs[r, 1], inputs[r, 2], inputs[r, 3]
        kp0, ki0, kd0 = inputs[r, 4], inputs[r, 5], inputs[r, 6]
        gm0, gm1, gm2 = p[P_GAIN_MAX], p[P_GAIN_MAX + 1], p[P_GAIN_MAX + 2]
        fb0, fb1, fb2 = _clip(kp0, 0.0, gm0), _clip(ki0, 0.0, gm1), _clip(kd0, 0.0, gm2)
        lim = p[P_INPUT_CLIP]
        su, se = p[P_COMMAND_SCALE], p[P_ERROR_SCALE]
        if not (math.isfinite(e) and math.isfinite(ei) and math.isfinite(ed) and math.isfinite(yv)):
            _diverge(r, 0.0, False, fb0, fb1, fb2, e, ei, ed, 0.0, 0.0, yv, lim, su,
                     theta, dtheta, fstate, istate, theta0, init_row, out)
            continue
        e_n = _clip(e / se, -lim, lim)
        y_n = _clip(yv / p[P_POSITION_SCALE], -lim, lim)

        id_err = 0.0
        constant = p[P_CONSTANT] != 0.0
        if istate[r, I_HAS_PREV] != 0 and not constant:
            id_err, outcome = _identify(p, th, dtheta[r], fs, istate[r], yv, dt, m, g, old, diff, d2, inv_b2, h)
            if outcome != IDENTIFIED:
                _diverge(r, id_err, outcome == DIVERGED_OVER, fb0, fb1, fb2, e, ei, ed, e_n, y_n, yv, lim, su,
                         theta, dtheta, fstate, istate, theta0, init_row, out)
                continue

        gp[0] = _clip(kp0 + fs[S_K1], 0.0, gm0)
        gp[1] = _clip(ki0 + fs[S_K1 + 1], 0.0, gm1)
        gp[2] = _clip(kd0 + fs[S_K1 + 2], 0.0, gm2)
        _make_x(gp[0], gp[1], gp[2], e, ei, ed, e_n, y_n, lim, su, x, 0)
        if constant:  # the ablation: the identifier bypassed, xi a fixed number
            xi = p[P_CONSTANT_JACOBIAN]
        else:
            xi = _jacobian(th, x, m, su, diff, d2, inv_b2, h)
            if not math.isfinite(xi):
                _diverge(r, id_err, False, fb0, fb1, fb2, e, ei, ed, e_n, y_n, yv, lim, su,
                         theta, dtheta, fstate, istate, theta0, init_row, out)
                continue
            xi = _clip(xi, p[P_JACOBIAN_LO], p[P_JACOBIAN_MAX])
        _compensate(p, fs, inputs[r, 4:7], gp, e_n, xi, x, dt, out[r])
        out[r, O_XI] = xi
        out[r, O_ID_ERR] = id_err
        _make_x(out[r, O_GAINS], out[r, O_GAINS + 1], out[r, O_GAINS + 2], e, ei, ed, e_n, y_n, lim, su,
                fs, S_X_PREV)
        fs[S_Y_PREV] = yv
        istate[r, I_HAS_PREV] = 1


# -- the two users of the kernel --------------------------------------------------------------------

def _check_dt(dt_s) -> float:
    dt = float(dt_s)
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt_s must be finite and positive (got {dt_s!r})")
    return dt


class RbfGainCompensator:
    """Online RBF identifier + eq. (27) gain compensation for one axis: one row of
    :func:`rbf_step_rows`.

    ``config`` may be replaced between ticks (the gain schedule raises ``gain_max``); the initial
    parameters, drawn at construction, and ``hidden_nodes`` stay those of the first config.
    """

    def __init__(self, config: RbfConfig, seed: int | None = None):
        self._seed = config.seed if seed is None else int(seed)
        self._theta0 = initial_theta(config, self._seed)[None, :]
        self._init_row = np.zeros(1, dtype=np.int64)
        self._theta = self._theta0.copy()
        self._dtheta = np.zeros_like(self._theta0)
        self._fstate = np.zeros((1, N_FSTATE))
        self._istate = np.zeros((1, 3), dtype=np.int64)
        self._inputs = np.zeros((1, N_IN))
        self._out = np.zeros((1, N_OUT))
        self.config = config

    @property
    def config(self) -> RbfConfig:
        return self._config

    @config.setter
    def config(self, config: RbfConfig) -> None:
        self._config = config
        self._params = param_row(config)[None, :]

    @property
    def resets(self) -> int:
        return int(self._istate[0, I_RESETS])

    @property
    def last_effective_step(self) -> float:
        """mu_k * |d y_m / d theta|^2 of the last identifier update."""
        return float(self._fstate[0, S_EFFECTIVE_STEP])

    def reset(self) -> None:
        """Back to the initial state (new flight): identifier, k1 = 0, reset count 0."""
        self._theta[:] = self._theta0
        self._dtheta[:] = 0.0
        self._fstate[:] = 0.0
        self._istate[:] = 0

    @property
    def centres(self) -> np.ndarray:
        m = self._config.hidden_nodes
        return self._theta[0, 2 * m:].reshape(m, N_INPUTS).copy()

    @property
    def widths(self) -> np.ndarray:
        m = self._config.hidden_nodes
        return self._theta[0, m:2 * m].copy()

    @property
    def weights(self) -> np.ndarray:
        return self._theta[0, :self._config.hidden_nodes].copy()

    def step(self, e: float, e_integral: float, e_rate: float, y_out: float,
             k0: Sequence[float], dt_s: float) -> RbfStep:
        """Compensation for position error ``e`` (m), ``∫e`` (m s), ``ė`` (m/s), measured
        position ``y_out`` (m), fuzzy gains ``k0 = (kp0, ki0, kd0)`` and tick period ``dt_s``."""
        kp0, ki0, kd0 = k0
        kp0, ki0, kd0 = float(kp0), float(ki0), float(kd0)
        if not (math.isfinite(kp0) and math.isfinite(ki0) and math.isfinite(kd0)):
            bad = next(i for i, v in enumerate((kp0, ki0, kd0)) if not math.isfinite(v))
            raise ValueError(f"k0[{bad}] must be finite (got {(kp0, ki0, kd0)[bad]!r})")
        dt = _check_dt(dt_s)
        self._inputs[0] = (float(e), float(e_integral), float(e_rate), float(y_out), kp0, ki0, kd0)
        rbf_step_rows(self._inputs, dt, self._params, self._theta, self._dtheta, self._fstate, self._istate,
                      self._theta0, self._init_row, self._out)
        g0, g1, g2, k10, k11, k12, xi, id_err = self._out[0].tolist()
        return RbfStep((k10, k11, k12), (g0, g1, g2), xi, id_err, int(self._istate[0, I_RESETS]))


class BatchRbfGainCompensator:
    """Online RBF identifier + eq. (27) gain compensation for M rows, :func:`rbf_step_rows` over all
    of them; row r equals ``RbfGainCompensator(configs[r], seed=seeds[r])``. A row is one (vehicle,
    axis) channel. All rows share ``hidden_nodes`` (the shape of θ) and ``jacobian_source``; every
    other field of :class:`RbfConfig` may differ per row. Rows with equal initial networks (seed,
    hidden_nodes, centre_spread, initial_width) share one copy of θ0.
    """

    def __init__(self, configs: Sequence[RbfConfig], seeds: Sequence[int | None]):
        configs = list(configs)
        seeds = list(seeds)
        if not configs:
            raise ValueError("a batch needs at least one row")
        if len(seeds) != len(configs):
            raise ValueError(f"one seed per row: {len(configs)} configs, {len(seeds)} seeds")
        for name in ("hidden_nodes", "jacobian_source"):
            values = {getattr(c, name) for c in configs}
            if len(values) > 1:
                raise ValueError(f"rbf.{name} must be equal on all rows (got {sorted(values)})")
        self._configs = configs
        self._seeds = [c.seed if s is None else int(s) for c, s in zip(configs, seeds)]
        self._params = np.array([param_row(c) for c in configs])
        table: dict[tuple, int] = {}
        init_row = []
        for c, s in zip(configs, self._seeds):
            init_row.append(table.setdefault((s, c.centre_spread, c.initial_width), len(table)))
        self._theta0 = np.empty((len(table), 7 * configs[0].hidden_nodes))
        for (s, spread, width), i in table.items():
            self._theta0[i] = initial_theta(RbfConfig(hidden_nodes=configs[0].hidden_nodes, centre_spread=spread,
                                                      initial_width=width), s)
        self._init_row = np.array(init_row, dtype=np.int64)
        n = len(configs)
        self._theta = self._theta0[self._init_row]
        self._dtheta = np.zeros_like(self._theta)
        self._fstate = np.zeros((n, N_FSTATE))
        self._istate = np.zeros((n, 3), dtype=np.int64)
        self._inputs = np.zeros((n, N_IN))

    # -- state ------------------------------------------------------------
    @property
    def size(self) -> int:
        return len(self._configs)

    @property
    def configs(self) -> list[RbfConfig]:
        return self._configs

    @property
    def hidden_nodes(self) -> int:
        return self._configs[0].hidden_nodes

    @property
    def resets(self) -> np.ndarray:
        """(M,) resets of each row (a view of the state)."""
        return self._istate[:, I_RESETS]

    @property
    def last_effective_step(self) -> np.ndarray:
        """(M,) mu_k |d y_m / d theta|^2 of each row's last identifier update (a view of the state)."""
        return self._fstate[:, S_EFFECTIVE_STEP]

    def reset(self) -> None:
        """Back to the initial state (new flight) on every row: identifier, k1 = 0, reset count 0."""
        self._theta[:] = self._theta0[self._init_row]
        self._dtheta[:] = 0.0
        self._fstate[:] = 0.0
        self._istate[:] = 0

    @property
    def centres(self) -> np.ndarray:
        """(M, m, 5) centres c_j of each row (the scalar's ``centres`` layout)."""
        m = self.hidden_nodes
        return self._theta[:, 2 * m:].reshape(-1, m, N_INPUTS).copy()

    @property
    def widths(self) -> np.ndarray:
        """(M, m) widths b_j."""
        m = self.hidden_nodes
        return self._theta[:, m:2 * m].copy()

    @property
    def weights(self) -> np.ndarray:
        """(M, m) output weights w_j."""
        return self._theta[:, :self.hidden_nodes].copy()

    @property
    def k1(self) -> np.ndarray:
        """(M, 3) compensation (kp1, ki1, kd1) of the last tick."""
        return self._fstate[:, S_K1:S_K1 + 3].copy()

    @property
    def state_bytes_per_row(self) -> int:
        """Bytes of per-row state: θ and its last step (2·7m floats), k1, x(k-1), y_out(k-1) and the
        last effective step (10 floats), the pair flag, the divergence counter and the reset count
        (3 int64), the parameter row and the index of the row's θ0 (θ0 itself, shared by rows with
        equal initial networks, not counted)."""
        return (2 * 7 * self.hidden_nodes + N_FSTATE + N_PARAMS) * 8 + 3 * 8 + 8

    def take(self, index) -> "BatchRbfGainCompensator":
        """A compensator of the rows ``index`` (int array, in that order), their state carried over."""
        index = check_index(index, self.size)
        new = object.__new__(BatchRbfGainCompensator)
        new._configs = [self._configs[i] for i in index.tolist()]
        new._seeds = [self._seeds[i] for i in index.tolist()]
        new._theta0 = self._theta0
        for name in ("_params", "_init_row", "_theta", "_dtheta", "_fstate", "_istate", "_inputs"):
            setattr(new, name, np.ascontiguousarray(getattr(self, name)[index]))
        return new

    # -- one tick ---------------------------------------------------------
    def step(self, e, e_integral, e_rate, y_out, k0, dt_s: float):
        """One tick of every row: position error ``e`` (m), ``∫e`` (m s), ``ė`` (m/s), measured
        position ``y_out`` (m), each (M,), fuzzy gains ``k0`` (M, 3) and the tick period ``dt_s``.

        Returns ``(gains, k1, rbf_jacobian, identification_error, resets)``: (M, 3), (M, 3), (M,),
        (M,), (M,) int, row r equal to the fields of the scalar's RbfStep.
        """
        n = self.size
        inputs = self._inputs
        inputs[:, 4:7] = np.asarray(k0, dtype=float).reshape(n, 3)
        finite_k0 = np.isfinite(inputs[:, 4:7])
        first = None
        if not finite_k0.all():
            first = int(np.flatnonzero(~finite_k0.all(axis=1))[0])
        if first is None or first > 0:
            dt = _check_dt(dt_s)
        if first is not None:
            col = int(np.flatnonzero(~finite_k0[first])[0])
            raise ValueError(f"k0[{col}] must be finite (got {float(inputs[first, 4 + col])!r}) (row {first})")
        for i, v in enumerate((e, e_integral, e_rate, y_out)):
            inputs[:, i] = v
        out = np.empty((n, N_OUT))
        rbf_step_rows(inputs, dt, self._params, self._theta, self._dtheta, self._fstate, self._istate,
                      self._theta0, self._init_row, out)
        return (out[:, O_GAINS:O_GAINS + 3], out[:, O_K1:O_K1 + 3], out[:, O_XI], out[:, O_ID_ERR],
                self._istate[:, I_RESETS].copy())
