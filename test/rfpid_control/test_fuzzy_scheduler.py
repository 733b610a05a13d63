"""Fuzzy gain scheduler (paper §III, eq. (17)-(18)) against scikit-fuzzy, plus properties; its kernel (through
FuzzyGainScheduler and BatchFuzzyGainScheduler) against the reference of test/support/oracles."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from fuzzy_oracle import IDENTITY, skfuzzy_simulation
from hypothesis import given, settings
from hypothesis import strategies as st
from oracles.fuzzy_scheduler_reference import ReferenceFuzzyGainScheduler
from plain_python import load_without_jit
from repo_paths import CONFIG_DIR

from rfpid_common.parameter_spec import ConfigError
from rfpid_control.fuzzy_scheduler import (
    INPUTS,
    OUTPUTS,
    BatchFuzzyGainScheduler,
    FuzzyGainScheduler,
    FuzzySchedulerConfig,
    Rule,
    RuleBase,
    load_rule_base,
)

RULES = CONFIG_DIR / "fuzzy_rules.yaml"
RANGES = np.array([7.0, 1.0, 0.1])  # kp0, ki0, kd0 universes of the default rule base
REACH_MARGIN = 0.035  # fraction of a range: a fully fired end set defuzzifies 3.24 % from the end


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
    with pytest.raises(ConfigError, match=r"nothing\.yaml: file not found"):
        load_rule_base(tmp_path / "nothing.yaml")


# --- every refusal of the loader, message word for word ----------------------------------------

class REPLACE_DOCUMENT:
    def __init__(self, doc):
        self.doc = doc


def _refusals():
    """(case, change of the shipped rule file, key, reason): the ConfigError is "<file>: <key>: <reason>"."""
    def sets(doc):
        return doc["sets"]

    def uni(doc):
        return doc["universes"]

    def rules(doc):
        return doc["rules"]

    return {
        "top level not a mapping": (lambda d: REPLACE_DOCUMENT(["a", "list"]), "top level",
                                    "must be a mapping with keys universes, sets, rules"),
        "unknown top key": (lambda d: d.__setitem__("rule", []), "rule",
                            "unknown key (expected one of universes, sets, rules)"),
        "missing top key": (lambda d: d.pop("sets"), "sets", "missing"),
        "rules not a list": (lambda d: d.__setitem__("rules", {"a": 1}), "rules", "must be a list of rules"),
        "rule not a mapping": (lambda d: rules(d).__setitem__(0, "NB N"), "rules[0]",
                               "must be a mapping with keys e, ec, kp0, ki0, kd0"),
        "unknown rule key": (lambda d: rules(d)[1].__setitem__("kp", "s"), "rules[1].kp",
                             "unknown key (expected one of e, ec, kp0, ki0, kd0)"),
        "missing rule key": (lambda d: rules(d)[2].pop("kd0"), "rules[2].kd0", "missing"),
        "set name not a string": (lambda d: rules(d)[3].__setitem__("ki0", 3), "rules[3].ki0",
                                  "unknown set 3 (expected one of ss, s, ms, m, mb, b, bb)"),
        "unknown e set": (lambda d: rules(d)[0].__setitem__("e", "XB"), "rules[0].e",
                          "unknown set 'XB' (expected one of NB, NM, NS, Z, PS, PM, PB)"),
        "unknown ec set": (lambda d: rules(d)[7].__setitem__("ec", "ZZ"), "rules[7].ec",
                           "unknown set 'ZZ' (expected one of N, Z, P)"),
        "duplicate rule": (lambda d: rules(d).__setitem__(5, dict(rules(d)[4])), "rules[5]",
                           "duplicate rule for e=NM, ec=Z (first at rules[4])"),
        "duplicate rule, other pair": (lambda d: rules(d).__setitem__(20, dict(rules(d)[18])), "rules[20]",
                                       "duplicate rule for e=PB, ec=N (first at rules[18])"),
        "missing rule": (lambda d: rules(d).pop(5), "rules", "missing rule for e=NM, ec=P (one rule per (e, ec) pair)"),
        "universe missing": (lambda d: uni(d).pop("kd0"), "universes.kd0", "missing"),
        "sets missing": (lambda d: sets(d).pop("ki0"), "sets.ki0", "missing"),
        "universes not a mapping": (lambda d: d.__setitem__("universes", [[-5.0, 5.0]]), "universes.e", "missing"),
        "sets not a mapping": (lambda d: d.__setitem__("sets", [[-5.0, 5.0]]), "sets.e", "missing"),
        "universe of 3": (lambda d: uni(d).__setitem__("kp0", [0.0, 7.0, 8.0]), "universes.kp0",
                          "must be [lo, hi] (got [0.0, 7.0, 8.0])"),
        "universe not a list": (lambda d: uni(d).__setitem__("kp0", 7.0), "universes.kp0",
                                "must be [lo, hi] (got 7.0)"),
        "universe not a number": (lambda d: uni(d).__setitem__("kd0", [0.0, "x"]), "universes.kd0[1]",
                                  "must be a finite number (got 'x')"),
        "universe bool": (lambda d: uni(d).__setitem__("ki0", [False, 1.0]), "universes.ki0[0]",
                          "must be a finite number (got False)"),
        "universe infinite": (lambda d: uni(d).__setitem__("e", [-math.inf, math.inf]), "universes.e[0]",
                              "must be a finite number (got -inf)"),
        "universe reversed": (lambda d: uni(d).__setitem__("kp0", [7.0, 0.0]), "universes.kp0",
                              "needs lo < hi (got [7.0, 0.0])"),
        "universe empty": (lambda d: uni(d).__setitem__("kp0", [7.0, 7.0]), "universes.kp0",
                           "needs lo < hi (got [7.0, 7.0])"),
        "input universe asymmetric": (lambda d: uni(d).__setitem__("ec", [-5.0, 6.0]), "universes.ec",
                                      "an input universe is [-p, p] for eq. (18) (got [-5.0, 6.0])"),
        "negative gain universe": (lambda d: uni(d).__setitem__("kd0", [-0.1, 0.1]), "universes.kd0",
                                   "gains are non-negative: lo must be >= 0 (got [-0.1, 0.1])"),
        "sets of a variable not a mapping": (lambda d: sets(d).__setitem__("e", [[-5.0, 5.0]]), "sets.e",
                                             "must be a non-empty mapping of set name -> points"),
        "no sets": (lambda d: sets(d).__setitem__("ec", {}), "sets.ec",
                    "must be a non-empty mapping of set name -> points"),
        "two points": (lambda d: sets(d)["kp0"].__setitem__("m", [1.0, 2.0]), "sets.kp0.m",
                       "must be [a, b, c] (triangle) or [a, b, c, d] (trapezoid) (got [1.0, 2.0])"),
        "five points": (lambda d: sets(d)["kp0"].__setitem__("m", [1, 2, 3, 4, 5]), "sets.kp0.m",
                        "must be [a, b, c] (triangle) or [a, b, c, d] (trapezoid) (got [1, 2, 3, 4, 5])"),
        "points not a list": (lambda d: sets(d)["kp0"].__setitem__("m", 3.5), "sets.kp0.m",
                              "must be [a, b, c] (triangle) or [a, b, c, d] (trapezoid) (got 3.5)"),
        "point not a number": (lambda d: sets(d)["ec"].__setitem__("Z", [-2.5, "zero", 2.5]), "sets.ec.Z[1]",
                               "must be a finite number (got 'zero')"),
        "point bool": (lambda d: sets(d)["ec"].__setitem__("Z", [-2.5, True, 2.5]), "sets.ec.Z[1]",
                       "must be a finite number (got True)"),
        "triangle unordered": (lambda d: sets(d)["e"].__setitem__("PS", [1.5, 0.0, 3.0]), "sets.e.PS",
                               "points must be ordered a <= b <= c (got [1.5, 0.0, 3.0])"),
        "trapezoid unordered": (lambda d: sets(d)["e"].__setitem__("PB", [3.0, 4.5, 5.0, 4.9]), "sets.e.PB",
                                "points must be ordered a <= b <= c <= d (got [3.0, 4.5, 5.0, 4.9])"),
        "zero width": (lambda d: sets(d)["kp0"].__setitem__("m", [3.5, 3.5, 3.5]), "sets.kp0.m",
                       "a set must have non-zero width (got [3.5, 3.5, 3.5])"),
        "beyond the top": (lambda d: sets(d)["kp0"].__setitem__("bb", [6.5, 6.8, 7.0, 7.5]), "sets.kp0.bb",
                           "outside the universe [0, 7] (got [6.5, 6.8, 7.0, 7.5])"),
        "below the bottom": (lambda d: sets(d)["ki0"].__setitem__("ss", [-0.1, 0.0, 0.083333]), "sets.ki0.ss",
                             "outside the universe [0, 1] (got [-0.1, 0.0, 0.083333])"),
        "narrow output set": (lambda d: sets(d)["kd0"].__setitem__("m", [0.05, 0.0502, 0.0504]), "sets.kd0.m",
                              "narrower than 4 steps of the 481-point centroid grid (got [0.05, 0.0502, 0.0504])"),
        "coverage gap at a breakpoint": (lambda d: sets(d)["e"].pop("Z"), "sets.e",
                                         "no set covers e = 0 (the sets must cover the universe)"),
        # Both sets are rectangles, μ = 1 up to 3 and from 4: only the midpoint probe 3.5 is uncovered.
        "coverage gap between breakpoints": (
            lambda d: sets(d).__setitem__("e", {"N": [-5.0, -5.0, 3.0, 3.0], "P": [4.0, 4.0, 5.0, 5.0]}),
            "sets.e", "no set covers e = 3.5 (the sets must cover the universe)"),
    }


@pytest.mark.parametrize("case", list(_refusals()))
def test_every_loader_refusal_word_for_word(tmp_path, case):
    doc = yaml.safe_load(RULES.read_text())
    change, key, reason = _refusals()[case]
    changed = change(doc)
    if isinstance(changed, REPLACE_DOCUMENT):  # the change replaces the whole document
        doc = changed.doc
    path = tmp_path / "fuzzy_rules.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(ConfigError) as err:
        load_rule_base(path)
    assert str(err.value) == f"{path}: {key}: {reason}"
    assert err.value.key == f"{path}: {key}" and err.value.reason == reason


def test_unreadable_and_malformed_file_messages(tmp_path):
    missing = tmp_path / "nothing.yaml"
    with pytest.raises(ConfigError) as err:
        load_rule_base(missing)
    assert str(err.value) == f"{missing}: file not found"
    # "key: value: more" on line 3: PyYAML's "mapping values are not allowed here", marked on line 3.
    path = tmp_path / "fuzzy_rules.yaml"
    path.write_text("universes: {}\nsets: {}\nrules: a: b\n")
    with pytest.raises(ConfigError) as err:
        load_rule_base(path)
    assert str(err.value) == f"{path}: malformed YAML at line 3, column 9: mapping values are not allowed here"
    # An error with a context line before its problem ("while parsing a flow sequence"): the refusal
    # names the problem, as PyYAML itself states it, not the context.
    path.write_text("universes: {}\nsets: {}\nrules: [a, b\n")
    try:
        yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        problem, line, column = exc.problem, exc.problem_mark.line + 1, exc.problem_mark.column + 1
    with pytest.raises(ConfigError) as err:
        load_rule_base(path)
    assert problem.startswith("expected ',' or ']'")
    assert str(err.value) == f"{path}: malformed YAML at line {line}, column {column}: {problem}"
    # A control character: a reader error, which carries no line mark (so no " at line").
    path.write_text("universes: {}\nsets: \x07\n")
    with pytest.raises(ConfigError) as err:
        load_rule_base(path)
    assert str(err.value).startswith(f"{path}: malformed YAML: unacceptable character #x0007")


def test_loader_accepts_what_it_should(tmp_path):
    """Right-angled triangles [a, b, b] and [a, a, c], an input set narrower than the output grid's
    4 steps (that bound is about the centroid grid, outputs only), and the returned path."""
    doc = yaml.safe_load(RULES.read_text())
    doc["sets"]["e"]["NB"] = [-5.0, -5.0, -3.0]
    doc["sets"]["e"]["PB"] = [3.0, 5.0, 5.0]
    doc["sets"]["e"]["Z"] = [-0.01, 0.0, 0.01]  # narrow (NS and PS still cover 0 ± 1.5)
    doc["sets"]["e"]["NS"] = [-3.0, -1.5, 0.0, 0.0]
    doc["sets"]["e"]["PS"] = [0.0, 0.0, 1.5, 3.0]
    doc["sets"]["kp0"]["bb"] = [5.833333, 7.0, 7.0]
    path = tmp_path / "fuzzy_rules.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    rb = load_rule_base(path)
    assert rb.path == str(path)
    e = rb.variables["e"]
    assert (e.name, e.lo, e.hi) == ("e", -5.0, 5.0)
    assert e.set_names == ("NB", "NM", "NS", "Z", "PS", "PM", "PB")
    assert e.set_points[0] == (-5.0, -5.0, -5.0, -3.0) and e.set_points[6] == (3.0, 5.0, 5.0, 5.0)
    assert e.set_points[3] == (-0.01, 0.0, 0.0, 0.01)
    assert rb.variables["kp0"].set_points[6] == (5.833333, 7.0, 7.0, 7.0)
    assert len(rb.rules) == 21 and rb.rules[0] == Rule("NB", "N", "bb", "ss", "ss")
    assert rb.rules[20] == Rule("PB", "P", "bb", "ss", "ss")


# --- a small rule base of our own: output universes off zero, widths at the grid bound -------------

def small_rule_base_doc(kp0_extra=None) -> dict:
    """e on [-2, 2] (3 sets), ec on [-1, 1] (2 sets), outputs on [0.5, 8], [0.1, 0.5], [0, 0.2] with
    2, 3 and 2 sets; 6 rules. The output grid step of kp0 is 7.5/480 = 1/64, so 4 steps = 1/16."""
    kp0 = {"lo": [0.5, 2.0, 3.5], "hi": [3.5, 8.0, 8.0]}
    kp0.update(kp0_extra or {})
    return {
        "universes": {"e": [-2.0, 2.0], "ec": [-1.0, 1.0], "kp0": [0.5, 8.0], "ki0": [0.1, 0.5], "kd0": [0.0, 0.2]},
        "sets": {
            "e": {"N": [-2.0, -2.0, -1.0, 0.0], "Z": [-1.0, 0.0, 1.0], "P": [0.0, 1.0, 2.0, 2.0]},
            "ec": {"N": [-1.0, -1.0, 0.5], "P": [-0.5, 1.0, 1.0]},
            "kp0": kp0,
            "ki0": {"a": [0.1, 0.1, 0.3], "b": [0.1, 0.3, 0.5], "c": [0.3, 0.5, 0.5]},
            "kd0": {"x": [0.0, 0.05, 0.1, 0.15], "y": [0.1, 0.2, 0.2]},
        },
        "rules": [
            {"e": "N", "ec": "N", "kp0": "hi", "ki0": "a", "kd0": "y"},
            {"e": "N", "ec": "P", "kp0": "lo", "ki0": "b", "kd0": "x"},
            {"e": "Z", "ec": "N", "kp0": "lo", "ki0": "c", "kd0": "x"},
            {"e": "Z", "ec": "P", "kp0": "lo", "ki0": "b", "kd0": "y"},
            {"e": "P", "ec": "N", "kp0": "lo", "ki0": "b", "kd0": "y"},
            {"e": "P", "ec": "P", "kp0": "hi", "ki0": "a", "kd0": "x"},
        ],
    }


def write_doc(tmp_path, doc, name="small.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.mark.parametrize("points, ok", [([2.0, 2.03125, 2.0625], True), ([2.0, 2.0, 2.0625], True),
                                        ([2.0, 2.03125, 2.0703125], True), ([2.0, 2.03, 2.0624], False),
                                        ([7.9376, 8.0, 8.0], False)])
def test_output_set_at_and_below_the_width_bound(tmp_path, points, ok):
    path = write_doc(tmp_path, small_rule_base_doc({"edge": points}))
    if ok:
        a, b, c = points  # a triangle is the trapezoid (a, b, b, c)
        assert load_rule_base(path).variables["kp0"].set_points[2] == (a, b, b, c)
    else:
        with pytest.raises(ConfigError) as err:
            load_rule_base(path)
        assert str(err.value) == (f"{path}: sets.kp0.edge: narrower than 4 steps of the 481-point centroid grid "
                                  f"(got {points})")


def grid_centroid_oracle(rule_base, config, e, ec):
    """Eq. (17)-(18) written out independently: scikit-fuzzy's trimf/trapmf for every membership,
    α = min(μ_e, μ_ec), clip at α, join by max, then the centroid ∫xδ dx / ∫δ dx by numpy's
    trapezoid rule on 481 evenly spaced points of each output universe (the grid the module
    documents); no rule fired → the universe midpoint. Returns (kp0, ki0, kd0) × their scales."""
    import skfuzzy as fuzz

    def mf(x, pts):
        a, b, c, d = pts
        x = np.atleast_1d(np.asarray(x, dtype=float))
        return fuzz.trimf(x, [a, b, d]) if b == c else fuzz.trapmf(x, [a, b, c, d])

    v = rule_base.variables
    crisp = {}
    for name, q, value in (("e", config.e_range_m, e), ("ec", config.ec_range_mps, ec)):
        p = v[name].hi
        crisp[name] = min(max(value * p / q, -p), p)  # eq. (18): x / κ, κ = q / p, saturated at ±p
    mu = {name: {s: float(mf(crisp[name], pts)[0]) for s, pts in zip(v[name].set_names, v[name].set_points)}
          for name in INPUTS}
    alpha = [min(mu["e"][r.e], mu["ec"][r.ec]) for r in rule_base.rules]
    out = []
    for name, scale in zip(OUTPUTS, (config.kp_scale, config.ki_scale, config.kd_scale)):
        var = v[name]
        x = np.linspace(var.lo, var.hi, 481)
        agg = np.zeros_like(x)
        for a, r in zip(alpha, rule_base.rules):
            if a > 0.0:
                agg = np.maximum(agg, np.minimum(a, mf(x, var.set_points[var.index(getattr(r, name))])))
        area = np.trapezoid(agg, x)
        centroid = np.trapezoid(x * agg, x) / area if area > 0.0 else 0.5 * (var.lo + var.hi)
        out.append(scale * centroid)
    return tuple(out)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_matches_the_grid_oracle_to_1e_9_of_each_range(rule_base, tmp_path):
    """Same grid, same rule: agreement to round-off (1e-9 of a range), which pins the trapezoid
    weights, the grid and the output mapping, not only the shape (the skfuzzy test: 1e-3)."""
    rng = np.random.default_rng(11)
    small = load_rule_base(write_doc(tmp_path, small_rule_base_doc()))
    cases = [
        (rule_base, FuzzySchedulerConfig.from_params(IDENTITY), 5.0, np.array([7.0, 1.0, 0.1])),
        (rule_base, FuzzySchedulerConfig.from_params({"fuzzy": {"e_range_m": 0.8, "ec_range_mps": 1.5, "kp_scale": 2.0,
                                                                "ki_scale": 0.5, "kd_scale": 3.0}}),
         1.0, np.array([14.0, 0.5, 0.3])),
        (small, FuzzySchedulerConfig.from_params({"fuzzy": {"e_range_m": 1.0, "ec_range_mps": 0.5}}),
         1.0, np.array([7.5, 0.4, 0.2])),
        (small, FuzzySchedulerConfig.from_params({"fuzzy": {"e_range_m": 4.0, "ec_range_mps": 2.0, "kp_scale": 0.5,
                                                            "ki_scale": 2.0, "kd_scale": 1.5}}),
         3.0, np.array([3.75, 0.8, 0.3])),
    ]
    for rb, config, spread, ranges in cases:
        scheduler = FuzzyGainScheduler(rb, config)
        points = list(rng.uniform(-spread, spread, size=(150, 2))) + [(0.0, 0.0), (spread, spread), (-spread, spread)]
        for e, ec in points:
            ours = np.array(scheduler.infer(e, ec))
            oracle = np.array(grid_centroid_oracle(rb, config, e, ec))
            assert np.all(np.abs(ours - oracle) <= 1e-9 * ranges), (e, ec, ours, oracle)


def test_single_rule_centroids_by_hand(rule_base, tmp_path):
    """One rule fully fired, its consequent sets unclipped. A set symmetric about a grid point has
    that point as its centroid on the (symmetric) grid; a right-angled triangle's is worked out."""
    identity = FuzzyGainScheduler(rule_base, FuzzySchedulerConfig.from_params(IDENTITY))
    kp0, _, kd0 = identity.infer(1.5, 0.0)  # PS peak, Z peak: rule (PS, Z) -> m, bb, m
    assert kp0 == pytest.approx(3.5, abs=1e-9)    # m = [2.333333, 3.5, 4.666667], 3.5 = grid point 240
    assert kd0 == pytest.approx(0.05, abs=1e-12)  # m = [0.0333333, 0.05, 0.0666667]
    small = load_rule_base(write_doc(tmp_path, small_rule_base_doc()))
    config = FuzzySchedulerConfig.from_params({"fuzzy": {"e_range_m": 1.0, "ec_range_mps": 0.5, "kp_scale": 2.0,
                                                         "ki_scale": 0.5, "kd_scale": 3.0}})
    scheduler = FuzzyGainScheduler(small, config)
    # e = 0 → Z peak (N, P zero there); ec = −0.5 m/s × (1 / 0.5) = −1 → N = 1, P = 0: rule (Z, N) -> lo, c, x.
    kp0, ki0, kd0 = scheduler.infer(0.0, -0.5)
    np.testing.assert_array_equal(scheduler.rule_activations, [0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    # kp0: lo = [0.5, 2, 3.5] about 2.0 (grid point 96 of [0.5, 8]) → 2.0, × kp_scale 2.
    assert kp0 == pytest.approx(2.0 * 2.0, abs=1e-9)
    # kd0: x = [0, 0.05, 0.1, 0.15] about 0.075 (grid point 180 of [0, 0.2]) → 0.075, × 3.
    assert kd0 == pytest.approx(3.0 * 0.075, abs=1e-12)
    # ki0: c = [0.3, 0.5, 0.5] on [0.1, 0.5], h = 1/1200: μ_k = k/240 at x_k = 0.3 + k h, k = 0..240,
    # the last point (k = 240, x = 0.5, μ = 1) an end of the grid with half weight:
    # ∫δ = h (Σk/240 − 1/2) = 120 h, ∫xδ = h (0.3 Σk/240 + h Σk²/240 − 0.5/2),
    # Σk = 28920, Σk² = 240·241·481/6 = 4636840 → centroid 0.43333449 (the continuous one: 1.3/3).
    centroid = (0.3 * 28920 / 240 + 4636840 / 240 / 1200 - 0.25) / 120
    assert centroid == pytest.approx(0.4333344907, abs=1e-10)
    assert ki0 == pytest.approx(0.5 * centroid, abs=1e-12)


def test_no_rule_fired_gives_each_universe_midpoint(rule_base):
    """A rule base built without the loader (so no completeness check): at (0, 0) its only rule,
    (PB, P), does not fire; every aggregate is empty and each gain is its universe midpoint."""
    only = RuleBase("hand-built", rule_base.variables, (rule_base.rules[-1],))
    scheduler = FuzzyGainScheduler(only, FuzzySchedulerConfig.from_params(
        {"fuzzy": {"e_range_m": 5.0, "ec_range_mps": 5.0, "kp_scale": 2.0, "ki_scale": 0.5, "kd_scale": 3.0}}))
    gains = scheduler.infer(0.0, 0.0)
    assert gains == pytest.approx((2.0 * 3.5, 0.5 * 0.5, 3.0 * 0.05), abs=1e-15)
    assert scheduler.rule_activations.tolist() == [0.0]
    kp0, ki0, kd0 = scheduler.infer(5.0, 5.0)  # now it fires fully: bb, ss, ss, near the ends
    assert kp0 > 2.0 * 6.5 and ki0 < 0.5 * 0.05 and kd0 < 3.0 * 0.005


def test_fresh_scheduler_has_zero_read_only_activations(rule_base):
    scheduler = FuzzyGainScheduler(rule_base)  # config None: the defaults
    assert scheduler.config == FuzzySchedulerConfig()
    act = scheduler.rule_activations
    assert act.shape == (21,) and not act.any()
    with pytest.raises(ValueError):
        act[0] = 1.0
    assert scheduler.rule_base is rule_base
    # Defaults q_e = q_ec = 2: e = 0.6 m → 1.5 (PS peak), ec = 0 → rule (PS, Z) alone.
    scheduler.infer(0.6, 0.0)
    assert scheduler.rule_activations.tolist() == [1.0 if (r.e, r.ec) == ("PS", "Z") else 0.0 for r in rule_base.rules]


def test_config_of_a_renamed_section():
    """The velocity loop's scheduler reads velocity_fuzzy.* (same specs, another name)."""
    values = {"fuzzy": {"e_range_m": 9.0}, "velocity_fuzzy": {"e_range_m": 0.5, "kp_scale": 3.0}}
    config = FuzzySchedulerConfig.from_params(values, "velocity_fuzzy")
    assert config == FuzzySchedulerConfig(e_range_m=0.5, kp_scale=3.0)
    assert FuzzySchedulerConfig.from_params(values) == FuzzySchedulerConfig(e_range_m=9.0)
    with pytest.raises(ConfigError) as err:
        FuzzySchedulerConfig.from_params({"velocity_fuzzy": {"kd_scale": -1.0}}, "velocity_fuzzy")
    assert err.value.key == "velocity_fuzzy.kd_scale"


def test_rule_file_is_read_as_utf8_whatever_the_locale():
    """The shipped file has non-ASCII comments (§); a node started under LC_ALL=C must still read it."""
    import locale

    assert "§" in RULES.read_text(encoding="utf-8")
    before = locale.setlocale(locale.LC_CTYPE)
    try:
        locale.setlocale(locale.LC_CTYPE, "C")  # the locale's codec is now ASCII
        rb = load_rule_base(RULES)
    finally:
        locale.setlocale(locale.LC_CTYPE, before)
    assert len(rb.rules) == 21


# --- the kernel against the reference (test/support/oracles) ------------------------------------------
# FuzzyGainScheduler (one row) and BatchFuzzyGainScheduler (M rows) run the kernel fuzzy_infer_rows.
# ReferenceFuzzyGainScheduler is the readable clip-and-max on the grid. Fuzzification and firing
# strengths are the same operations in the same order: equal (==). The centroid's grid sums are not:
# the kernel reads them from prefix-sum tables (inclusion-exclusion over overlapping output sets), the
# reference sums the clipped grid with numpy dot products, so the gains agree to rounding, checked at
# 1e-12 of each output's range × scale. ``method="grid"`` (the kernel's clip-and-max, summed in grid
# order) is checked the same way.

KERNEL_TOL = 1e-12
_INPUT = (st.floats(-8.0, 8.0) | st.sampled_from([0.0, -0.0, 1.5, -1.5, 2.5, 5.0, -5.0, 1e300, -math.inf, math.inf])
          | st.floats(allow_nan=False))
_CONFIG = st.builds(FuzzySchedulerConfig, e_range_m=st.sampled_from([0.37, 2.0, 5.0]) | st.floats(0.05, 20.0),
                    ec_range_mps=st.sampled_from([0.21, 2.0, 5.0]) | st.floats(0.05, 20.0),
                    kp_scale=st.floats(0.01, 4.0), ki_scale=st.just(0.0) | st.floats(1e-3, 4.0),
                    kd_scale=st.just(0.0) | st.floats(1e-3, 4.0))  # no subnormal scale: 1e-12 of it is 0


def _ranges(rb, config):
    spans = [rb.variables[n].hi - rb.variables[n].lo for n in OUTPUTS]
    return np.array(spans) * (config.kp_scale, config.ki_scale, config.kd_scale)


def _assert_row_matches(rb, config, e, ec, gains, activations, ref=None):
    ref = ref or ReferenceFuzzyGainScheduler(rb, config)
    want = np.array(ref.infer(e, ec))
    assert np.array_equal(activations, ref.rule_activations), (e, ec)
    err = np.abs(np.asarray(gains) - want)
    assert np.all(err <= KERNEL_TOL * _ranges(rb, config)), (e, ec, gains, want)


@settings(max_examples=300, deadline=None)
@given(_CONFIG, _INPUT, _INPUT)
def test_scalar_kernel_equals_the_reference(rule_base, config, e, ec):
    scheduler = FuzzyGainScheduler(rule_base, config)
    gains = scheduler.infer(e, ec)
    assert all(type(g) is float for g in gains)
    _assert_row_matches(rule_base, config, e, ec, gains, scheduler.rule_activations)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(_CONFIG, _INPUT, _INPUT), min_size=2, max_size=12), st.sampled_from(["auto", "grid"]))
def test_batch_rows_equal_the_reference_and_the_scalar(rule_base, rows, method):
    """M rows with their own configs (the kernel over rows, table or grid method) against the reference
    row by row; the table method's rows also equal the scalar class (one row of the same kernel) bit for bit."""
    configs = [c for c, _, _ in rows]
    e, ec = np.array([x for _, x, _ in rows]), np.array([y for _, _, y in rows])
    batch = BatchFuzzyGainScheduler(rule_base, configs, method=method)
    got = batch.infer(e, ec)
    alpha = batch.rule_activations
    for r, config in enumerate(configs):
        _assert_row_matches(rule_base, config, e[r], ec[r], got[r], alpha[r])
        if method == "auto":
            scalar = FuzzyGainScheduler(rule_base, config)
            assert scalar.infer(e[r], ec[r]) == tuple(got[r].tolist())
            assert np.array_equal(scalar.rule_activations, alpha[r])


def test_kernel_on_a_grid_of_breakpoints_and_the_small_rule_base(rule_base, tmp_path):
    """Every set breakpoint and the points between (memberships 0, 1 and exact halves; several rules at
    equal strength naming the same set), through the table and the grid method, on the repository's rule
    base and on the small one (output universes off zero, sets at the width bound)."""
    small = load_rule_base(write_doc(tmp_path, small_rule_base_doc({"edge": [2.0, 2.03125, 2.0625]})))
    for rb in (rule_base, small):
        p_e, p_ec = rb.variables["e"].hi, rb.variables["ec"].hi
        config = FuzzySchedulerConfig(e_range_m=p_e, ec_range_mps=p_ec, kp_scale=1.3, ki_scale=0.7, kd_scale=2.0)
        marks = {n: sorted({x for p in rb.variables[n].set_points for x in p}) for n in INPUTS}
        xs = {n: sorted(set(m) | {(a + b) / 2.0 for a, b in zip(m, m[1:])}) for n, m in marks.items()}
        pts = [(x, y) for x in xs["e"] for y in xs["ec"]]
        e, ec = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
        ref = ReferenceFuzzyGainScheduler(rb, config)
        for method in ("auto", "grid"):
            batch = BatchFuzzyGainScheduler(rb, [config] * len(pts), method=method)
            got, alpha = batch.infer(e, ec), batch.rule_activations
            for r in range(len(pts)):
                _assert_row_matches(rb, config, e[r], ec[r], got[r], alpha[r], ref)


def test_kernel_output_max_and_nan_refusals_equal_the_reference(rule_base):
    configs = [FuzzySchedulerConfig(), FuzzySchedulerConfig(e_range_m=0.8, kp_scale=1.7, ki_scale=0.3, kd_scale=2.9)]
    batch = BatchFuzzyGainScheduler(rule_base, configs)
    for r, config in enumerate(configs):
        want = ReferenceFuzzyGainScheduler(rule_base, config).output_max
        assert FuzzyGainScheduler(rule_base, config).output_max == want
        assert tuple(batch.output_max[r].tolist()) == want
    for e, ec in ((math.nan, 0.0), (0.0, math.nan), (math.nan, math.nan)):
        with pytest.raises(ValueError) as want:
            ReferenceFuzzyGainScheduler(rule_base, configs[0]).infer(e, ec)
        scheduler = FuzzyGainScheduler(rule_base, configs[0])
        with pytest.raises(ValueError) as got:
            scheduler.infer(e, ec)
        assert str(got.value) == str(want.value)
        assert not scheduler.rule_activations.any()   # refused before anything was computed


def test_the_grid_method_is_the_fallback_of_a_wide_rule_base(tmp_path):
    """More than MAX_TERMS overlapping output-set combinations: the scalar takes the grid method too
    (the scalar and the rows share one rule-base table), still the reference's numbers."""
    from rfpid_control.fuzzy_scheduler import MAX_TERMS

    doc = yaml.safe_load(RULES.read_text())
    for name, top in zip(OUTPUTS, RANGES.tolist()):  # seven sets that all overlap: 127 combinations per output
        names = list(doc["sets"][name])
        doc["sets"][name] = {n: [0.0, (0.1 + 0.1 * i) * top, (0.15 + 0.1 * i) * top, top] for i, n in enumerate(names)}
        for r, rule in enumerate(doc["rules"]):  # every set named by some rule
            rule[name] = names[(3 * r + len(name)) % len(names)]
    rb = load_rule_base(write_doc(tmp_path, doc))
    config = FuzzySchedulerConfig(e_range_m=1.0, ec_range_mps=0.5, kp_scale=0.9, ki_scale=1.1, kd_scale=1.0)
    scheduler = FuzzyGainScheduler(rb, config)
    assert scheduler._batch.method == "grid" and scheduler._batch._tables.n_terms > MAX_TERMS
    ref = ReferenceFuzzyGainScheduler(rb, config)
    rng = np.random.default_rng(4)
    for e, ec in rng.uniform(-1.2, 1.2, size=(200, 2)) * (1.0, 0.5):
        gains = scheduler.infer(e, ec)
        _assert_row_matches(rb, config, e, ec, gains, scheduler.rule_activations, ref)


def test_the_kernel_as_plain_python_gives_the_same_numbers(rule_base):
    """NUMBA_DISABLE_JIT=1's code (what mutmut and coverage run): fuzzy_infer_rows as plain Python, table
    and grid method, through the row class and the one-row class, equals the compiled kernel bit for bit."""
    plain = load_without_jit("rfpid_control.fuzzy_scheduler")
    rng = np.random.default_rng(17)
    configs = [FuzzySchedulerConfig(), FuzzySchedulerConfig(e_range_m=0.37, ec_range_mps=1.3, kp_scale=1.13,
                                                            ki_scale=0.41, kd_scale=7.0)] * 30
    e, ec = rng.uniform(-3.0, 3.0, len(configs)), rng.uniform(-3.0, 3.0, len(configs))
    e[:4], ec[:4] = (0.0, 1e300, -math.inf, 0.6), (0.0, -2.0, 0.5, 0.0)
    for method in ("auto", "grid"):
        compiled = BatchFuzzyGainScheduler(rule_base, configs, method=method)
        slow = plain.BatchFuzzyGainScheduler(rule_base, configs, method=method)
        assert np.array_equal(compiled.infer(e, ec), slow.infer(e, ec))
        assert np.array_equal(compiled.rule_activations, slow.rule_activations)
    one, plain_one = FuzzyGainScheduler(rule_base, configs[1]), plain.FuzzyGainScheduler(rule_base, configs[1])
    for x, y in zip(e[:8], ec[:8]):
        assert one.infer(x, y) == plain_one.infer(x, y)
        assert np.array_equal(one.rule_activations, plain_one.rule_activations)
    with pytest.raises(ValueError, match="input ec is NaN"):
        plain_one.infer(0.0, math.nan)
