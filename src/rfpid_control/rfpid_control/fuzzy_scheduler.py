"""Mamdani fuzzy gain scheduler of the position-loop PID (FPID), paper §III.

Inputs are the position error ``e`` (m) and its rate ``ec`` (m/s). Eq. (18)
maps them to the fuzzy universe [-p, p] (p = 5) by dividing by
κ = q / p, with q = ``e_range_m`` or ``ec_range_mps``; values beyond ±q
saturate at the universe edge, ±inf included, and NaN raises ``ValueError``
naming the input (a NaN error is a fault upstream, not a zero error).
Defaults q_e = 2 m, q_ec = 2 m/s: tracking errors well under a metre then
span the Z to PM sets, and a take-off transient of metres saturates at "big". The
outputs kp0 [1/s], ki0 [1/s²], kd0 [-] come out on their fuzzy universes
[0, 7], [0, 1], [0, 0.1] and are multiplied by the output factors
``kp_scale``, ``ki_scale``, ``kd_scale`` (1.0 by default, so the universes are
the gains). The position PID turns metres of error into a velocity setpoint
(m/s), so kp0 of 1-3 1/s is the usual operating range.

Inference (§III.B-C): e has seven sets {NB, NM, NS, Z, PS, PM, PB}, ec three
{N, Z, P}, each output seven {ss, s, ms, m, mb, b, bb}: triangles inside, the
end sets shoulders reaching the universe edge (so saturated inputs are fully
"big" and end rules defuzzify near the range ends). A rule fires with
α = min(μ_e, μ_ec); each consequent set is clipped at α (min implication),
the clipped sets are joined by max, and the crisp gain is the centroid of
eq. (17), v = ∫x δ(x) dx / ∫δ(x) dx, by the trapezoid rule on a fixed grid of
``GRID_POINTS`` samples per output universe (within 1e-4 of each range of
scikit-fuzzy run on a fine grid; see test_fuzzy_scheduler.py). An empty
aggregate (impossible when the input sets cover their universes, which the
loader checks) gives the universe midpoint.

The rule table. The paper's Table 1 is an image we do not have, so the 21
rules in ``config/fuzzy_rules.yaml`` are ours, from the heuristics of §III.B.
"Growing" means e and ec have the same sign, "shrinking" opposite signs::

    e \\ ec   N (shrinking if e>0)  Z (steady)        P (growing if e>0)
    PB        m,  ss, bb            b,  m,  m         bb, ss, ss
    PM        ms, s,  b             mb, b,  m         b,  s,  s
    PS        s,  s,  mb            m,  bb, m         m,  ms, m
    Z         ms, s,  m             ms, ms, m         ms, s,  m
    (NS, NM, NB mirror PS, PM, PB with N and P swapped)

(each cell kp0, ki0, kd0). Reasons: large |e| and |ec| growing -> kp0 large,
ki0 and kd0 small (bb, ss, ss: push hardest, no integral windup, no
derivative kick); the middle (small error just starting to grow) -> medium,
unchanged; shrinking error -> micro-adjust against overshoot: less kp0 and
ki0, more kd0 to brake, the more so the bigger the error (full kd0 at big
error closing fast); ec = Z with e ≠ 0 (steady-state error) -> kp0 and ki0
large, kd0 unchanged (m), with ki0 largest at small offsets and only m at big
ones (windup); e = Z -> moderate gains (ms, kd0 m), the same for either sign
of ec. kp0 never goes below s (kp0 = 0 would open the position loop).
The table is symmetric under (e, ec) -> (-e, -ec) (the mirrored situation),
not under e -> -e alone: the sign of e·ec tells growing from shrinking.

Use::

    config = FuzzySchedulerConfig.from_params({"fuzzy": {"e_range_m": 2.0}})
    scheduler = FuzzyGainScheduler(load_rule_base(config.rules_path(config_dir)), config)
    kp0, ki0, kd0 = scheduler.infer(e, ec)
    scheduler.rule_activations   # 21 firing strengths, YAML rule order
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from rfpid_common.config_files import ConfigFileError, read_yaml
from rfpid_common.parameter_spec import ConfigError, ParamSpec, parse_section, renamed_section
from rfpid_control.membership import as_trapezoid, trapezoid, trapezoid_grid

INPUTS = ("e", "ec")
OUTPUTS = ("kp0", "ki0", "kd0")
GRID_POINTS = 481  # samples per output universe; centroid error < 1e-4 of the range with the default sets

SPECS = (
    ParamSpec("fuzzy.e_range_m", 2.0, "position error q_e mapped to the edge of the e universe, eq. (18)",
              lo=0.0, lo_open=True),
    ParamSpec("fuzzy.ec_range_mps", 2.0, "error rate q_ec mapped to the edge of the ec universe, eq. (18)",
              lo=0.0, lo_open=True),
    ParamSpec("fuzzy.kp_scale", 1.0, "output factor: kp0 = kp_scale x fuzzy kp0 (1/s)", lo=0.0, lo_open=True),
    ParamSpec("fuzzy.ki_scale", 1.0, "output factor: ki0 = ki_scale x fuzzy ki0 (1/s^2)", lo=0.0),
    ParamSpec("fuzzy.kd_scale", 1.0, "output factor: kd0 = kd_scale x fuzzy kd0", lo=0.0),
    ParamSpec("fuzzy.rules_file", "fuzzy_rules.yaml",
              "rule base YAML (membership functions and 21 rules); a relative path is taken from the config folder"),
)


@dataclass(frozen=True)
class FuzzySchedulerConfig:
    """Scaling factors of eq. (18) and the rule-base file (see ``SPECS``)."""

    e_range_m: float = 2.0
    ec_range_mps: float = 2.0
    kp_scale: float = 1.0
    ki_scale: float = 1.0
    kd_scale: float = 1.0
    rules_file: str = "fuzzy_rules.yaml"

    @classmethod
    def from_params(cls, mapping: Mapping[str, Any] | None = None, section: str = "fuzzy") -> "FuzzySchedulerConfig":
        """Validate the ``<section>.*`` keys of ``mapping`` (other keys belong to other configs)."""
        specs = SPECS if section == "fuzzy" else renamed_section(SPECS, "fuzzy", section)
        return cls(**parse_section(specs, mapping, section))

    def rules_path(self, config_dir: str | Path) -> Path:
        """``rules_file`` resolved against ``config_dir`` (an absolute path is kept)."""
        return Path(config_dir) / self.rules_file


@dataclass(frozen=True)
class FuzzyVariable:
    """A linguistic variable: universe ``[lo, hi]`` and its sets, in order, as trapezoids."""

    name: str
    lo: float
    hi: float
    set_names: tuple[str, ...]
    set_points: tuple[tuple[float, float, float, float], ...]

    def index(self, set_name: str) -> int:
        return self.set_names.index(set_name)


@dataclass(frozen=True)
class Rule:
    """if e is ``e`` and ec is ``ec`` then kp0 is ``kp0``, ki0 is ``ki0``, kd0 is ``kd0``."""

    e: str
    ec: str
    kp0: str
    ki0: str
    kd0: str


@dataclass(frozen=True)
class RuleBase:
    """A validated rule base: the five variables and the rules in file order."""

    path: str
    variables: Mapping[str, FuzzyVariable]
    rules: tuple[Rule, ...]


def load_rule_base(path: str | Path) -> RuleBase:
    """Read and validate a rule-base YAML (format: ``config/fuzzy_rules.yaml``).

    Raises ``ConfigError`` whose one-line message names the file and the key.
    """
    where = str(path)

    def fail(key: str, reason: str):
        raise ConfigError(f"{where}: {key}", reason)

    try:
        doc = read_yaml(Path(path))
    except ConfigFileError as err:
        raise ConfigError(where, str(err).removeprefix(f"{path}: ")) from None
    _check_keys(doc, "", ("universes", "sets", "rules"), fail)

    variables = {}
    for name in INPUTS + OUTPUTS:
        variables[name] = _load_variable(name, doc["universes"], doc["sets"], fail)
    for name in INPUTS:
        _check_coverage(variables[name], fail)

    rules_doc = doc["rules"]
    if not isinstance(rules_doc, list):
        fail("rules", "must be a list of rules")
    rules, seen = [], {}
    for i, item in enumerate(rules_doc):
        key = f"rules[{i}]"
        _check_keys(item, key + ".", INPUTS + OUTPUTS, fail)
        for name in INPUTS + OUTPUTS:
            value, names = item[name], variables[name].set_names
            if not isinstance(value, str) or value not in names:
                fail(f"{key}.{name}", f"unknown set {value!r} (expected one of {', '.join(names)})")
        pair = (item["e"], item["ec"])
        if pair in seen:
            fail(key, f"duplicate rule for e={pair[0]}, ec={pair[1]} (first at rules[{seen[pair]}])")
        seen[pair] = i
        rules.append(Rule(**{name: item[name] for name in INPUTS + OUTPUTS}))
    for e in variables["e"].set_names:
        for ec in variables["ec"].set_names:
            if (e, ec) not in seen:
                fail("rules", f"missing rule for e={e}, ec={ec} (one rule per (e, ec) pair)")
    return RuleBase(where, variables, tuple(rules))


def _check_keys(doc: Any, prefix: str, expected: tuple[str, ...], fail) -> None:
    where = prefix.rstrip(".") or "top level"
    if not isinstance(doc, dict):
        fail(where, f"must be a mapping with keys {', '.join(expected)}")
    for key in doc:
        if key not in expected:
            fail(f"{prefix}{key}", f"unknown key (expected one of {', '.join(expected)})")
    for key in expected:
        if key not in doc:
            fail(f"{prefix}{key}", "missing")


def _number(value: Any, key: str, fail) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        fail(key, f"must be a finite number (got {value!r})")
    return float(value)


def _load_variable(name: str, universes: Any, sets: Any, fail) -> FuzzyVariable:
    for section, doc in (("universes", universes), ("sets", sets)):
        if not isinstance(doc, dict) or name not in doc:
            fail(f"{section}.{name}", "missing")
    uni = universes[name]
    if not isinstance(uni, list) or len(uni) != 2:
        fail(f"universes.{name}", f"must be [lo, hi] (got {uni!r})")
    lo, hi = (_number(v, f"universes.{name}[{i}]", fail) for i, v in enumerate(uni))
    if not lo < hi:
        fail(f"universes.{name}", f"needs lo < hi (got {uni!r})")
    if name in INPUTS and lo != -hi:
        fail(f"universes.{name}", f"an input universe is [-p, p] for eq. (18) (got {uni!r})")
    if name in OUTPUTS and lo < 0.0:
        fail(f"universes.{name}", f"gains are non-negative: lo must be >= 0 (got {uni!r})")
    doc = sets[name]
    if not isinstance(doc, dict) or not doc:
        fail(f"sets.{name}", "must be a non-empty mapping of set name -> points")
    names, points = [], []
    for set_name, pts in doc.items():
        key = f"sets.{name}.{set_name}"
        if not isinstance(pts, list) or len(pts) not in (3, 4):
            fail(key, f"must be [a, b, c] (triangle) or [a, b, c, d] (trapezoid) (got {pts!r})")
        values = [_number(v, f"{key}[{i}]", fail) for i, v in enumerate(pts)]
        if any(x > y for x, y in zip(values, values[1:])):
            fail(key, f"points must be ordered a <= b <= c{' <= d' if len(values) == 4 else ''} (got {pts!r})")
        if values[0] == values[-1]:
            fail(key, f"a set must have non-zero width (got {pts!r})")
        if values[0] < lo or values[-1] > hi:
            fail(key, f"outside the universe [{lo:g}, {hi:g}] (got {pts!r})")
        if name in OUTPUTS and values[-1] - values[0] < 4.0 * (hi - lo) / (GRID_POINTS - 1):
            fail(key, f"narrower than 4 steps of the {GRID_POINTS}-point centroid grid (got {pts!r})")
        names.append(str(set_name))
        points.append(as_trapezoid(values))
    return FuzzyVariable(name, lo, hi, tuple(names), tuple(points))


def _check_coverage(var: FuzzyVariable, fail) -> None:
    """Every point of an input universe must belong to some set (else no rule could fire)."""
    marks = sorted({var.lo, var.hi, *(x for p in var.set_points for x in p if var.lo <= x <= var.hi)})
    probes = marks + [(x + y) / 2.0 for x, y in zip(marks, marks[1:])]
    for x in probes:
        if not any(trapezoid(x, *p) > 0.0 for p in var.set_points):
            fail(f"sets.{var.name}", f"no set covers {var.name} = {x:g} (the sets must cover the universe)")


class FuzzyGainScheduler:
    """kp0, ki0, kd0 of the position PID from (e, ec), eq. (17)-(18).

    ``infer`` keeps the firing strength of every rule of its last call in
    ``rule_activations`` (rule-file order) for recording and plots.
    """

    def __init__(self, rule_base: RuleBase, config: FuzzySchedulerConfig | None = None):
        self.rule_base = rule_base
        self.config = config or FuzzySchedulerConfig()
        v = rule_base.variables
        # eq. (18): fuzzy = actual / κ with κ = q / p.
        self._e_in = (v["e"].hi / self.config.e_range_m, v["e"].lo, v["e"].hi, v["e"].set_points)
        self._ec_in = (v["ec"].hi / self.config.ec_range_mps, v["ec"].lo, v["ec"].hi, v["ec"].set_points)
        self._pairs = [(v["e"].index(r.e), v["ec"].index(r.ec)) for r in rule_base.rules]
        outs = [v[name] for name in OUTPUTS]
        n_sets = max(len(o.set_names) for o in outs)
        u = np.linspace(0.0, 1.0, GRID_POINTS)
        # grid_mu[o, k, :] = membership of set k of output o on the grid (normalised to u in [0, 1]).
        self._grid_mu = np.zeros((len(outs), n_sets, GRID_POINTS))
        for o, var in enumerate(outs):
            for k, pts in enumerate(var.set_points):
                self._grid_mu[o, k] = trapezoid_grid(var.lo + (var.hi - var.lo) * u, *pts)
        # consequent[o, r] = index of the set that rule r gives output o.
        self._consequent = np.array([[var.index(getattr(r, var.name)) for r in rule_base.rules] for var in outs])
        self._rows = np.arange(len(outs))[:, None]
        w = np.full(GRID_POINTS, 1.0 / (GRID_POINTS - 1))
        w[[0, -1]] *= 0.5  # trapezoid-rule weights
        self._moments = np.stack([w * u, w], axis=1)  # aggregate @ moments = (∫uδ du, ∫δ du)
        scales = (self.config.kp_scale, self.config.ki_scale, self.config.kd_scale)
        self._out = [(var.lo, var.hi - var.lo, scale) for var, scale in zip(outs, scales)]
        self._activations = np.zeros(len(rule_base.rules))
        self._activations.flags.writeable = False

    @property
    def rule_activations(self) -> np.ndarray:
        """Firing strength α of each rule at the last ``infer`` call (read-only, rule-file order)."""
        return self._activations

    @property
    def output_max(self) -> tuple[float, float, float]:
        """The largest (kp0, ki0, kd0) the scheduler can give: each output universe's top × its scale."""
        kp, ki, kd = (scale * (lo + span) for lo, span, scale in self._out)
        return kp, ki, kd

    def infer(self, e: float, ec: float) -> tuple[float, float, float]:
        """(kp0, ki0, kd0) in actual units for error ``e`` (m) and error rate ``ec`` (m/s)."""
        mu_e = self._fuzzify(e, "e", self._e_in)
        mu_ec = self._fuzzify(ec, "ec", self._ec_in)
        alpha = np.array([min(mu_e[i], mu_ec[j]) for i, j in self._pairs])
        alpha.flags.writeable = False
        self._activations = alpha
        fired = np.flatnonzero(alpha)
        if fired.size:
            # Clip each fired rule's consequent set at its α (min), join by max. Two rules
            # naming the same set join as min(max α, μ), the same as clipping at the max.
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
        return [trapezoid(x, *p) for p in set_points]
