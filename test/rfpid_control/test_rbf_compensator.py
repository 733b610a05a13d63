"""RBF online gain compensator (paper §IV, eq. 19-27): identifier, Jacobian, bounds, resets."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.rbf_compensator_reference import ReferenceRbfGainCompensator
from plain_python import load_without_jit
from repo_paths import CONFIG_DIR

from rfpid_common.parameter_spec import ConfigError
from rfpid_control.rbf_compensator import SPECS, BatchRbfGainCompensator, RbfConfig, RbfGainCompensator, RbfStep

CONFIG = CONFIG_DIR / "controller.yaml"
DT = 0.02  # 50 Hz position loop (config/timing.yaml)


def make(seed=None, **over) -> RbfGainCompensator:
    return RbfGainCompensator(RbfConfig.from_params({"rbf": over}), seed=seed)


def velocity_map(u: float) -> float:
    """Smooth, monotone 'plant': mean axis velocity over the next tick for command u (m/s)."""
    return 1.2 * math.tanh(u / 1.5)


def velocity_map_slope(u: float) -> float:
    return 0.8 / math.cosh(u / 1.5) ** 2


def learn_online(comp: RbfGainCompensator, n: int, seed: int):
    """Seeded smooth error signals and fuzzy-like k0; y_out(k) = y_out(k-1) + T f(u(k-1)).

    u is the velocity command with the gains the compensator returned (the applied gains).
    Returns |identification_error|, rbf_jacobian and the true slope f'(u) at each tick.
    """
    rng = np.random.default_rng(seed)
    z = np.zeros(3)
    y, u_prev = 0.0, None
    errs, jac, slope = [], [], []
    for _ in range(n):
        z = 0.95 * z + math.sqrt(1 - 0.95**2) * rng.normal(size=3) * (0.5, 0.5, 1.0)
        e, e_int, e_rate = (float(v) for v in z)
        k0 = (1.0 + 2.0 * math.tanh(abs(e)), 0.3 + 0.3 * math.tanh(abs(e_int)), 0.2 + 0.3 * math.tanh(abs(e_rate)))
        if u_prev is not None:
            y += DT * velocity_map(u_prev)
        r = comp.step(e, e_int, e_rate, y, k0, DT)
        u_prev = r.gains[0] * e + r.gains[1] * e_int + r.gains[2] * e_rate
        errs.append(abs(r.identification_error))
        jac.append(r.rbf_jacobian)
        slope.append(velocity_map_slope(u_prev))
    return np.array(errs), np.array(jac), np.array(slope)


# -- configuration ----------------------------------------------------------------------------

def test_dataclass_defaults_equal_spec_defaults():
    assert RbfConfig() == RbfConfig.from_params({})


def test_yaml_parses_and_lists_every_parameter():
    data = yaml.safe_load(CONFIG.read_text())["position_loop"]["ros__parameters"]
    cfg = RbfConfig.from_params(data)
    assert cfg.hidden_nodes == 8
    assert {f"rbf.{k}" for k in data["rbf"]} == {s.name for s in SPECS}


@pytest.mark.parametrize("key, value", [
    ("learning_rate", -0.1), ("learning_rate", math.nan), ("learning_rate", math.inf), ("learning_rate", 1),
    ("momentum", 1.0), ("momentum", -0.01), ("hidden_nodes", 0), ("hidden_nodes", 8.0),
    ("max_effective_step", 2.0), ("max_effective_step", 0.0), ("min_width", 0.0), ("eta_p", -1.0),
    ("command_scale_mps", 0.0), ("divergence_ticks", 0), ("seed", -1), ("jacobian_sign_prior", 1),
])
def test_bad_value_raises_config_error_naming_key(key, value):
    with pytest.raises(ConfigError) as err:
        RbfConfig.from_params({"rbf": {key: value}})
    assert err.value.key == f"rbf.{key}"
    assert f"rbf.{key}" in str(err.value)


@pytest.mark.parametrize("over, key", [
    ({"min_width": 1.0, "initial_width": 0.5}, "rbf.min_width"),
    ({"jacobian_min": 2.0, "jacobian_max": 1.0}, "rbf.jacobian_min"),
    ({"centre_spread": 4.0, "input_clip": 3.0}, "rbf.centre_spread"),
    ({"k1_min": [0.1, -0.5, -0.5]}, "rbf.k1_min[0]"),
    ({"k1_max": [1.0, -0.1, 0.5]}, "rbf.k1_max[1]"),
    ({"gain_max": [5.0, 2.0]}, "rbf.gain_max"),
    ({"learning_rat": 0.3}, "rbf.learning_rat"),
])
def test_inconsistent_or_unknown_config_names_key(over, key):
    with pytest.raises(ConfigError) as err:
        RbfConfig.from_params({"rbf": over})
    assert err.value.key == key


# -- initial state, determinism ---------------------------------------------------------------

def test_centres_are_distinct_in_every_coordinate_and_seeded():
    a, b, c = make(seed=3), make(seed=3), make(seed=4)
    centres = a.centres
    assert centres.shape == (8, 5)
    for i in range(5):  # Latin hypercube: no two nodes share a coordinate (symmetry is broken)
        assert len(np.unique(centres[:, i])) == 8
    assert np.all(np.abs(centres) <= a.config.centre_spread)
    np.testing.assert_array_equal(centres, b.centres)
    assert not np.array_equal(centres, c.centres)
    from_config = RbfGainCompensator(RbfConfig.from_params({"rbf": {"seed": 3}}))  # seed=None: config.seed
    np.testing.assert_array_equal(from_config.centres, centres)


def test_same_seed_same_outputs():
    runs = []
    for _ in range(2):
        comp = make(seed=7)
        rng = np.random.default_rng(0)
        runs.append([comp.step(*rng.normal(size=4), (2.0, 0.3, 0.2), DT) for _ in range(300)])
    assert runs[0] == runs[1]


def test_reset_restores_a_fresh_compensator():
    comp, fresh = make(seed=1, jacobian_min=0.5), make(seed=1, jacobian_min=0.5)
    for k in range(50):
        comp.step(0.3, 0.1, -0.2, 0.01 * k, (2.0, 0.3, 0.2), DT)
    comp.reset()
    assert comp.resets == 0 and not comp.weights.any()
    assert comp.step(0.3, 0.1, -0.2, 1.0, (2.0, 0.3, 0.2), DT) == fresh.step(0.3, 0.1, -0.2, 1.0, (2.0, 0.3, 0.2), DT)


# -- identifier and Jacobian --------------------------------------------------------------------

def test_identifier_learns_a_static_map_online():
    """Mean |y_out - y_hat| over the last 200 ticks (4 s at 50 Hz) vs the first 200 of 15000.

    Measured: factor 6.0 with this seed (5.9-11.1 over seeds 0-7); the mean of the
    identification index of eq. (21), Υ = ½ err², falls by about 35×.
    """
    comp = make(seed=0)
    errs, _, _ = learn_online(comp, 15000, seed=100)
    errs = errs[1:]  # the first tick has no prediction
    first, last = errs[:200].mean(), errs[-200:].mean()
    assert first / last >= 5.0, (first, last)
    assert (errs[:200] ** 2).mean() / (errs[-200:] ** 2).mean() >= 20.0
    assert comp.resets == 0
    w = comp.weights
    assert np.ptp(w) > 0.0  # nodes learned different weights: symmetry broken


def test_jacobian_sign_on_monotone_map():
    """Without the sign prior, the raw bounded Jacobian is >= 0 on at least 98 % of the last 5000
    ticks (measured 99.4 %) and follows the true slope f'(u) (correlation measured 0.95)."""
    comp = make(seed=1, jacobian_sign_prior=False)
    _, jac, slope = learn_online(comp, 15000, seed=101)
    jac, slope = jac[-5000:], slope[-5000:]
    assert (jac >= 0.0).mean() >= 0.98
    assert np.corrcoef(jac, slope)[0, 1] >= 0.8
    assert np.all(np.abs(jac) <= comp.config.jacobian_max)


def test_sign_prior_bounds_jacobian():
    comp = make(seed=1, jacobian_min=0.05, jacobian_max=0.4)
    _, jac, _ = learn_online(comp, 2000, seed=3)
    assert np.all((jac >= 0.05) & (jac <= 0.4))


# -- bounds, stability ---------------------------------------------------------------------

finite = st.one_of(st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False),
                   st.sampled_from([1e300, -1e300, 0.0, 5e-324, -1e-300]))
GMAX = RbfConfig().gain_max
k0s = st.tuples(*(st.floats(0.0, g) for g in GMAX))
ticks = st.lists(st.tuples(finite, finite, finite, finite, k0s), min_size=1, max_size=30)


def assert_sane(r: RbfStep, cfg: RbfConfig) -> None:
    values = (*r.k1, *r.gains, r.rbf_jacobian, r.identification_error)
    assert all(math.isfinite(v) for v in values), r
    for n in range(3):
        assert 0.0 <= r.gains[n] <= cfg.gain_max[n]
        assert cfg.k1_min[n] <= r.k1[n] <= cfg.k1_max[n]


@settings(max_examples=150, deadline=None)
@given(ticks, st.floats(1e-4, 0.1), st.booleans())
def test_any_finite_inputs_give_finite_bounded_outputs(seq, dt, prior):
    comp = make(seed=2, jacobian_sign_prior=prior, jacobian_min=0.0)
    for e, e_int, e_rate, y, k0 in seq:
        assert_sane(comp.step(e, e_int, e_rate, y, k0, dt), comp.config)


@settings(max_examples=100, deadline=None)
@given(ticks, st.integers(0, 3), st.sampled_from([math.nan, math.inf, -math.inf]), k0s)
def test_non_finite_input_resets_and_falls_back_to_k0(seq, which, bad, k0):
    """Decision: an inf/NaN measurement is a divergence (reset, k1 = 0, gains = k0), not an error."""
    comp = make(seed=2, jacobian_min=0.3)
    for e, e_int, e_rate, y, k in seq:
        comp.step(e, e_int, e_rate, y, k, DT)
    before = comp.resets
    args = [0.1, 0.0, 0.0, 1.0]
    args[which] = bad
    r = comp.step(*args, k0, DT)
    assert_sane(r, comp.config)
    assert r.resets == before + 1 == comp.resets
    assert r.k1 == (0.0, 0.0, 0.0)
    assert r.gains == tuple(min(max(k, 0.0), g) for k, g in zip(k0, GMAX))
    assert r.identification_error == 0.0
    assert_sane(comp.step(0.1, 0.0, 0.0, 1.0, k0, DT), comp.config)


def test_non_finite_k0_or_bad_dt_raises_naming_it():
    comp = make()
    with pytest.raises(ValueError, match=r"k0\[1\]"):
        comp.step(0.1, 0.0, 0.0, 0.0, (1.0, math.nan, 0.0), DT)
    for dt in (0.0, -0.01, math.nan, math.inf):
        with pytest.raises(ValueError, match="dt_s"):
            comp.step(0.1, 0.0, 0.0, 0.0, (1.0, 0.1, 0.0), dt)


def test_divergence_resets_and_falls_back_to_fuzzy_gains():
    comp = make(seed=0, jacobian_min=0.5, divergence_ticks=5)
    k0 = (2.0, 0.3, 0.2)
    for k in range(100):  # persistent error: with xi >= 0.5 the compensation grows
        r = comp.step(0.5, 0.2 * k * DT, 0.0, 0.001 * k, k0, DT)
    assert r.k1[0] > 0.0 and r.gains != k0 and r.resets == 0
    initial_centres = make(seed=0).centres
    for k in range(5):  # position jumps of 100 m per tick: the one-tick prediction error is huge
        r = comp.step(0.5, 0.2, 0.0, 100.0 * (-1) ** k, k0, DT)
        if k < 4:
            assert r.resets == 0 and abs(r.identification_error) > 0.5
    assert r.resets == 1 == comp.resets
    assert r.k1 == (0.0, 0.0, 0.0) and r.gains == k0 and r.rbf_jacobian == 0.0
    assert not comp.weights.any()
    np.testing.assert_array_equal(comp.centres, initial_centres)
    r = comp.step(0.5, 0.2, 0.0, 100.0, k0, DT)  # learning resumes from the initial state
    assert_sane(r, comp.config)


@pytest.mark.parametrize("momentum", [0.0, 0.9])
def test_huge_learning_rate_stays_bounded(momentum):
    """μ = 1e9 would make μ‖∂y_m/∂θ‖² ≫ 2 (divergent); the normalised step caps it at 0.5."""
    comp = make(seed=0, learning_rate=1e9, momentum=momentum, eta_p=0.0, eta_i=0.0, eta_d=0.0,
                position_scale_m=1e9)  # constant network input: the same pair every tick
    y, errs = 0.0, []
    for _ in range(200):
        r = comp.step(0.4, 0.1, -0.3, y, (2.0, 0.3, 0.2), DT)
        errs.append(abs(r.identification_error))
        if len(errs) > 1:
            assert comp.last_effective_step == pytest.approx(comp.config.max_effective_step)
            assert comp.last_effective_step < 2.0
        assert all(np.isfinite(comp.weights))
        y += DT * 1.0  # target: 1 m/s
    assert comp.resets == 0
    if momentum == 0.0:  # each step removes half of the (linearised) error: monotone decay
        assert all(b <= a or b < 1e-12 for a, b in zip(errs[1:], errs[2:]))  # down to round-off
    else:  # heavy ball: an oscillating transient, still bounded (stable for step < 2(1 + α))
        assert max(errs[1:]) <= 2.0 * errs[1]
    assert errs[-1] < (1e-6 if momentum == 0.0 else 1e-3) * errs[1]  # heavy ball converges slower


def test_gain_saturation_and_leak():
    comp = make(seed=0, jacobian_min=0.5, k1_leak_per_s=0.5)
    gmax = comp.config.gain_max
    for _ in range(100):  # k0 at its maximum: k1 must not wind up into the saturation
        r = comp.step(0.5, 0.1, 0.1, 0.0, gmax, DT)
        assert r.gains == gmax and r.k1[0] <= 0.0
    for k in range(100):
        r = comp.step(0.5, 0.0, 0.0, 0.0, (1.0, 0.0, 0.0), DT)
    k1 = r.k1[0]
    assert k1 > 0.0
    for _ in range(50):  # zero error: no gradient, k1 decays toward the fuzzy gains
        r = comp.step(0.0, 0.0, 0.0, 0.0, (1.0, 0.0, 0.0), DT)
    assert r.k1[0] == pytest.approx(k1 * math.exp(-0.5 * 50 * DT))


# -- reset and divergence: the state they leave -------------------------------------------------

def test_reset_clears_the_effective_step_telemetry():
    comp, fresh = make(seed=1), make(seed=1)
    y = 0.0
    for _ in range(20):  # a target of 1 m/s: the identifier steps every tick after the first
        comp.step(0.3, 0.1, -0.2, y, (2.0, 0.3, 0.2), DT)
        y += DT
    assert comp.last_effective_step > 0.0
    comp.reset()
    assert comp.last_effective_step == 0.0 == fresh.last_effective_step


def test_divergence_reset_keeps_the_current_tick_as_the_next_training_pair():
    """A reset by divergence keeps this tick's input and y_out: the next tick already has a
    prediction. With the weights back at 0, y_m = 0 and ŷ(k) = y_out(k−1), so the identification
    error is the position change itself: 100.3 − 100 = 0.3 m (by hand, eq. 21 with y_m = 0)."""
    comp = make(seed=0, divergence_ticks=5)
    k0 = (2.0, 0.3, 0.2)
    comp.step(0.5, 0.2, 0.0, 0.0, k0, DT)
    for k in range(5):  # jumps of 100 m per tick: five ticks over the threshold, then the reset
        r = comp.step(0.5, 0.2, 0.0, 100.0 * (-1) ** k, k0, DT)
    assert r.resets == 1 and r.k1 == (0.0, 0.0, 0.0)
    r = comp.step(0.5, 0.2, 0.0, 100.3, k0, DT)  # the reset tick was at y_out = 100 (k = 4)
    assert r.identification_error == pytest.approx(0.3, abs=1e-9)
    assert r.resets == 1


# -- an independent oracle: the algorithm of the module docstring in plain Python --------------

class ReferenceRbf:
    """Eq. (19)-(27) as the module docstring states them, written with math and lists (no numpy,
    no code of the module): the identifier trained on (x(k-1), v̄(k)) with the normalised,
    error-clipped momentum step, widths >= min_width and centres in the input box; ξ = (1/3)
    Σ_{i<=3} ∂y_m/∂x_i / su at x(k) formed with the gains of the last tick, bounded; k1 += η T e ξ
    (p, i, d) after the leak, no integration into saturation, clipped; resets on divergence.
    Only the initial centres are taken from the compensator (its Latin hypercube is checked on
    its own). ``hits`` counts the branches taken, so a test can show it exercised each one."""

    def __init__(self, cfg: RbfConfig, centres):
        self.cfg = cfg
        self.c0 = [list(map(float, row)) for row in centres]
        self.resets = 0
        self.last_effective_step = 0.0
        self.hits = {k: 0 for k in ("train", "normalised", "plain", "width_clamp", "centre_clamp", "over",
                                    "reset_error", "reset_input", "xi_low", "xi_high", "sat_guard", "k1_clip")}
        self.restore()

    def restore(self):
        m = self.cfg.hidden_nodes
        self.w = [0.0] * m
        self.b = [self.cfg.initial_width] * m
        self.c = [row[:] for row in self.c0]
        self.dw, self.db, self.dc = [0.0] * m, [0.0] * m, [[0.0] * 5 for _ in range(m)]
        self.k1 = [0.0, 0.0, 0.0]
        self.x_prev, self.y_prev, self.over = None, 0.0, 0

    @staticmethod
    def clip(v, lo, hi):
        return min(max(v, lo), hi)

    def x_of(self, gains, e, ei, ed, y):
        cfg, L = self.cfg, self.cfg.input_clip
        su = cfg.command_scale_mps
        return [self.clip(gains[0] * e / su, -L, L), self.clip(gains[1] * ei / su, -L, L),
                self.clip(gains[2] * ed / su, -L, L), self.clip(e / cfg.error_scale_m, -L, L),
                self.clip(y / cfg.position_scale_m, -L, L)]

    def h(self, x):
        return [math.exp(-sum((x[i] - cj[i]) ** 2 for i in range(5)) / (2.0 * bj * bj))
                for cj, bj in zip(self.c, self.b)]

    def diverged(self, fallback, id_err, x_next=None, y=None):
        self.restore()
        self.resets += 1
        if x_next is not None:
            self.x_prev, self.y_prev = x_next, y
        return (0.0, 0.0, 0.0), tuple(fallback), 0.0, id_err, self.resets

    def step(self, e, ei, ed, y, k0, dt):
        cfg, L = self.cfg, self.cfg.input_clip
        gmax = cfg.gain_max
        fallback = [self.clip(float(k), 0.0, g) for k, g in zip(k0, gmax)]
        if not all(math.isfinite(v) for v in (e, ei, ed, y)):
            self.hits["reset_input"] += 1
            return self.diverged(fallback, 0.0)
        m = cfg.hidden_nodes
        id_err = 0.0
        if self.x_prev is not None and cfg.jacobian_source != "constant":
            self.hits["train"] += 1
            x = self.x_prev
            h = self.h(x)
            y_m = sum(wj * hj for wj, hj in zip(self.w, h))
            err = (y - self.y_prev) / dt - y_m          # v̄ − y_m
            id_err = dt * err                           # y_out − ŷ, ŷ = y_out(k−1) + T y_m
            if abs(id_err) > cfg.divergence_error_m:
                self.hits["over"] += 1
                self.over += 1
                if self.over >= cfg.divergence_ticks:
                    self.hits["reset_error"] += 1
                    return self.diverged(fallback, id_err, self.x_of(fallback, e, ei, ed, y), y)
            else:
                self.over = 0
            d2 = [sum((x[i] - self.c[j][i]) ** 2 for i in range(5)) for j in range(m)]
            gw = h                                                                     # (22)
            gb = [self.w[j] * h[j] * d2[j] / self.b[j] ** 3 for j in range(m)]         # (23)
            gc = [[self.w[j] * h[j] * (x[i] - self.c[j][i]) / self.b[j] ** 2 for i in range(5)]
                  for j in range(m)]                                                   # (24), corrected
            norm2 = sum(v * v for v in gw) + sum(v * v for v in gb) + sum(v * v for r in gc for v in r)
            mu = cfg.learning_rate
            if mu * norm2 > cfg.max_effective_step:
                self.hits["normalised"] += 1
                mu = cfg.max_effective_step / norm2
            else:
                self.hits["plain"] += 1
            self.last_effective_step = mu * norm2
            lim = cfg.divergence_error_m / dt
            step = mu * self.clip(err, -lim, lim)
            a = cfg.momentum
            new_w = [self.w[j] + step * gw[j] + a * self.dw[j] for j in range(m)]
            new_b = [self.b[j] + step * gb[j] + a * self.db[j] for j in range(m)]
            new_c = [[self.c[j][i] + step * gc[j][i] + a * self.dc[j][i] for i in range(5)] for j in range(m)]
            if any(v < cfg.min_width for v in new_b):
                self.hits["width_clamp"] += 1
            if any(abs(v) > L for r in new_c for v in r):
                self.hits["centre_clamp"] += 1
            new_b = [max(v, cfg.min_width) for v in new_b]
            new_c = [[self.clip(v, -L, L) for v in r] for r in new_c]
            self.dw = [n - o for n, o in zip(new_w, self.w)]
            self.db = [n - o for n, o in zip(new_b, self.b)]
            self.dc = [[n - o for n, o in zip(rn, ro)] for rn, ro in zip(new_c, self.c)]
            self.w, self.b, self.c = new_w, new_b, new_c
        g_prev = [self.clip(k + k1, 0.0, g) for k, k1, g in zip(k0, self.k1, gmax)]
        x = self.x_of(g_prev, e, ei, ed, y)
        if cfg.jacobian_source == "constant":
            xi = cfg.constant_jacobian
        else:
            h = self.h(x)
            # ∂y_m/∂x_i = Σ_j w_j h_j (c_ji − x_i) / b_j²  (25, corrected), averaged over i = p, i, d.
            xi = sum(self.w[j] * h[j] * (self.c[j][i] - x[i]) / self.b[j] ** 2 for j in range(m) for i in range(3))
            xi /= 3.0 * cfg.command_scale_mps
            lo = cfg.jacobian_min if cfg.jacobian_sign_prior else -cfg.jacobian_max
            if xi < lo:
                self.hits["xi_low"] += 1
            if xi > cfg.jacobian_max:
                self.hits["xi_high"] += 1
            xi = self.clip(xi, lo, cfg.jacobian_max)
        e_used = x[3] * cfg.error_scale_m                 # e, clipped like the network input
        leak = math.exp(-cfg.k1_leak_per_s * dt)
        k1, gains = [], []
        for n, eta in enumerate((cfg.eta_p, cfg.eta_i, cfg.eta_d)):
            dk = eta * dt * e_used * xi * (x[n] * cfg.command_scale_mps)   # η T e ξ (p, i, d)
            if dk > 0.0 and g_prev[n] >= gmax[n]:
                self.hits["sat_guard"] += 1
                dk = 0.0
            raw = self.k1[n] * leak + dk
            if not cfg.k1_min[n] <= raw <= cfg.k1_max[n]:
                self.hits["k1_clip"] += 1
            k1.append(self.clip(raw, cfg.k1_min[n], cfg.k1_max[n]))
            gains.append(self.clip(k0[n] + k1[n], 0.0, gmax[n]))
        self.k1 = k1
        self.x_prev, self.y_prev = self.x_of(gains, e, ei, ed, y), y
        return tuple(k1), tuple(gains), xi, id_err, self.resets


def drive(n, seed, dt=DT, jumps=(), bad=(), k0_of=None):
    """Seeded smooth signals and a plant y(k) = y(k-1) + T f(u(k-1)) closed through the gains the
    compensator returns; ``jumps``: ticks at which y_out jumps by 3 m, ``bad``: ticks with a NaN."""
    rng = np.random.default_rng(seed)
    z = np.zeros(3)
    state = {"y": 0.0, "u": None}
    for k in range(n):
        z = 0.95 * z + math.sqrt(1 - 0.95**2) * rng.normal(size=3) * (0.6, 0.6, 1.2)
        e, ei, ed = (float(v) for v in z)
        k0 = k0_of(e, ei, ed) if k0_of else (1.0 + 2.0 * math.tanh(abs(e)), 0.3 + 0.3 * math.tanh(abs(ei)),
                                              0.2 + 0.3 * math.tanh(abs(ed)))
        if state["u"] is not None:
            state["y"] += dt * velocity_map(state["u"])
        y = state["y"] + (3.0 * (-1) ** k if k in jumps else 0.0)
        if k in bad:
            e = math.nan
        gains = yield (e, ei, ed, y, k0)
        state["u"] = gains[0] * e + gains[1] * ei + gains[2] * ed if math.isfinite(e) else state["u"]


ORACLE_CASES = {
    "defaults": ({}, {"n": 400, "seed": 5}),
    "slow plain steps, momentum, no sign prior": (
        {"learning_rate": 0.02, "momentum": 0.5, "jacobian_sign_prior": False, "jacobian_max": 0.05},
        {"n": 400, "seed": 6}),
    "fast, tight box and widths": (
        {"learning_rate": 50.0, "max_effective_step": 1.5, "momentum": 0.6, "min_width": 0.65, "input_clip": 0.75,
         "centre_spread": 0.7, "jacobian_min": 0.02, "jacobian_max": 0.2, "eta_p": 200.0, "eta_i": 100.0,
         "eta_d": 100.0, "k1_min": [-0.3, -0.2, -0.2], "k1_max": [0.3, 0.2, 0.2]}, {"n": 400, "seed": 7}),
    "scales, rate and leak": (
        {"error_scale_m": 0.5, "command_scale_mps": 1.5, "position_scale_m": 5.0, "k1_leak_per_s": 3.0,
         "hidden_nodes": 5, "initial_width": 0.9, "jacobian_min": 0.1, "seed": 9}, {"n": 300, "seed": 8, "dt": 0.01}),
    "divergence and bad input": (
        {"divergence_error_m": 0.5, "divergence_ticks": 3, "jacobian_min": 0.2},
        {"n": 300, "seed": 9, "jumps": set(range(100, 104)) | set(range(200, 203)), "bad": {150, 151}}),
    "at the gain limits": (
        {"jacobian_min": 0.3, "gain_max": [2.5, 0.6, 0.5]},
        {"n": 300, "seed": 10, "k0_of": lambda e, ei, ed: (2.5, 0.6, 0.0)}),
    "constant jacobian": ({"jacobian_source": "constant", "constant_jacobian": 0.2}, {"n": 200, "seed": 11}),
    "small gains": ({"jacobian_min": 0.3}, {"n": 300, "seed": 12, "k0_of": lambda e, ei, ed: (0.5, 0.05, 0.02)}),
}


RTOL, ATOL = 1e-8, 1e-11   # the tick-by-tick agreement with the reference algorithm (see below)


@pytest.mark.parametrize("case", list(ORACLE_CASES))
def test_matches_the_reference_algorithm_tick_by_tick(case):
    over, drive_args = ORACLE_CASES[case]
    comp = make(**over)
    ref = ReferenceRbf(comp.config, comp.centres)
    dt = drive_args.get("dt", DT)
    gen = drive(**drive_args)
    args = next(gen)
    for k in range(drive_args["n"]):
        r = comp.step(*args, dt)
        want = ref.step(*args, dt)
        got = (r.k1, r.gains, r.rbf_jacobian, r.identification_error, r.resets)
        # Rounding differs between the two (numpy's BLAS dot products, whose kernels and FMA use depend
        # on the CPU, against Python sums) and the adaptation carries it from tick to tick: on an AMD
        # EPYC "fast, tight box and widths" drifts to 1.4e-9 relative by tick 314. 1e-8 / 1e-11 keep
        # a 10x margin over that and stay far below what a wrong term or branch changes.
        for name, a, b in zip(("k1", "gains", "rbf_jacobian", "identification_error", "resets"), got, want):
            assert a == pytest.approx(b, rel=RTOL, abs=ATOL), (case, k, name, a, b)
        assert comp.last_effective_step == pytest.approx(ref.last_effective_step, rel=RTOL, abs=ATOL), (case, k)
        np.testing.assert_allclose(comp.weights, ref.w, rtol=RTOL, atol=ATOL, err_msg=f"{case} tick {k}")
        np.testing.assert_allclose(comp.widths, ref.b, rtol=RTOL, atol=ATOL, err_msg=f"{case} tick {k}")
        np.testing.assert_allclose(comp.centres, ref.c, rtol=RTOL, atol=ATOL, err_msg=f"{case} tick {k}")
        try:
            args = gen.send(r.gains)
        except StopIteration:
            break
    # The case exercised what it is there for (so a mutant on that branch cannot pass unseen).
    assert all(ref.hits[h] > 0 for h in ORACLE_BRANCHES[case]), (case, ref.hits)


ORACLE_BRANCHES = {
    "defaults": ("train", "normalised", "plain", "xi_low", "k1_clip"),
    "slow plain steps, momentum, no sign prior": ("plain", "xi_low", "xi_high"),
    "fast, tight box and widths": ("normalised", "width_clamp", "centre_clamp", "xi_low", "xi_high", "k1_clip"),
    "scales, rate and leak": ("normalised", "plain", "k1_clip"),
    "divergence and bad input": ("over", "reset_error", "reset_input"),
    "at the gain limits": ("sat_guard",),
    "constant jacobian": ("k1_clip",),
    "small gains": ("train", "xi_low"),
}


def test_first_ticks_by_hand():
    """Tick 1: no identifier pair yet, w = 0 so the raw ξ = 0, bounded up to jacobian_min = 0.5.
    Δkp1 = η_p T e ξ p with p = kp0 e = 2 · 0.5 = 1 m/s: 20 · 0.02 · 0.5 · 0.5 · 1 = 0.1;
    Δki1 = η_i T e ξ (ki0 ∫e) = 5 · 0.02 · 0.5 · 0.5 · (0.3 · 0.4) = 0.003;
    Δkd1 = η_d T e ξ (kd0 ė) = 5 · 0.02 · 0.5 · 0.5 · (0.2 · −0.5) = −0.0025.
    Tick 2 with e = 0 (no gradient): k1 only leaks, × exp(−0.5 · 0.02)."""
    comp = make(seed=0, jacobian_min=0.5)
    r = comp.step(0.5, 0.4, -0.5, 0.0, (2.0, 0.3, 0.2), DT)
    assert r.identification_error == 0.0 and r.rbf_jacobian == 0.5 and r.resets == 0
    assert r.k1 == pytest.approx((0.1, 0.003, -0.0025), abs=1e-15)
    assert r.gains == pytest.approx((2.1, 0.303, 0.1975), abs=1e-15)
    r = comp.step(0.0, 0.4, -0.5, 0.0, (2.0, 0.3, 0.2), DT)
    leak = math.exp(-0.5 * 0.02)
    assert r.k1 == pytest.approx((0.1 * leak, 0.003 * leak, -0.0025 * leak), abs=1e-15)
    # The clip of the inputs: e = 10 m is e_n = 3 (input_clip) × error_scale 1 m → used as 3 m,
    # p = kp0 e / su = 2 · 10 / 2 = 10 clipped to 3 → Δkp1 = 20 · 0.02 · 3 · 0.5 · (3 · 2) = 3.6 → k1_max 1.
    fresh = make(seed=0, jacobian_min=0.5, k1_max=[5.0, 0.5, 0.5])
    r = fresh.step(10.0, 0.0, 0.0, 0.0, (2.0, 0.3, 0.2), DT)
    assert r.k1[0] == pytest.approx(3.6, abs=1e-12) and r.gains[0] == 5.0  # gain_max 5


def test_constant_jacobian_bypasses_the_identifier():
    comp = make(seed=0, jacobian_source="constant", constant_jacobian=0.25)
    y = 0.0
    for _ in range(30):
        r = comp.step(0.3, 0.1, -0.2, y, (2.0, 0.3, 0.2), DT)
        assert r.rbf_jacobian == 0.25 and r.identification_error == 0.0
        y += DT * 1.0
    assert not comp.weights.any() and comp.last_effective_step == 0.0
    np.testing.assert_array_equal(comp.centres, make(seed=0).centres)


def test_centres_are_a_latin_hypercube():
    """Per input, the m centres fall one in each of the m equal strata of [−spread, spread]."""
    for seed, m, spread in ((0, 8, 0.7), (3, 5, 1.2), (11, 12, 0.4)):
        comp = make(seed=seed, hidden_nodes=m, centre_spread=spread)
        unit = (comp.centres / spread + 1.0) / 2.0  # back to [0, 1)
        assert np.all((unit >= 0.0) & (unit < 1.0))
        for i in range(5):
            assert sorted(np.floor(unit[:, i] * m).astype(int).tolist()) == list(range(m)), (seed, i)
        assert comp.widths.tolist() == [comp.config.initial_width] * m
        # Not all in the lower or upper part of their strata (uniform offsets within each).
        offsets = unit * m - np.floor(unit * m)
        assert 0.1 < offsets.mean() < 0.9


def test_renamed_section_and_cross_checks_word_for_word():
    values = {"rbf": {"eta_p": 1.0}, "velocity_rbf": {"eta_p": 7.0, "hidden_nodes": 4}}
    cfg = RbfConfig.from_params(values, "velocity_rbf")
    assert cfg == RbfConfig(eta_p=7.0, hidden_nodes=4)
    assert RbfConfig.from_params(values) == RbfConfig(eta_p=1.0)
    with pytest.raises(ConfigError) as err:
        RbfConfig.from_params({"velocity_rbf": {"momentum": 1.5}}, "velocity_rbf")
    assert err.value.key == "velocity_rbf.momentum"
    # The bounds between two keys are inclusive: equal values are accepted.
    assert RbfConfig.from_params({"rbf": {"min_width": 0.7, "initial_width": 0.7}}).min_width == 0.7
    assert RbfConfig.from_params({"rbf": {"jacobian_min": 1.0, "jacobian_max": 1.0}}).jacobian_min == 1.0
    assert RbfConfig.from_params({"rbf": {"centre_spread": 3.0, "input_clip": 3.0}}).centre_spread == 3.0
    for section, over, key, reason in (
            ("rbf", {"min_width": 0.8, "initial_width": 0.5}, "min_width", "must be <= rbf.initial_width (0.5)"),
            ("rbf", {"jacobian_min": 2.0, "jacobian_max": 1.5}, "jacobian_min", "must be <= rbf.jacobian_max (1.5)"),
            ("rbf", {"centre_spread": 4.0, "input_clip": 2.5}, "centre_spread", "must be <= rbf.input_clip (2.5)"),
            ("velocity_rbf", {"min_width": 0.8, "initial_width": 0.5}, "min_width",
             "must be <= velocity_rbf.initial_width (0.5)")):
        with pytest.raises(ConfigError) as err:
            RbfConfig.from_params({section: over}, section)
        assert (err.value.key, err.value.reason) == (f"{section}.{key}", reason)
        assert str(err.value) == f"{section}.{key}: {reason}"


def test_bad_k0_and_dt_messages():
    comp = make()
    for k0, bad in (((math.inf, 0.1, 0.0), "k0[0] must be finite (got inf)"),
                    ((1.0, math.nan, 0.0), "k0[1] must be finite (got nan)"),
                    ((1.0, 0.1, -math.inf), "k0[2] must be finite (got -inf)")):
        with pytest.raises(ValueError) as err:
            comp.step(0.1, 0.0, 0.0, 0.0, k0, DT)
        assert str(err.value) == bad
    for dt in (0.0, -0.01, math.nan, math.inf):
        with pytest.raises(ValueError) as err:
            comp.step(0.1, 0.0, 0.0, 0.0, (1.0, 0.1, 0.0), dt)
        assert str(err.value) == f"dt_s must be finite and positive (got {dt!r})"
    r = comp.step(0.1, 0.0, 0.0, 0.0, (1.0, 0.1, 0.0), 1e-6)  # a tiny positive period is fine
    assert r.resets == 0


def test_identification_error_exactly_at_the_threshold_does_not_count():
    """|identification_error| > divergence_error_m counts, equality does not. T = 0.125 s and a
    0.5 m step are exact in binary, and the first prediction has w = 0 (ŷ = y_out(k−1)), so the
    error is exactly 0.5 m."""
    k0 = (2.0, 0.3, 0.2)
    for step, resets in ((0.5, 0), (0.5000001, 1)):
        comp = make(seed=0, divergence_ticks=1, divergence_error_m=0.5)
        comp.step(0.1, 0.0, 0.0, 0.0, k0, 0.125)
        r = comp.step(0.1, 0.0, 0.0, step, k0, 0.125)
        assert r.identification_error == pytest.approx(step, abs=1e-15) and r.resets == resets


K0 = (2.0, 0.3, 0.2)
FALLBACK = (2.0, 0.3, 0.2)


def test_overflowing_prediction_error_resets():
    """Finite positions whose change overflows: (−1e308 − 1e308)/0.02 = −inf. A reset, reported with
    identification_error 0 (no usable prediction), like a non-finite input."""
    comp = make(seed=0)
    comp.step(0.1, 0.0, 0.0, 1e308, K0, DT)
    r = comp.step(0.1, 0.0, 0.0, -1e308, K0, DT)
    assert (r.k1, r.gains, r.rbf_jacobian, r.identification_error, r.resets) == ((0.0, 0.0, 0.0), FALLBACK, 0.0, 0.0, 1)


def test_overflowing_identifier_update_resets():
    """One node made flat (width 1000, h ≈ 1), μ huge so the normalised step applies, s = 1.9: the
    weight step is 1.9/h² · clip(v̄ − 0, ±thr/T) · h = 1.9e308/h → inf. The reset reports the
    tick's identification error, 1 s · (0.8e308 − (−0.8e308))/1 s = 1.6e308 m."""
    comp = make(seed=0, hidden_nodes=1, initial_width=1000.0, learning_rate=1e9, max_effective_step=1.9,
                divergence_error_m=1e308, divergence_ticks=1000, eta_p=0.0, eta_i=0.0, eta_d=0.0)
    with np.errstate(over="ignore", invalid="ignore"):
        comp.step(0.1, 0.0, 0.0, -0.8e308, K0, 1.0)
        r = comp.step(0.1, 0.0, 0.0, 0.8e308, K0, 1.0)
    assert (r.k1, r.gains, r.rbf_jacobian, r.resets) == ((0.0, 0.0, 0.0), FALLBACK, 0.0, 1)
    assert r.identification_error == 0.8e308 - (-0.8e308)
    assert not comp.weights.any()


def test_overflowing_jacobian_resets():
    """One node with its centre near 0 (spread 0.01) and width 0.2: a 1 m step in T = 1e-307 s is
    v̄ = 1e307 m/s, one normalised step (s = 1) makes w ≈ 1e307, and the Jacobian's w h / b² ≈
    1e307 · 0.97 · 25 overflows. The identification error, T v̄ = 1 m, is below the threshold
    (2 m) and is reported with the reset."""
    comp = make(seed=0, hidden_nodes=1, centre_spread=0.01, initial_width=0.2, learning_rate=1e9,
                max_effective_step=1.0, divergence_error_m=2.0)
    with np.errstate(over="ignore", invalid="ignore"):
        comp.step(0.0, 0.0, 0.0, 0.0, K0, 1e-307)
        r = comp.step(0.0, 0.0, 0.0, 1.0, K0, 1e-307)
    assert (r.k1, r.gains, r.rbf_jacobian, r.resets) == ((0.0, 0.0, 0.0), FALLBACK, 0.0, 1)
    assert r.identification_error == pytest.approx(1.0, rel=1e-12)
    assert not comp.weights.any()


# -- the kernel against the readable reference (test/support/oracles), bit for bit ---------------
#
# rbf_step_rows computes in the reference's operation order (the reference writes the three dot
# products the old module left to BLAS as left-to-right sums, the kernel's order), so every
# output and every parameter must be equal to 0.0, through the scalar class and through the
# batch class at N > 1.

def assert_equal_to_reference(got: RbfStep, want: RbfStep, comp, ref, where) -> None:
    assert got == want, where
    assert comp.last_effective_step == ref.last_effective_step, where
    assert np.array_equal(comp.weights, ref.weights), where
    assert np.array_equal(comp.widths, ref.widths), where
    assert np.array_equal(comp.centres, ref.centres), where


@pytest.mark.parametrize("case", list(ORACLE_CASES))
def test_kernel_equals_the_reference_on_the_oracle_flights(case):
    """The flights of test_matches_the_reference_algorithm_tick_by_tick (which checks that each
    reaches its branches: normalised step, width and centre clamps, ξ bounds, saturation guard,
    k1 clip, divergence and bad-input resets), compared with 0.0 tolerance."""
    over, drive_args = ORACLE_CASES[case]
    comp = make(**over)
    ref = ReferenceRbfGainCompensator(comp.config, seed=over.get("seed"))  # make() takes "seed" itself
    dt = drive_args.get("dt", DT)
    gen = drive(**drive_args)
    args = next(gen)
    for k in range(drive_args["n"]):
        r = comp.step(*args, dt)
        assert_equal_to_reference(r, ref.step(*args, dt), comp, ref, (case, k))
        try:
            args = gen.send(r.gains)
        except StopIteration:
            break


def _configs(draw, n_rows: int) -> list[RbfConfig]:
    """n_rows configurations sharing hidden_nodes and jacobian_source (what a batch must share)."""
    m = draw(st.integers(1, 9))
    source = draw(st.sampled_from(["identifier", "identifier", "constant"]))
    configs = []
    for _ in range(n_rows):
        lim = draw(st.floats(0.3, 4.0))
        width = draw(st.floats(0.1, 2.0))
        jmax = draw(st.floats(0.01, 2.0))
        configs.append(RbfConfig(
            hidden_nodes=m, jacobian_source=source,
            learning_rate=draw(st.sampled_from([0.0, 0.01, 0.3, 5.0, 1e6])),
            momentum=draw(st.floats(0.0, 0.95)), max_effective_step=draw(st.floats(0.01, 1.99)),
            eta_p=draw(st.floats(0.0, 200.0)), eta_i=draw(st.floats(0.0, 100.0)), eta_d=draw(st.floats(0.0, 100.0)),
            error_scale_m=draw(st.floats(0.1, 5.0)), command_scale_mps=draw(st.floats(0.1, 5.0)),
            position_scale_m=draw(st.floats(0.5, 50.0)), input_clip=lim,
            centre_spread=draw(st.floats(0.01, 1.0)) * lim, initial_width=width,
            min_width=draw(st.floats(0.05, 1.0)) * width, jacobian_max=jmax,
            jacobian_min=draw(st.floats(0.0, 1.0)) * jmax, jacobian_sign_prior=draw(st.booleans()),
            constant_jacobian=draw(st.floats(0.0, 1.0)),
            k1_min=tuple(draw(st.floats(-1.0, 0.0)) for _ in range(3)),
            k1_max=tuple(draw(st.floats(0.0, 1.0)) for _ in range(3)),
            gain_max=tuple(draw(st.floats(0.1, 5.0)) for _ in range(3)),
            k1_leak_per_s=draw(st.floats(0.0, 5.0)), divergence_error_m=draw(st.floats(0.001, 1.0)),
            k1_emod_per_m_s=draw(st.floats(0.0, 20.0)), weight_leak_per_s=draw(st.floats(0.0, 5.0)),
            weight_emod_per_m=draw(st.floats(0.0, 20.0)),
            divergence_ticks=draw(st.integers(1, 5)), seed=draw(st.integers(0, 2**31))))
    return configs


signal = st.one_of(st.floats(-3.0, 3.0), st.floats(-1e3, 1e3),
                   st.sampled_from([0.0, -0.0, 1e300, -1e300, 5e-324, math.nan, math.inf, -math.inf]))
gain0 = st.one_of(st.floats(-1.0, 6.0), st.sampled_from([0.0, 5.0, 2.0, 1e300]))


@st.composite
def batch_flights(draw):
    """(configs, seeds, dt, ticks): up to 4 rows; per tick and row (e, ∫e, ė, y_out step, k0). y_out
    walks by small steps (learning), now and then by a jump (divergence); inputs and k0 reach the
    clips, ±1e300 (overflow), NaN and ±inf (resets)."""
    n_rows = draw(st.integers(1, 4))
    configs = _configs(draw, n_rows)
    seeds = draw(st.lists(st.one_of(st.none(), st.integers(0, 2**40)), min_size=n_rows, max_size=n_rows))
    dt = draw(st.sampled_from([0.02, 0.004, 0.125, 1.0, 1e-4]))
    tick = st.tuples(signal, signal, signal, st.one_of(st.floats(-0.05, 0.05), signal), st.tuples(gain0, gain0, gain0))
    ticks = draw(st.lists(st.lists(tick, min_size=n_rows, max_size=n_rows), min_size=1, max_size=40))
    return configs, seeds, dt, ticks


@settings(max_examples=200, deadline=None)
@given(batch_flights())
def test_kernel_equals_the_reference_on_random_rows(flight):
    """Batch rows, one scalar per row and one reference per row, tick after tick: all equal to 0.0."""
    configs, seeds, dt, ticks = flight
    batch = BatchRbfGainCompensator(configs, seeds)
    scalars = [RbfGainCompensator(c, seed=s) for c, s in zip(configs, seeds)]
    refs = [ReferenceRbfGainCompensator(c, seed=s) for c, s in zip(configs, seeds)]
    y = np.zeros(len(configs))
    with np.errstate(all="ignore"):
        for k, rows in enumerate(ticks):
            e, ei, ed, dy, k0 = (np.array(v, dtype=float) for v in zip(*rows))
            y = y + dy
            gains, k1, xi, id_err, resets = batch.step(e, ei, ed, y, k0, dt)
            for r, (comp, ref) in enumerate(zip(scalars, refs)):
                args = (e[r], ei[r], ed[r], y[r], tuple(k0[r]), dt)
                want = ref.step(*args)
                assert_equal_to_reference(comp.step(*args), want, comp, ref, (k, r))
                got = RbfStep(tuple(k1[r].tolist()), tuple(gains[r].tolist()), float(xi[r]), float(id_err[r]),
                              int(resets[r]))
                assert got == want, (k, r)
                assert batch.last_effective_step[r] == ref.last_effective_step, (k, r)
                assert np.array_equal(batch.weights[r], ref.weights), (k, r)
                assert np.array_equal(batch.widths[r], ref.widths), (k, r)
                assert np.array_equal(batch.centres[r], ref.centres), (k, r)


def _rng_config(rng, m: int, source: str) -> RbfConfig:
    lim, width, jmax = rng.uniform(0.3, 4.0), rng.uniform(0.1, 2.0), rng.uniform(0.01, 2.0)
    return RbfConfig(
        hidden_nodes=m, jacobian_source=source, learning_rate=float(rng.choice([0.01, 0.3, 5.0, 1e6])),
        momentum=rng.uniform(0.0, 0.95), max_effective_step=rng.uniform(0.01, 1.99),
        eta_p=rng.uniform(0.0, 200.0), eta_i=rng.uniform(0.0, 100.0), eta_d=rng.uniform(0.0, 100.0),
        error_scale_m=rng.uniform(0.1, 5.0), command_scale_mps=rng.uniform(0.1, 5.0),
        position_scale_m=rng.uniform(0.5, 50.0), input_clip=lim, centre_spread=rng.uniform(0.01, 1.0) * lim,
        initial_width=width, min_width=rng.uniform(0.05, 1.0) * width, jacobian_max=jmax,
        jacobian_min=rng.uniform(0.0, 1.0) * jmax, jacobian_sign_prior=bool(rng.integers(2)),
        constant_jacobian=rng.uniform(0.0, 1.0), k1_min=tuple(rng.uniform(-1.0, 0.0, 3)),
        k1_max=tuple(rng.uniform(0.0, 1.0, 3)), gain_max=tuple(rng.uniform(0.1, 5.0, 3)),
        k1_leak_per_s=rng.uniform(0.0, 5.0), divergence_error_m=rng.uniform(0.001, 1.0),
        k1_emod_per_m_s=float(rng.choice([0.0, rng.uniform(0.0, 20.0)])),
        weight_leak_per_s=float(rng.choice([0.0, rng.uniform(0.0, 5.0)])),
        weight_emod_per_m=float(rng.choice([0.0, rng.uniform(0.0, 20.0)])),
        divergence_ticks=int(rng.integers(1, 6)), seed=int(rng.integers(0, 2**31)))


def test_kernel_equals_the_reference_on_seeded_rows_through_the_rare_branches():
    """30 seeded batches of 4 rows, 150 ticks of smooth signals with now and then a y_out jump, a
    NaN/inf or a ±1e300 input: batch rows equal the reference to 0.0, and the flights reach the
    rare branches (counted on the reference's outputs): resets by a bad input and by divergence,
    the normalised step, ξ at both bounds, k1 at a bound, gains at 0 and at gain_max."""
    seen = dict.fromkeys(("bad-input reset", "divergence reset", "normalised", "xi low", "xi high", "k1 bound",
                          "gain 0", "gain max"), 0)
    with np.errstate(all="ignore"):
        for flight in range(30):
            rng = np.random.default_rng(1000 + flight)
            m, source = int(rng.integers(1, 10)), ("identifier", "constant")[flight % 6 == 5]
            configs = [_rng_config(rng, m, source) for _ in range(4)]
            seeds = [int(s) for s in rng.integers(0, 2**40, 4)]
            dt = float(rng.choice([0.02, 0.004, 0.125]))
            batch = BatchRbfGainCompensator(configs, seeds)
            refs = [ReferenceRbfGainCompensator(c, seed=s) for c, s in zip(configs, seeds)]
            z, y = np.zeros((4, 3)), np.zeros(4)
            for k in range(150):
                z = 0.9 * z + rng.normal(0.0, 0.5, (4, 3)) * rng.choice([0.1, 1.0, 10.0])
                y = y + dt * np.tanh(z[:, 0]) + np.where(rng.random(4) < 0.03, rng.normal(0.0, 5.0, 4), 0.0)
                e, ei, ed = z.T.copy()
                bad = rng.random(4) < 0.02
                e[bad] = rng.choice([math.nan, math.inf, -math.inf, 1e300, -1e300], bad.sum())
                k0 = rng.uniform(-1.0, 6.0, (4, 3))
                gains, k1, xi, id_err, resets = batch.step(e, ei, ed, y, k0, dt)
                for r, (ref, cfg) in enumerate(zip(refs, configs)):
                    before = ref.resets
                    want = ref.step(e[r], ei[r], ed[r], y[r], tuple(k0[r]), dt)
                    got = RbfStep(tuple(k1[r].tolist()), tuple(gains[r].tolist()), float(xi[r]), float(id_err[r]),
                                  int(resets[r]))
                    assert got == want, (flight, k, r)
                    assert batch.last_effective_step[r] == ref.last_effective_step, (flight, k, r)
                    assert np.array_equal(batch.weights[r], ref.weights), (flight, k, r)
                    assert np.array_equal(batch.widths[r], ref.widths), (flight, k, r)
                    assert np.array_equal(batch.centres[r], ref.centres), (flight, k, r)
                    if want.resets > before:
                        finite = all(math.isfinite(v) for v in (e[r], ei[r], ed[r], y[r]))
                        seen["divergence reset" if finite and abs(want.identification_error) > cfg.divergence_error_m
                             else "bad-input reset"] += 1
                        continue
                    lo = cfg.jacobian_min if cfg.jacobian_sign_prior else -cfg.jacobian_max
                    seen["normalised"] += ref.last_effective_step == pytest.approx(cfg.max_effective_step)
                    seen["xi low"] += want.rbf_jacobian == lo and source == "identifier"
                    seen["xi high"] += want.rbf_jacobian == cfg.jacobian_max
                    seen["k1 bound"] += any(v != 0.0 and v in (a, b)
                                            for v, a, b in zip(want.k1, cfg.k1_min, cfg.k1_max))
                    seen["gain 0"] += 0.0 in want.gains
                    seen["gain max"] += any(g == gm for g, gm in zip(want.gains, cfg.gain_max))
    assert all(v > 0 for v in seen.values()), seen


def test_the_kernel_runs_as_plain_python():
    """NUMBA_DISABLE_JIT=1 (mutmut, coverage): the module's kernels as plain Python give the same
    numbers as the compiled ones on a flight that trains, saturates and resets."""
    plain = load_without_jit("rfpid_control.rbf_compensator")
    over, drive_args = ORACLE_CASES["divergence and bad input"]
    comp = make(**over)
    py = plain.RbfGainCompensator(plain.RbfConfig.from_params({"rbf": over}))
    gen = drive(**{**drive_args, "n": 160})
    args = next(gen)
    for k in range(160):
        r = comp.step(*args, DT)
        p = py.step(*args, DT)
        assert (r.k1, r.gains, r.rbf_jacobian, r.identification_error, r.resets) == \
            (p.k1, p.gains, p.rbf_jacobian, p.identification_error, p.resets), k
        assert np.array_equal(comp.weights, py.weights), k
        try:
            args = gen.send(r.gains)
        except StopIteration:
            break
    assert comp.resets > 0


# -- leakage: sigma- and e-modification (the rfpid_sigma / rfpid_emod variants) ----------------------

def _k1_after(comp, ticks, e):
    for _ in range(ticks):
        r = comp.step(e, 0.0, 0.0, 1.0, (1.0, 0.1, 0.01), DT)
    return r.k1[0]


@pytest.mark.parametrize("sigma, sigma_e, e", [(0.5, 0.0, 0.3), (0.0, 4.0, 0.3), (0.0, 4.0, -0.3), (1.0, 2.0, 0.25)])
def test_k1_leaks_at_sigma_plus_sigma_e_times_the_error(sigma, sigma_e, e):
    """No gain step (eta = 0, xi constant): k1 = k1_0 exp(-(sigma + sigma_e |e|) T) per tick, by hand."""
    comp = make(seed=0, jacobian_source="constant", eta_p=0.0, eta_i=0.0, eta_d=0.0, k1_leak_per_s=sigma,
                k1_emod_per_m_s=sigma_e)
    comp._fstate[0, 0] = 0.8                      # kp1 (layout S_K1 = 0), within k1_max = 1
    got = _k1_after(comp, 25, e)
    assert got == pytest.approx(0.8 * math.exp(-(sigma + sigma_e * abs(e)) * DT * 25), rel=1e-12)


def test_without_leakage_k1_holds_when_no_gain_step_is_taken():
    comp = make(seed=0, jacobian_source="constant", eta_p=0.0, eta_i=0.0, eta_d=0.0, k1_leak_per_s=0.0)
    comp._fstate[0, 0] = 0.8
    assert _k1_after(comp, 25, 0.3) == 0.8


def test_sigma_modification_shrinks_the_weights_by_exp_minus_sigma_t_per_tick():
    """learning_rate 0 and momentum 0: the identifier's step is zero, so w <- w exp(-sigma_w T) exactly
    (on every tick with a pair, i.e. from the second on); widths and centres do not move."""
    comp = make(seed=0, learning_rate=0.0, momentum=0.0, weight_leak_per_s=2.0)
    w0 = np.linspace(-0.01, 0.01, comp.config.hidden_nodes)
    comp._theta[0, :comp.config.hidden_nodes] = w0
    widths, centres = comp.widths, comp.centres
    for _ in range(11):
        comp.step(0.1, 0.0, 0.0, 1.0, (1.0, 0.1, 0.01), DT)
    np.testing.assert_allclose(comp.weights, w0 * math.exp(-2.0 * DT) ** 10, rtol=1e-12)
    assert np.array_equal(comp.widths, widths) and np.array_equal(comp.centres, centres)


def test_e_modification_of_the_weights_leaks_only_while_the_identifier_errs():
    """With y_out still and the weights at 0, y_m = 0 and the identification error is 0: nothing leaks
    (w stays 0 whatever sigma_e); with y_out moving at 0.5 m/s the clipped error is 0.5 m/s and the
    zero-step weights shrink by exp(-sigma_e 0.5 T) per tick."""
    comp = make(seed=0, learning_rate=0.0, momentum=0.0, weight_emod_per_m=3.0)
    m = comp.config.hidden_nodes
    w0 = np.full(m, 1e-9)                    # y_m ~ 1e-9: the error is the motion's
    comp._theta[0, :m] = w0
    y = 0.0
    for k in range(11):
        comp.step(0.1, 0.0, 0.0, y, (1.0, 0.1, 0.01), DT)
        y += 0.5 * DT
    np.testing.assert_allclose(comp.weights, w0 * math.exp(-3.0 * 0.5 * DT) ** 10, rtol=1e-6)
