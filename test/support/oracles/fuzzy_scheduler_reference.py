"""The Mamdani inference of paper §III (eq. 17-18) in plain Python/numpy: the oracle of
rfpid_control.fuzzy_scheduler's kernel.

Eq. (18): x = e / κ (κ = q / p) saturated at the universe edge ±p; μ of every input set (trapezoids,
membership.trapezoid's branches); a rule fires with α = min(μ_e, μ_ec); each consequent set is clipped
at α (min implication), the clipped sets are joined by max, and the crisp gain is the centroid of eq. (17),
∫u δ(u) du / ∫δ(u) du, by the trapezoid rule on ``GRID_POINTS`` samples of each output universe; an empty
aggregate gives the midpoint. Output = scale × (lo + span × centroid). The pre-kernel FuzzyGainScheduler,
arithmetic unchanged (its grid sums are numpy dot products).
"""

from __future__ import annotations

import numpy as np

GRID_POINTS = 481
OUTPUTS = ("kp0", "ki0", "kd0")


def reference_trapezoid(x: float, a: float, b: float, c: float, d: float) -> float:
    """Membership of ``x`` in the trapezoid ``(a, b, c, d)``."""
    if x < a or x > d:
        return 0.0
    if x < b:
        return (x - a) / (b - a)
    if x <= c:
        return 1.0
    return (d - x) / (d - c)


def reference_trapezoid_grid(x: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    """Membership of every point of ``x`` (numpy masks)."""
    x = np.asarray(x, dtype=float)
    y = np.zeros_like(x)
    rise = (x > a) & (x < b)
    y[rise] = (x[rise] - a) / (b - a)
    fall = (x > c) & (x < d)
    y[fall] = (d - x[fall]) / (d - c)
    y[(x >= b) & (x <= c)] = 1.0
    return y


class ReferenceFuzzyGainScheduler:
    """(kp0, ki0, kd0) from (e, ec) by clip-and-max on the centroid grid; ``rule_activations`` of the last call.

    ``rule_base`` is an rfpid_control.fuzzy_scheduler.RuleBase (plain data); ``config`` a FuzzySchedulerConfig.
    """

    def __init__(self, rule_base, config):
        v = rule_base.variables
        self._e_in = (v["e"].hi / config.e_range_m, v["e"].lo, v["e"].hi, v["e"].set_points)
        self._ec_in = (v["ec"].hi / config.ec_range_mps, v["ec"].lo, v["ec"].hi, v["ec"].set_points)
        self._pairs = [(v["e"].index(r.e), v["ec"].index(r.ec)) for r in rule_base.rules]
        outs = [v[name] for name in OUTPUTS]
        n_sets = max(len(o.set_names) for o in outs)
        u = np.linspace(0.0, 1.0, GRID_POINTS)
        self._grid_mu = np.zeros((len(outs), n_sets, GRID_POINTS))
        for o, var in enumerate(outs):
            for k, pts in enumerate(var.set_points):
                self._grid_mu[o, k] = reference_trapezoid_grid(var.lo + (var.hi - var.lo) * u, *pts)
        self._consequent = np.array([[var.index(getattr(r, var.name)) for r in rule_base.rules] for var in outs])
        self._rows = np.arange(len(outs))[:, None]
        w = np.full(GRID_POINTS, 1.0 / (GRID_POINTS - 1))
        w[[0, -1]] *= 0.5  # trapezoid-rule weights
        self._moments = np.stack([w * u, w], axis=1)
        scales = (config.kp_scale, config.ki_scale, config.kd_scale)
        self._out = [(var.lo, var.hi - var.lo, scale) for var, scale in zip(outs, scales)]
        self.rule_activations = np.zeros(len(rule_base.rules))

    @property
    def output_max(self) -> tuple[float, float, float]:
        kp, ki, kd = (scale * (lo + span) for lo, span, scale in self._out)
        return kp, ki, kd

    def memberships(self, e: float, ec: float) -> tuple[list[float], list[float]]:
        return self._fuzzify(e, "e", self._e_in), self._fuzzify(ec, "ec", self._ec_in)

    def infer(self, e: float, ec: float) -> tuple[float, float, float]:
        mu_e, mu_ec = self.memberships(e, ec)
        alpha = np.array([min(mu_e[i], mu_ec[j]) for i, j in self._pairs])
        self.rule_activations = alpha
        fired = np.flatnonzero(alpha)
        if fired.size:
            clipped = np.minimum(alpha[fired][None, :, None], self._grid_mu[self._rows, self._consequent[:, fired]])
            sums = (clipped.max(axis=1) @ self._moments).tolist()
        else:
            sums = [(0.0, 0.0)] * len(self._out)
        gains = []
        for (moment, area), (lo, span, scale) in zip(sums, self._out):
            centroid = moment / area if area > 0.0 else 0.5  # eq. (17); empty aggregate -> midpoint
            gains.append(scale * (lo + span * centroid))
        kp0, ki0, kd0 = gains
        return kp0, ki0, kd0

    @staticmethod
    def _fuzzify(value: float, name: str, spec) -> list[float]:
        gain, lo, hi, set_points = spec
        x = float(value)
        if x != x:
            raise ValueError(f"fuzzy scheduler input {name} is NaN")
        x = min(max(x * gain, lo), hi)
        return [reference_trapezoid(x, *p) for p in set_points]
