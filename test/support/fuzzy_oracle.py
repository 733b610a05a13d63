"""scikit-fuzzy as the independent oracle of rfpid_control.fuzzy_scheduler (paper §III.B, eq. (17)-(18))."""

from __future__ import annotations

import numpy as np

from rfpid_control.fuzzy_scheduler import INPUTS, RuleBase

# Fuzzy units in = actual units in: q = p = 5 makes κ = 1 in eq. (18).
IDENTITY = {"fuzzy.e_range_m": 5.0, "fuzzy.ec_range_mps": 5.0}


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
