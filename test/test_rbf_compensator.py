"""RBF online gain compensator (paper §IV, eq. 19-27): identifier, Jacobian, bounds, resets."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpid_common.parameter_spec import ConfigError
from rfpid_control.rbf_compensator import SPECS, RbfConfig, RbfGainCompensator, RbfStep

CONFIG = Path(__file__).resolve().parents[1] / "config" / "controller.yaml"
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
