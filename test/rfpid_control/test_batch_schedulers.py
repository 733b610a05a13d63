"""Batch FPID scheduler and RFPID compensator against their scalar oracles (paper eq. 17-27).

rfpid_control.fuzzy_scheduler.BatchFuzzyGainScheduler must equal FuzzyGainScheduler row by row,
and rfpid_control.rbf_compensator.BatchRbfGainCompensator must equal one RbfGainCompensator per row,
tick after tick. Tolerances:

* fuzzy gains: |batch - scalar| <= 1e-12 x (output range x scale) (the batch reads the grid
  sums of eq. (17) from prefix-sum tables; the scalar sums with a BLAS dot product);
* RBF outputs and parameters: exactly equal (0.0): the batch and the scalar run the same kernel,
  rbf_compensator.rbf_step_rows, on N rows and on one row.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import yaml
from repo_paths import CONFIG_DIR

from rfpid_common.seed_streams import CONTROLLER_INIT, stream_seed
from rfpid_control.fuzzy_scheduler import (
    BatchFuzzyGainScheduler,
    FuzzyGainScheduler,
    FuzzySchedulerConfig,
    RuleBase,
    load_rule_base,
)
from rfpid_control.gain_schedule import LOOPS
from rfpid_control.rbf_compensator import BatchRbfGainCompensator, RbfConfig, RbfGainCompensator

FUZZY_TOL = 1e-12
RBF_TOL = 0.0   # one kernel for both: bit for bit
DT = 0.02  # 50 Hz position loop


# -- fuzzy ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def rule_base():
    return load_rule_base(CONFIG_DIR / "fuzzy_rules.yaml")


def fuzzy_configs():
    """Row configurations: gains 1/κ of eq. (18) that are powers of two (1, 2, 0.5: breakpoints in
    fuzzy units stay exact), and arbitrary ranges and output scales."""
    return [
        FuzzySchedulerConfig(),
        FuzzySchedulerConfig(e_range_m=5.0, ec_range_mps=5.0),
        FuzzySchedulerConfig(e_range_m=2.5, ec_range_mps=10.0, kp_scale=1.7, ki_scale=0.0, kd_scale=2.5),
        FuzzySchedulerConfig(e_range_m=10.0, ec_range_mps=2.5, kp_scale=0.6, ki_scale=3.0, kd_scale=0.25),
        FuzzySchedulerConfig(e_range_m=0.37, ec_range_mps=1.3, kp_scale=1.13, ki_scale=0.41, kd_scale=7.0),
        FuzzySchedulerConfig(e_range_m=3.3, ec_range_mps=0.21, kp_scale=0.9, ki_scale=1.9, kd_scale=1.0),
    ]


def fuzzy_inputs(rule_base, configs, rng, n_random=500):
    """(rows' configs, e, ec): random inputs, saturated ones (±1e300, ±inf), zero and -0, every set
    breakpoint and points 1/8 apart (memberships that are exact binary fractions, e.g. α = 0.5),
    each for every config."""
    v = rule_base.variables
    marks = {name: sorted({x for p in v[name].set_points for x in p} | set(np.arange(-5.0, 5.01, 0.125)))
             for name in ("e", "ec")}
    special = [1e300, -1e300, math.inf, -math.inf, 0.0, -0.0, 5.0, -5.0, 1e-300]
    rows, e, ec = [], [], []
    for cfg in configs:
        ge, gec = v["e"].hi / cfg.e_range_m, v["ec"].hi / cfg.ec_range_mps
        pts = [(x, y) for x in marks["e"] for y in (-5.0, -2.5, -1.25, 0.0, 0.625, 2.5, 5.0)]
        pts += [(x, y) for y in marks["ec"] for x in (-4.5, -3.0, -0.75, 0.0, 1.5, 3.75)]
        fuzzy_pts = [(x / ge, y / gec) for x, y in pts]
        fuzzy_pts += [(a, b) for a in special for b in special[:5]] + [(a, b) for a in (0.1, -0.7) for b in special]
        fuzzy_pts += list(zip(rng.uniform(-1.3, 1.3, n_random) * cfg.e_range_m,
                              rng.uniform(-1.3, 1.3, n_random) * cfg.ec_range_mps))
        rows += [cfg] * len(fuzzy_pts)
        e += [p[0] for p in fuzzy_pts]
        ec += [p[1] for p in fuzzy_pts]
    return rows, np.array(e), np.array(ec)


def assert_fuzzy_matches(rule_base, rows, e, ec, got):
    schedulers = {}
    want = np.empty_like(got)
    top = np.array([rule_base.variables[n].hi - rule_base.variables[n].lo for n in ("kp0", "ki0", "kd0")])
    scale = np.empty_like(got)
    for r, cfg in enumerate(rows):
        if cfg not in schedulers:
            schedulers[cfg] = FuzzyGainScheduler(rule_base, cfg)
        want[r] = schedulers[cfg].infer(e[r], ec[r])
        scale[r] = top * (cfg.kp_scale, cfg.ki_scale, cfg.kd_scale)
    err = np.abs(got - want)
    worst = np.unravel_index(np.argmax(err - FUZZY_TOL * scale), err.shape)
    assert np.all(err <= FUZZY_TOL * scale), (worst, e[worst[0]], ec[worst[0]], got[worst], want[worst])


def test_fuzzy_batch_equals_scalar_on_the_repository_rule_base(rule_base):
    rng = np.random.default_rng(20250101)
    rows, e, ec = fuzzy_inputs(rule_base, fuzzy_configs(), rng)
    batch = BatchFuzzyGainScheduler(rule_base, rows)
    assert batch.method == "fast"
    got = batch.infer(e, ec)
    assert got.shape == (len(rows), 3)
    assert_fuzzy_matches(rule_base, rows, e, ec, got)
    # The same rows through the grid method (the fallback) agree too.
    grid = BatchFuzzyGainScheduler(rule_base, rows, method="grid")
    assert grid.method == "grid"
    assert_fuzzy_matches(rule_base, rows, e, ec, grid.infer(e, ec))


def test_fuzzy_output_max_activations_and_take(rule_base):
    configs = fuzzy_configs()
    batch = BatchFuzzyGainScheduler(rule_base, configs)
    want = np.array([FuzzyGainScheduler(rule_base, c).output_max for c in configs])
    assert np.array_equal(batch.output_max, want)
    rng = np.random.default_rng(3)
    e, ec = rng.uniform(-3.0, 3.0, len(configs)), rng.uniform(-3.0, 3.0, len(configs))
    assert not batch.rule_activations.any() and batch.rule_activations.shape == (len(configs), 21)
    full = batch.infer(e, ec)
    want_alpha = []
    for c, x, y in zip(configs, e, ec):
        scalar = FuzzyGainScheduler(rule_base, c)
        scalar.infer(x, y)
        want_alpha.append(scalar.rule_activations)
    assert np.array_equal(batch.rule_activations, np.array(want_alpha))
    index = np.array([4, 0, 4, 2])
    part = batch.take(index)
    assert part.size == 4 and [c for c in part.configs] == [configs[i] for i in index]
    assert np.array_equal(part.infer(e[index], ec[index]), full[index])
    assert np.array_equal(part.output_max, want[index])
    assert batch.take(np.array([], dtype=int)).infer(np.zeros(0), np.zeros(0)).shape == (0, 3)


def test_fuzzy_nan_input_raises_naming_it(rule_base):
    batch = BatchFuzzyGainScheduler(rule_base, fuzzy_configs())
    scalar = FuzzyGainScheduler(rule_base, FuzzySchedulerConfig())
    for e_bad, ec_bad, name in ((True, False, "e"), (False, True, "ec"), (True, True, "e")):
        e, ec = np.zeros(6), np.zeros(6)
        e[3] = math.nan if e_bad else 0.0
        ec[3] = math.nan if ec_bad else 0.0
        with pytest.raises(ValueError) as want:
            scalar.infer(e[3], ec[3])
        with pytest.raises(ValueError) as got:
            batch.infer(e, ec)
        assert str(got.value) == f"{want.value} (row 3)"
        assert f"input {name} is NaN" in str(got.value)
    with pytest.raises(ValueError, match="shape"):
        batch.infer(np.zeros(5), np.zeros(6))


def test_fuzzy_no_rule_fired_gives_each_universe_midpoint(rule_base):
    """A hand-built rule base (no completeness check) whose one rule does not fire at (0, 0):
    every aggregate is empty, each gain its universe midpoint × scale, as the scalar."""
    only = RuleBase("hand-built", rule_base.variables, (rule_base.rules[-1],))
    configs = [FuzzySchedulerConfig(e_range_m=5.0, ec_range_mps=5.0, kp_scale=2.0, ki_scale=0.5, kd_scale=3.0),
               FuzzySchedulerConfig()]
    e, ec = np.array([0.0, 5.0]), np.array([0.0, 5.0])
    for method in ("fast", "grid"):
        got = BatchFuzzyGainScheduler(only, configs, method=method).infer(e, ec)
        want = np.array([FuzzyGainScheduler(only, c).infer(x, y) for c, x, y in zip(configs, e, ec)])
        assert got[0].tolist() == want[0].tolist() == [2.0 * 3.5, 0.5 * 0.5, 3.0 * 0.05]
        assert np.allclose(got[1], want[1], rtol=0.0, atol=1e-14)


def wide_rule_base_yaml(path, output_sets):
    """A rule base whose input sets overlap three at a time (up to 9 rules fire; two have a vertical
    side inside the universe) and whose output sets are ``output_sets`` (name -> points on the
    universe [0, 1] scaled per output)."""
    names = list(output_sets)
    doc = {
        "universes": {"e": [-5.0, 5.0], "ec": [-5.0, 5.0], "kp0": [0.0, 7.0], "ki0": [0.0, 1.0], "kd0": [0.0, 0.1]},
        "sets": {
            "e": {"NB": [-5.0, -5.0, -4.0, -1.0], "NS": [-5.0, -2.0, 1.0, 1.0], "Z": [-3.0, 0.0, 3.0],
                  "PS": [-1.0, 2.0, 5.0], "PB": [1.0, 4.0, 5.0, 5.0]},
            "ec": {"N": [-5.0, -5.0, -1.0, 1.5], "Z": [-3.0, -3.0, 0.3, 3.5], "P": [-1.5, 1.0, 5.0, 5.0]},
        },
        "rules": [],
    }
    for out, top in (("kp0", 7.0), ("ki0", 1.0), ("kd0", 0.1)):
        doc["sets"][out] = {n: [round(x * top, 9) for x in pts] for n, pts in output_sets.items()}
    k = 0
    for e in doc["sets"]["e"]:
        for ec in doc["sets"]["ec"]:
            doc["rules"].append({"e": e, "ec": ec, "kp0": names[k % len(names)],
                                 "ki0": names[(3 * k + 1) % len(names)], "kd0": names[(5 * k + 2) % len(names)]})
            k += 1
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_rule_base(path)


def test_fuzzy_wide_overlapping_output_sets(tmp_path):
    """Output sets three deep (triples in the inclusion-exclusion) and a rule base where every
    set overlaps every other (too many combinations: the grid method): both equal the scalar."""
    wide = wide_rule_base_yaml(tmp_path / "wide.yaml", {
        "a": [0.0, 0.0, 0.1, 0.35], "b": [0.0, 0.2, 0.5], "c": [0.1, 0.37, 0.66],
        "d": [0.3, 0.5, 0.6, 0.85], "e": [0.45, 0.8, 1.0], "f": [0.7, 0.9, 1.0, 1.0]})
    batch = BatchFuzzyGainScheduler(wide, fuzzy_configs())
    assert batch.method == "fast"
    terms = [t.members for ts in batch._tables.terms for t in ts]
    assert any(len(m) == 3 for m in terms)  # three sets overlap at some grid point
    rng = np.random.default_rng(7)
    rows, e, ec = fuzzy_inputs(wide, fuzzy_configs(), rng, n_random=300)
    for method in ("auto", "grid"):
        got = BatchFuzzyGainScheduler(wide, rows, method=method).infer(e, ec)
        assert_fuzzy_matches(wide, rows, e, ec, got)

    everything = wide_rule_base_yaml(tmp_path / "everything.yaml", {
        f"s{i}": [0.0, 0.1 + 0.1 * i, 0.15 + 0.1 * i, 1.0] for i in range(7)})
    rows, e, ec = fuzzy_inputs(everything, fuzzy_configs()[:3], rng, n_random=200)
    batch = BatchFuzzyGainScheduler(everything, rows)
    assert batch.method == "grid"  # 127 combinations per output
    assert_fuzzy_matches(everything, rows, e, ec, batch.infer(e, ec))
    with pytest.raises(ValueError, match="method"):
        BatchFuzzyGainScheduler(wide, rows, method="brute")


# -- RBF --------------------------------------------------------------------------------------

def axis_seed(rbf: RbfConfig, run_seed: int, axis: int) -> int:
    """The seed ChannelSchedule gives the network of one position-loop axis."""
    return stream_seed((rbf.seed, run_seed), CONTROLLER_INIT, LOOPS.index("position"), axis)


def raised(rbf: RbfConfig, fuzzy: FuzzySchedulerConfig, rule_base) -> RbfConfig:
    """gain_max raised to the fuzzy output_max, as ChannelSchedule.apply_config does."""
    top = FuzzyGainScheduler(rule_base, fuzzy).output_max
    return replace(rbf, gain_max=tuple(max(a, b) for a, b in zip(rbf.gain_max, top)))


def rbf_rows(rule_base):
    """(fuzzy config, rbf config, seed, what the row exercises) for 12 rows."""
    d = RbfConfig()
    f0 = FuzzySchedulerConfig()
    f1 = FuzzySchedulerConfig(e_range_m=1.0, ec_range_mps=1.5, kp_scale=1.4)
    f2 = FuzzySchedulerConfig(e_range_m=3.0, ec_range_mps=2.0, ki_scale=0.0, kd_scale=2.0)
    rows = [
        (f0, raised(d, f0, rule_base), "default"),
        (f1, raised(replace(d, learning_rate=2.0, momentum=0.3, max_effective_step=1.2), f1, rule_base), "normalised"),
        (f0, raised(replace(d, jacobian_sign_prior=False, jacobian_max=0.3, k1_min=(-0.05, -0.02, -0.01),
                            k1_max=(0.05, 0.02, 0.01), eta_p=60.0), f0, rule_base), "k1 bounds"),
        (f0, raised(replace(d, divergence_error_m=0.004, divergence_ticks=3), f0, rule_base), "divergence"),
        (f1, raised(d, f1, rule_base), "non-finite"),
        (f2, replace(d, gain_max=(1.2, 0.2, 0.05), eta_p=80.0, eta_i=40.0, eta_d=40.0, k1_leak_per_s=0.0),
         "saturation"),
        (f0, raised(replace(d, input_clip=1.0, centre_spread=0.9, initial_width=0.7, min_width=0.6,
                            learning_rate=5.0, max_effective_step=1.5, momentum=0.6), f0, rule_base), "box"),
        (f1, raised(replace(d, eta_p=35.0, eta_i=12.0, k1_leak_per_s=0.0, jacobian_min=0.05), f1, rule_base),
         "no leak"),
        (f2, raised(replace(d, position_scale_m=2.0, error_scale_m=0.3, command_scale_mps=0.8), f2, rule_base),
         "scales"),
        (f0, raised(replace(d, learning_rate=0.05, momentum=0.0, jacobian_max=2.0, k1_leak_per_s=2.0), f0,
                    rule_base), "slow"),
        (f1, raised(replace(d, seed=7, initial_width=1.1, min_width=0.1, centre_spread=1.5), f1, rule_base), "seed 7"),
        (f2, raised(replace(d, seed=3, divergence_error_m=0.02, divergence_ticks=1, momentum=0.9), f2, rule_base),
         "one-tick divergence"),
    ]
    return [(f, r, axis_seed(r, 11, i % 3), what) for i, (f, r, what) in enumerate(rows)]


def position_loop_signals(n_rows: int, ticks: int, seed: int):
    """Per tick: e, ∫e, ė, y_out like a position loop's axis (smooth, decaying take-off transient,
    a slow route, noise-free), with y_out glitches for the divergence rows and non-finite inputs
    for the "non-finite" row."""
    rng = np.random.default_rng(seed)
    amp, om, ph = rng.uniform(0.2, 2.5, n_rows), rng.uniform(0.3, 1.5, n_rows), rng.uniform(0.0, 6.3, n_rows)
    route_amp, drift = rng.uniform(2.0, 30.0, n_rows), rng.uniform(-0.5, 0.5, n_rows)
    integral = np.zeros(n_rows)
    for k in range(ticks):
        t = k * DT
        decay = np.exp(-t / 8.0)
        e = amp * np.sin(om * t + ph) * decay + 0.03 * np.sin(4.3 * t + 2.0 * ph)
        e_rate = (amp * decay * (om * np.cos(om * t + ph) - np.sin(om * t + ph) / 8.0)
                  + 0.129 * np.cos(4.3 * t + 2.0 * ph))
        integral = integral + DT * e
        y = route_amp * np.sin(0.05 * t + ph) + drift * t - e
        yield k, e, integral.copy(), e_rate, y


def compare_rbf(batch, scalars, out, k):
    gains, k1, xi, id_err, resets = out
    for r, comp in enumerate(scalars):
        want = comp._last
        got = np.concatenate((gains[r], k1[r], (xi[r], id_err[r])))
        ref = np.concatenate((want.gains, want.k1, (want.rbf_jacobian, want.identification_error)))
        assert np.all(np.abs(got - ref) <= RBF_TOL * (1.0 + np.abs(ref))), (k, r, got, ref)
        assert resets[r] == want.resets, (k, r)
    centres, widths, weights = batch.centres, batch.widths, batch.weights
    for r, comp in enumerate(scalars):
        for a, b in ((centres[r], comp.centres), (widths[r], comp.widths), (weights[r], comp.weights),
                     (batch.last_effective_step[r], comp.last_effective_step)):
            assert np.all(np.abs(a - b) <= RBF_TOL * (1.0 + np.abs(b))), (k, r, a, b)


def step_all(batch, scalars, e, ei, er, y, k0):
    out = batch.step(e, ei, er, y, k0, DT)
    for r, comp in enumerate(scalars):
        comp._last = comp.step(e[r], ei[r], er[r], y[r], k0[r], DT)
    return out


def test_rbf_batch_equals_scalar_tick_by_tick(rule_base):
    """12 rows of different configs and seeds, 2000 ticks of position-loop-like signals with k0
    from the scalar fuzzy scheduler: every output and every parameter at every tick. The rows
    are built to exercise the branches: the assertions at the end check that they did."""
    spec = rbf_rows(rule_base)
    fuzzy = [FuzzyGainScheduler(rule_base, f) for f, _, _, _ in spec]
    configs = [r for _, r, _, _ in spec]
    seeds = [s for _, _, s, _ in spec]
    what = [w for _, _, _, w in spec]
    batch = BatchRbfGainCompensator(configs, seeds)
    scalars = [RbfGainCompensator(c, seed=s) for c, s in zip(configs, seeds)]
    assert np.array_equal(batch.centres, np.array([s.centres for s in scalars]))  # the same Latin hypercube
    n = len(spec)
    div, bad = what.index("divergence"), what.index("non-finite")
    one_tick, sat, box, norm = what.index("one-tick divergence"), what.index("saturation"), what.index("box"), \
        what.index("normalised")
    hit = {"upper saturation": 0, "lower saturation": 0, "normalised step": 0, "centre clip": 0, "width clip": 0,
           "k1 clip": 0}
    k1_prev = np.zeros((n, 3))
    for k, e, ei, er, y in position_loop_signals(n, 2000, seed=5):
        if 400 <= k < 420 or 1500 <= k < 1510:
            y[[div, one_tick]] += np.where(k % 2, 0.3, -0.3)   # a sensor glitch: the identifier diverges
        if k in (300, 301):
            e[bad] = math.nan
        elif k == 800:
            y[bad] = math.inf
        elif k == 1200:
            ei[bad] = -math.inf
        k0 = np.array([f.infer(e[r], er[r]) if math.isfinite(e[r]) else f.infer(0.0, er[r])
                       for r, f in enumerate(fuzzy)])
        out = step_all(batch, scalars, e, ei, er, y, k0)
        compare_rbf(batch, scalars, out, k)
        gm = np.array(configs[sat].gain_max)
        g_prev = np.clip(k0[sat] + k1_prev[sat], 0.0, gm)
        hit["upper saturation"] += bool(np.any(g_prev >= gm))
        hit["lower saturation"] += bool(np.any(g_prev <= 0.0))
        hit["normalised step"] += abs(batch.last_effective_step[norm] - configs[norm].max_effective_step) < 1e-9
        hit["centre clip"] += bool(np.any(np.abs(batch.centres[box]) == configs[box].input_clip))
        hit["width clip"] += bool(np.any(batch.widths[box] == configs[box].min_width))
        hit["k1 clip"] += bool(np.any(np.abs(out[1][2]) == np.array(configs[2].k1_max)))
        k1_prev = out[1]
    resets = out[4]
    assert resets[bad] == 4                       # NaN twice, +inf, -inf
    assert resets[div] >= 2 and resets[one_tick] >= 2
    assert all(resets[r] == 0 for r, w in enumerate(what) if w not in ("divergence", "non-finite",
                                                                       "one-tick divergence"))
    assert all(v > 0 for v in hit.values()), hit


def test_rbf_take_keeps_the_rows_state(rule_base):
    """After 300 ticks keep rows (5, 0, 9, 3) in that order; both continue equal to the scalars."""
    spec = rbf_rows(rule_base)
    configs = [r for _, r, _, _ in spec]
    seeds = [s for _, _, s, _ in spec]
    batch = BatchRbfGainCompensator(configs, seeds)
    scalars = [RbfGainCompensator(c, seed=s) for c, s in zip(configs, seeds)]
    signals = position_loop_signals(len(spec), 500, seed=9)
    k0 = np.tile((2.0, 0.4, 0.05), (len(spec), 1))
    for k, e, ei, er, y in signals:
        if k == 300:
            index = np.array([5, 0, 9, 3])
            batch, scalars, k0 = batch.take(index), [scalars[i] for i in index], k0[index]
        if k >= 300:
            e, ei, er, y = e[index], ei[index], er[index], y[index]
        out = step_all(batch, scalars, e, ei, er, y, k0)
        compare_rbf(batch, scalars, out, k)
    assert batch.size == 4 and batch.configs == [configs[i] for i in index]
    assert batch.resets.any() and batch.weights.any()
    batch.reset()  # a new flight: every row as a fresh scalar compensator
    fresh = [RbfGainCompensator(configs[i], seed=seeds[i]) for i in index]
    assert not batch.resets.any() and not batch.weights.any() and not batch.k1.any()
    assert np.array_equal(batch.centres, np.array([f.centres for f in fresh]))
    assert np.array_equal(batch.widths, np.array([f.widths for f in fresh]))


def test_rbf_constant_jacobian_rows():
    """jacobian_source constant: the identifier bypassed, ξ = constant_jacobian per row."""
    base = RbfConfig(jacobian_source="constant")
    configs = [base, replace(base, constant_jacobian=0.4, eta_p=50.0), replace(base, constant_jacobian=0.0, seed=4)]
    seeds = [1, 2, None]
    batch = BatchRbfGainCompensator(configs, seeds)
    scalars = [RbfGainCompensator(c, seed=s) for c, s in zip(configs, seeds)]
    for k, e, ei, er, y in position_loop_signals(3, 400, seed=2):
        if k == 100:
            y[1] = math.nan
        k0 = np.column_stack((1.5 + 0.5 * np.tanh(e), 0.3 + 0 * e, 0.05 + 0 * e))
        out = step_all(batch, scalars, e, ei, er, y, k0)
        compare_rbf(batch, scalars, out, k)
    assert out[4].tolist() == [0, 1, 0]


def test_rbf_overflow_resets_like_the_scalar():
    """The scalar's overflow cases (test_rbf_compensator): an identifier step to inf, a parameter
    vector whose sum overflows, a Jacobian to inf and a prediction error to -inf reset their rows,
    next to a row that does not."""
    cases = [
        (dict(hidden_nodes=1, initial_width=1000.0, learning_rate=1e9, max_effective_step=1.9,
              divergence_error_m=1e308, divergence_ticks=1000, eta_p=0.0, eta_i=0.0, eta_d=0.0),
         (0.1, 0.0, 0.0, -0.8e308), (0.1, 0.0, 0.0, 0.8e308), 1.0),
        # two weights of 1.52e308 each: finite, but θ's sum overflows (the Jacobian stays finite)
        (dict(hidden_nodes=2, initial_width=1000.0, centre_spread=0.01, learning_rate=1e9, max_effective_step=1.9,
              divergence_error_m=1e308, divergence_ticks=1000, eta_p=0.0, eta_i=0.0, eta_d=0.0),
         (0.1, 0.0, 0.0, -0.8e308), (0.1, 0.0, 0.0, 0.8e308), 1.0),
        (dict(hidden_nodes=1, centre_spread=0.01, initial_width=0.2, learning_rate=1e9,
              max_effective_step=1.0, divergence_error_m=2.0), (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), 1e-307),
        (dict(hidden_nodes=1), (0.1, 0.0, 0.0, 1e308), (0.1, 0.0, 0.0, -1e308), DT),
        (dict(hidden_nodes=1), (0.1, 0.0, 0.0, 0.0), (0.1, 0.0, 0.2, 0.01), DT),
    ]
    k0 = np.array([(2.0, 0.3, 0.2)])
    for over, first, second, dt in cases:
        cfg = RbfConfig.from_params({"rbf": over})
        pair = [cfg, replace(cfg, divergence_error_m=1e308)]
        batch = BatchRbfGainCompensator(pair, [0, 0])
        scalars = [RbfGainCompensator(c, seed=0) for c in pair]
        with np.errstate(all="ignore"):
            for inputs in (first, second):
                got = batch.step(*(np.full(2, v) for v in inputs), np.repeat(k0, 2, axis=0), dt)
                want = [s.step(*inputs, k0[0], dt) for s in scalars]
        for r, w in enumerate(want):
            assert (tuple(got[0][r]), tuple(got[1][r]), got[2][r], got[4][r]) == \
                (w.gains, w.k1, w.rbf_jacobian, w.resets)
            assert got[3][r] == pytest.approx(w.identification_error, rel=1e-12)
            assert np.array_equal(batch.weights[r], scalars[r].weights)
    assert want[0].resets == 0  # the last case resets nothing


def test_rbf_refusals():
    with pytest.raises(ValueError, match="hidden_nodes"):
        BatchRbfGainCompensator([RbfConfig(), RbfConfig(hidden_nodes=6)], [0, 1])
    with pytest.raises(ValueError, match="jacobian_source"):
        BatchRbfGainCompensator([RbfConfig(), RbfConfig(jacobian_source="constant")], [0, 1])
    with pytest.raises(ValueError, match="one seed per row"):
        BatchRbfGainCompensator([RbfConfig()], [0, 1])
    batch = BatchRbfGainCompensator([RbfConfig()] * 3, [0, 1, 2])
    scalar = RbfGainCompensator(RbfConfig(), seed=0)
    z = np.zeros(3)
    k0 = np.tile((1.0, 0.1, 0.0), (3, 1))
    for bad_k0, n in (((math.nan, 0.1, 0.0), 0), ((1.0, 0.1, math.inf), 2)):
        k = k0.copy()
        k[1] = bad_k0
        with pytest.raises(ValueError) as want:
            scalar.step(0.1, 0.0, 0.0, 0.0, bad_k0, DT)
        with pytest.raises(ValueError) as got:
            batch.step(z, z, z, z, k, DT)
        assert str(got.value) == f"{want.value} (row 1)" and f"k0[{n}]" in str(got.value)
    for dt in (0.0, -0.02, math.nan, math.inf):
        with pytest.raises(ValueError) as want:
            scalar.step(0.1, 0.0, 0.0, 0.0, k0[0], dt)
        with pytest.raises(ValueError) as got:
            batch.step(z, z, z, z, k0, dt)
        assert str(got.value) == str(want.value)
    assert batch.resets.tolist() == [0, 0, 0] and not batch.weights.any()
