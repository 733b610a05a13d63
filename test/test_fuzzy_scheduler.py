"""Fuzzy gain scheduler (paper §III, eq. (17)-(18)) against scikit-fuzzy, plus properties."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpid_common.parameter_spec import ConfigError
from rfpid_control.fuzzy_scheduler import (
                                           INPUTS,
                                           OUTPUTS,
                                           FuzzyGainScheduler,
                                           FuzzySchedulerConfig,
                                           RuleBase,
                                           load_rule_base,
                                           )

RULES = Path(__file__).resolve().parents[1] / "config" / "fuzzy_rules.yaml"
# Fuzzy units in = actual units in: q = p = 5 makes κ = 1 in eq. (18).
IDENTITY = {"fuzzy.e_range_m": 5.0, "fuzzy.ec_range_mps": 5.0}
RANGES = np.array([7.0, 1.0, 0.1])  # kp0, ki0, kd0 universes of the default rule base
REACH_MARGIN = 0.035  # fraction of a range: a fully fired end set defuzzifies 3.24 % from the end


def skfuzzy_simulation(rule_base: RuleBase, points: int = 241):
    """A scikit-fuzzy ControlSystemSimulation of ``rule_base`` (the independent oracle).

    Same sets via ``skfuzzy.trimf``/``trapmf`` on universes of ``points`` samples
    plus every breakpoint, min "and", min (clip) implication, max aggregation,
    centroid. Output sets that no rule names are left out: they never fire, and
    skfuzzy's array mode fails on a term without a value.
    """
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    variables = {}
    for name, var in rule_base.variables.items():
        universe = np.union1d(np.linspace(var.lo, var.hi, points), [x for p in var.set_points for x in p])
        if name in INPUTS:
            obj = ctrl.Antecedent(universe, name)
        else:
            obj = ctrl.Consequent(universe, name, defuzzify_method="centroid")
        used = {getattr(r, name) for r in rule_base.rules}
        for set_name, (a, b, c, d) in zip(var.set_names, var.set_points):
            if set_name in used:
                obj[set_name] = fuzz.trimf(universe, [a, b, d]) if b == c else fuzz.trapmf(universe, [a, b, c, d])
        variables[name] = obj
    v = variables
    rules = [ctrl.Rule(v["e"][r.e] & v["ec"][r.ec], (v["kp0"][r.kp0], v["ki0"][r.ki0], v["kd0"][r.kd0]))
             for r in rule_base.rules]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


@pytest.fixture(scope="module")
def rule_base() -> RuleBase:
    return load_rule_base(RULES)


@pytest.fixture(scope="module")
def identity(rule_base) -> FuzzyGainScheduler:
    return FuzzyGainScheduler(rule_base, FuzzySchedulerConfig.from_params(IDENTITY))


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # inside skfuzzy 0.5 (np.maximum out=)
def test_matches_scikit_fuzzy_within_1e_3_of_each_range(rule_base, identity):
    rng = np.random.default_rng(20240917)
    pts = rng.uniform(-5.0, 5.0, size=(2000, 2))
    peaks = [-5.0, -4.5, -3.0, -1.5, 0.0, 1.5, 3.0, 4.5, 5.0]  # set peaks and shoulder corners
    pts = np.vstack([pts, [(e, ec) for e in peaks for ec in (-5.0, -2.5, 0.0, 2.5, 5.0)]])
    sim = skfuzzy_simulation(rule_base)
    sim.input["e"] = pts[:, 0]
    sim.input["ec"] = pts[:, 1]
    sim.compute()  # array mode: one pass over all points
    expected = np.stack([sim.output[name] for name in OUTPUTS], axis=1)
    ours = np.array([identity.infer(e, ec) for e, ec in pts])
    err = np.abs(ours - expected) / RANGES
    worst = err.max(axis=0)
    assert np.all(worst < 1e-3), f"worst error / range (kp0, ki0, kd0): {worst}"


def test_rule_activations_follow_rule_file_order(rule_base, identity):
    assert identity.rule_activations.shape == (21,)
    identity.infer(1.5, 0.0)  # PS peak, Z peak: exactly one rule fires fully
    act = identity.rule_activations
    index = [(r.e, r.ec) for r in rule_base.rules].index(("PS", "Z"))
    assert act[index] == 1.0 and np.count_nonzero(act) == 1
    identity.infer(0.75, -1.25)  # halfway Z-PS, halfway N-Z: four rules at 0.5
    act = identity.rule_activations
    fired = {(rule_base.rules[i].e, rule_base.rules[i].ec) for i in np.flatnonzero(act)}
    assert fired == {("Z", "N"), ("Z", "Z"), ("PS", "N"), ("PS", "Z")}
    assert np.allclose(act[act > 0], 0.5)
    with pytest.raises(ValueError):
        act[0] = 1.0  # read-only: a recorder cannot corrupt the scheduler


def test_extreme_corners_reach_the_range_ends(identity):
    """End sets are shoulders: a fully fired end rule lands within 3.5 % of the range end."""
    lo, hi = REACH_MARGIN * RANGES, (1.0 - REACH_MARGIN) * RANGES
    for e, ec in [(5.0, 5.0), (-5.0, -5.0)]:  # big and growing: bb, ss, ss
        kp0, ki0, kd0 = identity.infer(e, ec)
        assert kp0 >= hi[0] and ki0 <= lo[1] and kd0 <= lo[2]
    for e, ec in [(5.0, -5.0), (-5.0, 5.0)]:  # big and closing fast: full D
        assert identity.infer(e, ec)[2] >= hi[2]
    for e in (1.5, -1.5):  # small steady offset: full integral
        assert identity.infer(e, 0.0)[1] >= hi[1]


def test_symmetric_under_mirrored_error(identity):
    rng = np.random.default_rng(7)
    for e, ec in rng.uniform(-6.0, 6.0, size=(300, 2)):
        assert identity.infer(e, ec) == pytest.approx(identity.infer(-e, -ec), abs=1e-12)


def test_scaling_factors_of_eq_18(rule_base, identity):
    config = FuzzySchedulerConfig.from_params(
        {"fuzzy": {"e_range_m": 0.8, "ec_range_mps": 1.5, "kp_scale": 2.0, "ki_scale": 0.5, "kd_scale": 3.0}})
    scheduler = FuzzyGainScheduler(rule_base, config)
    for e, ec in [(0.3, -0.2), (-0.7, 1.1), (0.8, 1.5), (0.05, 0.0)]:
        fuzzy = identity.infer(e / 0.8 * 5.0, ec / 1.5 * 5.0)  # actual / κ, κ = q / 5
        assert scheduler.infer(e, ec) == pytest.approx(
            (2.0 * fuzzy[0], 0.5 * fuzzy[1], 3.0 * fuzzy[2]), rel=1e-12)


def test_inputs_saturate_at_the_universe_edge(identity):
    assert identity.infer(1e9, -3.0) == identity.infer(5.0, -3.0)
    assert identity.infer(-math.inf, math.inf) == identity.infer(-5.0, 5.0)


@pytest.mark.parametrize("e, ec, culprit", [(math.nan, 0.0, "e"), (0.0, math.nan, "ec")])
def test_nan_input_raises_naming_it(identity, e, ec, culprit):
    with pytest.raises(ValueError, match=rf"input {culprit} is NaN"):
        identity.infer(e, ec)


SCALED = FuzzySchedulerConfig.from_params({"fuzzy": {"kp_scale": 1.5, "ki_scale": 0.2, "kd_scale": 4.0}})


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=False) | st.sampled_from([1e300, -1e300, math.inf, -math.inf]),
       st.floats(allow_nan=False) | st.sampled_from([1e300, -1e300, math.inf, -math.inf]))
def test_outputs_finite_and_bounded_for_any_input(rule_base, e, ec):
    scheduler = FuzzyGainScheduler(rule_base, SCALED)
    gains = np.array(scheduler.infer(e, ec))
    bound = RANGES * [1.5, 0.2, 4.0]
    assert np.all(np.isfinite(gains)) and np.all(gains >= 0.0) and np.all(gains <= bound)
    assert gains[0] >= 1.16 * 1.5  # kp0 never below set s (7/6): the loop never opens


# --- configuration --------------------------------------------------------------------------

def test_config_defaults_and_validation():
    config = FuzzySchedulerConfig.from_params({})
    assert config == FuzzySchedulerConfig()
    assert config.rules_path(RULES.parent) == RULES and RULES.is_file()
    assert FuzzySchedulerConfig.from_params({"fuzzy.rules_file": "/x.yaml"}).rules_path(RULES.parent) == Path("/x.yaml")
    for bad in ({"fuzzy.e_range_m": 2}, {"fuzzy.e_range_m": 0.0}, {"fuzzy.kd_scale": -1.0}, {"fuzzy.e_range": 2.0},
                {"fuzzy.ec_range_mps": math.inf}):
        with pytest.raises(ConfigError) as err:
            FuzzySchedulerConfig.from_params(bad)
        assert next(iter(bad)) in str(err.value)


def _edit(doc):
    rules = doc["rules"]
    return {
        "unknown set": (lambda: rules[3].__setitem__("kp0", "huge"),
                        "rules[3].kp0: unknown set 'huge' (expected one of ss, s, ms, m, mb, b, bb)"),
        "outside universe": (lambda: doc["sets"]["kp0"].__setitem__("bb", [6.5, 6.8, 7.0, 7.5]),
                             "sets.kp0.bb: outside the universe [0, 7]"),
        "unordered": (lambda: doc["sets"]["e"].__setitem__("PS", [1.5, 0.0, 3.0]), "sets.e.PS: points must be ordered"),
        "not a number": (lambda: doc["sets"]["ec"].__setitem__("Z", [-2.5, "zero", 2.5]), "sets.ec.Z[1]"),
        "missing rule": (lambda: rules.pop(5), "rules: missing rule for e=NM, ec=P"),
        "duplicate rule": (lambda: rules.__setitem__(5, dict(rules[4])),
                           "rules[5]: duplicate rule for e=NM, ec=Z (first at rules[4])"),
        "rule key missing": (lambda: rules[2].pop("kd0"), "rules[2].kd0: missing"),
        "unknown key": (lambda: doc.__setitem__("rule", []), "rule: unknown key"),
        "coverage gap": (lambda: doc["sets"]["e"].pop("Z"), "sets.e: no set covers e = 0"),
        "asymmetric input": (lambda: doc["universes"].__setitem__("ec", [-5.0, 6.0]), "universes.ec"),
    }


@pytest.mark.parametrize("case", list(_edit({"rules": [], "sets": {}, "universes": {}})))
def test_bad_rule_file_names_file_and_key(tmp_path, case):
    doc = yaml.safe_load(RULES.read_text())
    change, expected = _edit(doc)[case]
    change()
    path = tmp_path / "fuzzy_rules.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(ConfigError) as err:
        load_rule_base(path)
    message = str(err.value)
    assert message.startswith(f"{path}: ") and expected in message and "\n" not in message


def test_malformed_or_missing_file(tmp_path):
    path = tmp_path / "fuzzy_rules.yaml"
    path.write_text("universes: {e: [-5.0, 5.0]\nrules: [\n")
    with pytest.raises(ConfigError, match=r"fuzzy_rules.yaml: malformed YAML at line \d+") as err:
        load_rule_base(path)
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match=r"nothing\.yaml: cannot read rule file"):
        load_rule_base(tmp_path / "nothing.yaml")
